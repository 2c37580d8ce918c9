//! The paper's workspace experiment (docs/references.md §4) on a unit as built: the burr driven to each axis
//! limit and measured by the tracker (the range along x, y and z), then a sphere of radius 10 mm
//! traced continuously and its deviation from the sphere measured.
//!
//! An axis limit is where the nominal IK first puts a slider at an end of its stroke (or a limb
//! out of reach), searched along the axis from the home point (the paper's target centre). The
//! tracker's measurement is the true burr position plus the unit's bias field there and one
//! frame's white noise (`[tracker]`); a range is the difference of two such measurements.
//!
//! The sphere is traced as a spiral from pole to pole (8 turns in 30 s, about 11 mm/s), commanded
//! at the controller's rate through the nominal IK; points the IK cannot reach within the stroke
//! are skipped and counted. The tracker samples it at its frame rate.

use super::bench::Bench;
use crate::output::UserError;
use crate::run::Model;
use controller::handheld::PAPER_TARGET_CENTRE_M;
use nalgebra::Vector3;
use rand::SeedableRng;
use serde::Serialize;

/// The sphere's radius (docs/references.md §1: a workspace sphere of radius 10 mm).
pub const SPHERE_RADIUS_MM: f64 = 10.0;
/// Spiral turns of the trace.
const TURNS: f64 = 8.0;
/// Duration of the trace (s).
const TRACE_S: f64 = 30.0;

/// One axis's range.
#[derive(Clone, Debug, Serialize)]
pub struct AxisRange {
    /// "x", "y" or "z".
    pub axis: String,
    /// The commanded limits relative to the home point (mm).
    pub commanded_mm: [f64; 2],
    /// What limits each end.
    pub limited_by: [String; 2],
    /// The tracker-measured range, limit to limit (mm).
    pub measured_range_mm: f64,
    /// The true range (mm).
    pub true_range_mm: f64,
}

/// The sphere trace.
#[derive(Clone, Debug, Serialize)]
pub struct SphereTrace {
    /// Radius (mm).
    pub radius_mm: f64,
    /// Fraction of the spiral's commanded points within reach.
    pub reachable_fraction: f64,
    /// Tracker frames of reached points.
    pub frames: usize,
    /// Mean |distance to the centre − radius| as tracked (mm).
    pub mean_deviation_mm: f64,
    /// Largest, as tracked (mm).
    pub max_deviation_mm: f64,
    /// Mean, of the true burr (mm).
    pub true_mean_deviation_mm: f64,
    /// Largest, of the true burr (mm).
    pub true_max_deviation_mm: f64,
}

/// The experiment's result.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The unit (`unit.seed`).
    pub unit_seed: u64,
    /// x, y, z.
    pub axes: Vec<AxisRange>,
    /// The sphere.
    pub sphere: SphereTrace,
}

/// Why the nominal IK stops at `p` (None when it reaches it within the stroke).
fn blocked(model: &Model, p: &Vector3<f64>) -> Option<String> {
    let g = &model.geometry;
    match controller::handheld::ik(g, p) {
        Err(e) => Some(e.to_string()),
        Ok(q) => (0..3).find_map(|i| {
            if q[i] < 0.0 {
                Some(format!("slider {} at q = 0", i + 1))
            } else if q[i] > g.stroke_m {
                Some(format!("slider {} at q = {} mm", i + 1, g.stroke_m * 1e3))
            } else {
                None
            }
        }),
    }
}

/// The farthest reachable point along `dir` from `c` (m), and what stops it (bisection to 1 µm).
fn limit(model: &Model, c: &Vector3<f64>, dir: &Vector3<f64>) -> (f64, String) {
    let (mut lo, mut hi) = (0.0, 0.05);
    if blocked(model, &(c + dir * hi)).is_none() {
        return (hi, "the search's 50 mm".into());
    }
    while hi - lo > 1e-6 {
        let mid = 0.5 * (lo + hi);
        if blocked(model, &(c + dir * mid)).is_none() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo, blocked(model, &(c + dir * hi)).unwrap_or_default())
}

/// Runs the experiment on the unit of `model`; the tracker's frame noise comes from `seed`.
pub fn run(model: &Model, seed: u64) -> Result<Report, UserError> {
    let mut bench = Bench::new(model, seed)?;
    let tp = &model.parts.tracker;
    let bias = tp.bias_field();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut gauss = crate::disturbance::Gaussian::default();
    let mut track = |bench: &Bench<'_>, p_base: &Vector3<f64>| -> Vector3<f64> {
        let w = bench.base_pose() * nalgebra::Point3::from(*p_base);
        let noise = gauss.vector3(&mut rng, tp.noise_sd_m);
        let m = w.coords + bias.at(&w.coords) + noise;
        (bench.base_pose().inverse() * nalgebra::Point3::from(m)).coords
    };
    let c = Vector3::from(PAPER_TARGET_CENTRE_M);
    let home = controller::fixture::home_q(&model.geometry);
    let mut axes = Vec::new();
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let mut ends = Vec::new();
        for sign in [-1.0, 1.0] {
            let dir = Vector3::from_fn(|i, _| if i == a { sign } else { 0.0 });
            let (s, why) = limit(model, &c, &dir);
            let q = controller::handheld::ik(&model.geometry, &(c + dir * s))
                .map_err(|e| UserError::input(format!("workspace: {e}")))?;
            bench.move_to(&home);
            let truth = bench.move_to(&q);
            let measured = track(&bench, &truth);
            ends.push((sign * s, why, truth, measured));
        }
        axes.push(AxisRange {
            axis: name.to_string(),
            commanded_mm: [ends[0].0 * 1e3, ends[1].0 * 1e3],
            limited_by: [ends[0].1.clone(), ends[1].1.clone()],
            measured_range_mm: (ends[1].3[a] - ends[0].3[a]) * 1e3,
            true_range_mm: (ends[1].2[a] - ends[0].2[a]) * 1e3,
        });
    }
    // The sphere: a pole-to-pole spiral, commanded every controller tick.
    let r = SPHERE_RADIUS_MM * 1e-3;
    let rates = model.rates;
    let dt = rates.servo_dt();
    let frame_every = (1.0 / (tp.rate_hz * dt)).round().max(1.0) as usize;
    let point = |t: f64| {
        let theta = std::f64::consts::PI * (t / TRACE_S);
        let phi = TURNS * std::f64::consts::TAU * (t / TRACE_S);
        c + Vector3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        ) * r
    };
    let start = controller::handheld::ik(&model.geometry, &point(0.0)).unwrap_or(home);
    bench.move_to(&start);
    let ticks = (TRACE_S / dt).round() as usize;
    let (mut reached, mut frames) = (0usize, 0usize);
    let (mut sum, mut max, mut tsum, mut tmax) = (0.0, 0.0f64, 0.0, 0.0f64);
    let mut last_q = start;
    for k in 0..ticks {
        let p = point(k as f64 * dt);
        let ok = blocked(model, &p).is_none();
        if let (true, Ok(q)) = (ok, controller::handheld::ik(&model.geometry, &p)) {
            reached += 1;
            last_q = q;
            bench.hold(&q, dt);
            if k % frame_every == 0 {
                let truth = bench.burr();
                let m = track(&bench, &truth);
                let dev = ((m - c).norm() - r).abs();
                let tdev = ((truth - c).norm() - r).abs();
                frames += 1;
                sum += dev;
                max = max.max(dev);
                tsum += tdev;
                tmax = tmax.max(tdev);
            }
        } else {
            // Out of reach: the sliders hold their last command.
            bench.hold(&last_q, dt);
        }
    }
    let n = frames.max(1) as f64;
    Ok(Report {
        unit_seed: model.parts.unit.seed,
        axes,
        sphere: SphereTrace {
            radius_mm: SPHERE_RADIUS_MM,
            reachable_fraction: reached as f64 / ticks.max(1) as f64,
            frames,
            mean_deviation_mm: sum / n * 1e3,
            max_deviation_mm: max * 1e3,
            true_mean_deviation_mm: tsum / n * 1e3,
            true_max_deviation_mm: tmax * 1e3,
        },
    })
}
