//! The paper's positioning-accuracy experiment (docs/references.md §4, eq. 25) on units as built: targets
//! P1–P8 in a 20 mm sphere, 5 repetitions each, commanded through the controller's IK (the
//! nominal one, or a calibration's) and measured by a coordinate-measuring machine (CMM);
//! A_p = |commanded − mean of the measured points|.
//!
//! As the paper performs it: the robot is homed (its sliders set to zero by the homing
//! procedure: where that leaves their zeros is the drive train's, [`crate::actuators::slider`]);
//! the CMM establishes the base frame from probings of the base's structural features (its
//! mounting face, bore and slot, [`super::cmm::establish_frame`]; where those sit against the
//! mechanism is the unit's); each repetition starts from home (every slider at mid-stroke), as
//! a repeated positioning test does; the CMM measures the burr's geometric centre as the centre
//! of a sphere fitted to points probed on it ([`super::cmm::fit_burr`]), in the frame it
//! established. Every probed point carries the CMM's noise: per-axis sd `cmm_sd_mm` (default
//! 1 µm: a bridge CMM's few-µm class figure, docs/references.md §7, read as its 2σ).

use super::bench::Bench;
use crate::output::UserError;
use crate::predict::stats::{interval, Interval};
use crate::run::Model;
use controller::fixture::Kinematics;
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use serde::Serialize;

/// The paper's targets (mm, base frame), docs/references.md §4.
pub const TARGETS_MM: [(&str, [f64; 3]); 8] = [
    ("P1", [-4.494, 4.494, 178.192]),
    ("P2", [4.494, 4.494, 178.192]),
    ("P3", [0.0, -4.494, 173.698]),
    ("P4", [0.0, -4.494, 183.186]),
    ("P5", [0.0, 7.070, 171.122]),
    ("P6", [0.0, 7.070, 185.262]),
    ("P7", [-7.070, -7.070, 178.192]),
    ("P8", [7.070, -7.070, 178.192]),
];

/// Repetitions per target (docs/references.md §4).
pub const REPETITIONS: usize = 5;

/// The design requirement (docs/references.md §1): absolute positioning accuracy below 1 mm.
pub const REQUIREMENT_MM: f64 = 1.0;

/// Default CMM noise, per-axis sd (mm).
pub const CMM_SD_MM: f64 = 0.001;

/// One target's result.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    /// P1…P8.
    pub name: String,
    /// The commanded point (mm, base frame).
    pub target_mm: [f64; 3],
    /// A_p (mm), eq. 25.
    pub ap_mm: f64,
    /// The mean measured point (mm).
    pub measured_mean_mm: [f64; 3],
    /// The largest distance of a repetition's point from their mean (mm): repeatability.
    pub repeatability_mm: f64,
}

/// A unit's summary.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Summary {
    /// The unit (`unit.seed`).
    pub unit_seed: u64,
    /// Largest A_p over the targets (mm).
    pub max_ap_mm: f64,
    /// Mean A_p (mm).
    pub mean_ap_mm: f64,
    /// Smallest A_p (mm).
    pub min_ap_mm: f64,
}

/// One unit's experiment.
#[derive(Clone, Debug, Serialize)]
pub struct UnitResult {
    /// Every target.
    pub points: Vec<Point>,
    /// Their summary.
    pub summary: Summary,
}

/// Runs the experiment on the unit of `model`, commanding through `kinematics`; the CMM's noise
/// and the homing come from `seed`.
pub fn run_unit(
    model: &Model,
    kinematics: &Kinematics,
    cmm_sd_mm: f64,
    seed: u64,
) -> Result<UnitResult, UserError> {
    let datum = model.built.map_or_else(Isometry3::identity, |b| b.datum());
    run_unit_with(model, kinematics, cmm_sd_mm, &datum, seed)
}

/// [`run_unit`] with the base's datum frame `datum` (base frame) given.
pub fn run_unit_with(
    model: &Model,
    kinematics: &Kinematics,
    cmm_sd_mm: f64,
    datum: &Isometry3<f64>,
    seed: u64,
) -> Result<UnitResult, UserError> {
    let mut bench = Bench::new(model, seed)?;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut gauss = crate::disturbance::Gaussian::default();
    let sd = cmm_sd_mm * 1e-3;
    let mut noise = || gauss.vector3(&mut rng, sd);
    let frame = super::cmm::establish_frame(datum, &mut noise);
    let to_cmm = frame.inverse();
    let home = controller::fixture::home_q(&model.geometry);
    let mut points = Vec::new();
    for (name, t) in TARGETS_MM {
        let target = Vector3::from(t) * 1e-3;
        let q = kinematics.ik(&target).map_err(|e| {
            UserError::input(format!("positioning: target {name} is out of reach: {e}"))
        })?;
        let mut measured = Vec::with_capacity(REPETITIONS);
        for _ in 0..REPETITIONS {
            bench.move_to(&home);
            let p = bench.move_to(&q);
            let c = super::cmm::fit_burr(&p, model.burr_radius_m, &mut noise);
            measured.push((to_cmm * nalgebra::Point3::from(c)).coords);
        }
        let mean = measured.iter().sum::<Vector3<f64>>() / measured.len() as f64;
        let repeat = measured
            .iter()
            .map(|m| (m - mean).norm())
            .fold(0.0, f64::max);
        points.push(Point {
            name: name.into(),
            target_mm: t,
            ap_mm: (target - mean).norm() * 1e3,
            measured_mean_mm: (mean * 1e3).into(),
            repeatability_mm: repeat * 1e3,
        });
    }
    let ap: Vec<f64> = points.iter().map(|p| p.ap_mm).collect();
    let summary = Summary {
        unit_seed: model.parts.unit.seed,
        max_ap_mm: ap.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        mean_ap_mm: ap.iter().sum::<f64>() / ap.len() as f64,
        min_ap_mm: ap.iter().cloned().fold(f64::INFINITY, f64::min),
    };
    Ok(UnitResult { points, summary })
}

/// The experiment's JSON: `points` and `summary` of the first unit, `units` one summary each.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The first unit's targets.
    pub points: Vec<Point>,
    /// The first unit's summary.
    pub summary: Summary,
    /// Every unit's summary.
    pub units: Vec<Summary>,
    /// The paper's requirement (mm).
    pub requirement_mm: f64,
    /// The CMM's per-axis sd (mm).
    pub cmm_sd_mm: f64,
    /// Which kinematics the commands went through ("nominal" or "calibrated").
    pub kinematics: String,
    /// The distributions over the units (more than one unit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub over_units: Option<OverUnits>,
    /// Each error source alone, over the same units (`--sensitivity`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sensitivity: Vec<SourceEffect>,
}

/// A's distributions over the units: median, 5 and 95 %.
#[derive(Clone, Debug, Serialize)]
pub struct OverUnits {
    /// The units.
    pub units: usize,
    /// Each target's A_p.
    pub points: Vec<(String, Interval)>,
    /// The largest A_p of a unit.
    pub max_ap_mm: Interval,
    /// A unit's mean A_p.
    pub mean_ap_mm: Interval,
    /// The smallest A_p of a unit.
    pub min_ap_mm: Interval,
    /// (max − min) / mean of a unit: how much A_p varies over P1–P8.
    pub variation: Interval,
}

impl OverUnits {
    /// The distributions of `results`.
    pub fn of(results: &[UnitResult]) -> OverUnits {
        let col =
            |f: &dyn Fn(&UnitResult) -> f64| interval(&results.iter().map(f).collect::<Vec<_>>());
        OverUnits {
            units: results.len(),
            points: TARGETS_MM
                .iter()
                .enumerate()
                .map(|(i, (name, _))| (name.to_string(), col(&|r| r.points[i].ap_mm)))
                .collect(),
            max_ap_mm: col(&|r| r.summary.max_ap_mm),
            mean_ap_mm: col(&|r| r.summary.mean_ap_mm),
            min_ap_mm: col(&|r| r.summary.min_ap_mm),
            variation: col(&|r| {
                (r.summary.max_ap_mm - r.summary.min_ap_mm) / r.summary.mean_ap_mm.max(1e-12)
            }),
        }
    }
}

/// One error source alone (every other one off) over the units.
#[derive(Clone, Debug, Serialize)]
pub struct SourceEffect {
    /// The source.
    pub source: String,
    /// A unit's mean A_p with it alone (mm).
    pub mean_ap_mm: Interval,
    /// A unit's (max − min) A_p over P1–P8 with it alone (mm).
    pub spread_mm: Interval,
}

/// The error sources of the experiment, as [`source_model`] switches them on one at a time.
pub const SOURCES: [&str; 7] = [
    "links and ball centres",
    "slider axes",
    "home switches",
    "tool clamp and burr seating",
    "datum features (the CMM's frame)",
    "drive train and homing",
    "CMM noise",
];

/// The model, datum and CMM noise with source `k` of [`SOURCES`] alone: the unit of `full`
/// (the as-built model) with every other source off, built on `ideal` (the same scenario in
/// the ideal world).
pub fn source_model(
    full: &Model,
    ideal: &Model,
    k: usize,
    cmm_sd_mm: f64,
) -> Result<(Model, Isometry3<f64>, f64), UserError> {
    use crate::sources::unit::{BuiltGeometry, Deviations};
    let mut m = ideal.clone();
    let (mut datum, mut cmm) = (Isometry3::identity(), 0.0);
    let dev = full.built.map(|b| b.dev).unwrap_or_else(Deviations::zero);
    let mut part = Deviations::zero();
    match k {
        0 => {
            part.db = dev.db;
            part.da = dev.da;
            part.dl = dev.dl;
        }
        1 => part.tilt = dev.tilt,
        2 => part.dq = dev.dq,
        3 => {
            part.dt = dev.dt;
            part.mount = dev.mount;
            part.mount_tilt = dev.mount_tilt;
        }
        4 => datum = full.built.map_or_else(Isometry3::identity, |b| b.datum()),
        5 => {
            let (u, f) = (&mut m.parts.unit, &full.parts.unit);
            u.screw_class = f.screw_class;
            u.screw_play_mm = f.screw_play_mm;
            u.gearhead_backlash_deg = f.gearhead_backlash_deg;
            u.homing_repeatability_mm = f.homing_repeatability_mm;
        }
        _ => cmm = cmm_sd_mm,
    }
    if !part.is_zero() {
        let b = BuiltGeometry {
            nominal: full.geometry,
            dev: part,
        };
        let path = crate::models::cache::cached_unit_model(
            &b,
            &format!("unit{}-source{k}", full.parts.unit.seed),
        )
        .map_err(|e| {
            UserError::input(format!(
                "positioning: the unit as built cannot be generated: {e}"
            ))
        })?;
        m.robot = crate::world::Urdf::load(&path)?;
        m.truth = b.kinematics();
        m.built = Some(b);
    }
    Ok((m, datum, cmm))
}

/// A statistic of a unit's summary, by name.
pub type Stat = (&'static str, fn(&Summary) -> f64);

/// The summary's statistics: max, mean and min A_p.
pub const STATS: [Stat; 3] = [
    ("max", |s| s.max_ap_mm),
    ("mean", |s| s.mean_ap_mm),
    ("min", |s| s.min_ap_mm),
];

/// A PNG of the units' max, mean and min A_p (one dot per unit per statistic).
pub fn plot(path: &std::path::Path, r: &Report) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let stats = STATS;
    let top = r
        .units
        .iter()
        .map(|s| s.max_ap_mm)
        .fold(0.0, f64::max)
        .max(1e-3)
        * 1.15;
    crate::plot::render_atomic(path, (720, 480), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Positioning accuracy A_p over {} units ({} IK; requirement < {} mm)",
                    r.units.len(),
                    r.kinematics,
                    r.requirement_mm
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5f64..2.5f64, 0.0f64..top)?;
        chart
            .configure_mesh()
            .x_labels(3)
            .x_label_formatter(&|x| {
                let i = x.round() as usize;
                stats
                    .get(i)
                    .map_or(String::new(), |s| format!("{} A_p", s.0))
            })
            .y_desc("A_p (mm)")
            .draw()?;
        for (i, (_, f)) in stats.iter().enumerate() {
            let n = r.units.len().max(1) as f64;
            chart.draw_series(r.units.iter().enumerate().map(|(k, s)| {
                let x = i as f64 + 0.3 * ((k as f64 + 0.5) / n - 0.5);
                Circle::new((x, f(s)), 4, crate::plot::SERIES_COLORS[i].filled())
            }))?;
        }
        Ok(())
    })
}
