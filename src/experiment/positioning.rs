//! The paper's positioning-accuracy experiment (docs/references.md §4, eq. 25) on units as built: targets
//! P1–P8 in a 20 mm sphere, 5 repetitions each, commanded through the controller's IK (the
//! nominal one, or a calibration's) and measured by a coordinate-measuring machine (CMM);
//! A_p = |commanded − mean of the measured points|.
//!
//! Each repetition starts from home (every slider at mid-stroke), as a repeated positioning
//! test does. The CMM is modelled by its measurement noise: per-axis sd `cmm_sd_mm` (default
//! 1 µm: a bridge CMM's few-µm class figure, docs/references.md §7, read as its 2σ), in the robot's base
//! frame (the base's datum features taken as exactly registered).

use super::bench::Bench;
use crate::output::UserError;
use crate::run::Model;
use controller::fixture::Kinematics;
use nalgebra::Vector3;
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
/// comes from `seed`.
pub fn run_unit(
    model: &Model,
    kinematics: &Kinematics,
    cmm_sd_mm: f64,
    seed: u64,
) -> Result<UnitResult, UserError> {
    let mut bench = Bench::new(model, seed)?;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut gauss = crate::disturbance::Gaussian::default();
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
            let noise = gauss.vector3(&mut rng, cmm_sd_mm * 1e-3);
            measured.push(p + noise);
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
