//! The paper's workspace experiment (docs/references.md §4) on a unit as built: the burr driven to each axis
//! limit and measured by the tracker (the range along x, y and z), then a sphere of radius 10 mm
//! traced continuously and its deviation from the sphere measured.
//!
//! An axis limit is the farthest point along the axis from the home point (the paper's target
//! centre) that the robot reaches, found by bisection to 1 µm with the robot moved in its world
//! from home to each candidate: the first limit that binds is reported per end, one of
//! * the nominal IK (a limb out of reach) or a slider's stroke (the command's slider positions);
//! * a ball joint's swivel stop (`unit.swivel_range_deg`, a stop in either solver): the sliders
//!   stall short of their command, a limb's links at their stop;
//! * interference: two links of different limbs, or a link and the platform or the tool, touch
//!   (their collision meshes' clearance by parry, [`crate::world::interference`]).
//!
//! Each end also reports the links' largest swivel and the nearest pair's clearance there. The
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
    /// Each end: the limit that binds, the swivel and the clearance there.
    pub ends: [End; 2],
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

/// A limit that binds at an axis end.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Binding {
    /// The nominal IK cannot reach the point.
    Reach,
    /// A slider at an end of its stroke.
    Stroke,
    /// A ball joint at its swivel stop.
    Swivel,
    /// Two bodies touch.
    Interference,
    /// Nothing within the search's 50 mm.
    Search,
}

impl Binding {
    /// Every binding, in the order of the tally.
    pub const ALL: [Binding; 5] = [
        Binding::Reach,
        Binding::Stroke,
        Binding::Swivel,
        Binding::Interference,
        Binding::Search,
    ];

    /// Its name as the JSON writes it.
    pub fn name(self) -> &'static str {
        match self {
            Binding::Reach => "reach",
            Binding::Stroke => "stroke",
            Binding::Swivel => "swivel",
            Binding::Interference => "interference",
            Binding::Search => "search",
        }
    }
}

/// What stops the robot at one axis end.
#[derive(Clone, Debug, Serialize)]
pub struct End {
    /// The commanded limit relative to the home point (mm).
    pub commanded_mm: f64,
    /// The limit that binds.
    pub binding: Binding,
    /// In words.
    pub detail: String,
    /// The links' largest swivel from their home direction there (degrees).
    pub max_swivel_deg: f64,
    /// The nearest pair of bodies' clearance there (mm).
    pub clearance_mm: f64,
    /// The nearest pair.
    pub nearest: [String; 2],
}

/// Whether the nominal IK reaches `p` within the stroke (the sphere trace's commands).
fn command(model: &Model, p: &Vector3<f64>) -> Result<Vector3<f64>, (Binding, String)> {
    let g = &model.geometry;
    let q = controller::handheld::ik(g, p).map_err(|e| (Binding::Reach, e.to_string()))?;
    for i in 0..3 {
        if q[i] < 0.0 {
            return Err((Binding::Stroke, format!("slider {} at q = 0", i + 1)));
        } else if q[i] > g.stroke_m {
            return Err((
                Binding::Stroke,
                format!("slider {} at q = {} mm", i + 1, g.stroke_m * 1e3),
            ));
        }
    }
    Ok(q)
}

/// A limb whose swivel is within this of its range (rad, 0.01°) is at its stop: the stop
/// holds it there to the solver's precision, a free limb short of it is farther off (at the
/// bisection's 1 µm, 0.001°).
const AT_STOP_RAD: f64 = 1.75e-4;

/// Why the robot of `bench` does not reach `p` (None when it does), moved there from home.
fn blocked(
    bench: &mut Bench<'_>,
    model: &Model,
    checks: &Checks,
    p: &Vector3<f64>,
) -> Option<(Binding, String)> {
    let q = match command(model, p) {
        Err(why) => return Some(why),
        Ok(q) => q,
    };
    bench.move_to(&controller::fixture::home_q(&model.geometry));
    bench.move_to(&q);
    if let Some(c) = checks.clearance(bench) {
        if c.distance_m <= 0.0 {
            return Some((
                Binding::Interference,
                format!("{} touches {}", c.between[0], c.between[1]),
            ));
        }
    }
    if let Some(a) = bench.robot().swivel_angles() {
        let (i, worst) = a
            .iter()
            .enumerate()
            .fold((0, 0.0f64), |b, (i, &x)| if x > b.1 { (i, x) } else { b });
        if worst < checks.swivel_deg.to_radians() - AT_STOP_RAD {
            return None;
        }
        return Some((
            Binding::Swivel,
            format!(
                "limb {}'s ball joints at their {:.1}° stop ({:.2}°)",
                i + 1,
                checks.swivel_deg,
                worst.to_degrees()
            ),
        ));
    }
    None
}

/// The world's checks beside the stroke: the swivel stops' range and the interference pairs.
struct Checks<'a> {
    swivel_deg: f64,
    interference: &'a crate::world::interference::Interference,
}

impl Checks<'_> {
    fn clearance(&self, bench: &Bench<'_>) -> Option<crate::world::interference::Clearance> {
        let robot = bench.robot();
        self.interference.clearance(&|name| robot.link_pose(name))
    }
}

/// The farthest reachable point along `dir` from `c` (m), and what stops it (bisection to 1 µm).
fn limit(
    bench: &mut Bench<'_>,
    model: &Model,
    checks: &Checks,
    c: &Vector3<f64>,
    dir: &Vector3<f64>,
) -> (f64, Binding, String) {
    let (mut lo, mut hi) = (0.0, 0.05);
    if blocked(bench, model, checks, &(c + dir * hi)).is_none() {
        return (hi, Binding::Search, "the search's 50 mm".into());
    }
    while hi - lo > 1e-6 {
        let mid = 0.5 * (lo + hi);
        if blocked(bench, model, checks, &(c + dir * mid)).is_none() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (b, why) =
        blocked(bench, model, checks, &(c + dir * hi)).unwrap_or((Binding::Search, String::new()));
    (lo, b, why)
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
    let checks = Checks {
        swivel_deg: model.parts.unit.swivel_range_deg,
        interference: &model.interference,
    };
    let mut axes = Vec::new();
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let mut ends = Vec::new();
        for sign in [-1.0, 1.0] {
            let dir = Vector3::from_fn(|i, _| if i == a { sign } else { 0.0 });
            let (s, binding, why) = limit(&mut bench, model, &checks, &c, &dir);
            let q = controller::handheld::ik(&model.geometry, &(c + dir * s))
                .map_err(|e| UserError::input(format!("workspace: {e}")))?;
            bench.move_to(&home);
            let truth = bench.move_to(&q);
            let measured = track(&bench, &truth);
            let swivel = bench
                .robot()
                .swivel_angles()
                .map_or(0.0, |x| x.into_iter().fold(0.0, f64::max).to_degrees());
            let near = checks.clearance(&bench);
            let end = End {
                commanded_mm: sign * s * 1e3,
                binding,
                detail: why,
                max_swivel_deg: swivel,
                clearance_mm: near.as_ref().map_or(f64::INFINITY, |n| n.distance_m * 1e3),
                nearest: near.map_or_else(Default::default, |n| n.between),
            };
            ends.push((end, truth, measured));
        }
        axes.push(AxisRange {
            axis: name.to_string(),
            commanded_mm: [ends[0].0.commanded_mm, ends[1].0.commanded_mm],
            limited_by: [ends[0].0.detail.clone(), ends[1].0.detail.clone()],
            measured_range_mm: (ends[1].2[a] - ends[0].2[a]) * 1e3,
            true_range_mm: (ends[1].1[a] - ends[0].1[a]) * 1e3,
            ends: [ends[0].0.clone(), ends[1].0.clone()],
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
        if let Ok(q) = command(model, &p) {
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
