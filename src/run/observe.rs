//! Observers of a run: what they see of each physics step ([`Frame`]), the [`Observer`] trait the
//! recorder implements, and the metrics observer ([`Metrics`]) whose result is the run's.
//! Observers read; they never change the run.

use crate::bone::{Bone, SafetyMonitor};
use crate::metrics::{ErrorAccumulator, MeanSd, PathErrors};
use crate::output::UserError;
use crate::world::handheld::HandheldWorld;
use crate::world::master::MasterWorld;
use controller::handheld::HandheldGeometry;
use controller::master as mk;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

/// The largest error of each kind of joint over a run ([`crate::world::JointErrors`]), each
/// joint measured on the axes it locks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct JointErrorReport {
    /// Loop closures: distance between the two joint frames (mm).
    pub loops_mm: f64,
    /// Tree joints (sliders, ball joints): translation along their locked axes (mm).
    pub tree_mm: f64,
    /// Tree joints: rotation about their locked axes (mrad).
    pub tree_mrad: f64,
    /// The angular support (3-RRR+C): rotation about its locked axes (mrad).
    pub support_mrad: f64,
}

/// What one repetition measured.
#[derive(Clone, Debug, Serialize)]
pub struct RunResult {
    /// Seed of this repetition.
    pub seed: u64,
    /// The paper's path errors (mm) of the true burr trajectory against the true path (the line
    /// drawn on the block).
    pub errors: PathErrors,
    /// The same errors as the paper measured them (handheld runs): the trajectory as the
    /// tracker records it (its 20 Hz frames of the markers and the believed tool) against the
    /// path as the probe registered it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub errors_as_tracked: Option<PathErrors>,
    /// A plan's errors per segment, in order (its passes and the ramps between them): each
    /// sample counts for the segment its arc length falls in (`path.plan` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub errors_by_segment: Option<Vec<PathErrors>>,
    /// Attenuation (dB) of the tremor band (6–12 Hz) from the handle's motion to the burr's
    /// (Welch spectra, [`crate::spectrum`]; handheld runs of at least 1.024 s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tremor_attenuation_db: Option<f64>,
    /// Bone removed (mm³).
    pub removed_volume_mm3: f64,
    /// Deepest point of the groove below the top face (mm).
    pub max_groove_depth_mm: f64,
    /// Entries of the burr into the zone beyond the safety boundary.
    pub safety_crossings: usize,
    /// Time spent beyond the boundary (s).
    pub time_beyond_boundary_s: f64,
    /// Deepest penetration beyond the boundary (mm; ≤ 0 means never beyond).
    pub max_penetration_mm: f64,
    /// Time the guard had the spindle stopped (s; guarded runs only): what its safety costs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spindle_stopped_s: Option<f64>,
    /// Largest loop-closure error over the run (mm).
    pub max_loop_error_mm: f64,
    /// The links' largest swivel from their home directions (degrees), checked at 20 Hz
    /// (`unit.swivel_range_deg` is their stop).
    pub max_swivel_deg: f64,
    /// The nearest the links came to one another, the platform or the tool, when closer than
    /// [`INTERFERENCE_MARGIN_MM`] (checked at 20 Hz; absent when never that close).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub near_interference: Option<NearInterference>,
    /// Largest error of every joint over the whole run (the positioning phase too), the worst
    /// joint of each kind.
    pub max_joint_errors: JointErrorReport,
    /// Largest distance between the simulated burr and the closed-form FK of the simulated
    /// slider positions, both in the base frame (mm).
    pub max_fk_error_mm: f64,
    /// Fraction of controller ticks with the command clamped to the compensation workspace.
    pub saturated_fraction: f64,
    /// Largest cutting force (N).
    pub max_cutting_force_n: f64,
    /// Mean cutting force while cutting (N).
    pub mean_cutting_force_n: f64,
    /// Physics steps taken (measured).
    pub steps: usize,
    /// How many samples each figure rests on, and whether the path errors rest on fewer than
    /// the path implies.
    pub samples: Samples,
    /// The master arm's figures (teleoperated runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub teleop: Option<TeleopMetrics>,
    /// The critical anatomy's figures (`[anatomy]` runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anatomy: Option<AnatomyMetrics>,
    /// Wall-clock time of the run (s); not part of the deterministic output.
    #[serde(skip)]
    pub wall_s: f64,
    /// Wall-clock time of the measured steps alone (s), without the run's set-up and its
    /// positioning phase: the figure to set beside a peer engine's stepping loop (`surgbench
    /// run --timing`). Not part of the deterministic output.
    #[serde(skip)]
    pub measured_wall_s: f64,
}

/// What a run on an anatomy did near its critical structures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AnatomyMetrics {
    /// The burr surface's closest approach to the critical structures (mm; < 0 inside them).
    pub min_distance_to_dura_mm: f64,
    /// Entries of the burr's surface into a critical structure.
    pub dura_breaches: usize,
    /// The bone left under the groove's floor along the planned path, vertically, at every
    /// voxel's column the path crosses where the burr removed bone (mm): the thinnest, the mean
    /// and how many columns (`None` when nothing was removed along the path).
    pub residual_thickness_mm: Option<Residual>,
}

/// The residual bone along the path.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Residual {
    /// The thinnest (mm).
    pub min: f64,
    /// The mean (mm).
    pub mean: f64,
    /// The columns measured.
    pub columns: usize,
}

/// The samples behind a repetition's figures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Samples {
    /// Measured physics steps: the safety, loop, FK and force figures look at every one.
    pub steps: usize,
    /// Steps whose burr lay along the path (0 ≤ x_s ≤ |Q₁Q₂|): the path errors' samples.
    pub path: usize,
    /// The samples the path implies: the steps the intended motion takes to cover Q₁Q₂ at the
    /// operator's speed (every measured step for a replayed hand), at most the measured steps.
    pub path_expected: usize,
    /// Controller ticks (the saturated fractions' denominator).
    pub controller_ticks: usize,
    /// Steps with a cutting force (the mean cutting force's samples).
    pub cutting: usize,
    /// The path errors rest on fewer than half the samples the path implies (the burr left
    /// the path's span, or the run was cut short): the errors describe part of the pass only.
    pub short: bool,
}

/// Below this fraction of the samples the path implies, a repetition's path errors are flagged
/// ([`Samples::short`]).
pub const SHORT_FRACTION: f64 = 0.5;

/// A whole scenario's result: every repetition and their summary.
#[derive(Clone, Debug, Serialize)]
pub struct ScenarioResult {
    /// Scenario name.
    pub scenario: String,
    /// Controller in the loop.
    pub controller: String,
    /// Per repetition.
    pub runs: Vec<RunResult>,
    /// Depth error over repetitions (mean ± sd of the per-repetition means, mm).
    pub depth_mm: MeanSd,
    /// Horizontal error over repetitions (mm).
    pub horizontal_mm: MeanSd,
    /// Combined error over repetitions (mm).
    pub combined_mm: MeanSd,
    /// Removed volume over repetitions (mm³).
    pub removed_volume_mm3: MeanSd,
    /// Safety-boundary crossings, all repetitions together.
    pub safety_crossings: usize,
    /// The errors as the paper measured them (tracker record against the registered path),
    /// over repetitions (handheld runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub as_tracked: Option<TrackedSummary>,
}

/// The errors as the tracker recorded them, over repetitions (mm).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct TrackedSummary {
    /// What the record reads the burr from (`tracker.record`): "tool_marker" or
    /// "base_and_fk".
    pub reading: &'static str,
    /// Depth.
    pub depth_mm: MeanSd,
    /// Horizontal.
    pub horizontal_mm: MeanSd,
    /// Combined.
    pub combined_mm: MeanSd,
}

/// What a teleoperated run measured beyond the path errors.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TeleopMetrics {
    /// Largest distance between the rapier master's wrist point and the D-H FK of its joint
    /// angles (read from the bodies), mm.
    pub max_master_fk_error_mm: f64,
    /// Largest |θ4 + θ2 + θ3| (θ4 measured from the bodies), mrad.
    pub max_coupling_error_mrad: f64,
    /// Largest loop-closure error of the master's parallelograms, mm.
    pub max_master_loop_error_mm: f64,
    /// Largest commanded |τ_i| / limit_i over the run (≤ 1 when the saturation works).
    pub max_torque_ratio: f64,
    /// Largest motor torque commanded to J1, J2, J3 (N·m).
    pub max_torque_nm: [f64; 3],
    /// The joints' torque limits (N·m).
    pub torque_limit_nm: [f64; 3],
    /// Fraction of controller ticks whose haptic torque had to be scaled down.
    pub haptic_saturated_fraction: f64,
    /// Mean and largest haptic force requested at the handle (N).
    pub mean_haptic_force_n: f64,
    /// Largest haptic force requested at the handle (N).
    pub max_haptic_force_n: f64,
    /// Mean hand force on the handle (N), without the hand's own weight.
    pub mean_hand_force_n: f64,
    /// Steps with θ1, θ2 or θ3 outside Table 1's ranges. The rapier arm has no joint stops (the
    /// file's home lies outside the ranges, see `world::master`), so a run that drives the arm
    /// there is flagged here rather than stopped.
    pub steps_outside_joint_ranges: usize,
    /// Simulated time (s) at which the run was stopped because the master's mechanism came
    /// apart in the solver (wrist point more than [`super::options::UNSTABLE_M`] from the D-H FK of its
    /// joint angles, or a loop open by more): the sign of an unstable haptic loop. `None` for a
    /// run that went to its end. The other figures cover the run up to there.
    pub unstable_at_s: Option<f64>,
}

/// What the controller did at a tick (the frames of the steps at which it ran carry it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    /// The command was clamped to the compensation workspace.
    pub saturated: bool,
    /// Teleoperation: the fraction of the haptic torque rendered (1 = none clipped).
    pub haptic_fraction: f64,
}

/// The master's part of a [`Frame`].
#[derive(Clone, Copy)]
pub struct MasterFrame<'a> {
    /// The master's world (link poses: `world.link_pose(name)`).
    pub world: &'a MasterWorld,
    /// Wrist point P (master world = master base frame, m).
    pub handle: Point3<f64>,
    /// The hand's target for P (m).
    pub hand_target: Point3<f64>,
    /// Force of the hand on the handle (N), without the hand's own weight.
    pub hand_force: Vector3<f64>,
    /// Haptic force requested at P (N).
    pub haptic_force: Vector3<f64>,
    /// Motor torques commanded to J1–J3 (N·m).
    pub torque: [f64; 3],
    /// The slave's burr-centre command (slave world, m).
    pub slave_target: Point3<f64>,
    /// The joint angles θ1…θ7 read from the bodies after the step (rad).
    pub angles: [f64; 7],
    /// Distance between P and the D-H FK of the angles (m).
    pub fk_error: f64,
    /// Largest loop-closure error of the parallelograms (m).
    pub loop_error: f64,
}

/// Everything an observer (the recorder, a debugger) may want to see of one physics step. All
/// world-frame positions in metres.
///
/// In a teleoperated run `world`, `q`, `q_cmd`, `burr` and `base` are the slave's (the handheld
/// mechanism on its fixed mount), `p_n` is the slave's burr command, `hand_target` and
/// `hand_force` are the hand's on the master's handle (master world), there is no tracker
/// sample, and `master` carries the master arm.
#[derive(Clone)]
pub struct Frame<'a> {
    /// Step index (measured steps, from 0).
    pub step: usize,
    /// Simulated time at the end of the step (s).
    pub t: f64,
    /// Burr centre (world).
    pub burr: Point3<f64>,
    /// Burr centre in the task frame (x along the path, y lateral, z out of the bone).
    pub burr_task: Point3<f64>,
    /// The reference point P_N (world): where the burr would be with the robot at home.
    pub p_n: Point3<f64>,
    /// The operator's hand target for P_N (world).
    pub hand_target: Point3<f64>,
    /// Slider positions (m).
    pub q: Vector3<f64>,
    /// Slider commands (m).
    pub q_cmd: Vector3<f64>,
    /// Cutting force on the tool (world, N).
    pub cutting_force: Vector3<f64>,
    /// Hand force on the handle (world, N), without gravity compensation.
    pub hand_force: Vector3<f64>,
    /// The tracker sample the controller received this step, if any.
    pub tracker: Option<crate::sensors::TrackerSample>,
    /// The controller's tick, on the steps at which it ran.
    pub tick: Option<Tick>,
    /// The robot base pose (world).
    pub base: Isometry3<f64>,
    /// The bone pose (world).
    pub bone: Isometry3<f64>,
    /// The bone model, for observers that show the groove.
    pub bone_model: &'a Bone,
    /// Voxels removed this step.
    pub cut: &'a crate::bone::Cut,
    /// The burr's penetration beyond the safety boundary (m; ≤ 0 is safe).
    pub penetration: f64,
    /// The largest loop-closure error after this step (m).
    pub loop_error: f64,
    /// Physics step (s).
    pub dt: f64,
    /// The rapier world after this step (link poses for a recorder:
    /// `world.link_pose(name)`). In a teleoperated run: the slave.
    pub world: &'a HandheldWorld,
    /// The master arm (teleoperated runs only; its frame is the master's own world).
    pub master: Option<MasterFrame<'a>>,
    /// The spindle runs (a guard stops it).
    pub spindle_on: bool,
    /// The handheld law's estimate and its guard's state at the last controller tick.
    pub control: ControlState,
    /// The injected faults active now, one bit each ([`crate::safety::faults::kind`]).
    pub faults: u8,
}

/// The handheld law's state at a controller tick, for observers.
#[derive(Clone, Copy, Debug, Default)]
pub struct ControlState {
    /// The poses the law acted on.
    pub estimate: Option<controller::fixture::Estimate>,
    /// The guard's state, when guarded.
    pub guard: Option<controller::guard::GuardState>,
    /// The guard's clearances in its views (m; tracker, IMU, law's; NaN where missing).
    pub guard_clearance: Option<[f64; 3]>,
    /// The IMU sample the law received at the tick (`imu_fusion`).
    pub imu: Option<controller::estimator::ImuSample>,
    /// The slider velocity offsets (m/s) the law sent with its command, if any.
    pub velocity_offset: Option<Vector3<f64>>,
}

impl std::fmt::Debug for Frame<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frame")
            .field("step", &self.step)
            .field("t", &self.t)
            .field("burr", &self.burr)
            .field("burr_task", &self.burr_task)
            .field("q", &self.q)
            .field("q_cmd", &self.q_cmd)
            .finish_non_exhaustive()
    }
}

/// An observer of a run: sees every measured physics step, then the run's result.
pub trait Observer {
    /// One measured physics step.
    fn observe(&mut self, frame: &Frame<'_>);
    /// The run has ended with `result`. An observer that writes a file completes it here; it
    /// may turn a result into an error (a file that cannot be written). The default passes it
    /// through.
    fn finish(&mut self, result: Result<RunResult, UserError>) -> Result<RunResult, UserError> {
        result
    }
}

/// An observer that sees nothing (a run for its metrics only).
pub struct Unobserved;

impl Observer for Unobserved {
    fn observe(&mut self, _: &Frame<'_>) {}
}

impl<F: FnMut(&Frame<'_>)> Observer for F {
    fn observe(&mut self, frame: &Frame<'_>) {
        self(frame)
    }
}

/// A run reports the links' nearest approach when it comes closer than this (mm): the bench's
/// choice, half a link's 2 mm radius.
pub const INTERFERENCE_MARGIN_MM: f64 = 1.0;

/// The nearest approach of two of the robot's bodies in a run.
#[derive(Clone, Debug, Serialize)]
pub struct NearInterference {
    /// Their clearance (mm; 0: they touch).
    pub clearance_mm: f64,
    /// The two bodies (URDF links).
    pub between: [String; 2],
    /// When (s).
    pub t_s: f64,
}

/// The metrics observer: accumulates the run's [`RunResult`] from its frames.
#[derive(Clone)]
pub struct Metrics {
    acc: ErrorAccumulator,
    /// A plan's segments: each one's arc length at its end (m) and its errors.
    segments: Option<(Vec<f64>, Vec<ErrorAccumulator>)>,
    safety: SafetyMonitor,
    path_len_m: f64,
    geometry: HandheldGeometry,
    max_loop: f64,
    /// The interference check and its cadence (every so many steps).
    interference: Option<(
        std::sync::Arc<crate::world::interference::Interference>,
        usize,
    )>,
    max_swivel: f64,
    near: Option<NearInterference>,
    max_joints: crate::world::JointErrors,
    max_fk: f64,
    saturated: usize,
    ticks: usize,
    max_force: f64,
    sum_force: f64,
    n_force: usize,
    steps: usize,
    /// Teleoperated runs.
    teleop: Option<TeleopTally>,
    /// The path samples the run implies (see [`Samples::path_expected`]) if it goes to its end.
    path_expected: usize,
    /// The errors as the tracker records them, against the registered path of this length
    /// (handheld runs).
    tracked: Option<(ErrorAccumulator, f64)>,
    /// The handle's and the burr's world positions at every measured step, and the step
    /// (handheld runs), for the tremor band's attenuation.
    trajectories: Option<Trajectories>,
    /// Time with the spindle stopped (s), once a guard has reported (guarded runs).
    stopped_s: Option<f64>,
    /// On an anatomy: the safety margin (m), the monitor of the burr's surface inside the
    /// critical structures, and the planned path's points where the residual bone is measured
    /// (bone frame).
    anatomy: Option<(f64, SafetyMonitor, Vec<[f64; 2]>)>,
}

/// The handle's and the burr's world positions, and the step (s).
type Trajectories = (Vec<Vector3<f64>>, Vec<Vector3<f64>>, f64);

/// The master's accumulators.
#[derive(Clone, Default)]
struct TeleopTally {
    m: TeleopMetrics,
    haptic_saturated: usize,
    sum_haptic: f64,
    sum_hand: f64,
}

impl Metrics {
    /// Metrics of a run along a path of `path_len_m` with the robot of `geometry`;
    /// `torque_limit_nm` for a teleoperated run.
    ///
    /// `path_expected`: the path samples the run implies ([`Samples::path_expected`]).
    pub fn new(
        path_len_m: f64,
        geometry: HandheldGeometry,
        torque_limit_nm: Option<f64>,
        path_expected: usize,
    ) -> Self {
        Metrics {
            acc: ErrorAccumulator::default(),
            segments: None,
            safety: SafetyMonitor::default(),
            path_len_m,
            geometry,
            max_loop: 0.0,
            interference: None,
            max_swivel: 0.0,
            near: None,
            max_joints: Default::default(),
            max_fk: 0.0,
            saturated: 0,
            ticks: 0,
            max_force: 0.0,
            sum_force: 0.0,
            n_force: 0,
            steps: 0,
            path_expected,
            tracked: None,
            trajectories: None,
            stopped_s: None,
            anatomy: None,
            teleop: torque_limit_nm.map(|limit| TeleopTally {
                m: TeleopMetrics {
                    torque_limit_nm: [limit; 3],
                    ..TeleopMetrics::default()
                },
                ..TeleopTally::default()
            }),
        }
    }

    /// Checks the links' swivels and their interference every `every` steps.
    pub fn enable_interference(
        &mut self,
        check: std::sync::Arc<crate::world::interference::Interference>,
        every: usize,
    ) {
        self.interference = Some((check, every.max(1)));
    }

    /// Measures the errors per segment too, of a plan whose segments are `lengths_m` long.
    pub fn enable_segments(&mut self, lengths_m: &[f64]) {
        let ends = lengths_m
            .iter()
            .scan(0.0, |s, l| {
                *s += l;
                Some(*s)
            })
            .collect();
        self.segments = Some((ends, vec![ErrorAccumulator::default(); lengths_m.len()]));
    }

    /// Measures the errors as the tracker records them too, against a registered path of
    /// `path_len_m`.
    pub fn enable_tracked(&mut self, path_len_m: f64) {
        self.tracked = Some((ErrorAccumulator::default(), path_len_m));
    }

    /// Keeps the handle's and the burr's trajectories (`steps` of `dt`) for the tremor band's
    /// attenuation.
    pub fn enable_spectrum(&mut self, steps: usize, dt: f64) {
        self.trajectories = Some((Vec::with_capacity(steps), Vec::with_capacity(steps), dt));
    }

    /// One tracker frame of the burr centre in the registered path's task frame (m).
    pub fn observe_tracked(&mut self, task: [f64; 3]) {
        if let Some((acc, len)) = &mut self.tracked {
            acc.add(task, *len);
        }
    }

    /// The joints' errors after a step of the positioning phase, which the observers do not
    /// see: `max_joint_errors` covers the whole run.
    pub fn joints_settling(&mut self, e: crate::world::JointErrors) {
        self.max_joints = self.max_joints.max(e);
    }

    /// Marks the run as stopped at `t` by an unstable haptic loop.
    pub fn unstable_at(&mut self, t: f64) {
        if let Some(tt) = &mut self.teleop {
            tt.m.unstable_at_s = Some(t);
        }
    }

    /// The repetition's result, the bone as it was left.
    pub fn result(
        self,
        seed: u64,
        bone: &Bone,
        wall: std::time::Instant,
        measured_from: Option<std::time::Instant>,
    ) -> RunResult {
        let ticks = self.ticks.max(1) as f64;
        let teleop = self.teleop.map(|mut tt| {
            tt.m.haptic_saturated_fraction = tt.haptic_saturated as f64 / ticks;
            tt.m.mean_haptic_force_n = tt.sum_haptic / ticks;
            tt.m.mean_hand_force_n = tt.sum_hand / self.steps.max(1) as f64;
            tt.m
        });
        let errors = self.acc.errors();
        let expected = self.path_expected.min(self.steps);
        let samples = Samples {
            steps: self.steps,
            path: errors.samples,
            path_expected: expected,
            controller_ticks: self.ticks,
            cutting: self.n_force,
            short: (errors.samples as f64) < SHORT_FRACTION * expected as f64,
        };
        RunResult {
            seed,
            errors,
            errors_as_tracked: self.tracked.map(|(acc, _)| acc.errors()),
            errors_by_segment: self
                .segments
                .as_ref()
                .map(|(_, accs)| accs.iter().map(ErrorAccumulator::errors).collect()),
            tremor_attenuation_db: self
                .trajectories
                .as_ref()
                .and_then(|(h, b, dt)| crate::spectrum::tremor_attenuation_db(h, b, *dt)),
            removed_volume_mm3: bone.removed_volume_m3() * 1e9,
            max_groove_depth_mm: bone.max_groove_depth_m() * 1e3,
            safety_crossings: self.safety.crossings(),
            time_beyond_boundary_s: self.safety.time_beyond_s(),
            max_penetration_mm: self.safety.max_penetration_m() * 1e3,
            spindle_stopped_s: self.stopped_s,
            anatomy: self.anatomy.as_ref().map(|(margin, inside, stations)| {
                let r: Vec<f64> = stations
                    .iter()
                    .filter_map(|&[x, y]| bone.residual_below(x, y))
                    .collect();
                AnatomyMetrics {
                    min_distance_to_dura_mm: (margin - self.safety.max_penetration_m()) * 1e3,
                    dura_breaches: inside.crossings(),
                    residual_thickness_mm: (!r.is_empty()).then(|| Residual {
                        min: r.iter().copied().fold(f64::INFINITY, f64::min) * 1e3,
                        mean: r.iter().sum::<f64>() / r.len() as f64 * 1e3,
                        columns: r.len(),
                    }),
                }
            }),
            max_loop_error_mm: self.max_loop * 1e3,
            max_swivel_deg: self.max_swivel.to_degrees(),
            near_interference: self.near,
            max_joint_errors: JointErrorReport {
                loops_mm: self.max_joints.loops_m * 1e3,
                tree_mm: self.max_joints.tree_m * 1e3,
                tree_mrad: self.max_joints.tree_rad * 1e3,
                support_mrad: self.max_joints.support_rad * 1e3,
            },
            max_fk_error_mm: self.max_fk * 1e3,
            saturated_fraction: self.saturated as f64 / ticks,
            max_cutting_force_n: self.max_force,
            mean_cutting_force_n: self.sum_force / self.n_force.max(1) as f64,
            steps: self.steps,
            samples,
            teleop,
            wall_s: wall.elapsed().as_secs_f64(),
            measured_wall_s: measured_from.map_or(0.0, |t| t.elapsed().as_secs_f64()),
        }
    }
}

impl Metrics {
    /// Measures the critical anatomy's figures: the boundary is `margin_m` off the
    /// structures; the residual bone at `stations` (bone frame x, y).
    pub fn enable_anatomy(&mut self, margin_m: f64, stations: Vec<[f64; 2]>) {
        self.anatomy = Some((margin_m, SafetyMonitor::default(), stations));
    }
}

impl Observer for Metrics {
    fn observe(&mut self, f: &Frame<'_>) {
        self.steps += 1;
        if let Some(tick) = &f.tick {
            self.ticks += 1;
            self.saturated += tick.saturated as usize;
        }
        // The cutting force and the burr's penetration beyond the safety boundary.
        let fm = f.cutting_force.norm();
        if fm > 0.0 {
            self.max_force = self.max_force.max(fm);
            self.sum_force += fm;
            self.n_force += 1;
        }
        self.safety.update(f.penetration, f.dt);
        if let Some((margin, inside, _)) = &mut self.anatomy {
            inside.update(f.penetration - *margin, f.dt);
        }
        if f.control.guard.is_some() || self.stopped_s.is_some() {
            *self.stopped_s.get_or_insert(0.0) += if f.spindle_on { 0.0 } else { f.dt };
        }
        if let Some((h, b, _)) = &mut self.trajectories {
            h.push(f.base.translation.vector);
            b.push(f.burr.coords);
        }
        // The path errors, the loop error, the slider positions against the closed-form FK.
        let e = &f.burr_task;
        if self.acc.add([e.x, e.y, e.z], self.path_len_m) {
            if let Some((ends, accs)) = &mut self.segments {
                let k = ends.partition_point(|&end| end < e.x).min(ends.len() - 1);
                let start = if k == 0 { 0.0 } else { ends[k - 1] };
                accs[k].add([e.x - start, e.y, e.z], ends[k] - start);
            }
        }
        self.max_loop = self.max_loop.max(f.loop_error);
        if let Some((check, every)) = &self.interference {
            if f.step.is_multiple_of(*every) {
                if let Some(a) = f.world.swivel_angles() {
                    self.max_swivel = a.into_iter().fold(self.max_swivel, f64::max);
                }
                let limit = self
                    .near
                    .as_ref()
                    .map_or(INTERFERENCE_MARGIN_MM, |n| n.clearance_mm)
                    * 1e-3;
                if let Some(Some(c)) = check.nearest(&|name| f.world.link_pose(name), limit) {
                    self.near = Some(NearInterference {
                        clearance_mm: c.distance_m * 1e3,
                        between: c.between,
                        t_s: f.t,
                    });
                }
            }
        }
        self.max_joints = self.max_joints.max(f.world.joint_errors(f.loop_error));
        if let Ok(p_fk) = controller::handheld::fk(&self.geometry, &f.q) {
            self.max_fk = self
                .max_fk
                .max((f.world.burr_in_base().coords - p_fk).norm());
        }
        let (Some(tt), Some(mf)) = (&mut self.teleop, &f.master) else {
            return;
        };
        let m = &mut tt.m;
        if let Some(tick) = &f.tick {
            tt.haptic_saturated += (tick.haptic_fraction < 1.0) as usize;
            let limit = m.torque_limit_nm[0];
            for (mx, tau) in m.max_torque_nm.iter_mut().zip(mf.torque) {
                *mx = mx.max(tau.abs());
                m.max_torque_ratio = m.max_torque_ratio.max(tau.abs() / limit);
            }
            let hf = mf.haptic_force.norm();
            tt.sum_haptic += hf;
            m.max_haptic_force_n = m.max_haptic_force_n.max(hf);
        }
        let a = mf.angles;
        m.max_master_fk_error_mm = m.max_master_fk_error_mm.max(mf.fk_error * 1e3);
        if !(0..3).all(|i| mk::JOINT_RANGES[i].contains(a[i])) {
            m.steps_outside_joint_ranges += 1;
        }
        m.max_coupling_error_mrad = m
            .max_coupling_error_mrad
            .max((a[3] + a[1] + a[2]).abs() * 1e3);
        m.max_master_loop_error_mm = m.max_master_loop_error_mm.max(mf.loop_error * 1e3);
        tt.sum_hand += mf.hand_force.norm();
    }
}
