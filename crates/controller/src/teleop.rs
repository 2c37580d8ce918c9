//! Teleoperated grinding: the master arm M drives the handheld robot H, mounted on a fixed
//! support, and renders a haptic virtual fixture and the cutting force.
//!
//! The operator moves the handle of M. Its wrist point P (the position part of M, joints θ1, θ2,
//! θ3; see [`crate::master`]) is mapped, scaled down and optionally tremor-filtered, onto the
//! burr centre of H ([`TeleopMapping`]); H's sliders follow through its inverse kinematics, inside
//! the compensation workspace and the stroke and rate limits of [`crate::fixture`]. The motors of
//! θ1..θ3 compensate the arm's gravity and render, through Jᵀ, a force at P made of
//!
//! * a **virtual fixture**: a spring pulling the (unfiltered) mapped point back onto the planned
//!   path and a damper on the master velocity across the path, both in master space, and
//! * **force feedback**: the force on the slave's tool, scaled by `force_feedback_scale`.
//!
//! Frames: the *master base frame* is frame 0 of M ([`crate::master::fk_position`]); the *slave
//! world* is the frame of the planned path, in which the slave's base sits at the fixed pose
//! `slave_base`; the *slave base frame* is H's paper frame O-xyz ([`crate::handheld`]).
//!
//! Like the rest of the crate, this module does no I/O: one [`Teleoperation::update`] per
//! controller tick, with encoder and force-sensor readings in, commands out.

use crate::fixture::{self, CommandLimits, PlannedPath};
use crate::gravity::GravityModel;
use crate::handheld::{self, HandheldGeometry};
use crate::master::{self, MasterGeometry};
use crate::problem::{number, Problem};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use std::f64::consts::{PI, SQRT_2};
use std::fmt;

/// Parameters of the teleoperation controller. [`Default`] gives the bench's values; each field
/// documents where its default comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeleopParams {
    /// Controller rate (Hz). Default 1000: the 1 kHz embedded loop of the bench (docs/references.md §3), also
    /// the usual rate of impedance-type haptic rendering.
    pub rate_hz: f64,
    /// Motion scaling s: a master displacement d gives a slave displacement d / s. Default 3.0
    /// ("1:3"): H's compensation workspace, a 10 mm sphere ([`CommandLimits::default`]), becomes
    /// a 30 mm sphere at the hand, a small part of the master's reach, and the hand's tremor and
    /// drift reach the burr divided by three.
    pub scale: f64,
    /// Cutoff (Hz) of the optional tremor filter: a 2nd-order Butterworth low-pass
    /// ([`Butterworth2`]: bilinear transform with frequency pre-warping, at `rate_hz`) applied to
    /// the master point before it is mapped to the slave. `None` turns it off.
    ///
    /// The trade-off: physiological tremor lies in 6–12 Hz, voluntary motion below about 1 Hz
    /// (the bench's operator corrects with a crossover of 3 rad/s, docs/scenarios.md). The filter's gain is
    /// 1/√(1 + (f/fc)⁴) and its group delay at low frequency √2/(2π·fc). Default `None` (off:
    /// the filter is an option, and the shipped scenarios leave it off so that they isolate the
    /// haptic fixture). A good setting is 3 Hz: gain 0.24 at 6 Hz, 0.14 at 8 Hz, 0.06 at 12 Hz
    /// (−12, −17, −24 dB; with the 1:3 scaling the 8 Hz tremor reaches the burr at 1/22 of its
    /// amplitude) and 0.994 at 1 Hz, for a delay of 75 ms, which costs 13° of phase at the
    /// operator's 3 rad/s crossover. A 2 Hz cutoff would attenuate 8 Hz to 0.06 but delay by
    /// 113 ms (19°) and already take 3 % off 1 Hz motion. The delay only affects the slave's
    /// tracking: the virtual fixture acts on the unfiltered master point, so the haptic loop
    /// sees no filter delay.
    pub tremor_filter_hz: Option<f64>,
    /// Virtual-fixture stiffness in master space (N/m): the force toward the planned path is
    /// −K·e_m, with e_m the deviation from the path mapped into master space (s times the slave
    /// deviation). Default 1000 N/m, a choice (the master's motors and friction are not given by
    /// the paper): at 1:3 a 1 mm slave deviation is felt as 3 N, twice the bench hand's own
    /// stiffness (500 N/m, docs/scenarios.md), so the fixture guides the hand noticeably without locking it.
    pub fixture_stiffness_n_m: f64,
    /// Virtual-fixture damping (N·s/m) on the component of the master velocity perpendicular to
    /// the mapped path (motion along the path is not resisted). Default 5 N·s/m, chosen with the
    /// stiffness against Colgate and Schenkel's passivity condition for a sampled virtual wall,
    /// b > K·T/2 + B, where b is the physical damping at the handle: with K = 1000 N/m and
    /// T = 1 ms, K·T/2 + B = 5.5 N·s/m, just below the bench hand's 6 N·s/m (docs/teleoperation.md; the arm's
    /// own friction adds margin). With the hand's 0.5 kg and 500 N/m the lateral mode then has a
    /// damping ratio (5 + 6)/(2·√(1500·0.5)) ≈ 0.2; more damping would need more physical
    /// damping to stay provably passive. Measured in the bench (docs/teleoperation.md, `sweeps/fixture_gains.toml`,
    /// seeds 1–5): stable on every seed up to K = 2000 N/m with B ≤ 5; from K = 2000 N/m,
    /// B = 10 on some seeds limit-cycle against the torque limits: the loop's lags (the sample,
    /// the velocity filter, the capstans), more than the condition above, set the margin.
    pub fixture_damping_n_s_m: f64,
    /// Master force per newton of slave tool force. Default 1/scale (= 1/3 with the default
    /// scale): power-consistent scaling (master power (f/s)·v_m = slave power f·v_s), so the
    /// ideal teleoperator neither creates nor dissipates energy.
    pub force_feedback_scale: f64,
    /// Joint-torque limits of the three position motors (θ1, θ2, θ3), N·m, symmetric
    /// (|τ_i| ≤ limit_i). Default 1.77 N·m each: the `effort` of j1–j3 in
    /// `models/master/master.urdf`, the bench's default capstan drive (maxon RE 40, 0.177 N·m
    /// continuous, through 10:1; models/README.md; not a paper figure).
    pub torque_limits_nm: [f64; 3],
    /// Cutoff (Hz) of the first-order low-pass on the finite-difference master velocity used by
    /// the damping term (discretised exactly: v += (1 − e^(−2π·fc·T))·(v_raw − v)). Default
    /// 50 Hz, within the 20–100 Hz of haptics practice: it attenuates the encoder quantisation
    /// noise that differentiation at 1 kHz amplifies, for a lag of 1/(2π·50 Hz) = 3.2 ms.
    pub velocity_filter_hz: f64,
}

impl Default for TeleopParams {
    fn default() -> Self {
        let scale = 3.0;
        TeleopParams {
            rate_hz: 1000.0,
            scale,
            tremor_filter_hz: None,
            fixture_stiffness_n_m: 1000.0,
            fixture_damping_n_s_m: 5.0,
            force_feedback_scale: 1.0 / scale,
            torque_limits_nm: [1.77; 3],
            velocity_filter_hz: 50.0,
        }
    }
}

/// Rejected teleoperation parameters: every problem found, each a [`Problem`] (the field, its
/// value and the rule it breaks), in the vocabulary of the bench's scenario validation.
#[derive(Clone, Debug, PartialEq)]
pub struct TeleopParamError {
    /// Every problem, in the order of the checks (declaration order of the fields).
    pub problems: Vec<Problem>,
}

impl fmt::Display for TeleopParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

impl std::error::Error for TeleopParamError {}

/// Collects the problems of a check.
#[derive(Default)]
struct Checks(Vec<Problem>);

impl Checks {
    /// `v` finite and > 0.
    fn positive(&mut self, field: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.0
                .push(Problem::new(field, number(v), "a finite number > 0"));
        }
    }

    /// `v` finite and ≥ 0.
    fn non_negative(&mut self, field: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.0
                .push(Problem::new(field, number(v), "a finite number ≥ 0"));
        }
    }

    /// Every component finite.
    fn finite_vector(&mut self, field: &str, v: &[f64]) {
        if !v.iter().all(|x| x.is_finite()) {
            let shown: Vec<String> = v.iter().map(|x| number(*x)).collect();
            self.0.push(Problem::new(
                field,
                format!("[{}]", shown.join(", ")),
                "finite numbers",
            ));
        }
    }

    /// `fc` a positive cutoff below the Nyquist frequency `rate / 2`.
    /// A bad `rate_hz` is reported on its own: the cutoff is then only checked for being a
    /// positive number.
    fn cutoff(&mut self, field: &str, fc: f64, rate_hz: f64) {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            self.positive(field, fc);
            return;
        }
        if !(fc.is_finite() && fc > 0.0 && fc < 0.5 * rate_hz) {
            self.0.push(Problem::new(
                field,
                number(fc),
                format!(
                    "0 < x < {} Hz (below the Nyquist frequency of rate_hz = {})",
                    number(0.5 * rate_hz),
                    number(rate_hz)
                ),
            ));
        }
    }

    fn into_result(self) -> Result<(), TeleopParamError> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(TeleopParamError { problems: self.0 })
        }
    }
}

impl TeleopParams {
    /// Every problem of the parameters, in declaration order (empty when valid): the rate, the
    /// scale and the torque limits must be finite and positive, the fixture gains and the
    /// force-feedback scale finite and non-negative, the filter cutoffs positive and below the
    /// Nyquist frequency `rate_hz / 2`.
    pub fn problems(&self) -> Vec<Problem> {
        let mut c = Checks::default();
        self.check(&mut c);
        c.0
    }

    fn check(&self, c: &mut Checks) {
        c.positive("rate_hz", self.rate_hz);
        c.positive("scale", self.scale);
        if let Some(fc) = self.tremor_filter_hz {
            c.cutoff("tremor_filter_hz", fc, self.rate_hz);
        }
        c.non_negative("fixture_stiffness_n_m", self.fixture_stiffness_n_m);
        c.non_negative("fixture_damping_n_s_m", self.fixture_damping_n_s_m);
        c.non_negative("force_feedback_scale", self.force_feedback_scale);
        for (i, l) in self.torque_limits_nm.iter().enumerate() {
            c.positive(&format!("torque_limits_nm[{i}]"), *l);
        }
        c.cutoff("velocity_filter_hz", self.velocity_filter_hz, self.rate_hz);
    }

    /// `Ok` when [`TeleopParams::problems`] finds none; the error lists them all.
    pub fn validate(&self) -> Result<(), TeleopParamError> {
        let mut c = Checks::default();
        self.check(&mut c);
        c.into_result()
    }
}

/// Master base frame ↔ slave world frame:
/// `slave = slave_ref + rotation · (master − master_ref) / scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeleopMapping {
    /// The master point (master base frame, m) that maps onto `slave_ref`.
    pub master_ref: Vector3<f64>,
    /// The slave point (slave world frame, m) that `master_ref` maps onto.
    pub slave_ref: Point3<f64>,
    /// Rotation from master base axes to slave world axes.
    pub rotation: UnitQuaternion<f64>,
    /// Motion scaling s (master displacement per unit slave displacement); must equal
    /// [`TeleopParams::scale`] ([`Teleoperation::new`] checks it).
    pub scale: f64,
}

impl TeleopMapping {
    /// The slave point (slave world) of master point `p_master` (master base frame).
    pub fn to_slave(&self, p_master: &Vector3<f64>) -> Point3<f64> {
        self.slave_ref + self.rotation * (p_master - self.master_ref) / self.scale
    }

    /// The master point (master base frame) of slave point `p_slave` (slave world); the inverse
    /// of [`TeleopMapping::to_slave`].
    pub fn to_master(&self, p_slave: &Point3<f64>) -> Vector3<f64> {
        self.master_ref + self.rotation.inverse() * (p_slave - self.slave_ref) * self.scale
    }

    /// A slave-world vector expressed in master base axes (rotation⁻¹·v, no scaling): used for
    /// directions and forces.
    pub fn vector_to_master(&self, v_slave: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.inverse() * v_slave
    }
}

/// Second-order Butterworth low-pass on a 3-vector, discretised by the bilinear transform with
/// frequency pre-warping (the digital cutoff is exactly `cutoff_hz`):
/// with K = tan(π·fc/fs), `H(z) = K²(1 + z⁻¹)² / ((1 + √2K + K²) + 2(K² − 1)z⁻¹ + (1 − √2K + K²)z⁻²)`.
/// Direct form I, so the state is the last two inputs and outputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Butterworth2 {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    /// (x[k−1], x[k−2], y[k−1], y[k−2]); `None` before the first sample.
    state: Option<[Vector3<f64>; 4]>,
    k: f64,
    rate_hz: f64,
}

impl Butterworth2 {
    /// A filter with cutoff `cutoff_hz` sampled at `rate_hz` (requires
    /// 0 < cutoff_hz < rate_hz / 2, see [`TeleopParams::validate`]).
    pub fn new(cutoff_hz: f64, rate_hz: f64) -> Self {
        let k = (PI * cutoff_hz / rate_hz).tan();
        let k2 = k * k;
        let norm = 1.0 / (1.0 + SQRT_2 * k + k2);
        let b0 = k2 * norm;
        Butterworth2 {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (k2 - 1.0) * norm,
            a2: (1.0 - SQRT_2 * k + k2) * norm,
            state: None,
            k,
            rate_hz,
        }
    }

    /// Filters one sample. The first sample initialises the filter at rest on it (steady state,
    /// no start-up transient).
    pub fn filter(&mut self, x: &Vector3<f64>) -> Vector3<f64> {
        let [x1, x2, y1, y2] = self.state.unwrap_or([*x; 4]);
        let y = x * self.b0 + x1 * self.b1 + x2 * self.b2 - y1 * self.a1 - y2 * self.a2;
        self.state = Some([*x, x1, y, y1]);
        y
    }

    /// The exact gain |H(e^{jω})| of the digital filter at frequency `f_hz`:
    /// 1/√(1 + (tan(πf/fs)/K)⁴). It is at most the analog 1/√(1 + (f/fc)⁴) above the cutoff
    /// (tan x / x grows with x).
    pub fn gain(&self, f_hz: f64) -> f64 {
        let r = (PI * f_hz / self.rate_hz).tan() / self.k;
        1.0 / (1.0 + r.powi(4)).sqrt()
    }
}

/// Joint torques τ = J_pᵀ(θ)·F of the position motors θ1..θ3 that render force `force` (master
/// base frame, N) at the wrist point P ([`master::jacobian_position`]; virtual work: τ_i = F·∂P/∂θ_i).
pub fn joint_torques(geom: &MasterGeometry, theta: &[f64; 3], force: &Vector3<f64>) -> [f64; 3] {
    let j = master::jacobian_position(geom, theta[0], theta[1], theta[2]);
    let t = j.transpose() * force;
    [t[0], t[1], t[2]]
}

/// Adds the haptic torque `haptic` to the gravity torque `gravity` within the symmetric limits
/// `limits`, keeping the haptic torque's direction: τ = g + α·τ_h with the largest α ∈ [0, 1]
/// such that every |g_i + α·τ_h,i| ≤ limit_i. Returns (τ, α).
///
/// * τ_h = 0: α = 1 (nothing requested, nothing lost).
/// * Some |g_i| > limit_i (gravity alone cannot be held): α = 0 and each component of g is
///   clipped to its limit.
/// * A non-finite τ_h gives α = 0; a non-finite g_i is replaced by 0 (motor i off).
///
/// In every case |τ_i| ≤ limit_i.
pub fn saturate_torques(
    gravity: &[f64; 3],
    haptic: &[f64; 3],
    limits: &[f64; 3],
) -> ([f64; 3], f64) {
    let g: [f64; 3] = std::array::from_fn(|i| {
        if gravity[i].is_finite() {
            gravity[i]
        } else {
            0.0
        }
    });
    let lim: [f64; 3] = std::array::from_fn(|i| limits[i].max(0.0));
    let clip = |t: [f64; 3]| -> [f64; 3] { std::array::from_fn(|i| t[i].clamp(-lim[i], lim[i])) };
    if haptic.iter().all(|&t| t == 0.0) {
        return (clip(g), 1.0);
    }
    if !haptic.iter().all(|t| t.is_finite()) || (0..3).any(|i| g[i].abs() > lim[i]) {
        return (clip(g), 0.0);
    }
    let mut alpha: f64 = 1.0;
    for i in 0..3 {
        let h = haptic[i];
        let room = if h > 0.0 {
            (lim[i] - g[i]) / h
        } else if h < 0.0 {
            (-lim[i] - g[i]) / h
        } else {
            continue;
        };
        alpha = alpha.min(room.max(0.0));
    }
    // The final clip only removes rounding at the limit.
    let tau = clip(std::array::from_fn(|i| g[i] + alpha * haptic[i]));
    (tau, alpha)
}

/// What the teleoperation controller receives in one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeleopInputs {
    /// Controller clock (s). Carried for logs: the law assumes a tick every 1/rate_hz.
    pub t: f64,
    /// Master joint angles θ1, θ2, θ3 from the encoders (rad).
    pub master_theta: [f64; 3],
    /// Slave slider positions from the encoders (m). Not used by this law (the slave is
    /// position-commanded and the force comes from the force sensor); kept for logs and for
    /// laws that feed back the slave's position error.
    pub slave_encoders: Vector3<f64>,
    /// Force on the slave's tool from the tool's force sensor, in the sensor's frame (N): the
    /// grinder's, which the parallelograms keep parallel to the slave's base. The law turns it
    /// into the slave world with the base's orientation as it knows it.
    pub slave_force: Vector3<f64>,
    /// Wrist joint angles θ5, θ6, θ7 from the wrist's encoders (rad): with θ1–θ3 they place
    /// the wrist's mass for the gravity model.
    pub wrist_theta: [f64; 3],
}

/// What the teleoperation controller outputs each tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeleopOutputs {
    /// Slider commands (m), rate- and stroke-limited with [`fixture::limit_command`].
    pub q_cmd: Vector3<f64>,
    /// Burr-centre command in the slave world frame (after the tremor filter and the workspace
    /// clamp).
    pub slave_target: Point3<f64>,
    /// Master wrist point P (master base frame, m) from the encoders.
    pub master_point: Vector3<f64>,
    /// Haptic force requested at P (master base frame, N): fixture + force feedback, before
    /// saturation. Zero with haptics off.
    pub haptic_force: Vector3<f64>,
    /// Joint torques commanded to the θ1..θ3 motors (N·m): gravity + Jᵀ·haptic, saturated by
    /// [`saturate_torques`]; |τ_i| ≤ `torque_limits_nm[i]` always.
    pub master_torque: [f64; 3],
    /// The force-feedback part of `haptic_force` (master base frame, N): the sensed tool force
    /// mapped to the master and scaled. Zero with haptics off.
    pub force_feedback: Vector3<f64>,
    /// Fraction α (0..1) of the haptic torque that was rendered (1 = unsaturated or nothing
    /// requested).
    pub haptic_fraction: f64,
    /// The slave command was clamped to the workspace sphere or to the stroke, or the IK failed
    /// (the previous target is then kept).
    pub workspace_saturated: bool,
    /// Deviation of the (unfiltered) master point, mapped to the slave, from the planned path
    /// (slave world frame, m): p − projection.
    pub path_deviation: Vector3<f64>,
}

/// The teleoperation controller: position mapping master → slave, virtual fixture and force
/// feedback rendered on the master (see the module documentation).
#[derive(Clone, Debug)]
pub struct Teleoperation {
    params: TeleopParams,
    master: MasterGeometry,
    slave: HandheldGeometry,
    slave_base: Isometry3<f64>,
    slave_base_inv: Isometry3<f64>,
    mapping: TeleopMapping,
    path: PlannedPath,
    limits: CommandLimits,
    haptic: bool,
    /// Tick period 1/rate_hz (s).
    dt: f64,
    /// Smoothing factor of the velocity low-pass, 1 − exp(−2π·fc·dt).
    velocity_alpha: f64,
    /// Burr centre at `fixture::home_q` (slave base frame).
    p_home: Point3<f64>,
    /// Unit path direction Q₁→Q₂ in master axes (zero for a degenerate path).
    path_dir_master: Vector3<f64>,
    tremor: Option<Butterworth2>,
    prev_point: Option<Vector3<f64>>,
    velocity: Vector3<f64>,
    /// Burr-centre target (slave base frame) and its slider positions.
    target_base: Point3<f64>,
    target_q: Vector3<f64>,
    /// `None` before the first tick.
    q_cmd: Option<Vector3<f64>>,
    /// The arm's mass model for the gravity compensation (none: no compensation).
    gravity: Option<GravityModel>,
}

impl Teleoperation {
    /// A controller for master `master` driving slave `slave`.
    ///
    /// `slave_base`: pose of the slave's base in the slave world (the fixed mount); `mapping`:
    /// master base frame → slave world, whose `scale` must equal `params.scale`; `path`: planned
    /// path in the slave world; `limits`: the slave's workspace radius (around the burr centre
    /// at [`fixture::home_q`]) and command rate; `haptic`: false gives pure position
    /// teleoperation with gravity compensation only (fixture and force feedback off).
    ///
    /// The error lists every bad field: of `params` ([`TeleopParams::problems`]), then
    /// `mapping.*`, `master.*`, `slave` (its [`HandheldGeometry::validate`] message),
    /// `slave_base.*`, `path.*`, `limits.*`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        params: TeleopParams,
        master: MasterGeometry,
        slave: HandheldGeometry,
        slave_base: Isometry3<f64>,
        mapping: TeleopMapping,
        path: PlannedPath,
        limits: CommandLimits,
        haptic: bool,
    ) -> Result<Self, TeleopParamError> {
        let mut c = Checks::default();
        params.check(&mut c);
        c.positive("mapping.scale", mapping.scale);
        if (mapping.scale - params.scale).abs() > 1e-12 * params.scale {
            c.0.push(Problem::new(
                "mapping.scale",
                number(mapping.scale),
                format!("equal to params.scale = {}", number(params.scale)),
            ));
        }
        c.finite_vector("mapping.master_ref", mapping.master_ref.as_slice());
        c.finite_vector("mapping.slave_ref", mapping.slave_ref.coords.as_slice());
        c.finite_vector("mapping.rotation", mapping.rotation.coords.as_slice());
        c.positive("master.a2_m", master.a2_m);
        c.positive("master.a3_m", master.a3_m);
        c.non_negative("master.a4_m", master.a4_m);
        c.finite_vector("master.d5_m", &[master.d5_m]);
        if let Err(e) = slave.validate() {
            c.0.push(Problem::new(
                "slave",
                "its geometry",
                format!("valid ({e})"),
            ));
        }
        c.finite_vector(
            "slave_base.translation",
            slave_base.translation.vector.as_slice(),
        );
        c.finite_vector("slave_base.rotation", slave_base.rotation.coords.as_slice());
        c.finite_vector("path.q1", path.q1.coords.as_slice());
        c.finite_vector("path.q2", path.q2.coords.as_slice());
        c.non_negative("limits.workspace_radius_m", limits.workspace_radius_m);
        c.positive("limits.max_rate_m_s", limits.max_rate_m_s);
        c.into_result()?;
        let q_home = fixture::home_q(&slave);
        let p_home = handheld::fk(&slave, &q_home).map_err(|e| TeleopParamError {
            problems: vec![Problem::new(
                "slave",
                "its geometry",
                format!("assemblable at the home sliders ({e})"),
            )],
        })?;
        let d = mapping.vector_to_master(&(path.q2 - path.q1));
        let path_dir_master = if d.norm() > 0.0 {
            d.normalize()
        } else {
            Vector3::zeros()
        };
        let dt = 1.0 / params.rate_hz;
        Ok(Teleoperation {
            params,
            master,
            slave,
            slave_base,
            slave_base_inv: slave_base.inverse(),
            mapping,
            path,
            limits,
            haptic,
            dt,
            velocity_alpha: 1.0 - (-2.0 * PI * params.velocity_filter_hz * dt).exp(),
            p_home: Point3::from(p_home),
            path_dir_master,
            tremor: params
                .tremor_filter_hz
                .map(|fc| Butterworth2::new(fc, params.rate_hz)),
            prev_point: None,
            velocity: Vector3::zeros(),
            target_base: Point3::from(p_home),
            target_q: q_home,
            q_cmd: None,
            gravity: None,
        })
    }

    /// The controller with the arm's mass model: every tick then adds the gravity
    /// compensation of θ1–θ3, evaluated at the encoders' angles, to the motor torques.
    pub fn with_gravity_model(mut self, model: GravityModel) -> Self {
        self.gravity = Some(model);
        self
    }

    /// The gravity-compensation torques of θ1–θ3 (N·m) at the measured angles (zero without a
    /// mass model).
    pub fn gravity_torques(&self, inputs: &TeleopInputs) -> [f64; 3] {
        let Some(g) = &self.gravity else {
            return [0.0; 3];
        };
        let (th, w) = (inputs.master_theta, inputs.wrist_theta);
        let theta = [th[0], th[1], th[2], w[0], w[1], w[2]];
        let wanted = [true, true, true, false, false, false];
        let tau = g.torques_with(&theta, &g.held, &g.base, &g.gravity, &wanted);
        [tau[0], tau[1], tau[2]]
    }

    /// The parameters in use.
    pub fn params(&self) -> &TeleopParams {
        &self.params
    }

    /// The mapping in use.
    pub fn mapping(&self) -> &TeleopMapping {
        &self.mapping
    }

    /// One controller tick (every 1/rate_hz):
    ///
    /// 1. P = [`master::fk_position`]`(θ)`; its velocity is the backward difference low-passed
    ///    at `velocity_filter_hz` (zero on the first tick). A non-finite P (encoder fault) is
    ///    replaced by the previous one.
    /// 2. The slave target: tremor-filtered P, mapped to the slave world, expressed in the slave
    ///    base frame, its offset from the home burr point clamped to the workspace radius, then
    ///    the IK (on failure the previous target is kept); q_cmd = [`fixture::limit_command`]
    ///    from the previous q_cmd. On the first tick q_cmd is the (stroke-clamped) IK of the
    ///    target itself, so a run starting in place does not jump.
    /// 3. With haptics on: the unfiltered P mapped to the slave, its deviation e from the path,
    ///    e_m = s·rotation⁻¹·e; F = −K·e_m − B·v⊥ + force_feedback_scale·rotation⁻¹·R_b·f_sensor,
    ///    with v⊥ the master velocity across the path direction and R_b the slave base's
    ///    orientation as the law knows it (the sensor reads in the grinder's frame).
    /// 4. τ = g + α·Jᵀ F by [`saturate_torques`].
    pub fn update(&mut self, inputs: &TeleopInputs) -> TeleopOutputs {
        let th = inputs.master_theta;
        let p_raw = master::fk_position(&self.master, th[0], th[1], th[2]);
        let p = if p_raw.iter().all(|x| x.is_finite()) {
            p_raw
        } else {
            self.prev_point.unwrap_or(self.mapping.master_ref)
        };

        // 1. Velocity.
        if let Some(p0) = self.prev_point {
            let raw = (p - p0) / self.dt;
            self.velocity += (raw - self.velocity) * self.velocity_alpha;
        } else {
            self.velocity = Vector3::zeros();
        }
        self.prev_point = Some(p);

        // 2. Slave command.
        let p_f = match &mut self.tremor {
            Some(f) => f.filter(&p),
            None => p,
        };
        let mut target = self.slave_base_inv * self.mapping.to_slave(&p_f);
        let offset = target - self.p_home;
        let radius = self.limits.workspace_radius_m;
        let mut saturated = offset.norm() > radius;
        if saturated {
            target = self.p_home + offset * (radius / offset.norm());
        }
        match handheld::ik(&self.slave, &target.coords) {
            Ok(q) if q.iter().all(|x| x.is_finite()) => {
                if q.iter().any(|&x| !(0.0..=self.slave.stroke_m).contains(&x)) {
                    saturated = true;
                }
                self.target_q = q;
                self.target_base = target;
            }
            _ => saturated = true,
        }
        let q_cmd = match self.q_cmd {
            Some(prev) => {
                fixture::limit_command(&self.slave, &self.limits, &prev, &self.target_q, self.dt)
            }
            None => fixture::limit_command(
                &self.slave,
                &self.limits,
                &self.target_q,
                &self.target_q,
                0.0,
            ),
        };
        self.q_cmd = Some(q_cmd);

        // 3. Haptic force.
        let p_s = self.mapping.to_slave(&p);
        let deviation = p_s - self.path.project(&p_s);
        let (force, f_fb) = if self.haptic {
            let e_m = self.mapping.vector_to_master(&deviation) * self.mapping.scale;
            let t = self.path_dir_master;
            let v_perp = self.velocity - t * self.velocity.dot(&t);
            let f_fix = -e_m * self.params.fixture_stiffness_n_m
                - v_perp * self.params.fixture_damping_n_s_m;
            let f_slave = self.slave_base.rotation * inputs.slave_force;
            let f_fb = self.mapping.vector_to_master(&f_slave) * self.params.force_feedback_scale;
            (f_fix + f_fb, f_fb)
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };

        // 4. Torques.
        let tau_h = if self.haptic {
            joint_torques(&self.master, &th, &force)
        } else {
            [0.0; 3]
        };
        let (tau, alpha) = saturate_torques(
            &self.gravity_torques(inputs),
            &tau_h,
            &self.params.torque_limits_nm,
        );

        TeleopOutputs {
            q_cmd,
            slave_target: self.slave_base * self.target_base,
            master_point: p,
            haptic_force: force,
            force_feedback: f_fb,
            master_torque: tau,
            haptic_fraction: alpha,
            workspace_saturated: saturated,
            path_deviation: deviation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    use crate::test_rng::Rng;

    impl Rng {
        fn vector(&mut self, half: f64) -> Vector3<f64> {
            Vector3::new(
                self.range(-half, half),
                self.range(-half, half),
                self.range(-half, half),
            )
        }
        fn theta(&mut self) -> [f64; 3] {
            std::array::from_fn(|i| master::JOINT_RANGES[i].lerp(self.next_f64()))
        }
    }

    /// Mid-range master configuration θ = (0, −75°, 90°).
    fn theta_ref() -> [f64; 3] {
        [0.0, (-75f64).to_radians(), 90f64.to_radians()]
    }

    fn mgeom() -> MasterGeometry {
        MasterGeometry::paper_optimum()
    }

    fn sgeom() -> HandheldGeometry {
        HandheldGeometry::paper_optimum()
    }

    /// Slave-world point where the slave's home burr point sits (away from the origin, so that
    /// frame mix-ups show).
    fn home_world() -> Point3<f64> {
        Point3::new(0.05, -0.02, 0.01)
    }

    /// The slave's base mounted tool-down (π about x, then turned 0.7 rad about z) with its home
    /// burr point at [`home_world`]. Not an involution, unlike a bare half-turn.
    fn slave_base() -> Isometry3<f64> {
        let g = sgeom();
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
        let home = handheld::fk(&g, &fixture::home_q(&g)).unwrap();
        Isometry3::from_parts(Translation3::from(home_world().coords - rot * home), rot)
    }

    /// Mapping the reference master point onto the home burr point, rotated by `yaw` about z.
    fn mapping(yaw: f64) -> TeleopMapping {
        let t = theta_ref();
        TeleopMapping {
            master_ref: master::fk_position(&mgeom(), t[0], t[1], t[2]),
            slave_ref: home_world(),
            rotation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            scale: 3.0,
        }
    }

    /// The planned path: 20 mm along world x through the home burr point.
    fn path() -> PlannedPath {
        PlannedPath::segment(
            home_world() - Vector3::x() * 0.01,
            home_world() + Vector3::x() * 0.01,
        )
    }

    fn controller(params: TeleopParams, yaw: f64, haptic: bool) -> Teleoperation {
        Teleoperation::new(
            params,
            mgeom(),
            sgeom(),
            slave_base(),
            mapping(yaw),
            path(),
            CommandLimits::default(),
            haptic,
        )
        .unwrap()
    }

    /// A mass model of the master's position chain (J1 about z, J2 and J3 about y, the
    /// wrist's J5–J7): the links after J2 and J3 of `mass_kg`, the wrist's of a tenth of it,
    /// each with its centre of mass 0.1 m along x, the joints 0.2 m apart.
    fn arm_model(mass_kg: f64) -> GravityModel {
        use crate::gravity::{LinkMass, TreeJoint};
        let axes = [
            Vector3::z(),
            Vector3::y(),
            Vector3::y(),
            Vector3::x(),
            Vector3::y(),
            Vector3::x(),
        ];
        let link = |m: f64| LinkMass {
            mass_kg: m,
            com: Vector3::new(0.1, 0.0, 0.0),
        };
        let mut links = vec![link(0.0)];
        let mut joints = Vec::new();
        let mut coupling = Vec::new();
        for (k, axis) in axes.into_iter().enumerate() {
            links.push(link(if k == 1 || k == 2 {
                mass_kg
            } else {
                0.1 * mass_kg
            }));
            joints.push(TreeJoint {
                parent: k,
                child: k + 1,
                origin: Isometry3::translation(if k == 0 { 0.0 } else { 0.2 }, 0.0, 0.0),
                axis,
            });
            let mut c = [0.0; 6];
            c[k] = 1.0;
            coupling.push(Some(c));
        }
        GravityModel {
            links,
            root: 0,
            joints,
            coupling,
            held: vec![0.0; 6],
            base: Isometry3::identity(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        }
    }

    /// Master joints placing P at `p` (master base frame).
    fn theta_at(p: &Vector3<f64>) -> [f64; 3] {
        master::ik_position(&mgeom(), p).unwrap()
    }

    fn inputs(k: usize, theta: [f64; 3]) -> TeleopInputs {
        TeleopInputs {
            t: k as f64 * 1e-3,
            master_theta: theta,
            slave_encoders: Vector3::zeros(),
            slave_force: Vector3::zeros(),
            wrist_theta: [0.0; 3],
        }
    }

    /// Steady-state gain of a Butterworth2 (cutoff `fc`) at `f_hz`: a sinusoid through the
    /// filter, `settle_s` discarded, then the amplitude of the output's fundamental over
    /// `periods` whole periods.
    fn gain_of(fc: f64, f_hz: f64, rate: f64, settle_s: f64, periods: usize) -> f64 {
        let mut filt = Butterworth2::new(fc, rate);
        let per = (rate / f_hz).round() as usize;
        assert!(
            (per as f64 - rate / f_hz).abs() < 1e-9,
            "whole samples per period"
        );
        let settle = (settle_s * rate) as usize;
        let w = 2.0 * PI * f_hz / rate;
        let (mut a, mut b) = (0.0, 0.0);
        for k in 0..settle + periods * per {
            let x = (w * k as f64).sin();
            let y = filt.filter(&Vector3::new(x, -x, 0.5 * x)).x;
            if k >= settle {
                a += y * (w * k as f64).sin();
                b += y * (w * k as f64).cos();
            }
        }
        let n = (periods * per) as f64;
        2.0 / n * a.hypot(b)
    }

    #[test]
    fn mapping_round_trip_and_scale() {
        let mut rng = Rng(0xABCD);
        for _ in 0..500 {
            let axis = nalgebra::Unit::new_normalize(rng.vector(1.0));
            let m = TeleopMapping {
                master_ref: rng.vector(0.3),
                slave_ref: Point3::from(rng.vector(0.1)),
                rotation: UnitQuaternion::from_axis_angle(&axis, rng.range(-PI, PI)),
                scale: 3.0,
            };
            let p = rng.vector(0.4);
            assert!((m.to_master(&m.to_slave(&p)) - p).norm() < 1e-14);
            let s = Point3::from(rng.vector(0.1));
            assert!((m.to_slave(&m.to_master(&s)) - s).norm() < 1e-14);
            // 3 mm at the master moves the slave 1 mm, in the rotated direction.
            let d = rng.vector(1.0).normalize() * 0.003;
            let ds = m.to_slave(&(p + d)) - m.to_slave(&p);
            assert!((ds.norm() - 0.001).abs() < 1e-15);
            assert!((m.vector_to_master(&ds) * 3.0 - d).norm() < 1e-15);
            assert!((m.rotation * m.vector_to_master(&ds) - ds).norm() < 1e-16);
        }
    }

    #[test]
    fn jacobian_transpose_is_virtual_work() {
        let g = mgeom();
        let h = 1e-6;
        let mut rng = Rng(17);
        for _ in 0..1000 {
            let th = rng.theta();
            let f = rng.vector(10.0);
            let tau = joint_torques(&g, &th, &f);
            for (i, &tau_i) in tau.iter().enumerate() {
                let (mut a, mut b) = (th, th);
                a[i] += h;
                b[i] -= h;
                let dp = (master::fk_position(&g, a[0], a[1], a[2])
                    - master::fk_position(&g, b[0], b[1], b[2]))
                    / (2.0 * h);
                assert!((tau_i - f.dot(&dp)).abs() < 1e-8, "joint {i}");
            }
        }
    }

    #[test]
    fn torques_never_exceed_the_limits_and_keep_their_direction() {
        let limits = [0.8, 1.2, 0.5];
        let mut rng = Rng(99);
        let mut seen = [0usize; 3]; // unsaturated, partially rendered, gravity-limited
        for k in 0..20_000 {
            let g = [
                rng.range(-1.0, 1.0),
                rng.range(-1.5, 1.5),
                rng.range(-0.6, 0.6),
            ];
            let scale = 10f64.powf(rng.range(-3.0, 1.0));
            let mut h = [
                rng.range(-1.0, 1.0) * scale,
                rng.range(-1.0, 1.0) * scale,
                rng.range(-1.0, 1.0) * scale,
            ];
            if k % 7 == 0 {
                h[k % 3] = 0.0;
            }
            let (tau, alpha) = saturate_torques(&g, &h, &limits);
            assert!((0.0..=1.0).contains(&alpha));
            for i in 0..3 {
                assert!(tau[i].abs() <= limits[i], "{tau:?} vs {limits:?}");
            }
            let gravity_ok = (0..3).all(|i| g[i].abs() <= limits[i]);
            if !gravity_ok {
                assert_eq!(alpha, 0.0);
                for i in 0..3 {
                    assert_eq!(tau[i], g[i].clamp(-limits[i], limits[i]));
                }
                seen[2] += 1;
                continue;
            }
            // Rendered haptic torque = α·requested (parallel, same sense).
            for i in 0..3 {
                assert!((tau[i] - g[i] - alpha * h[i]).abs() < 1e-12);
            }
            if alpha < 1.0 {
                // α is the largest: some joint is at its limit.
                assert!((0..3).any(|i| (tau[i].abs() - limits[i]).abs() < 1e-12));
                seen[1] += 1;
            } else {
                seen[0] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n > 100), "{seen:?}");
        // Non-finite inputs never leak into the command.
        let (tau, alpha) = saturate_torques(&[f64::NAN, 0.2, 0.0], &[f64::NAN, 1.0, 0.0], &limits);
        assert_eq!((tau, alpha), ([0.0, 0.2, 0.0], 0.0));
        assert_eq!(
            saturate_torques(&[0.3, 0.0, 0.0], &[0.0; 3], &limits).1,
            1.0
        );

        // The same through the controller, at random configurations and tool forces.
        let params = TeleopParams {
            torque_limits_nm: limits,
            ..TeleopParams::default()
        };
        let mut rng = Rng(7);
        let mut partial = 0;
        for _ in 0..2000 {
            let c = controller(params, 0.4, true);
            let th = rng.theta();
            let mut c = c.with_gravity_model(arm_model(rng.range(0.0, 0.3)));
            let mut inp = inputs(0, th);
            inp.slave_force = rng.vector(20.0);
            inp.wrist_theta = [rng.range(-1.0, 1.0), rng.range(0.5, 2.5), 0.0];
            let g = c.gravity_torques(&inp);
            let out = c.update(&inp);
            for (tau, lim) in out.master_torque.iter().zip(limits) {
                assert!(tau.abs() <= lim);
            }
            let a = out.haptic_fraction;
            if a > 0.0 {
                let req = joint_torques(&mgeom(), &th, &out.haptic_force);
                for (i, r) in req.iter().enumerate() {
                    let rendered = out.master_torque[i] - g[i];
                    assert!((rendered - a * r).abs() < 1e-12);
                }
                if a < 1.0 {
                    partial += 1;
                }
            }
        }
        assert!(partial > 100, "{partial}");
    }

    #[test]
    fn fixture_force_is_zero_on_the_path_and_restoring_off_it() {
        let yaw = 0.5;
        let params = TeleopParams::default();
        let m = mapping(yaw);
        let k = params.fixture_stiffness_n_m;
        // On the path (along its master-space direction, within the segment).
        let along = m.vector_to_master(&Vector3::x());
        for s in [-0.02, 0.0, 0.012, 0.025] {
            let mut c = controller(params, yaw, true);
            let out = c.update(&inputs(0, theta_at(&(m.master_ref + along * s))));
            assert!(out.haptic_force.norm() < 1e-9, "{}", out.haptic_force);
            assert!(out.path_deviation.norm() < 1e-12);
        }
        // Off the path: the force points back toward it, −K·e_m.
        let mut rng = Rng(3);
        for _ in 0..300 {
            let d = rng.vector(0.04);
            let mut c = controller(params, yaw, true);
            let out = c.update(&inputs(0, theta_at(&(m.master_ref + d))));
            let e = out.path_deviation;
            let p_s = m.to_slave(&out.master_point);
            assert!((e - (p_s - path().project(&p_s))).norm() < 1e-15);
            if e.norm() < 1e-6 {
                continue;
            }
            let e_m = m.vector_to_master(&e) * m.scale;
            assert!(out.haptic_force.dot(&e_m) < 0.0);
            assert!((out.haptic_force + e_m * k).norm() < 1e-9 * k);
        }
        // Perpendicular offset of 6 mm at the master = 2 mm at the slave.
        let perp = m.vector_to_master(&Vector3::y());
        let mut c = controller(params, yaw, true);
        let out = c.update(&inputs(0, theta_at(&(m.master_ref + perp * 0.006))));
        assert!((out.path_deviation - Vector3::y() * 0.002).norm() < 1e-12);
        assert!((out.haptic_force + perp * 0.006 * k).norm() < 1e-8);
    }

    #[test]
    fn damping_acts_only_across_the_path() {
        let params = TeleopParams {
            fixture_stiffness_n_m: 0.0,
            force_feedback_scale: 0.0,
            ..TeleopParams::default()
        };
        let yaw = -0.3;
        let m = mapping(yaw);
        let speed = 0.01; // m/s at the master
        for (dir, across) in [
            (m.vector_to_master(&Vector3::x()), false),
            (m.vector_to_master(&Vector3::z()), true),
        ] {
            let mut c = controller(params, yaw, true);
            let mut out = c.update(&inputs(0, theta_at(&m.master_ref)));
            for k in 1..=300 {
                let p = m.master_ref + dir * (speed * k as f64 * 1e-3);
                out = c.update(&inputs(k, theta_at(&p)));
            }
            let v = dir * speed;
            if across {
                let expected = -v * params.fixture_damping_n_s_m;
                assert!((out.haptic_force - expected).norm() < 1e-3 * expected.norm());
                assert!(out.haptic_force.dot(&v) < 0.0);
            } else {
                assert!(out.haptic_force.norm() < 1e-6, "{}", out.haptic_force);
            }
        }
    }

    #[test]
    fn force_feedback_direction_and_scale() {
        let yaw = 1.1;
        let params = TeleopParams::default();
        let m = mapping(yaw);
        let mut rng = Rng(5);
        for _ in 0..200 {
            let f = rng.vector(10.0);
            let mut c = controller(params, yaw, true);
            let mut inp = inputs(0, theta_ref());
            // The sensor reads in the grinder's frame, parallel to the base.
            inp.slave_force = slave_base().rotation.inverse() * f;
            let out = c.update(&inp);
            let expected = m.vector_to_master(&f) / 3.0;
            assert!((out.haptic_force - expected).norm() < 1e-9);
            assert!((out.force_feedback - expected).norm() < 1e-9);
            assert!((out.haptic_force.norm() - f.norm() / 3.0).abs() < 1e-9);
            // The operator feels the force the tool feels, rotated into master axes.
            assert!((m.rotation * out.haptic_force).dot(&f) > 0.0);
        }
    }

    #[test]
    fn haptics_off_renders_gravity_only() {
        let params = TeleopParams::default();
        let m = mapping(0.2);
        let mut c = controller(params, 0.2, false);
        let p = m.master_ref + Vector3::new(0.003, 0.009, -0.006);
        let lim = params.torque_limits_nm;
        // An arm whose weight the J2 motor can hold, and one eight times as heavy, whose
        // gravity torque exceeds the J2 limit: it is clipped.
        for (k, mass) in [0.1, 0.8].into_iter().enumerate() {
            let model = arm_model(mass);
            c = c.with_gravity_model(model);
            let mut inp = inputs(k, theta_at(&p));
            inp.slave_force = Vector3::new(1.0, 2.0, -3.0);
            let g = c.gravity_torques(&inp);
            assert!(g[1].abs() > 0.1, "the arm has weight: {g:?}");
            assert_eq!(k == 1, g[1].abs() > lim[1], "{g:?}");
            let out = c.update(&inp);
            assert_eq!(out.haptic_force, Vector3::zeros());
            let clipped: [f64; 3] = std::array::from_fn(|i| g[i].clamp(-lim[i], lim[i]));
            assert_eq!(out.master_torque, clipped);
            assert_eq!(out.haptic_fraction, 1.0);
            assert!(out.path_deviation.norm() > 1e-3, "deviation still reported");
        }
    }

    #[test]
    fn butterworth_gain_matches_the_design() {
        let rate = 1000.0;
        let fc = 3.0;
        let low = gain_of(fc, 0.2, rate, 5.0, 2);
        assert!((low - 1.0).abs() < 0.01, "gain at 0.2 Hz {low}");
        let high = gain_of(fc, 8.0, rate, 2.0, 16);
        let analog = 1.0 / (1.0 + (8.0f64 / fc).powi(4)).sqrt();
        assert!(
            high <= analog + 1e-3,
            "gain at 8 Hz {high} vs analog {analog}"
        );
        assert!(high > 0.9 * analog, "{high}");
        let design = Butterworth2::new(fc, rate);
        assert!((high - design.gain(8.0)).abs() < 1e-6);
        assert!(
            (design.gain(fc) - SQRT_2.recip()).abs() < 1e-12,
            "−3 dB at fc"
        );
        let at_fc = gain_of(fc, 4.0, rate, 2.0, 8);
        assert!((at_fc - design.gain(4.0)).abs() < 1e-6);
        // DC passes exactly and the first sample starts the filter at rest.
        let mut f = Butterworth2::new(fc, rate);
        let x = Vector3::new(0.1, -0.2, 0.3);
        for _ in 0..100 {
            assert!((f.filter(&x) - x).norm() < 1e-15);
        }
    }

    #[test]
    fn slave_tracks_a_slow_master_motion_and_is_clamped() {
        let g = sgeom();
        let base = slave_base();
        let limits = CommandLimits::default();
        let m = mapping(0.3);
        for tremor in [None, Some(3.0)] {
            let params = TeleopParams {
                tremor_filter_hz: tremor,
                ..TeleopParams::default()
            };
            let mut c = controller(params, 0.3, true);
            // Starting in place: q_cmd is the IK of the mapped point at once (here home).
            let out = c.update(&inputs(0, theta_ref()));
            assert!((out.q_cmd - fixture::home_q(&g)).norm() < 1e-12);
            // 15 mm at the master over 3 s (5 mm at the slave), then hold 2 s.
            let d = Vector3::new(0.010, -0.010, 0.005);
            let mut k = 1;
            let mut out = out;
            while k <= 5000 {
                let s = (k as f64 / 3000.0).min(1.0);
                let p = m.master_ref + d * s;
                out = c.update(&inputs(k, theta_at(&p)));
                let wanted = base.inverse() * m.to_slave(&p);
                let burr = handheld::fk(&g, &out.q_cmd).unwrap();
                let tol = if tremor.is_some() { 2e-4 } else { 1e-5 };
                assert!((burr - wanted.coords).norm() < tol, "k {k}");
                assert!(!out.workspace_saturated);
                k += 1;
            }
            let p = m.master_ref + d;
            let q_ik = handheld::ik(&g, &(base.inverse() * m.to_slave(&p)).coords).unwrap();
            assert!((out.q_cmd - q_ik).norm() < 1e-9, "{tremor:?}");
            assert!((out.slave_target - m.to_slave(&p)).norm() < 1e-9);

            // 60 mm at the master = 20 mm at the slave: clamped at the 10 mm radius.
            let far = m.master_ref + m.vector_to_master(&Vector3::y()) * 0.060;
            for j in 0..3000 {
                out = c.update(&inputs(k + j, theta_at(&far)));
            }
            assert!(out.workspace_saturated);
            let home_w = base * Point3::from(handheld::fk(&g, &fixture::home_q(&g)).unwrap());
            assert!((home_w - home_world()).norm() < 1e-15);
            let r = (out.slave_target - home_w).norm();
            assert!((r - limits.workspace_radius_m).abs() < 1e-12, "{r}");
            assert!((out.slave_target - home_w).normalize().dot(&Vector3::y()) > 1.0 - 1e-9);
            let burr = base * Point3::from(handheld::fk(&g, &out.q_cmd).unwrap());
            assert!((burr - out.slave_target).norm() < 1e-9);
            assert!(out.q_cmd.iter().all(|q| (0.0..=g.stroke_m).contains(q)));
        }
    }

    #[test]
    fn slave_command_rate_is_limited() {
        let params = TeleopParams {
            tremor_filter_hz: None,
            ..TeleopParams::default()
        };
        let m = mapping(0.0);
        let mut c = controller(params, 0.0, true);
        let q0 = c.update(&inputs(0, theta_ref())).q_cmd;
        let p = m.master_ref + Vector3::new(0.0, 0.015, 0.0);
        let q1 = c.update(&inputs(1, theta_at(&p))).q_cmd;
        let step = CommandLimits::default().max_rate_m_s * 1e-3;
        assert!((q1 - q0).amax() <= step + 1e-15);
        assert!((q1 - q0).amax() > 0.5 * step);
    }

    #[test]
    fn params_validation_names_the_field() {
        assert_eq!(TeleopParams::default().validate(), Ok(()));
        let d = TeleopParams::default();
        let cases: [(TeleopParams, &str); 9] = [
            (
                TeleopParams {
                    rate_hz: f64::NAN,
                    ..d
                },
                "rate_hz",
            ),
            (TeleopParams { scale: 0.0, ..d }, "scale"),
            (TeleopParams { scale: -3.0, ..d }, "scale"),
            (
                TeleopParams {
                    tremor_filter_hz: Some(600.0),
                    ..d
                },
                "tremor_filter_hz",
            ),
            (
                TeleopParams {
                    fixture_stiffness_n_m: -1.0,
                    ..d
                },
                "fixture_stiffness_n_m",
            ),
            (
                TeleopParams {
                    fixture_damping_n_s_m: f64::INFINITY,
                    ..d
                },
                "fixture_damping_n_s_m",
            ),
            (
                TeleopParams {
                    force_feedback_scale: f64::NAN,
                    ..d
                },
                "force_feedback_scale",
            ),
            (
                TeleopParams {
                    torque_limits_nm: [1.0, 1.0, f64::NAN],
                    ..d
                },
                "torque_limits_nm[2]",
            ),
            (
                TeleopParams {
                    velocity_filter_hz: 0.0,
                    ..d
                },
                "velocity_filter_hz",
            ),
        ];
        for (p, field) in cases {
            let e = p.validate().unwrap_err();
            assert_eq!(e.problems.len(), 1, "{e}");
            assert_eq!(e.problems[0].key, field);
            assert!(e.to_string().starts_with(&format!("{field} = ")), "{e}");
            assert_eq!(p.problems(), e.problems);
        }
        // Every bad field is reported, not only the first.
        let bad = TeleopParams {
            scale: -1.0,
            fixture_damping_n_s_m: f64::NAN,
            velocity_filter_hz: 900.0,
            ..d
        };
        let keys: Vec<String> = bad.problems().into_iter().map(|p| p.key).collect();
        assert_eq!(
            keys,
            ["scale", "fixture_damping_n_s_m", "velocity_filter_hz"].map(String::from)
        );
        // new() checks the rest and the scale's consistency.
        let mut m = mapping(0.0);
        m.scale = 2.0;
        let e = Teleoperation::new(
            d,
            mgeom(),
            sgeom(),
            slave_base(),
            m,
            path(),
            CommandLimits::default(),
            true,
        )
        .unwrap_err();
        assert_eq!(e.problems[0].key, "mapping.scale");
        let e = Teleoperation::new(
            TeleopParams { scale: 0.0, ..d },
            mgeom(),
            sgeom(),
            slave_base(),
            mapping(0.0),
            path(),
            CommandLimits::default(),
            true,
        )
        .unwrap_err();
        // The inconsistent mapping scale is reported with the bad scale.
        assert_eq!(
            e.to_string(),
            "scale = 0: must be a finite number > 0; mapping.scale = 3: must be equal to params.scale = 0"
        );
    }
}
