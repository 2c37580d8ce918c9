//! The `surgbench` command line.

use crate::analysis::handheld::{self as ha, WorkspaceModel};
use crate::analysis::master::{self as ma, MasterIndexOptions};
use crate::optimize::{self, DeSettings, GaSettings, OptResult};
use crate::output::{ensure_parent, print_json, write_atomic, UserError};
use crate::plot;
use crate::reproduce::{self, ReproduceOptions};
use clap::{Args, Parser, Subcommand, ValueEnum};
use controller::handheld::{GammaReading, HandheldGeometry};
use controller::master::MasterGeometry;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// surgbench: a physics-simulation test bench for a handheld laminae-grinding robot and a
/// force-feedback master arm.
#[derive(Parser, Debug)]
#[command(name = "surgbench", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Design analysis of one geometry (workspace, indices).
    #[command(subcommand)]
    Analyze(AnalyzeCommand),
    /// Re-optimise a geometry with the papers' genetic algorithm (or differential evolution).
    #[command(subcommand)]
    Optimize(OptimizeCommand),
    /// Print every figure of the papers the bench can compute, beside the paper's.
    Reproduce(ReproduceArgs),
    /// Write the model files: URDF + meshes of H or M, or the bone block mesh.
    #[command(subcommand)]
    Model(crate::models::ModelCommand),
    /// Run a grinding scenario headless and print the paper's metrics (a file, or the name of
    /// a built-in scenario: `surgbench run paper_assisted`).
    Run(RunArgs),
    /// List the built-in scenarios (the shipped ones, embedded in the binary).
    Scenarios,
    /// Print (or write) the JSON Schema of the scenario or the sweep files, for TOML editors
    /// (a `#:schema PATH` first line; docs/scenario_keys.md says how).
    Schema(SchemaArgs),
    /// A built-in scenario's TOML.
    #[command(subcommand)]
    Scenario(ScenarioCommand),
    /// Fit the operator model's drift to the paper's UNASSISTED figures (never the assisted).
    Calibrate(CalibrateArgs),
    /// Run a sweep: a scenario crossed with axes of its keys, over many seeds, on this machine
    /// or as one shard of a Slurm job array or Kubernetes Indexed Job; `sweep merge` joins the
    /// shards.
    Sweep(crate::sweep::SweepArgs),
    /// The predictive distribution of a scenario's metrics over the priors of every
    /// uncalibrated parameter × seeds (Latin hypercube on the sweep engine), with a
    /// sensitivity table.
    Predict(crate::predict::PredictArgs),
    /// The paper's workspace and positioning experiments on a unit as built, and the unit's
    /// kinematic calibration.
    #[command(subcommand)]
    Experiment(crate::experiment::command::ExperimentCommand),
    /// Read a rerun recording (`run --record`) back and print a summary: entities, time
    /// range, sample counts and the metrics recomputed from the recorded trajectory.
    Inspect(InspectArgs),
    /// Write a recording's data as tables (CSV or Parquet): one row per physics step (time,
    /// the burr in the task frame, the path errors, the sliders, the cutting force), and the
    /// tracker samples as their own table.
    Export(crate::record::export::ExportArgs),
}

#[derive(Args, Debug)]
struct SchemaArgs {
    /// Which files' schema.
    #[arg(value_enum, default_value_t = SchemaKind::Scenario)]
    kind: SchemaKind,
    /// Write it to this file instead of standard output.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing file.
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SchemaKind {
    /// Scenario files (`scenarios/*.toml`).
    Scenario,
    /// Sweep files (`sweeps/*.toml`).
    Sweep,
}

fn run_schema(a: &SchemaArgs) -> Result<(), UserError> {
    use crate::scenario::schema;
    let text = schema::render(&match a.kind {
        SchemaKind::Scenario => schema::scenario_schema(),
        SchemaKind::Sweep => crate::sweep::schema::sweep_schema(),
    });
    match &a.out {
        None => crate::out!("{text}"),
        Some(p) => {
            crate::output::refuse_existing(p, "--out", "schema", a.force)?;
            write_atomic(p, text.as_bytes())?;
        }
    }
    Ok(())
}

#[derive(Subcommand, Debug)]
enum ScenarioCommand {
    /// Print a built-in scenario's TOML to start a new one from (its model paths point at the
    /// built-in models, so the text works saved anywhere): `surgbench scenario show
    /// paper_assisted > mine.toml`.
    Show {
        /// The scenario's name (`surgbench scenarios` lists them).
        name: String,
    },
}

fn run_scenarios() -> Result<(), UserError> {
    let list = crate::builtin::scenarios();
    let width = list.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (name, text) in &list {
        let description = toml::from_str::<toml::Table>(text)
            .ok()
            .and_then(|t| t.get("description")?.as_str().map(str::to_owned))
            .unwrap_or_default();
        crate::outln!("{name:<width$}  {description}");
    }
    crate::outln!(
        "\n(run one by name from any folder: `surgbench run {}`; `surgbench scenario show NAME` \
         prints its TOML)",
        list.first().map_or("NAME", |(n, _)| n)
    );
    Ok(())
}

#[derive(Args, Debug)]
struct InspectArgs {
    /// The `.rrd` file.
    file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Read a partial recording too (cut off, empty, or without the run's metrics: a killed
    /// run, a viewer's saved live stream): print what it holds and name what is missing.
    /// Without it such a file is an error (exit 2).
    #[arg(long)]
    lenient: bool,
}

fn run_inspect(a: &InspectArgs) -> Result<(), UserError> {
    let i = if a.lenient {
        crate::record::inspect_lenient(&a.file)?
    } else {
        crate::record::inspect(&a.file)?
    };
    if a.json {
        return print_json(&i);
    }
    for m in &i.missing {
        crate::outln!("missing: {m}");
    }
    crate::outln!("{}: application '{}'", a.file.display(), i.application_id);
    match i.time_range_s {
        Some((t0, t1)) => crate::outln!("sim_time {t0:.3} … {t1:.3} s"),
        None => crate::outln!("no sim_time data"),
    }
    crate::outln!(
        "{} decimated frames ({}), {} burr samples ({})",
        i.frames,
        crate::record::FRAME_ENTITY,
        i.burr_samples,
        crate::record::BURR_TASK_ENTITY
    );
    crate::outln!("{:<36} {:>8} {:>7}", "entity", "rows", "static");
    for (name, e) in &i.entities {
        crate::outln!("{name:<36} {:>8} {:>7}", e.rows, e.static_rows);
    }
    if let Some(m) = &i.master {
        crate::outln!(
            "master arm: {} links, {} frames, {} torque samples, largest |τ| {:.3} / {:.3} / {:.3} N·m (limit {}), largest haptic force {:.2} N",
            m.links.len(),
            m.frames,
            m.torque_samples,
            m.max_torque_nm[0],
            m.max_torque_nm[1],
            m.max_torque_nm[2],
            m.torque_limit_nm
                .map_or("not recorded".to_string(), |l| format!("{l:.3} N·m")),
            m.max_haptic_force_n
        );
    }
    if let Some(e) = &i.recomputed {
        crate::outln!(
            "recomputed from the recorded trace: depth {:.4} mm, horizontal {:.4} mm, combined {:.4} mm ({} samples)",
            e.depth_mm, e.horizontal_mm, e.combined_mm, e.samples
        );
    }
    if let Some(r) = i
        .recorded
        .as_ref()
        .and_then(|v| v.get("run")?.get("errors").cloned())
    {
        let g = |k: &str| r.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        crate::outln!(
            "stored by the run:                  depth {:.4} mm, horizontal {:.4} mm, combined {:.4} mm",
            g("depth_mm"),
            g("horizontal_mm"),
            g("combined_mm")
        );
    }
    Ok(())
}

#[derive(Subcommand, Debug)]
enum AnalyzeCommand {
    /// The handheld robot H: good workspace (eq. 18–19), occupied space (eq. 21), η (eq. 20).
    Handheld(AnalyzeHandheld),
    /// The master arm M: conditioning index η, fluctuation σ, f = η − σ, good-dexterity volume.
    Master(AnalyzeMaster),
}

#[derive(Subcommand, Debug)]
enum OptimizeCommand {
    /// Maximise η = V_w / V_R of H over 20 ≤ r ≤ 30, 30 ≤ R ≤ 50, 40 ≤ L ≤ 60 mm.
    Handheld(OptimizeHandheld),
    /// Maximise f = η − σ of M over 200 ≤ a2 ≤ 300, 150 ≤ a3 ≤ 200, 90 ≤ a4 ≤ 110 mm.
    Master(OptimizeMaster),
}

/// Handheld geometry in millimetres (defaults: the paper's initial design).
#[derive(Args, Debug, Clone)]
struct HandheldGeometryArgs {
    /// Moving-platform radius r, mm.
    #[arg(long = "r", default_value_t = 23.0, allow_negative_numbers = true)]
    r: f64,
    /// Base radius R, mm.
    #[arg(long = "R", default_value_t = 40.0, allow_negative_numbers = true)]
    big_r: f64,
    /// Link length L, mm.
    #[arg(long = "L", default_value_t = 50.0, allow_negative_numbers = true)]
    l: f64,
}

/// The model choices of the good workspace.
#[derive(Args, Debug, Clone)]
struct HandheldModelArgs {
    /// How the ball-joint rotation γ of eq. 18 is read: cone, out-of-plane, about-na, in-plane.
    #[arg(long, default_value = "cone", value_parser = parse_reading)]
    gamma_reading: GammaReading,
    /// γ_max in degrees (paper: 15).
    #[arg(long, default_value_t = ha::PAPER_GAMMA_MAX_DEG, allow_negative_numbers = true)]
    gamma_max_deg: f64,
    /// LTI threshold (paper: 0.5).
    #[arg(long, default_value_t = ha::PAPER_LTI_MIN, allow_negative_numbers = true)]
    lti_min: f64,
    /// Monte Carlo samples N₀ (paper: 200000).
    #[arg(long, default_value_t = ha::PAPER_SAMPLES)]
    samples: usize,
    /// Seed of the Monte Carlo samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn parse_reading(s: &str) -> Result<GammaReading, String> {
    s.parse()
}

#[derive(Args, Debug)]
struct AnalyzeHandheld {
    #[command(flatten)]
    geometry: HandheldGeometryArgs,
    #[command(flatten)]
    model: HandheldModelArgs,
    /// Evaluate every γ reading, not only --gamma-reading.
    #[arg(long)]
    all_readings: bool,
    /// Write a picture of the good workspace (X–Y and X–Z projections) to this PNG file.
    #[arg(long)]
    picture: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Master geometry in millimetres (defaults: the paper's initial design).
#[derive(Args, Debug, Clone)]
struct MasterGeometryArgs {
    /// Link a2, mm.
    #[arg(long, default_value_t = 250.0, allow_negative_numbers = true)]
    a2: f64,
    /// Link a3, mm.
    #[arg(long, default_value_t = 175.0, allow_negative_numbers = true)]
    a3: f64,
    /// Link a4, mm.
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    a4: f64,
}

/// The model choices of the master indices.
#[derive(Args, Debug, Clone)]
struct MasterModelArgs {
    /// Jacobian: 3x3 positional or 6x6 over the six active joints.
    #[arg(long, value_enum, default_value_t = MasterIndexOptions::default().jacobian)]
    jacobian: ma::JacobianForm,
    /// Length unit of the 6x6 Jacobian's translational rows.
    #[arg(long, value_enum, default_value_t = MasterIndexOptions::default().length_unit)]
    length_unit: ma::LengthUnit,
    /// σ of eq. 19 as standard deviation or variance.
    #[arg(long, value_enum, default_value_t = MasterIndexOptions::default().sigma)]
    sigma: ma::SigmaReading,
    /// Sample uniformly in joint space or in the Cartesian workspace.
    #[arg(long, value_enum, default_value_t = MasterIndexOptions::default().sampling)]
    sampling: ma::Sampling,
    /// Samples per evaluation.
    #[arg(long, default_value_t = MasterIndexOptions::default().samples)]
    samples: usize,
    /// Seed of the samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl MasterModelArgs {
    fn options(&self) -> Result<MasterIndexOptions, UserError> {
        if self.samples == 0 {
            return Err(UserError::input("--samples must be at least 1"));
        }
        Ok(MasterIndexOptions {
            jacobian: self.jacobian,
            length_unit: self.length_unit,
            sigma: self.sigma,
            sampling: self.sampling,
            samples: self.samples,
            seed: self.seed,
        })
    }
}

#[derive(Args, Debug)]
struct AnalyzeMaster {
    #[command(flatten)]
    geometry: MasterGeometryArgs,
    #[command(flatten)]
    model: MasterModelArgs,
    /// Write a dexterity picture (X–Y and X–Z projections, coloured by 1/κ) to this PNG file.
    #[arg(long)]
    picture: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum OptimizerChoice {
    /// The papers' genetic algorithm.
    Ga,
    /// Differential evolution (metaheuristics-nature).
    De,
    /// Both, and a verdict on whether the GA found the DE optimum.
    Both,
}

/// Settings shared by both optimisations.
#[derive(Args, Debug, Clone)]
struct OptimizerArgs {
    /// Which optimiser.
    #[arg(long, value_enum, default_value_t = OptimizerChoice::Ga)]
    optimizer: OptimizerChoice,
    /// Seed of the optimiser.
    #[arg(long, default_value_t = 1)]
    opt_seed: u64,
    /// Population size (default: the paper's 200).
    #[arg(long)]
    population: Option<usize>,
    /// Generations (default: the paper's, 100 for H, 120 for M).
    #[arg(long)]
    generations: Option<usize>,
    /// Folder for the evolution curve (CSV and PNG) and the result (JSON).
    #[arg(long, default_value = "out/optimize")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum EstimatorChoice {
    /// The paper's Monte Carlo estimator (eq. 19).
    Mc,
    /// The deterministic column quadrature (h = 0.1 mm).
    Quadrature,
}

#[derive(Args, Debug)]
struct OptimizeHandheld {
    #[command(flatten)]
    model: HandheldModelArgs,
    /// Estimator of V_w inside the fitness.
    #[arg(long, value_enum, default_value_t = EstimatorChoice::Mc)]
    estimator: EstimatorChoice,
    #[command(flatten)]
    opt: OptimizerArgs,
}

#[derive(Args, Debug)]
struct OptimizeMaster {
    #[command(flatten)]
    model: MasterModelArgs,
    #[command(flatten)]
    opt: OptimizerArgs,
}

#[derive(Args, Debug)]
struct ReproduceArgs {
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Samples per evaluation inside the master GA (final figures use 200000).
    #[arg(long, default_value_t = ReproduceOptions::default().master_ga_samples)]
    master_ga_samples: usize,
    /// Also write the evolution curves (CSV, PNG) and pictures into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Parses the arguments and runs the command; the caller prints the error and exits with its
/// code.
pub fn run(cli: Cli) -> Result<(), UserError> {
    match cli.command {
        Command::Analyze(AnalyzeCommand::Handheld(a)) => analyze_handheld(&a),
        Command::Analyze(AnalyzeCommand::Master(a)) => analyze_master(&a),
        Command::Optimize(OptimizeCommand::Handheld(a)) => optimize_handheld(&a),
        Command::Optimize(OptimizeCommand::Master(a)) => optimize_master(&a),
        Command::Reproduce(a) => run_reproduce(&a),
        Command::Model(c) => run_model(&c),
        Command::Run(a) => run_run(&a),
        Command::Calibrate(a) => run_calibrate(&a),
        Command::Inspect(a) => run_inspect(&a),
        Command::Scenarios => run_scenarios(),
        Command::Schema(a) => run_schema(&a),
        Command::Scenario(ScenarioCommand::Show { name }) => {
            crate::out!("{}", crate::builtin::scenario_to_copy(&name)?);
            Ok(())
        }
        Command::Export(a) => {
            for (p, rows) in crate::record::export::run(&a)? {
                eprintln!("wrote {} ({rows} rows)", p.display());
            }
            Ok(())
        }
        Command::Experiment(c) => crate::experiment::command::run(&c),
        Command::Predict(a) => crate::predict::run(&a, &INTERRUPT, install_interrupt_handler),
        Command::Sweep(a) => crate::sweep::command::run(&a, &INTERRUPT, install_interrupt_handler),
    }
}

/// `surgbench model …` (see [`crate::models::command`]).
fn run_model(c: &crate::models::ModelCommand) -> Result<(), UserError> {
    crate::models::command::run(c)
}

fn handheld_geometry(a: &HandheldGeometryArgs) -> Result<HandheldGeometry, UserError> {
    let g = HandheldGeometry::from_mm(a.r, a.big_r, a.l);
    g.validate()
        .map_err(|e| UserError::input(format!("invalid handheld geometry: {e}")))?;
    Ok(g)
}

fn handheld_model(a: &HandheldModelArgs) -> Result<WorkspaceModel, UserError> {
    if !(a.gamma_max_deg.is_finite() && a.gamma_max_deg > 0.0 && a.gamma_max_deg < 90.0) {
        return Err(UserError::input(format!(
            "--gamma-max-deg must lie in (0, 90) degrees (got {})",
            a.gamma_max_deg
        )));
    }
    if !(a.lti_min.is_finite() && (0.0..1.0).contains(&a.lti_min)) {
        return Err(UserError::input(format!(
            "--lti-min must lie in [0, 1) (got {})",
            a.lti_min
        )));
    }
    if a.samples == 0 {
        return Err(UserError::input("--samples must be at least 1"));
    }
    Ok(WorkspaceModel {
        gamma_reading: a.gamma_reading,
        gamma_max_rad: a.gamma_max_deg.to_radians(),
        lti_min: a.lti_min,
    })
}

fn master_geometry(a: &MasterGeometryArgs) -> Result<MasterGeometry, UserError> {
    let g = MasterGeometry::from_mm(a.a2, a.a3, a.a4);
    ma::validate(&g).map_err(|e| UserError::input(format!("invalid master geometry: {e}")))?;
    Ok(g)
}

fn warn_outside(names: &[&str], x: &[f64], bounds: &[(f64, f64)]) {
    for ((n, v), (lo, hi)) in names.iter().zip(x).zip(bounds) {
        if v < lo || v > hi {
            eprintln!(
                "warning: {n} = {v} mm lies outside the paper's design space [{lo}, {hi}] mm"
            );
        }
    }
}

fn analyze_handheld(a: &AnalyzeHandheld) -> Result<(), UserError> {
    let g = handheld_geometry(&a.geometry)?;
    let base = handheld_model(&a.model)?;
    warn_outside(
        &["r", "R", "L"],
        &[a.geometry.r, a.geometry.big_r, a.geometry.l],
        &ha::DESIGN_BOUNDS_MM,
    );
    let readings: Vec<GammaReading> = if a.all_readings {
        GammaReading::ALL.to_vec()
    } else {
        vec![base.gamma_reading]
    };
    let reports: Vec<ha::DesignReport> = readings
        .iter()
        .map(|&r| {
            let m = WorkspaceModel {
                gamma_reading: r,
                ..base
            };
            ha::design_report(&g, &m, a.model.samples, a.model.seed)
        })
        .collect();
    if let Some(path) = &a.picture {
        let ev = ha::Evaluator::new(&g, &base);
        let pts = ha::good_points_mm(&ev, 5e-4);
        ensure_parent(path)?;
        plot::scatter_projections_png(
            path,
            &format!(
                "Good workspace of H (r {}, R {}, L {} mm; γ {} ≤ {}°, LTI > {})",
                a.geometry.r,
                a.geometry.big_r,
                a.geometry.l,
                base.gamma_reading,
                a.model.gamma_max_deg,
                base.lti_min
            ),
            &pts,
            None,
            &[],
            ["x", "y", "z"],
        )
        .map_err(|e| UserError::failure(format!("cannot write {}: {e}", path.display())))?;
        eprintln!("wrote {} ({} grid points)", path.display(), pts.len());
    }
    if a.json {
        return print_json(&reports);
    }
    crate::outln!(
        "handheld robot H: r = {} mm, R = {} mm, L = {} mm (tool offset e = {:.3} mm, stroke {} mm)",
        a.geometry.r,
        a.geometry.big_r,
        a.geometry.l,
        g.e_m * 1e3,
        g.stroke_m * 1e3
    );
    crate::outln!(
        "occupied space V_R (eq. 21) = {:.4e} mm³",
        reports[0].occupied_mm3
    );
    for rep in &reports {
        crate::outln!(
            "γ reading {:<13} γmax {:>5.1}°  LTI > {}",
            rep.model.gamma_reading,
            rep.model.gamma_max_rad.to_degrees(),
            rep.model.lti_min
        );
        crate::outln!(
            "  V_w Monte Carlo (eq. 19, N₀ = {}, seed {}) = {:.4e} ± {:.0} mm³ (1 s.e.)",
            rep.monte_carlo.samples,
            rep.monte_carlo.seed,
            rep.monte_carlo.volume_mm3,
            rep.monte_carlo.std_error_mm3
        );
        crate::outln!(
            "  V_w quadrature (h = {} mm, exact in z)     = {:.4e} mm³ (at 2h: {:.4e})",
            rep.quadrature.h_m * 1e3,
            rep.quadrature.volume_mm3,
            rep.quadrature.volume_2h_mm3
        );
        crate::outln!(
            "  η = V_w / V_R = {:.4} (quadrature), {:.4} (Monte Carlo)",
            rep.eta,
            rep.eta_monte_carlo
        );
        let lo = rep.quadrature.bbox_lo_m.map(|v| v * 1e3);
        let hi = rep.quadrature.bbox_hi_m.map(|v| v * 1e3);
        crate::outln!(
            "  good workspace spans x {:.1}…{:.1}, y {:.1}…{:.1}, z {:.1}…{:.1} mm{}",
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            if rep.paper_box_holds_workspace {
                ""
            } else {
                " — beyond the paper's 44×32×80 mm box: the Monte Carlo figure underestimates"
            }
        );
    }
    crate::outln!("paper (initial design, γmax 15°): V_w = 1.62e4 mm³, V_R = 1.50e5 mm³");
    Ok(())
}

fn analyze_master(a: &AnalyzeMaster) -> Result<(), UserError> {
    let g = master_geometry(&a.geometry)?;
    let opts = a.model.options()?;
    warn_outside(
        &["a2", "a3", "a4"],
        &[a.geometry.a2, a.geometry.a3, a.geometry.a4],
        &ma::DESIGN_BOUNDS_MM,
    );
    let mi = ma::master_indices(&g, &opts);
    if let Some(path) = &a.picture {
        let samples = ma::dexterity_samples(&g, &opts, 20_000);
        let pts: Vec<[f64; 3]> = samples.iter().map(|s| s.p_mm).collect();
        let vals: Vec<f64> = samples.iter().map(|s| s.inv_kappa).collect();
        ensure_parent(path)?;
        plot::scatter_projections_png(
            path,
            &format!(
                "Dexterity 1/κ of M (a2 {}, a3 {}, a4 {} mm; {:?} J, {:?} sampling)",
                a.geometry.a2, a.geometry.a3, a.geometry.a4, opts.jacobian, opts.sampling
            ),
            &pts,
            Some(&vals),
            &plot::dexterity_classes(),
            ["x", "y", "z"],
        )
        .map_err(|e| UserError::failure(format!("cannot write {}: {e}", path.display())))?;
        eprintln!("wrote {} ({} samples)", path.display(), pts.len());
    }
    if a.json {
        #[derive(Serialize)]
        struct Out<'a> {
            a2_mm: f64,
            a3_mm: f64,
            a4_mm: f64,
            model: String,
            indices: &'a ma::MasterIndices,
        }
        return print_json(&Out {
            a2_mm: a.geometry.a2,
            a3_mm: a.geometry.a3,
            a4_mm: a.geometry.a4,
            model: ma::describe(&opts),
            indices: &mi,
        });
    }
    crate::outln!(
        "master arm M: a2 = {} mm, a3 = {} mm, a4 = {} mm",
        a.geometry.a2,
        a.geometry.a3,
        a.geometry.a4
    );
    crate::outln!("model: {}", ma::describe(&opts));
    crate::outln!("  global conditioning index η = mean 1/κ = {:.4}", mi.gci);
    crate::outln!("  fluctuation σ                          = {:.4}", mi.sigma);
    crate::outln!("  comprehensive index f = η − σ          = {:.4}", mi.f);
    crate::outln!(
        "  samples: poor (1/κ < 0.2) {:.1} %, medium {:.1} %, good (≥ 0.5) {:.1} %",
        mi.frac_poor * 100.0,
        mi.frac_medium * 100.0,
        mi.frac_good * 100.0
    );
    crate::outln!(
        "  good-dexterity volume (1/κ ≥ 0.5) = {:.4e} mm³ of {:.4e} mm³ reachable",
        mi.good_volume_mm3,
        mi.reachable_volume_mm3
    );
    crate::outln!("paper (initial design 250/175/100): f_b = 0.3315");
    Ok(())
}

fn settings_override(mut s: GaSettings, opt: &OptimizerArgs) -> Result<GaSettings, UserError> {
    if let Some(p) = opt.population {
        if p < 2 {
            return Err(UserError::input("--population must be at least 2"));
        }
        s.population = p;
        s.elites = s.elites.min(p / 5);
    }
    if let Some(g) = opt.generations {
        s.generations = g;
    }
    Ok(s)
}

#[derive(Serialize)]
struct OptimizeOutput<'a> {
    robot: &'a str,
    model: String,
    bounds: &'a optimize::Bounds,
    results: &'a [OptResult],
    verdict: Option<String>,
}

/// An optimisation task as the command line runs it.
struct Task<'a> {
    /// "handheld" or "master" (used in file names).
    robot: &'a str,
    /// The model choices, for the report.
    model: String,
    problem: optimize::Problem<'a>,
    bounds: optimize::Bounds,
    ga_settings: GaSettings,
    /// The quantity the user cares about from a fitness value (η = 1 − fitness, f = −fitness).
    to_quality: fn(f64) -> f64,
    quality_name: &'a str,
}

fn run_optimizers(task: Task<'_>, opt: &OptimizerArgs) -> Result<(), UserError> {
    let Task {
        robot,
        model,
        problem,
        bounds,
        ga_settings,
        to_quality,
        quality_name,
    } = task;
    let bounds = &bounds;
    let settings = settings_override(ga_settings, opt)?;
    let progress = !opt.quiet && !opt.json;
    let mut results = Vec::new();
    if matches!(opt.optimizer, OptimizerChoice::Ga | OptimizerChoice::Both) {
        results.push(optimize::ga(
            problem,
            bounds,
            &settings,
            opt.opt_seed,
            progress,
        ));
    }
    if matches!(opt.optimizer, OptimizerChoice::De | OptimizerChoice::Both) {
        let de = DeSettings::new(settings.population, settings.generations);
        results.push(optimize::de(problem, bounds, &de, opt.opt_seed, progress));
    }
    let verdict = (results.len() == 2).then(|| {
        let (qg, qd) = (to_quality(results[0].best_f), to_quality(results[1].best_f));
        if qg >= qd - 1e-3 * qd.abs() {
            format!("the GA reached the optimum DE found ({quality_name} {qg:.5} vs {qd:.5})")
        } else {
            format!("the GA stopped short of the DE optimum ({quality_name} {qg:.5} vs {qd:.5})")
        }
    });
    // Files: history CSV per optimiser, one PNG, one JSON.
    let dir = &opt.out;
    for r in &results {
        let csv = dir.join(format!(
            "{robot}-{}-seed{}.csv",
            r.optimizer.to_lowercase(),
            r.seed
        ));
        write_csv(&csv, r)?;
    }
    let png = dir.join(format!("{robot}-evolution-seed{}.png", opt.opt_seed));
    ensure_parent(&png)?;
    let refs: Vec<&OptResult> = results.iter().collect();
    plot::evolution_png(
        &png,
        &format!("{robot}: fitness per generation ({model})"),
        &refs,
    )
    .map_err(|e| UserError::failure(format!("cannot write {}: {e}", png.display())))?;
    let out = OptimizeOutput {
        robot,
        model: model.clone(),
        bounds,
        results: &results,
        verdict: verdict.clone(),
    };
    let json = serde_json::to_vec_pretty(&out)
        .map_err(|e| UserError::failure(format!("cannot encode JSON: {e}")))?;
    let json_path = dir.join(format!("{robot}-result-seed{}.json", opt.opt_seed));
    write_atomic(&json_path, &json)?;
    if opt.json {
        return print_json(&out);
    }
    crate::outln!("{robot}: {model}");
    for r in &results {
        crate::outln!(
            "{} (seed {}, {} evaluations): best {} = {} → {quality_name} = {:.5}",
            r.optimizer,
            r.seed,
            r.evaluations,
            bounds.names.join(", "),
            fmt_vec(&r.best_x),
            to_quality(r.best_f)
        );
        crate::outln!("  generation  best fitness  mean fitness");
        let step = (r.history.len() / 10).max(1);
        for h in r.history.iter().step_by(step) {
            crate::outln!("  {:>10}  {:>12.6}  {:>12.6}", h.generation, h.best, h.mean);
        }
        if let Some(last) = r.history.last() {
            crate::outln!(
                "  {:>10}  {:>12.6}  {:>12.6}",
                last.generation,
                last.best,
                last.mean
            );
        }
    }
    if let Some(v) = verdict {
        crate::outln!("{v}");
    }
    crate::outln!("wrote {} (CSV per optimiser, PNG, JSON)", dir.display());
    Ok(())
}

fn write_csv(path: &Path, r: &OptResult) -> Result<(), UserError> {
    ensure_parent(path)?;
    optimize::write_history_csv(path, r)
        .map_err(|e| UserError::failure(format!("cannot write {}: {e}", path.display())))
}

fn fmt_vec(x: &[f64]) -> String {
    let parts: Vec<String> = x.iter().map(|v| format!("{v:.3}")).collect();
    format!("({})", parts.join(", "))
}

fn optimize_handheld(a: &OptimizeHandheld) -> Result<(), UserError> {
    let model = handheld_model(&a.model)?;
    let estimator = match a.estimator {
        EstimatorChoice::Mc => ha::Estimator::MonteCarlo {
            samples: a.model.samples,
            seed: a.model.seed,
        },
        EstimatorChoice::Quadrature => ha::Estimator::Quadrature { h_m: 1e-4 },
    };
    let problem = |x: &[f64]| ha::fitness(x, &model, &estimator);
    let desc = format!(
        "fitness 1 − η; γ {} ≤ {}°, LTI > {}; {}",
        model.gamma_reading,
        a.model.gamma_max_deg,
        model.lti_min,
        match estimator {
            ha::Estimator::MonteCarlo { samples, seed } =>
                format!("Monte Carlo N₀ = {samples}, seed {seed}"),
            ha::Estimator::Quadrature { h_m } => format!("quadrature h = {} mm", h_m * 1e3),
        }
    );
    run_optimizers(
        Task {
            robot: "handheld",
            model: desc,
            problem: &problem,
            bounds: reproduce::handheld_bounds(),
            ga_settings: GaSettings::paper_handheld(),
            to_quality: |f| 1.0 - f,
            quality_name: "η",
        },
        &a.opt,
    )
}

fn optimize_master(a: &OptimizeMaster) -> Result<(), UserError> {
    let opts = a.model.options()?;
    let problem = |x: &[f64]| ma::fitness(x, &opts);
    run_optimizers(
        Task {
            robot: "master",
            model: format!("fitness −f; {}", ma::describe(&opts)),
            problem: &problem,
            bounds: reproduce::master_bounds(),
            ga_settings: GaSettings::paper_master(),
            to_quality: |f| -f,
            quality_name: "f",
        },
        &a.opt,
    )
}

fn run_reproduce(a: &ReproduceArgs) -> Result<(), UserError> {
    if a.master_ga_samples == 0 {
        return Err(UserError::input("--master-ga-samples must be at least 1"));
    }
    let t = std::time::Instant::now();
    let rep = reproduce::reproduce(&ReproduceOptions {
        seed: a.seed,
        master_ga_samples: a.master_ga_samples,
        progress: !a.quiet && !a.json,
    });
    if let Some(dir) = &a.out {
        write_reproduce_files(dir, &rep)?;
    }
    if a.json {
        return print_json(&rep);
    }
    crate::out!("{}", reproduce::render_table(&rep.rows));
    crate::outln!("({:.1} s)", t.elapsed().as_secs_f64());
    Ok(())
}

fn write_reproduce_files(dir: &Path, rep: &reproduce::Reproduction) -> Result<(), UserError> {
    for (name, r) in &rep.runs {
        write_csv(&dir.join(format!("{}.csv", name.replace(' ', "-"))), r)?;
    }
    let png = dir.join("evolution.png");
    ensure_parent(&png)?;
    let refs: Vec<&OptResult> = rep.runs.iter().map(|(_, r)| r).collect();
    let h: Vec<&OptResult> = refs
        .iter()
        .copied()
        .filter(|r| {
            rep.runs
                .iter()
                .any(|(n, x)| n.starts_with("handheld") && x == *r)
        })
        .collect();
    plot::evolution_png(&png, "H: 1 − η per generation (GA and DE)", &h)
        .map_err(|e| UserError::failure(format!("cannot write {}: {e}", png.display())))?;
    let json = serde_json::to_vec_pretty(rep)
        .map_err(|e| UserError::failure(format!("cannot encode JSON: {e}")))?;
    write_atomic(&dir.join("reproduce.json"), &json)
}

#[derive(Args, Debug)]
struct RunArgs {
    /// Scenario files (TOML); several are run one after the other and compared in one table.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Seed of the first repetition (default: the scenario's).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: Option<u64>,
    /// Repetitions (default: the scenario's).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_repeats)]
    repeats: Option<u32>,
    /// Set a scenario key over the file's (repeatable): `--set tracker.rate_hz=250`,
    /// `--set controller.kind=imu_fusion`. Checked as the file's own keys are.
    #[arg(long, value_name = "KEY=VALUE", value_parser = crate::compile::parse_override)]
    set: Vec<(String, toml::Value)>,
    /// Print one line per repetition too.
    #[arg(long)]
    per_run: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Record the first repetition to this rerun file (`.rrd`); overrides the scenario's
    /// `record`. Only with one scenario file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Rate of the recording's decimated content (poses, 3-D points, most plots), Hz; the
    /// task-frame burr trace and the path errors are recorded at every physics step.
    #[arg(long, default_value_t = crate::record::DEFAULT_RATE_HZ)]
    record_rate_hz: f64,
    /// Stream the first repetition live to a running rerun viewer or server (gRPC): HOST:PORT,
    /// a port, or a `rerun+http://…/proxy` URL; alone, the viewer's default 127.0.0.1:9876.
    /// With --record (or the scenario's `record`) the file is written too. One scenario file.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = crate::record::live::DEFAULT_URL, conflicts_with = "spawn")]
    connect: Option<String>,
    /// Start the rerun viewer (`rerun` on PATH) and stream the first repetition to it live.
    #[arg(long)]
    spawn: bool,
    /// For tests of the divergence guard: a non-finite force on the tool at this physics step
    /// of every repetition (the run must stop with exit code 3).
    #[arg(long, hide = true)]
    inject_nan_step: Option<usize>,
    /// Run in this world instead of the scenario's `world`: `ideal` turns every error source
    /// off (the exact robot, an unbiased tracker, exact registration, one operator).
    #[arg(long, value_enum)]
    world: Option<WorldArg>,
    /// Print wall-clock times to stderr: loading and building the models, and per repetition
    /// its measured steps' time and rate (without its set-up and positioning phase), as a
    /// peer engine's stepping loop is timed (benches/peer_mujoco.sh). Never in the output.
    #[arg(long)]
    timing: bool,
    /// Save the first repetition's drilled bone as a labelled NIfTI volume (`.nii` or
    /// `.nii.gz`) on the bone's voxel lattice (bone frame, mm): the cortical and cancellous
    /// labels of `[anatomy]` (1 and 2 by default; the block's bone is all cancellous) where
    /// bone is left, 10 where the run removed it. One scenario file.
    #[arg(long, value_name = "FILE")]
    drilled: Option<PathBuf>,
    /// Replace an existing --drilled file.
    #[arg(long, requires = "drilled")]
    force: bool,
}

/// The label of the removed voxels in `run --drilled`'s volume.
pub const DRILLED_REMOVED_LABEL: u8 = 10;

/// `--seed`: an integer ≥ 0 (clap's own message for `-1` would suggest `-- -1`).
fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim()
        .parse::<u64>()
        .map_err(|_| format!("a seed is an integer 0 ≤ seed ≤ 2⁶⁴ − 1 (got {s})"))
}

/// `--repeats`: a count (its range is the scenario's `repeats`, checked with the scenario).
fn parse_repeats(s: &str) -> Result<u32, String> {
    s.trim()
        .parse::<u32>()
        .map_err(|_| format!("repetitions are an integer 1 ≤ n ≤ 10000 (got {s})"))
}

/// `--world`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum WorldArg {
    /// Every error source at its scenario value.
    AsBuilt,
    /// Every error source off.
    Ideal,
}

fn run_run(a: &RunArgs) -> Result<(), UserError> {
    let started = std::time::Instant::now();
    // Load and validate every file before running any, so a typo in the last file does not
    // cost the runs of the first.
    let mut loaded: Vec<_> = a
        .files
        .iter()
        .map(|f| crate::compile::load_with(f, &a.set))
        .collect::<Result<_, _>>()?;
    if let Some(w) = a.world {
        for s in &mut loaded {
            s.scenario.world = match w {
                WorldArg::AsBuilt => crate::sources::WorldKind::AsBuilt,
                WorldArg::Ideal => crate::sources::WorldKind::Ideal,
            };
        }
    }
    for s in &loaded {
        crate::compile::check_overrides(s, a.seed, a.repeats)?;
    }
    if a.record.is_some() && loaded.len() > 1 {
        return Err(UserError::input(
            "--record: give one scenario file (or set `record` in each scenario)",
        ));
    }
    let live = match (&a.connect, a.spawn) {
        (Some(addr), _) => Some(crate::record::Live::Connect(
            crate::record::live::connect_url(addr)?,
        )),
        (None, true) => Some(crate::record::Live::Spawn),
        (None, false) => None,
    };
    if live.is_some() && loaded.len() > 1 {
        let flag = if a.spawn { "--spawn" } else { "--connect" };
        return Err(UserError::input(format!(
            "{flag}: give one scenario file (the first repetition of one run is streamed)"
        )));
    }
    if let Some(d) = &a.drilled {
        if loaded.len() > 1 {
            return Err(UserError::input(
                "--drilled: give one scenario file (the first repetition's bone is saved)",
            ));
        }
        let name = d.file_name().map(|n| n.to_string_lossy().into_owned());
        if !name.is_some_and(|n| n.ends_with(".nii") || n.ends_with(".nii.gz")) {
            return Err(UserError::input(format!(
                "--drilled: {} is not a NIfTI file name (end it in .nii or .nii.gz)",
                d.display()
            )));
        }
        crate::output::refuse_existing(d, "--drilled", "run", a.force)?;
    }
    if !(a.record_rate_hz.is_finite() && a.record_rate_hz > 0.0) {
        return Err(UserError::input(format!(
            "--record-rate-hz: must be a positive number (got {})",
            a.record_rate_hz
        )));
    }
    let models: Vec<crate::run::Model> = loaded
        .iter()
        .map(crate::run::Model::compile)
        .collect::<Result<_, _>>()?;
    if a.timing {
        eprintln!(
            "timing: loading and building {} model(s): {:.4} s",
            models.len(),
            started.elapsed().as_secs_f64()
        );
    }
    let plan: Vec<(u64, u32)> = models
        .iter()
        .map(|m| {
            let sc = &m.loaded().scenario;
            (a.seed.unwrap_or(sc.seed), a.repeats.unwrap_or(sc.repeats))
        })
        .collect();
    let total: u64 = models
        .iter()
        .zip(&plan)
        .map(|(m, (_, r))| m.rates.total_steps() as u64 * *r as u64)
        .sum();
    let bar = step_bar(total, !a.quiet && !a.json);
    let mut results = Vec::new();
    for (model, &(seed, repeats)) in models.iter().zip(&plan) {
        let s = model.loaded();
        bar.set_message(s.scenario.name.clone());
        let path = a.record.clone().or_else(|| s.scenario.record.clone());
        let record = (path.is_some() || live.is_some()).then(|| crate::record::RecordOptions {
            path,
            rate_hz: a.record_rate_hz,
            live: live.clone(),
        });
        let mut recorder = match &record {
            Some(r) => {
                install_interrupt_handler();
                Some(crate::record::Recorder::new(s, r)?)
            }
            None => None,
        };
        let labels = s
            .scenario
            .anatomy
            .as_ref()
            .map_or([1, 2], |an| [an.cortical_label, an.cancellous_label]);
        let drilled = a.drilled.as_ref().map(|_| crate::run::DrilledSink {
            seed,
            labels: [labels[0], labels[1], DRILLED_REMOVED_LABEL],
            volume: Default::default(),
        });
        let opts = crate::run::RunOptions {
            interrupt: &INTERRUPT,
            progress: Some(&bar),
            inject_nan_at_step: a.inject_nan_step,
            drilled: drilled.as_ref(),
        };
        let first = recorder
            .as_mut()
            .map(|r| r as &mut (dyn crate::run::Observer + Send));
        let result = crate::run::run_scenario(model, seed, repeats, &opts, first);
        if result.is_err() {
            bar.finish_and_clear();
        }
        let result = result?;
        let live_status = recorder.as_ref().and_then(|r| r.live_status());
        if a.timing {
            for r in &result.runs {
                bar.suspend(|| eprintln!("{}", timing_line(&result.scenario, r, model)));
            }
        }
        if let (Some(path), Some(sink)) = (&a.drilled, &drilled) {
            let vol = sink
                .volume
                .lock()
                .ok()
                .and_then(|mut v| v.take())
                .ok_or_else(|| {
                    UserError::failure(format!(
                        "--drilled: the repetition with seed {seed} left no bone to save"
                    ))
                })?;
            crate::anatomy::nifti::write_nifti(
                path,
                &vol,
                &format!("surgbench drilled bone: {} seed {seed}", s.scenario.name),
            )?;
            if !a.json {
                bar.suspend(|| eprintln!("saved seed {seed}'s drilled bone to {}", path.display()));
            }
        }
        results.push(result);
        if let Some(path) = record.as_ref().and_then(|r| r.path.as_ref()) {
            if !a.json {
                bar.suspend(|| eprintln!("recorded seed {seed} to {}", path.display()));
            }
        }
        match live_status {
            Some((url, None)) if !a.json => {
                bar.suspend(|| eprintln!("streamed seed {seed} to {url}"))
            }
            Some((url, Some(why))) => bar.suspend(|| {
                eprintln!(
                    "warning: the viewer at {url} did not take the whole stream of seed {seed} \
                     ({why}); the metrics and any --record file are complete"
                )
            }),
            _ => {}
        }
    }
    bar.finish_and_clear();
    if a.json {
        return print_json(&results);
    }
    let refs: Vec<&crate::run::ScenarioResult> = results.iter().collect();
    crate::out!("{}", crate::report::metrics_table(&refs));
    if a.per_run {
        for r in &results {
            crate::outln!(
                "\n{} (controller.kind = {:?})",
                r.scenario,
                crate::report::controller_kind(&r.controller)
            );
            crate::out!("{}", crate::report::runs_table(r));
        }
    }
    Ok(())
}

/// `--timing`'s line for one repetition.
fn timing_line(scenario: &str, r: &crate::run::RunResult, model: &crate::run::Model) -> String {
    if r.steps == 0 || r.measured_wall_s <= 0.0 {
        return format!(
            "timing: {scenario} seed {}: no measured steps; the repetition {:.4} s",
            r.seed, r.wall_s
        );
    }
    let rate = r.steps as f64 / r.measured_wall_s;
    let simulated = r.steps as f64 * model.rates.dt;
    format!(
        "timing: {scenario} seed {}: {} measured steps in {:.4} s ({rate:.0} steps/s, {:.1}× real \
         time); the repetition {:.4} s with its set-up and positioning",
        r.seed,
        r.steps,
        r.measured_wall_s,
        simulated / r.measured_wall_s,
        r.wall_s
    )
}

/// Set by the Ctrl-C handler: every running simulation stops at its next step (a recording
/// is then completed under `NAME.interrupted.rrd`).
pub static INTERRUPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Installs a SIGINT (Ctrl-C) handler that sets [`INTERRUPT`], so that a recorded run stops at
/// its next step and its file is completed; a second Ctrl-C exits at once.
pub fn install_interrupt_handler() {
    #[cfg(unix)]
    {
        extern "C" fn on_sigint(_: libc::c_int) {
            use std::sync::atomic::Ordering;
            if INTERRUPT.swap(true, Ordering::SeqCst) {
                // SAFETY: `_exit` is async-signal-safe.
                unsafe { libc::_exit(crate::run::INTERRUPTED_CODE) };
            }
        }
        // SAFETY: the handler only touches an atomic and calls `_exit`, both async-signal-safe.
        unsafe {
            libc::signal(
                libc::SIGINT,
                on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    }
}

/// Work that takes longer than this (s) shows its progress bar.
const BAR_AFTER_S: u64 = 2;

/// A progress bar over `total` physics steps on standard error: drawn only when `show`, when
/// standard error is a terminal (indicatif's draw target hides itself otherwise), and only
/// once the work has taken [`BAR_AFTER_S`] (short runs print nothing extra).
fn step_bar(total: u64, show: bool) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template(
            "{msg:24} [{bar:30}] {percent:>3}% of the simulated steps, {elapsed} (ETA {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let b = bar.clone();
    std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_secs(BAR_AFTER_S));
        if !b.is_finished() {
            b.set_draw_target(ProgressDrawTarget::stderr());
        }
    });
    bar
}

#[derive(Args, Debug)]
struct CalibrateArgs {
    /// The scenario whose operator is fitted (its controller is replaced by the locked robot):
    /// a file, or a built-in scenario's name.
    #[arg(default_value = "paper_unassisted")]
    file: PathBuf,
    /// Rounds: a proportional step, then secant steps (`calibrate::drift_step`).
    #[arg(long, default_value_t = 4)]
    rounds: usize,
    /// Repetitions per round: the same seeds every round, from 1001 (disjoint from the
    /// scenarios').
    #[arg(long, default_value_t = crate::calibrate::DEFAULT_REPEATS)]
    repeats: u32,
    /// Write the fitted [operator] block into these scenario files.
    #[arg(long, num_args = 1..)]
    write: Vec<PathBuf>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

fn run_calibrate(a: &CalibrateArgs) -> Result<(), UserError> {
    // A fit converges in a few rounds; 10 000 repetitions a round is the scenario's own bound.
    if !(1..=100).contains(&a.rounds) || !(1..=10_000).contains(&a.repeats) {
        return Err(UserError::input(format!(
            "--rounds = {}, --repeats = {}: must be 1 ≤ rounds ≤ 100 and 1 ≤ repeats ≤ 10000",
            a.rounds, a.repeats
        )));
    }
    let s = crate::compile::load(&a.file)?;
    if s.master_urdf_path.is_some() {
        return Err(UserError::input(format!(
            "{}: calibrate fits the operator on the handheld paper's unassisted figures and needs \
             a handheld scenario (paper_unassisted); this one is teleoperated (--write may name \
             teleoperated files to receive the fitted block)",
            a.file.display()
        )));
    }
    // Check the files to be written before spending the calibration's time.
    let targets: Vec<(PathBuf, String)> = a
        .write
        .iter()
        .map(|f| crate::compile::load(f).map(|l| (f.clone(), l.text)))
        .collect::<Result<_, _>>()?;
    let steps = (s.scenario.duration_s * s.scenario.physics.rate_hz).round() as u64;
    let bar = step_bar(
        steps * a.repeats as u64 * a.rounds as u64,
        !a.quiet && !a.json,
    );
    bar.set_message("calibration");
    let opts = crate::run::RunOptions {
        progress: Some(&bar),
        ..Default::default()
    };
    let c = crate::calibrate::calibrate(&s, a.rounds, a.repeats, &opts);
    bar.finish_and_clear();
    let c = c?;
    let block = crate::calibrate::operator_block(&c);
    for (f, text) in &targets {
        let new = crate::calibrate::replace_block(text, &block);
        crate::compile::parse(f, new.clone())?;
        write_atomic(f, new.as_bytes())?;
    }
    if a.json {
        return print_json(&c);
    }
    crate::outln!(
        "fitted on the unassisted figures (depth 0.77 mm, horizontal 1.08 mm), seeds {}…{}:",
        c.seed,
        c.seed + c.repeats as u64 - 1
    );
    for r in &c.rounds {
        crate::outln!(
            "  drift RMS y {:.3} mm, z {:.3} mm → depth {:.3} ± {:.3}, horizontal {:.3} ± {:.3}, combined {:.3} mm (± one standard error)",
            r.drift_rms_mm[0],
            r.drift_rms_mm[1],
            r.depth_mm,
            r.depth_se_mm,
            r.horizontal_mm,
            r.horizontal_se_mm,
            r.combined_mm
        );
    }
    crate::outln!(
        "fitted drift RMS: y {:.3} ± {:.3} mm, z {:.3} ± {:.3} mm (± one standard error; x {:.3} mm, not fitted)",
        c.drift_rms_m[1] * 1e3,
        c.drift_rms_se_m[1] * 1e3,
        c.drift_rms_m[2] * 1e3,
        c.drift_rms_se_m[2] * 1e3,
        c.drift_rms_m[0] * 1e3
    );
    crate::out!("{block}");
    for (f, _) in &targets {
        crate::outln!("wrote the block into {}", f.display());
    }
    Ok(())
}
