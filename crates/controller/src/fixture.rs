//! Control of the handheld robot H: the paper's position-based virtual fixture (eq. 24) and the
//! embedded slider servo, behind a [`Controller`] trait so other laws can be plugged in.
//!
//! A controller sees measurements only — tracker samples of the robot base and of the bone
//! marker, and the slider encoders — never the simulated world's true state, so the same code
//! could run on the device (host PC + Beckhoff CX5130 in the paper, docs/references.md §3).
//!
//! Frames: `world` is the tracker's frame; `base` the robot's paper frame O-xyz (see
//! [`crate::handheld`]); `bone` the bone marker's frame, in which the planned path Q₁Q₂ was
//! registered with a tracked probe.

use crate::asbuilt::AsBuilt;
use crate::estimator::{Eskf, EstimatorParams, ImuSample, PoseKf};
use crate::handheld::{self, HandheldGeometry, KinematicsError};
use nalgebra::{Isometry3, Point3, Vector3};

/// The planned path in the bone-marker frame (m): the paper's segment Q₁Q₂, or a polyline
/// Q₁ → `via`… → Q₂ (a laminectomy plan: passes over the lamina joined by depth steps).
///
/// Positions along the path are arc lengths from Q₁. A point is projected onto its nearest
/// segment (the first of equally near ones), and its path-local frame is that segment's:
/// along the segment, across it, and the given up direction made orthogonal to it. A segment
/// (no `via`) keeps the paper's arithmetic exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedPath {
    /// Start point Q₁ (bone frame).
    pub q1: Point3<f64>,
    /// End point Q₂ (bone frame).
    pub q2: Point3<f64>,
    /// The polyline's points between Q₁ and Q₂, in order (empty: the segment Q₁Q₂).
    pub via: Vec<Point3<f64>>,
}

/// The nearest segment of a path to a point: its ends, its index, the projection's parameter
/// on it (unclamped) and the arc length at its start.
struct Nearest {
    a: Point3<f64>,
    b: Point3<f64>,
    index: usize,
    t: f64,
    s0: f64,
}

impl PlannedPath {
    /// The segment Q₁Q₂.
    pub fn segment(q1: Point3<f64>, q2: Point3<f64>) -> PlannedPath {
        PlannedPath {
            q1,
            q2,
            via: Vec::new(),
        }
    }

    /// The polyline through `points` (at least two; `None` otherwise).
    pub fn polyline(points: &[Point3<f64>]) -> Option<PlannedPath> {
        let (first, rest) = points.split_first()?;
        let (last, via) = rest.split_last()?;
        Some(PlannedPath {
            q1: *first,
            q2: *last,
            via: via.to_vec(),
        })
    }

    /// The path's points, Q₁ to Q₂.
    pub fn points(&self) -> impl Iterator<Item = &Point3<f64>> + '_ {
        std::iter::once(&self.q1)
            .chain(self.via.iter())
            .chain(std::iter::once(&self.q2))
    }

    /// The path's segments, in order.
    pub fn segments(&self) -> impl Iterator<Item = (Point3<f64>, Point3<f64>)> + '_ {
        self.points()
            .zip(self.points().skip(1))
            .map(|(a, b)| (*a, *b))
    }

    /// The number of segments.
    pub fn segment_count(&self) -> usize {
        self.via.len() + 1
    }

    /// The path's length (m).
    pub fn length(&self) -> f64 {
        if self.via.is_empty() {
            return (self.q2 - self.q1).norm();
        }
        self.segments().map(|(a, b)| (b - a).norm()).sum()
    }

    /// The segment nearest to `p` (the first of equally near ones).
    fn nearest(&self, p: &Point3<f64>) -> Nearest {
        let mut best: Option<(f64, Nearest)> = None;
        let mut s0 = 0.0;
        for (index, (a, b)) in self.segments().enumerate() {
            let d = b - a;
            let len2 = d.norm_squared();
            let t = if len2 > 0.0 {
                (p - a).dot(&d) / len2
            } else {
                0.0
            };
            let dist2 = (p - (a + d * t.clamp(0.0, 1.0))).norm_squared();
            if best.as_ref().is_none_or(|(b2, _)| dist2 < *b2) {
                best = Some((dist2, Nearest { a, b, index, t, s0 }));
            }
            s0 += len2.sqrt();
        }
        best.expect("a path has a segment").1
    }

    /// Orthogonal projection of `p` onto the path (its nearest segment, clamped to the
    /// segment's ends), in the frame of the path's points. This is M_o(V, P) of eq. 24.
    pub fn project(&self, p: &Point3<f64>) -> Point3<f64> {
        if !self.via.is_empty() {
            let n = self.nearest(p);
            return n.a + (n.b - n.a) * n.t.clamp(0.0, 1.0);
        }
        let d = self.q2 - self.q1;
        let len2 = d.norm_squared();
        if len2 == 0.0 {
            return self.q1;
        }
        let t = ((p - self.q1).dot(&d) / len2).clamp(0.0, 1.0);
        self.q1 + d * t
    }

    /// The arc length (m) from Q₁ of `p`'s projection onto its nearest segment, unclamped
    /// before Q₁ and past Q₂ (along the first and the last segment); `None` for a path of no
    /// length.
    pub fn coordinate(&self, p: &Point3<f64>) -> Option<f64> {
        if self.via.is_empty() {
            return self.arc(p, None);
        }
        self.arc(p, Some(&self.nearest(p)))
    }

    /// [`PlannedPath::coordinate`] of `p`, given its nearest segment `n` (a polyline's; `None`
    /// for the segment Q₁Q₂, which keeps the paper's arithmetic).
    fn arc(&self, p: &Point3<f64>, n: Option<&Nearest>) -> Option<f64> {
        let Some(n) = n else {
            let d = self.q2 - self.q1;
            let len = d.norm();
            return (len > 0.0).then(|| (p - self.q1).dot(&d) / len);
        };
        let len = (n.b - n.a).norm();
        let last = n.index + 1 == self.segment_count();
        let t = match (n.index == 0, last) {
            (true, true) => n.t,
            (true, false) => n.t.min(1.0),
            (false, true) => n.t.max(0.0),
            (false, false) => n.t.clamp(0.0, 1.0),
        };
        (self.length() > 0.0).then_some(n.s0 + t * len)
    }

    /// The path's point `s` (m) from Q₁ along it, clamped to the path.
    pub fn point_at(&self, s: f64) -> Point3<f64> {
        if !self.via.is_empty() {
            let mut rest = s.max(0.0);
            for (a, b) in self.segments() {
                let len = (b - a).norm();
                if rest <= len && len > 0.0 {
                    return a + (b - a) * (rest / len);
                }
                rest -= len;
            }
            return self.q2;
        }
        let d = self.q2 - self.q1;
        let len = d.norm();
        if len > 0.0 {
            self.q1 + d * (s / len).clamp(0.0, 1.0)
        } else {
            self.q1
        }
    }

    /// The unit direction of the path at `s` (m from Q₁; clamped to the path), `None` for a
    /// path of no length.
    pub fn direction_at(&self, s: f64) -> Option<Vector3<f64>> {
        let mut rest = s.max(0.0);
        let mut last = None;
        for (a, b) in self.segments() {
            let len = (b - a).norm();
            if len > 0.0 {
                last = Some((b - a) / len);
                if rest <= len {
                    break;
                }
            }
            rest -= len;
        }
        last
    }

    /// `p` in the path-local frame of its nearest segment, with `up` the direction that is
    /// "out of the bone": (the arc length of its projection as [`PlannedPath::coordinate`],
    /// its offset across the segment, its height above it), the axes along the segment, across
    /// it (up × along) and `up` made orthogonal to it. `None` for a segment of no length or one
    /// along `up`. For a segment along X with `up` = Z these are `p`'s own coordinates,
    /// relative to Q₁.
    pub fn local(&self, p: &Point3<f64>, up: &Vector3<f64>) -> Option<Point3<f64>> {
        self.local_frame(p, up).map(|(l, _, _)| l)
    }

    /// [`PlannedPath::local`] of `p` with the frame's across and up axes, from one search for
    /// the nearest segment.
    pub fn local_frame(
        &self,
        p: &Point3<f64>,
        up: &Vector3<f64>,
    ) -> Option<(Point3<f64>, Vector3<f64>, Vector3<f64>)> {
        let n = self.nearest(p);
        let x = (n.b - n.a).try_normalize(0.0)?;
        let z = (up - x * x.dot(up)).try_normalize(1e-9)?;
        let y = z.cross(&x);
        let s = self.arc(p, (!self.via.is_empty()).then_some(&n))?;
        let d = p - n.a;
        Some((Point3::new(s, d.dot(&y), d.dot(&z)), y, z))
    }

    /// The path with every point mapped by `iso`.
    pub fn transformed(&self, iso: &Isometry3<f64>) -> PlannedPath {
        PlannedPath {
            q1: iso * self.q1,
            q2: iso * self.q2,
            via: self.via.iter().map(|p| iso * p).collect(),
        }
    }
}

/// What the controller receives in one tick of the embedded loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs {
    /// Controller clock (s).
    pub t: f64,
    /// A tracker sample delivered since the previous tick, if any.
    pub tracker: Option<TrackerMeasurement>,
    /// Slider positions from the encoders (m).
    pub encoders: Vector3<f64>,
    /// The handle's IMU sample since the previous tick, if the robot has one.
    pub imu: Option<ImuSample>,
}

/// One optical-tracker sample as the host receives it. `None` marks an occluded marker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerMeasurement {
    /// When the tracker took the sample (its own clock, s).
    pub t_measured: f64,
    /// Robot base pose in the tracker frame.
    pub base: Option<Isometry3<f64>>,
    /// Bone marker pose in the tracker frame.
    pub bone: Option<Isometry3<f64>>,
}

/// What the guard is doing at a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardState {
    /// The law's command passes unchanged.
    Clear,
    /// The command is lifted off the boundary.
    Retracting,
    /// The burr, where its encoders put it, is deeper than half the margin: the spindle is
    /// stopped (the bone then holds the burr) while the command is lifted, until the burr is
    /// three quarters of the margin clear.
    TooDeep,
    /// Tracking lost: the spindle is stopped and the robot holds.
    TrackingLost,
    /// A drive or encoder fault: the spindle is stopped and the robot holds (latched).
    DriveFault,
}

impl GuardState {
    /// 0–4 for plots.
    pub fn level(&self) -> f64 {
        match self {
            GuardState::Clear => 0.0,
            GuardState::Retracting => 1.0,
            GuardState::TrackingLost => 2.0,
            GuardState::DriveFault => 3.0,
            GuardState::TooDeep => 4.0,
        }
    }
}

/// What the controller outputs each tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    /// Slider position commands (m), within the stroke.
    pub q_cmd: Vector3<f64>,
    /// The deviation of the reference point P_N from the planned path, as shown to the surgeon
    /// (tracker frame, m); `None` until the first complete tracker sample.
    pub deviation_display: Option<Vector3<f64>>,
    /// The burr-centre command was clamped to the compensation workspace this tick.
    pub saturated: bool,
    /// Time since the last complete tracker sample (s); large values mean tracking is lost.
    pub tracking_age_s: f64,
    /// The poses the law acted on this tick, if it tracks (for the guard and the recordings).
    pub estimate: Option<Estimate>,
    /// The spindle may run (a guard stops it when tracking is lost).
    pub spindle_on: bool,
    /// The safety guard's state, when a guard wraps the law.
    pub guard: Option<GuardState>,
    /// The guard's clearances (m) of the burr's lowest point above the boundary, where its
    /// encoders put it, in the guard's views: the tracker alone, the IMU fused with it, the
    /// law's estimate (NaN where a view is missing), when a guard wraps the law.
    pub guard_clearance: Option<[f64; 3]>,
    /// Slider velocities (m/s) the drives add to their position loops' output, if the law
    /// sends them.
    pub velocity_offset: Option<Vector3<f64>>,
}

/// The base and bone poses a law acted on at a tick (tracker frame), with what its estimator
/// knows of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The robot base's pose.
    pub base: Isometry3<f64>,
    /// The bone marker's pose.
    pub bone: Isometry3<f64>,
    /// Per-axis sd of the base position estimate (m), if the estimator has a covariance.
    pub base_sd: Option<Vector3<f64>>,
    /// The base velocity estimate (m/s), if the estimator has one.
    pub base_velocity: Option<Vector3<f64>>,
    /// The last tracker sample's normalised innovation (IMU fusion), if any.
    pub innovation: Option<f64>,
}

/// The pose estimators of the laws beyond the paper.
#[derive(Clone, Debug)]
pub enum Estimator {
    /// `predictive_fixture`: constant-velocity Kalman filters of the base and bone markers,
    /// each predicted to the tick.
    Predictive {
        /// The base marker's filter.
        base: Box<PoseKf>,
        /// The bone marker's filter.
        bone: PoseKf,
    },
    /// `imu_fusion`: the handle's pose from its IMU fused with the tracker (error-state
    /// Kalman filter, at the IMU's rate); the bone's from a constant-velocity filter.
    ImuFusion {
        /// The handle's filter.
        base: Box<Eskf>,
        /// The bone marker's filter.
        bone: PoseKf,
    },
}

impl Estimator {
    /// The estimator of `predictive_fixture`.
    pub fn predictive(p: EstimatorParams) -> Estimator {
        Estimator::Predictive {
            base: Box::new(PoseKf::new(p)),
            bone: PoseKf::new(p.for_bone()),
        }
    }

    /// The estimator of `imu_fusion`.
    pub fn imu_fusion(p: EstimatorParams) -> Estimator {
        Estimator::ImuFusion {
            base: Box::new(Eskf::new(p)),
            bone: PoseKf::new(p.for_bone()),
        }
    }

    /// The tick's measurements (what each filter uses of them).
    pub fn feed(&mut self, inputs: &Inputs) {
        match self {
            Estimator::Predictive { base, bone } => {
                if let Some(m) = &inputs.tracker {
                    if let Some(b) = &m.base {
                        base.update(m.t_measured, b);
                    }
                    if let Some(b) = &m.bone {
                        bone.update(m.t_measured, b);
                    }
                }
            }
            Estimator::ImuFusion { base, bone } => {
                if let Some(s) = &inputs.imu {
                    base.imu(s);
                }
                if let Some(m) = &inputs.tracker {
                    if let Some(b) = &m.base {
                        base.tracker(m.t_measured, b);
                    }
                    if let Some(b) = &m.bone {
                        bone.update(m.t_measured, b);
                    }
                }
            }
        }
    }

    /// The constant-velocity filter's per-axis sd of the base's translation (m) and rotation
    /// vector (rad) predicted to `t` (`predictive_fixture`'s estimator only).
    pub fn base_sd_at(&self, t: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match self {
            Estimator::Predictive { base, .. } => base.sd_at(t),
            Estimator::ImuFusion { .. } => None,
        }
    }

    /// How many tracker samples the IMU fusion could not explain so far (each reset its bias
    /// covariance: a bias jump; `imu_fusion`'s estimator only).
    pub fn imu_resets(&self) -> Option<usize> {
        match self {
            Estimator::ImuFusion { base, .. } => Some(base.resets),
            Estimator::Predictive { .. } => None,
        }
    }

    /// The poses at `t`, once both markers have been seen.
    pub fn at(&self, t: f64) -> Option<Estimate> {
        match self {
            Estimator::Predictive { base, bone } => Some(Estimate {
                base: base.at(t)?,
                bone: bone.at(t)?,
                base_sd: None,
                base_velocity: base.velocity(),
                innovation: None,
            }),
            Estimator::ImuFusion { base, bone } => Some(Estimate {
                base: base.at(t)?,
                bone: bone.at(t)?,
                base_sd: base.position_sd(),
                base_velocity: base.state().map(|(_, x)| x.v),
                innovation: Some(base.last_nis),
            }),
        }
    }
}

/// A control law of the handheld robot.
pub trait Controller {
    /// One tick of the embedded loop (1 kHz). Deterministic; performs no I/O.
    fn update(&mut self, inputs: &Inputs) -> Outputs;
    /// A short name for reports.
    fn name(&self) -> &'static str;
    /// A copy of the law with its whole state (a run's snapshot).
    fn clone_box(&self) -> Box<dyn Controller + Send>;
}

impl Clone for Box<dyn Controller + Send> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// Limits applied to every command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandLimits {
    /// Radius of the compensation workspace around the home point (docs/references.md §1: a sphere of
    /// radius 10 mm).
    pub workspace_radius_m: f64,
    /// Maximum slider command rate (m/s).
    pub max_rate_m_s: f64,
}

impl Default for CommandLimits {
    fn default() -> Self {
        CommandLimits {
            workspace_radius_m: 0.010,
            max_rate_m_s: 0.05,
        }
    }
}

/// The kinematics a controller assumes: the nominal geometry's closed forms (the paper's
/// eq. 6–7), or a unit's identified parameters (its kinematic calibration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kinematics {
    /// The geometry the robot was designed to.
    Nominal(HandheldGeometry),
    /// One unit's identified kinematics.
    Identified(AsBuilt),
}

impl Kinematics {
    /// Burr centre (base frame) at slider positions `q`.
    pub fn fk(&self, q: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        match self {
            Kinematics::Nominal(g) => handheld::fk(g, q),
            Kinematics::Identified(k) => k.fk(q),
        }
    }

    /// Slider positions that put the burr centre at `p` (base frame).
    pub fn ik(&self, p: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        match self {
            Kinematics::Nominal(g) => handheld::ik(g, p),
            Kinematics::Identified(k) => k.ik(p),
        }
    }
}

/// What the controller believes of the tool: its kinematics and the offset the marker-to-burr
/// (pivot) calibration found at home beyond them, `tool_offset` = measured − fk(home).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolModel {
    /// The kinematics.
    pub kinematics: Kinematics,
    /// The pivot calibration's correction (base frame, m).
    pub tool_offset: Vector3<f64>,
}

impl ToolModel {
    /// The nominal kinematics of `g`, no correction.
    pub fn nominal(g: &HandheldGeometry) -> ToolModel {
        ToolModel {
            kinematics: Kinematics::Nominal(*g),
            tool_offset: Vector3::zeros(),
        }
    }

    /// The burr centre (base frame) the controller believes at slider positions `q`.
    pub fn burr(&self, q: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        let p = self.kinematics.fk(q)?;
        Ok(if self.tool_offset == Vector3::zeros() {
            p
        } else {
            p + self.tool_offset
        })
    }

    /// Slider positions that put the believed burr centre at `p`.
    pub fn ik(&self, p: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        if self.tool_offset == Vector3::zeros() {
            self.kinematics.ik(p)
        } else {
            self.kinematics.ik(&(p - self.tool_offset))
        }
    }
}

/// The home configuration: every slider at mid-stroke, burr at x = y = 0. The robot "locked at
/// zero" of the unassisted experiment holds this configuration, and P_N is the burr centre here.
pub fn home_q(g: &HandheldGeometry) -> Vector3<f64> {
    Vector3::repeat(0.5 * g.stroke_m)
}

/// Rate- and stroke-limits a command.
/// Each slider moves at most `limits.max_rate_m_s · dt` from `previous` toward `wanted`, then
/// stays within the stroke [0, `g.stroke_m`].
pub fn limit_command(
    g: &HandheldGeometry,
    limits: &CommandLimits,
    previous: &Vector3<f64>,
    wanted: &Vector3<f64>,
    dt: f64,
) -> Vector3<f64> {
    let step = limits.max_rate_m_s * dt.max(0.0);
    Vector3::from_fn(|i, _| {
        let q = wanted[i].clamp(previous[i] - step, previous[i] + step);
        q.clamp(0.0, g.stroke_m)
    })
}

/// Unassisted operation: the robot is locked at home and shows nothing (docs/references.md §4).
#[derive(Clone, Debug)]
pub struct Locked {
    q: Vector3<f64>,
}

impl Locked {
    /// Holds `home_q(g)`.
    pub fn new(g: &HandheldGeometry) -> Self {
        Locked { q: home_q(g) }
    }
}

impl Controller for Locked {
    fn update(&mut self, _inputs: &Inputs) -> Outputs {
        Outputs {
            q_cmd: self.q,
            deviation_display: None,
            saturated: false,
            tracking_age_s: 0.0,
            estimate: None,
            spindle_on: true,
            guard: None,
            guard_clearance: None,
            velocity_offset: None,
        }
    }
    fn name(&self) -> &'static str {
        "locked"
    }

    fn clone_box(&self) -> Box<dyn Controller + Send> {
        Box::new(self.clone())
    }
}

/// The paper's position-based virtual fixture (eq. 24): on each tracker sample, P_N (the burr
/// centre of the home configuration, fixed to the base) is projected orthogonally onto the
/// planned path, and the projection becomes the burr-centre command, through the IK.
///
/// Optionally (`feed_forward`, off in the paper, which names it as future work) the base and
/// bone poses are extrapolated over the sample's age with the velocity of the last two samples.
#[derive(Clone, Debug)]
pub struct VirtualFixture {
    geometry: HandheldGeometry,
    path: PlannedPath,
    limits: CommandLimits,
    feed_forward: bool,
    /// The tool the law believes in.
    tool: ToolModel,
    /// Burr centre at home, base frame.
    p_home: Point3<f64>,
    last_base: Option<(f64, Isometry3<f64>)>,
    prev_base: Option<(f64, Isometry3<f64>)>,
    last_bone: Option<(f64, Isometry3<f64>)>,
    prev_bone: Option<(f64, Isometry3<f64>)>,
    /// Target burr centre (base frame) from the latest sample.
    target_q: Vector3<f64>,
    /// How long an estimator may predict without a complete sample (s).
    horizon_s: f64,
    q_cmd: Vector3<f64>,
    last_t: Option<f64>,
    display: Option<Vector3<f64>>,
    saturated: bool,
    last_complete_t: Option<f64>,
    /// When the base marker was last seen (the estimator laws' freshness).
    last_base_t: Option<f64>,
    /// The estimator of a law beyond the paper (`None`: the samples as delivered).
    estimator: Option<Estimator>,
    /// The poses acted on at the last recomputation.
    estimate: Option<Estimate>,
    /// The target's rate for the drives (laws with an estimator).
    velocity_offset: Option<Vector3<f64>>,
    /// The tremor filter of the target's along-path coordinate (laws with an estimator).
    along: Option<AlongPath>,
}

/// The along-path part of a tremor-cancelling fixture: eq. 24 projects P_N onto the path, so
/// the hand's tremor along the path passes to the burr; with a 1 kHz estimate of the base the
/// law can hold the burr at a low-passed along-path position instead (the voluntary advance
/// passes, the 6–12 Hz band does not), as the tremor-cancelling handheld tools do (Micron:
/// docs/references.md §6). Two cascaded first-order low-passes at `cutoff_hz` (exact discretisation), on
/// the along-path coordinate of P_N in the bone frame (m from Q₁).
#[derive(Clone, Copy, Debug, PartialEq)]
struct AlongPath {
    tau_s: f64,
    /// The two stages' outputs (m); `None` before the first estimate.
    y: Option<(f64, f64)>,
}

impl AlongPath {
    fn new(cutoff_hz: f64) -> AlongPath {
        AlongPath {
            tau_s: 1.0 / (std::f64::consts::TAU * cutoff_hz),
            y: None,
        }
    }

    /// One step of `dt` with the raw coordinate `s`; the filtered coordinate and its rate.
    fn step(&mut self, s: f64, dt: f64) -> (f64, f64) {
        let (y1, y2) = match self.y {
            None => (s, s),
            Some((y1, y2)) => {
                let a = 1.0 - (-dt.max(0.0) / self.tau_s).exp();
                let y1 = y1 + a * (s - y1);
                (y1, y2 + a * (y1 - y2))
            }
        };
        self.y = Some((y1, y2));
        (y2, (y1 - y2) / self.tau_s)
    }
}

impl VirtualFixture {
    /// A fixture for geometry `g` following `path` (bone-marker frame).
    pub fn new(
        g: &HandheldGeometry,
        path: PlannedPath,
        limits: CommandLimits,
        feed_forward: bool,
    ) -> Self {
        let q = home_q(g);
        let p_home = handheld::fk(g, &q).unwrap_or_else(|_| g.home_point(q.x));
        VirtualFixture {
            geometry: *g,
            path,
            limits,
            feed_forward,
            tool: ToolModel::nominal(g),
            p_home: Point3::from(p_home),
            last_base: None,
            prev_base: None,
            last_bone: None,
            prev_bone: None,
            target_q: q,
            horizon_s: f64::INFINITY,
            q_cmd: q,
            last_t: None,
            display: None,
            saturated: false,
            last_complete_t: None,
            last_base_t: None,
            estimator: None,
            estimate: None,
            velocity_offset: None,
            along: None,
        }
    }

    /// The estimator laws' tremor filter along the path at `cutoff_hz` (0 = none, the target
    /// moves along the path with P_N as in eq. 24).
    pub fn with_tremor_cutoff(mut self, cutoff_hz: f64) -> Self {
        self.along = (cutoff_hz > 0.0).then(|| AlongPath::new(cutoff_hz));
        self
    }

    /// The same law acting, at every tick, on the poses `estimator` predicts to that tick
    /// (`predictive_fixture`, `imu_fusion`). Beyond `horizon_s` without a sample of the base
    /// marker the target is held (the guard, if any, then stops the spindle); a bone marker
    /// lost that long is held at its estimate.
    pub fn with_estimator(mut self, estimator: Estimator, horizon_s: f64) -> Self {
        self.estimator = Some(estimator);
        self.horizon_s = horizon_s;
        self
    }

    /// The same law believing in `tool` (identified kinematics, a pivot calibration's offset):
    /// P_N is the believed burr at home and the IK is the tool's.
    pub fn with_tool(mut self, tool: ToolModel) -> Self {
        let q = home_q(&self.geometry);
        if tool != ToolModel::nominal(&self.geometry) {
            if let Ok(p) = tool.burr(&q) {
                self.p_home = Point3::from(p);
            }
        }
        self.tool = tool;
        self
    }

    /// Pose extrapolated to time t with the velocity of the last two samples.
    fn extrapolate(
        last: &(f64, Isometry3<f64>),
        prev: &Option<(f64, Isometry3<f64>)>,
        t: f64,
    ) -> Isometry3<f64> {
        match prev {
            Some((tp, pp)) if last.0 > *tp => {
                let s = (t - last.0) / (last.0 - tp);
                let dv = last.1.translation.vector - pp.translation.vector;
                let rel = last.1.rotation * pp.rotation.inverse();
                let rot = nalgebra::UnitQuaternion::identity().slerp(&rel, s.clamp(-2.0, 2.0))
                    * last.1.rotation;
                Isometry3::from_parts((last.1.translation.vector + dv * s).into(), rot)
            }
            _ => last.1,
        }
    }

    fn recompute(&mut self, t: f64) {
        let (Some(base), Some(bone)) = (self.last_base, self.last_bone) else {
            return;
        };
        let (base_pose, bone_pose) = if self.feed_forward {
            (
                Self::extrapolate(&base, &self.prev_base, t),
                Self::extrapolate(&bone, &self.prev_bone, t),
            )
        } else {
            (base.1, bone.1)
        };
        self.estimate = Some(Estimate {
            base: base_pose,
            bone: bone_pose,
            base_sd: None,
            base_velocity: None,
            innovation: None,
        });
        self.act(&base_pose, &bone_pose);
    }

    /// The law (eq. 24) on the base and bone poses `base_pose`, `bone_pose`.
    fn act(&mut self, base_pose: &Isometry3<f64>, bone_pose: &Isometry3<f64>) {
        self.act_at(base_pose, bone_pose, None);
    }

    fn act_at(&mut self, base_pose: &Isometry3<f64>, bone_pose: &Isometry3<f64>, s: Option<f64>) {
        let (display, saturated, q) = self.target(base_pose, bone_pose, s);
        self.display = Some(display);
        self.apply(saturated, q);
    }

    fn apply(&mut self, saturated: bool, q: Option<Vector3<f64>>) {
        self.saturated = saturated || q.is_none();
        if let Some(q) = q {
            self.target_q = q;
        }
    }

    /// Eq. 24 on the poses: the display P_N − its projection on the path, whether the command
    /// saturates, and the slider target (`None` where the IK fails). With `along` the target is the path's point
    /// that far (m) from Q₁ (clamped to the path) instead of P_N's projection.
    fn target(
        &self,
        base_pose: &Isometry3<f64>,
        bone_pose: &Isometry3<f64>,
        along: Option<f64>,
    ) -> (Vector3<f64>, bool, Option<Vector3<f64>>) {
        let p_n = base_pose * self.p_home;
        let path_world = self.path.transformed(bone_pose);
        let projection = path_world.project(&p_n);
        let target_world = match along {
            None => projection,
            Some(s) => path_world.point_at(s),
        };
        // Command in the base frame, clamped to the compensation workspace.
        let mut target = base_pose.inverse() * target_world;
        let offset = target - self.p_home;
        let saturated = offset.norm() > self.limits.workspace_radius_m;
        if saturated {
            target = self.p_home + offset * (self.limits.workspace_radius_m / offset.norm());
        }
        // The display is eq. 24's deviation from the path whatever the target: the along-path
        // filter's lag is no error of the surgeon's.
        (
            p_n - projection,
            saturated,
            self.tool.ik(&target.coords).ok(),
        )
    }

    /// P_N's coordinate along the path (m from Q₁, bone frame) at the poses `e`.
    fn along_path(&self, e: &Estimate) -> Option<f64> {
        self.path
            .coordinate(&(e.bone.inverse() * (e.base * self.p_home)))
    }

    /// The target's rate (m/s per slider) predicted from the estimate's base velocity: the
    /// drives' velocity offset (CiA 402 cyclic synchronous position mode, object 0x60B1), so
    /// the position loops follow a moving target without lag.
    fn target_rate(&self, e: &Estimate, t: f64, along: Option<(f64, f64)>) -> Option<Vector3<f64>> {
        const DELTA: f64 = 1e-3;
        let v = e.base_velocity?;
        let base = Isometry3::from_parts(
            (e.base.translation.vector + v * DELTA).into(),
            e.base.rotation,
        );
        let bone = match &self.estimator {
            Some(est) => est.at(t + DELTA).map_or(e.bone, |n| n.bone),
            None => e.bone,
        };
        let (_, _, q1) = self.target(&base, &bone, along.map(|(s, ds)| s + ds * DELTA));
        let rate = (q1? - self.target_q) / DELTA;
        let m = self.limits.max_rate_m_s;
        Some(rate.map(|x| x.clamp(-m, m)))
    }
}

impl Controller for VirtualFixture {
    fn update(&mut self, inputs: &Inputs) -> Outputs {
        let dt = self.last_t.map_or(0.0, |t0| inputs.t - t0);
        self.last_t = Some(inputs.t);
        if let Some(est) = &mut self.estimator {
            est.feed(inputs);
            if let Some(m) = &inputs.tracker {
                if m.base.is_some() {
                    self.last_base_t = Some(m.t_measured);
                }
                if m.base.is_some() && m.bone.is_some() {
                    self.last_complete_t = Some(m.t_measured);
                }
            }
            // The base's estimate decides: an occluded bone marker holds the bone's estimate
            // (its filter stops extrapolating beyond the horizon, as the paper's law keeps
            // the last bone sample) while the hand's tremor is still cancelled; a base marker
            // lost beyond the horizon holds the target.
            let fresh = self
                .last_base_t
                .is_some_and(|t0| inputs.t - t0 <= self.horizon_s);
            self.velocity_offset = None;
            if let (true, Some(e)) = (fresh, est.at(inputs.t)) {
                self.estimate = Some(e);
                let s = self.along_path(&e);
                let along = match (&mut self.along, s) {
                    (Some(f), Some(s)) => Some(f.step(s, dt)),
                    _ => None,
                };
                self.act_at(&e.base, &e.bone, along.map(|a| a.0));
                self.velocity_offset = self.target_rate(&e, inputs.t, along);
            }
        } else if let Some(m) = &inputs.tracker {
            if let Some(b) = m.base {
                self.prev_base = self.last_base;
                self.last_base = Some((m.t_measured, b));
            }
            if let Some(b) = m.bone {
                self.prev_bone = self.last_bone;
                self.last_bone = Some((m.t_measured, b));
            }
            if m.base.is_some() && m.bone.is_some() {
                self.last_complete_t = Some(m.t_measured);
            }
            self.recompute(inputs.t);
        } else if self.feed_forward {
            self.recompute(inputs.t);
        }
        self.q_cmd = limit_command(
            &self.geometry,
            &self.limits,
            &self.q_cmd,
            &self.target_q,
            dt,
        );
        Outputs {
            q_cmd: self.q_cmd,
            deviation_display: self.display,
            saturated: self.saturated,
            tracking_age_s: self
                .last_complete_t
                .map_or(f64::INFINITY, |t0| inputs.t - t0),
            estimate: self.estimate,
            spindle_on: true,
            guard: None,
            guard_clearance: None,
            // Only while the command follows its target (not while rate-limited towards it).
            velocity_offset: self
                .velocity_offset
                .filter(|_| (self.q_cmd - self.target_q).amax() < 1e-9),
        }
    }
    fn clone_box(&self) -> Box<dyn Controller + Send> {
        Box::new(self.clone())
    }

    fn name(&self) -> &'static str {
        match &self.estimator {
            Some(Estimator::Predictive { .. }) => return "predictive fixture (Kalman)",
            Some(Estimator::ImuFusion { .. }) => return "IMU fusion (ESKF)",
            None => {}
        }
        if self.feed_forward {
            "virtual fixture + feed-forward"
        } else {
            "virtual fixture (eq. 24)"
        }
    }
}

/// The embedded position loop of one slider drive: a PD on the encoder position giving a
/// velocity command to the drive's inner velocity/current loop (modelled by the world), saturated
/// at the drive's speed limit. Runs at the servo rate (1 kHz, docs/references.md §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliderServo {
    /// Proportional gain (1/s): velocity command per metre of position error.
    pub kp_per_s: f64,
    /// Derivative gain (dimensionless): velocity command per m/s of error rate.
    pub kd: f64,
    /// Maximum slider speed (m/s): motor speed limit through gearbox and screw.
    pub max_speed_m_s: f64,
    last_error: Option<f64>,
}

impl SliderServo {
    /// A servo with the given gains and speed limit.
    pub fn new(kp_per_s: f64, kd: f64, max_speed_m_s: f64) -> Self {
        SliderServo {
            kp_per_s,
            kd,
            max_speed_m_s,
            last_error: None,
        }
    }

    /// Velocity command (m/s) for position command `q_cmd` and encoder reading `q_enc`.
    pub fn update(&mut self, q_cmd: f64, q_enc: f64, dt: f64) -> f64 {
        self.update_with(q_cmd, 0.0, q_enc, dt)
    }

    /// The same with a velocity offset `v_offset` (m/s) added before the speed limit.
    pub fn update_with(&mut self, q_cmd: f64, v_offset: f64, q_enc: f64, dt: f64) -> f64 {
        let e = q_cmd - q_enc;
        let de = match self.last_error {
            Some(e0) if dt > 0.0 => (e - e0) / dt,
            _ => 0.0,
        };
        self.last_error = Some(e);
        (self.kp_per_s * e + self.kd * de + v_offset).clamp(-self.max_speed_m_s, self.max_speed_m_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn geometry() -> HandheldGeometry {
        HandheldGeometry::paper_optimum()
    }

    fn path() -> PlannedPath {
        PlannedPath::segment(
            Point3::new(-0.01, 0.0, -0.001),
            Point3::new(0.01, 0.0, -0.001),
        )
    }

    /// The base held so that its home burr point sits at world point `p`, tool pointing down.
    fn base_pose_for(g: &HandheldGeometry, p: Vector3<f64>) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let home = handheld::fk(g, &home_q(g)).unwrap();
        Isometry3::from_parts(Translation3::from(p - rot * home), rot)
    }

    /// `c` after one tracker sample of `base` at t = 0 and `ticks` − 1 ticks (1 kHz) without.
    fn settled(c: &mut VirtualFixture, base: Isometry3<f64>, ticks: usize) -> Outputs {
        let mut out = c.update(&sample(0.0, base));
        for k in 1..ticks {
            out = c.update(&Inputs {
                t: k as f64 * 1e-3,
                tracker: None,
                encoders: Vector3::zeros(),
                imu: None,
            });
        }
        out
    }

    fn sample(t: f64, base: Isometry3<f64>) -> Inputs {
        Inputs {
            t,
            tracker: Some(TrackerMeasurement {
                t_measured: t,
                base: Some(base),
                bone: Some(Isometry3::identity()),
            }),
            encoders: Vector3::zeros(),
            imu: None,
        }
    }

    #[test]
    fn projection_clamps_to_the_segment() {
        let p = path();
        assert_eq!(
            p.project(&Point3::new(0.0, 0.3, 0.2)),
            Point3::new(0.0, 0.0, -0.001)
        );
        assert_eq!(p.project(&Point3::new(0.5, 0.0, 0.0)), p.q2);
    }

    #[test]
    fn fixture_puts_the_burr_on_the_path() {
        let g = geometry();
        let mut c = VirtualFixture::new(&g, path(), CommandLimits::default(), false);
        // Hand 3 mm off to the side and 2 mm too high.
        let base = base_pose_for(&g, Vector3::new(0.002, 0.003, 0.001));
        let out = settled(&mut c, base, 1000);
        let burr_base = handheld::fk(&g, &out.q_cmd).unwrap();
        let burr_world = base * Point3::from(burr_base);
        assert!((burr_world - Point3::new(0.002, 0.0, -0.001)).norm() < 1e-9);
        let d = out.deviation_display.unwrap();
        assert!((d - Vector3::new(0.0, 0.003, 0.002)).norm() < 1e-9);
        assert!(!out.saturated);
    }

    /// An L: 10 mm along +X, then 10 mm along +Y (m).
    fn l_path() -> PlannedPath {
        PlannedPath::polyline(&[
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.01, 0.0, 0.0),
            Point3::new(0.01, 0.01, 0.0),
        ])
        .unwrap()
    }

    #[test]
    fn a_polyline_projects_onto_its_nearest_segment_and_measures_along_its_arc() {
        let p = l_path();
        assert_eq!(p.length(), 0.02);
        let q = Point3::new(0.012, 0.006, 0.001);
        assert!((p.project(&q) - Point3::new(0.01, 0.006, 0.0)).norm() < 1e-15);
        assert!((p.coordinate(&q).unwrap() - 0.016).abs() < 1e-15);
        assert!((p.point_at(0.016) - Point3::new(0.01, 0.006, 0.0)).norm() < 1e-15);
        // Across the second segment (along +Y) is up × along = −X; up is +Z.
        let l = p.local(&q, &Vector3::z()).unwrap();
        assert!(
            (l - Point3::new(0.016, -0.002, 0.001)).norm() < 1e-15,
            "{l}"
        );
        assert!((p.direction_at(0.016).unwrap() - Vector3::y()).norm() < 1e-15);
        // Unclamped before Q₁ and past Q₂, along the end segments; clamped at the corner.
        assert!((p.coordinate(&Point3::new(-0.003, 0.0, 0.0)).unwrap() + 0.003).abs() < 1e-15);
        assert!((p.coordinate(&Point3::new(0.01, 0.013, 0.0)).unwrap() - 0.023).abs() < 1e-15);
        assert!((p.coordinate(&Point3::new(0.012, -0.002, 0.0)).unwrap() - 0.01).abs() < 1e-15);
        assert_eq!(p.point_at(1.0), p.q2);
        assert_eq!(p.point_at(-1.0), p.q1);
    }

    #[test]
    fn a_two_point_polyline_is_the_segment_and_its_local_frame_is_the_task_frame() {
        let s = path();
        assert_eq!(PlannedPath::polyline(&[s.q1, s.q2]).unwrap(), s);
        assert!(PlannedPath::polyline(&[s.q1]).is_none());
        let q = Point3::new(0.004, 0.003, 0.002);
        let l = s.local(&q, &Vector3::z()).unwrap();
        assert!((l.coords - (q - s.q1)).norm() < 1e-15, "{l}");
        // A segment along the up direction has no local frame.
        let vertical = PlannedPath::segment(Point3::origin(), Point3::new(0.0, 0.0, 0.01));
        assert!(vertical.local(&q, &Vector3::z()).is_none());
    }

    #[test]
    fn fixture_puts_the_burr_on_the_nearest_segment_of_a_polyline() {
        let g = geometry();
        // Along +X to x = 4 mm, then along +Y: the hand (as in the test above) is nearer the
        // second segment (√8 mm) than the first (√13 mm).
        let path = PlannedPath::polyline(&[
            Point3::new(-0.01, 0.0, -0.001),
            Point3::new(0.004, 0.0, -0.001),
            Point3::new(0.004, 0.01, -0.001),
        ])
        .unwrap();
        let mut c = VirtualFixture::new(&g, path, CommandLimits::default(), false);
        let base = base_pose_for(&g, Vector3::new(0.002, 0.003, 0.001));
        let out = settled(&mut c, base, 1000);
        let burr_world = base * Point3::from(handheld::fk(&g, &out.q_cmd).unwrap());
        assert!(
            (burr_world - Point3::new(0.004, 0.003, -0.001)).norm() < 1e-9,
            "{burr_world}"
        );
        let d = out.deviation_display.unwrap();
        assert!((d - Vector3::new(-0.002, 0.0, 0.002)).norm() < 1e-9, "{d}");
    }

    #[test]
    fn fixture_saturates_outside_the_workspace_and_respects_the_stroke() {
        let g = geometry();
        let mut c = VirtualFixture::new(&g, path(), CommandLimits::default(), false);
        let base = base_pose_for(&g, Vector3::new(0.0, 0.02, 0.0));
        let out = settled(&mut c, base, 2000);
        assert!(out.saturated);
        let burr = handheld::fk(&g, &out.q_cmd).unwrap();
        let home = handheld::fk(&g, &home_q(&g)).unwrap();
        assert!((burr - home).norm() <= 0.010 + 1e-9);
        assert!(out.q_cmd.iter().all(|q| (0.0..=g.stroke_m).contains(q)));
    }

    #[test]
    fn command_rate_is_limited() {
        let g = geometry();
        let limits = CommandLimits::default();
        let mut c = VirtualFixture::new(&g, path(), limits, false);
        let base = base_pose_for(&g, Vector3::new(0.0, 0.006, 0.0));
        let q0 = home_q(&g);
        let out = c.update(&sample(0.0, base));
        assert_eq!(out.q_cmd, q0, "no time has passed");
        let out = c.update(&Inputs {
            t: 1e-3,
            tracker: None,
            encoders: Vector3::zeros(),
            imu: None,
        });
        assert!((out.q_cmd - q0).amax() <= limits.max_rate_m_s * 1e-3 + 1e-15);
    }

    #[test]
    fn dropouts_hold_the_last_command_and_age_grows() {
        let g = geometry();
        let mut c = VirtualFixture::new(&g, path(), CommandLimits::default(), false);
        let base = base_pose_for(&g, Vector3::new(0.0, 0.001, 0.0));
        c.update(&sample(0.0, base));
        let out = c.update(&Inputs {
            t: 0.05,
            tracker: Some(TrackerMeasurement {
                t_measured: 0.05,
                base: None,
                bone: Some(Isometry3::identity()),
            }),
            encoders: Vector3::zeros(),
            imu: None,
        });
        assert!((out.tracking_age_s - 0.05).abs() < 1e-12);
    }

    /// An estimator law that has seen both markers, then only the base marker for `lost_s`
    /// (the bone marker occluded) while the hand moves sideways: its command at the end.
    fn command_with_the_bone_marker_lost(lost_s: f64, side_m: f64) -> Vector3<f64> {
        let g = geometry();
        let p = crate::estimator::tests::params();
        let mut c = VirtualFixture::new(&g, path(), CommandLimits::default(), false)
            .with_estimator(Estimator::predictive(p), p.max_horizon_s);
        let mut out = None;
        let frames = ((0.5 + lost_s) * 20.0).round() as usize;
        for k in 0..=frames * 50 {
            let t = k as f64 * 1e-3;
            // Still for 0.5 s, then a step `side_m` sideways (held from there on).
            let lost = t > 0.5;
            let base = base_pose_for(&g, Vector3::new(0.0, if lost { side_m } else { 0.0 }, 0.0));
            let tracker = (k % 50 == 0).then(|| TrackerMeasurement {
                t_measured: t,
                base: Some(base),
                bone: (!lost).then(Isometry3::identity),
            });
            out = Some(c.update(&Inputs {
                t,
                tracker,
                encoders: Vector3::zeros(),
                imu: None,
            }));
        }
        out.unwrap().q_cmd
    }

    #[test]
    fn an_occluded_bone_marker_does_not_stop_the_estimator_laws_following_the_hand() {
        // The bone marker lost for a second, four times the horizon: the law still moves the
        // burr back onto the path when the hand moves 1 mm sideways, on the bone's last
        // estimate (before, it held its command once no complete sample was left).
        let g = geometry();
        let q = command_with_the_bone_marker_lost(1.0, 0.001);
        let base = base_pose_for(&g, Vector3::new(0.0, 0.001, 0.0));
        let burr = base * Point3::from(handheld::fk(&g, &q).unwrap());
        assert!(burr.y.abs() < 1e-6, "burr {burr:?}");
        assert_ne!(q, home_q(&g));
    }

    #[test]
    fn feed_forward_extrapolates_a_moving_base() {
        let g = geometry();
        let mut ff = VirtualFixture::new(&g, path(), CommandLimits::default(), true);
        let v = Vector3::new(0.0, 0.004, 0.0); // 4 mm/s sideways
        ff.update(&sample(0.0, base_pose_for(&g, Vector3::zeros())));
        ff.update(&sample(0.05, base_pose_for(&g, v * 0.05)));
        let out = ff.update(&Inputs {
            t: 0.075,
            tracker: None,
            encoders: Vector3::zeros(),
            imu: None,
        });
        // Display extrapolated to 0.075 s: 0.3 mm off the path.
        let d = out.deviation_display.unwrap();
        assert!((d.y - 0.0003).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn servo_saturates_at_the_speed_limit() {
        let mut s = SliderServo::new(200.0, 0.0, 0.01);
        assert_eq!(s.update(0.01, 0.0, 1e-3), 0.01);
        assert!((s.update(0.0, 1e-5, 1e-3) + 200.0 * 1e-5).abs() < 1e-12);
    }
}
