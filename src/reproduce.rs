//! `surgbench reproduce`: every figure of docs/references.md §2 and §5 the code can compute, beside the
//! paper's, with the model choice that produced it and an honest verdict.

use crate::analysis::handheld::{self as ha, WorkspaceModel};
use crate::analysis::master::{self as ma, MasterIndexOptions};
use crate::optimize::{self, Bounds, DeSettings, GaSettings, OptResult};
use controller::handheld::{self as hk, GammaReading, HandheldGeometry};
use controller::master::MasterGeometry;
use serde::Serialize;

/// Relative tolerance under which a figure counts as reproduced: the papers print three or
/// four significant digits, and the bench's Monte Carlo figures carry ~1 % standard error.
pub const REL_TOL: f64 = 0.02;

/// One row of the reproduction table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Which robot: "H" or "M".
    pub robot: &'static str,
    /// The quantity, with its unit.
    pub quantity: String,
    /// The paper's figure, if docs/references.md gives one.
    pub paper: Option<String>,
    /// The bench's figure.
    pub bench: String,
    /// The model choice that produced it.
    pub model: String,
    /// "reproduced", "not reproduced (…)" or "no paper figure".
    pub verdict: String,
}

/// The whole reproduction.
#[derive(Clone, Debug, Serialize)]
pub struct Reproduction {
    /// Table rows in print order.
    pub rows: Vec<Row>,
    /// The optimisation runs behind the optimum rows.
    pub runs: Vec<(String, OptResult)>,
}

fn verdict_scalar(paper: f64, bench: f64) -> String {
    let rel = (bench - paper) / paper;
    if rel.abs() <= REL_TOL {
        format!("reproduced ({:+.1} %)", rel * 100.0)
    } else {
        format!("not reproduced ({:+.1} %)", rel * 100.0)
    }
}

/// Verdict for a design point: reproduced when every coordinate lies within `tol` (absolute)
/// of the paper's (which is rounded to `tol`).
fn verdict_point(paper: &[f64], bench: &[f64], tol: f64) -> String {
    let worst = paper
        .iter()
        .zip(bench)
        .map(|(p, b)| (p - b).abs())
        .fold(0.0, f64::max);
    if worst <= tol {
        format!("reproduced (max |Δ| {worst:.2} mm)")
    } else {
        format!("not reproduced (max |Δ| {worst:.2} mm)")
    }
}

fn fmt_point(x: &[f64], digits: usize) -> String {
    let parts: Vec<String> = x.iter().map(|v| format!("{v:.digits$}")).collect();
    format!("({})", parts.join(", "))
}

fn sci(v: f64) -> String {
    format!("{v:.3e}")
}

/// The handheld design space of eq. 22–23.
pub fn handheld_bounds() -> Bounds {
    let b = ha::DESIGN_BOUNDS_MM;
    Bounds::new(&[
        ("r_mm", b[0].0, b[0].1),
        ("R_mm", b[1].0, b[1].1),
        ("L_mm", b[2].0, b[2].1),
    ])
}

/// The master design space of docs/references.md §5.
pub fn master_bounds() -> Bounds {
    let b = ma::DESIGN_BOUNDS_MM;
    Bounds::new(&[
        ("a2_mm", b[0].0, b[0].1),
        ("a3_mm", b[1].0, b[1].1),
        ("a4_mm", b[2].0, b[2].1),
    ])
}

/// Options of a reproduction run.
#[derive(Clone, Debug)]
pub struct ReproduceOptions {
    /// Seed of every random choice (sampling, optimisers).
    pub seed: u64,
    /// Samples per master-index evaluation inside the master GA (the final figures use the
    /// paper's 2×10⁵).
    pub master_ga_samples: usize,
    /// Show progress bars.
    pub progress: bool,
}

impl Default for ReproduceOptions {
    fn default() -> Self {
        ReproduceOptions {
            seed: 1,
            master_ga_samples: 20_000,
            progress: false,
        }
    }
}

/// Runs the reproduction. Takes well under a minute on two cores with the release build.
pub fn reproduce(opts: &ReproduceOptions) -> Reproduction {
    let mut rows = Vec::new();
    let mut runs = Vec::new();
    let seed = opts.seed;

    // ---------- H: occupied space (a formula: must reproduce) ----------
    let init = HandheldGeometry::paper_initial();
    let opt = HandheldGeometry::paper_optimum();
    let vr0 = hk::occupied_volume(&init) * 1e9;
    let vr1 = hk::occupied_volume(&opt) * 1e9;
    for (name, paper, bench) in [
        ("V_R initial (23/40/50), mm³", 1.50e5, vr0),
        ("V_R optimum (20/38/53), mm³", 1.36e5, vr1),
    ] {
        rows.push(Row {
            robot: "H",
            quantity: name.into(),
            paper: Some(sci(paper)),
            bench: sci(bench),
            model: "eq. 21 (frustum)".into(),
            verdict: verdict_scalar(paper, bench),
        });
    }
    let dvr = (vr1 / vr0 - 1.0) * 100.0;
    rows.push(Row {
        robot: "H",
        quantity: "change of V_R, %".into(),
        paper: Some("-9.33".into()),
        bench: format!("{dvr:.2}"),
        model: "eq. 21 at the rounded designs".into(),
        verdict: if (dvr + 9.33).abs() <= 0.2 {
            "reproduced".into()
        } else {
            format!(
                "not reproduced ({:+.2} points; the paper's figure may use the unrounded optimum)",
                dvr + 9.33
            )
        },
    });

    // ---------- H: good workspace under each γ reading ----------
    let mut default_report = None;
    for reading in GammaReading::ALL {
        let model = WorkspaceModel {
            gamma_reading: reading,
            ..Default::default()
        };
        let rep = ha::design_report(&init, &model, ha::PAPER_SAMPLES, seed);
        let box_note = if rep.paper_box_holds_workspace {
            ""
        } else {
            "; workspace exceeds the paper box, MC underestimates"
        };
        rows.push(Row {
            robot: "H",
            quantity: "V_w initial, mm³".into(),
            paper: Some(sci(1.62e4)),
            bench: format!(
                "{} (MC {} ± {:.0})",
                sci(rep.quadrature.volume_mm3),
                sci(rep.monte_carlo.volume_mm3),
                rep.monte_carlo.std_error_mm3
            ),
            model: format!(
                "γ: {}, γmax 15°, LTI > 0.5; quadrature h = 0.05 mm{box_note}",
                reading.describe()
            ),
            verdict: verdict_scalar(1.62e4, rep.quadrature.volume_mm3),
        });
        if reading == GammaReading::Cone {
            default_report = Some(rep);
        }
    }
    let rep = default_report.expect("the cone reading is evaluated");
    rows.push(Row {
        robot: "H",
        quantity: "η initial = V_w / V_R".into(),
        paper: Some(format!("{:.4} (1.62e4 / 1.50e5)", 1.62e4 / 1.50e5)),
        bench: format!("{:.4}", rep.eta),
        model: "γ: cone, γmax 15°; quadrature".into(),
        verdict: verdict_scalar(1.62e4 / 1.50e5, rep.eta),
    });

    // ---------- H: optimisation (GA with the paper's settings, DE as a cross-check) ----------
    let model = WorkspaceModel::default();
    let estimator = ha::Estimator::MonteCarlo {
        samples: ha::PAPER_SAMPLES,
        seed,
    };
    let problem = |x: &[f64]| ha::fitness(x, &model, &estimator);
    let bounds = handheld_bounds();
    let ga = optimize::ga(
        &problem,
        &bounds,
        &GaSettings::paper_handheld(),
        seed,
        opts.progress,
    );
    let de = optimize::de(
        &problem,
        &bounds,
        &DeSettings::new(40, 100),
        seed,
        opts.progress,
    );
    rows.push(Row {
        robot: "H",
        quantity: "optimum (r, R, L), mm".into(),
        paper: Some("(20, 38, 53)".into()),
        bench: fmt_point(&ga.best_x, 2),
        model: format!("GA 200×100, cross 0.8, 40 elites, seed {seed}; γ cone 15°; MC N₀ = 2e5"),
        verdict: verdict_point(&[20.0, 38.0, 53.0], &ga.best_x, 0.5),
    });
    rows.push(Row {
        robot: "H",
        quantity: "η at the optimum".into(),
        paper: None,
        bench: format!("GA {:.4}, DE {:.4}", 1.0 - ga.best_f, 1.0 - de.best_f),
        model: format!(
            "DE 40×100 (metaheuristics-nature) at {}",
            fmt_point(&de.best_x, 2)
        ),
        verdict: ga_vs_de(&ga, &de),
    });
    runs.push(("handheld GA".to_string(), ga));
    runs.push(("handheld DE".to_string(), de));

    // ---------- M: comprehensive index at the initial design under each reading ----------
    let m_init = MasterGeometry::paper_initial();
    let m_opt = MasterGeometry::paper_optimum();
    use ma::{JacobianForm as J, LengthUnit as U, Sampling as S, SigmaReading as Sg};
    let readings = [
        (J::Pos3x3, U::Millimetre, S::Joint, Sg::Std),
        (J::Pos3x3, U::Millimetre, S::Joint, Sg::Variance),
        (J::Pos3x3, U::Millimetre, S::Cartesian, Sg::Std),
        (J::Pos3x3, U::Millimetre, S::Cartesian, Sg::Variance),
        (J::Full6x6, U::Millimetre, S::Joint, Sg::Std),
        (J::Full6x6, U::Metre, S::Joint, Sg::Std),
        (J::Full6x6, U::Characteristic, S::Joint, Sg::Std),
        (J::Full6x6, U::Characteristic, S::Cartesian, Sg::Std),
    ];
    for (jacobian, length_unit, sampling, sigma) in readings {
        let o = MasterIndexOptions {
            jacobian,
            length_unit,
            sampling,
            sigma,
            seed,
            ..Default::default()
        };
        let mi = ma::master_indices(&m_init, &o);
        rows.push(Row {
            robot: "M",
            quantity: "f_b = η − σ at (250, 175, 100)".into(),
            paper: Some(format!("{}", ma::PAPER_F_INITIAL)),
            bench: format!("{:.4} (η {:.4}, σ {:.4})", mi.f, mi.gci, mi.sigma),
            model: ma::describe(&o),
            verdict: verdict_scalar(ma::PAPER_F_INITIAL, mi.f),
        });
    }

    // ---------- M: optimisation ----------
    let m_opts = MasterIndexOptions {
        seed,
        ..Default::default()
    };
    let ga_opts = MasterIndexOptions {
        samples: opts.master_ga_samples,
        ..m_opts
    };
    let problem = |x: &[f64]| ma::fitness(x, &ga_opts);
    let mga = optimize::ga(
        &problem,
        &master_bounds(),
        &GaSettings::paper_master(),
        seed,
        opts.progress,
    );
    let at = |x: &[f64]| ma::master_indices(&MasterGeometry::from_mm(x[0], x[1], x[2]), &m_opts);
    let f_best = at(&mga.best_x);
    let f_paper_opt = ma::master_indices(&m_opt, &m_opts);
    rows.push(Row {
        robot: "M",
        quantity: "optimum (a2, a3, a4), mm".into(),
        paper: Some("(266.08, 151.69, 92.02)".into()),
        bench: fmt_point(&mga.best_x, 2),
        model: format!(
            "GA 200×120, seed {seed}, {} samples per evaluation; {}",
            opts.master_ga_samples,
            ma::describe(&m_opts)
        ),
        verdict: verdict_point(&[266.08, 151.69, 92.02], &mga.best_x, 1.0),
    });
    rows.push(Row {
        robot: "M",
        quantity: "f_max (f at the optimum)".into(),
        paper: None,
        bench: format!(
            "{:.4} at the bench optimum; {:.4} at the paper's optimum",
            f_best.f, f_paper_opt.f
        ),
        model: format!("2e5 samples; {}", ma::describe(&m_opts)),
        verdict: "no paper figure in docs/references.md".into(),
    });
    runs.push(("master GA".to_string(), mga));

    Reproduction { rows, runs }
}

/// Whether the GA reached the optimum DE found (within 0.1 % of η).
fn ga_vs_de(ga: &OptResult, de: &OptResult) -> String {
    let (eg, ed) = (1.0 - ga.best_f, 1.0 - de.best_f);
    if eg >= ed * (1.0 - 1e-3) {
        "GA reached the DE optimum".into()
    } else {
        format!(
            "GA short of the DE optimum by {:.2} %",
            (ed - eg) / ed * 100.0
        )
    }
}

/// Renders the table as aligned text.
pub fn render_table(rows: &[Row]) -> String {
    let headers = [
        "robot",
        "quantity",
        "paper",
        "bench",
        "verdict",
        "model choice",
    ];
    let cells: Vec<[String; 6]> = rows
        .iter()
        .map(|r| {
            [
                r.robot.to_string(),
                r.quantity.clone(),
                r.paper.clone().unwrap_or_else(|| "—".into()),
                r.bench.clone(),
                r.verdict.clone(),
                r.model.clone(),
            ]
        })
        .collect();
    let mut width = headers.map(|h| h.chars().count());
    for c in &cells {
        for k in 0..6 {
            width[k] = width[k].max(c[k].chars().count());
        }
    }
    let line = |c: &[String]| {
        let mut s = String::new();
        for k in 0..6 {
            let pad = width[k] - c[k].chars().count();
            s.push_str(&c[k]);
            if k < 5 {
                s.push_str(&" ".repeat(pad + 2));
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(&headers.map(String::from));
    out.push_str(&line(&width.map(|w| "-".repeat(w))));
    for c in &cells {
        out.push_str(&line(c));
    }
    out
}
