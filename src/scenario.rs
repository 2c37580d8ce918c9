//! Grinding scenarios: TOML files parsed with serde (unknown keys rejected), validated as a
//! whole so that every bad key is reported at once, with the file and the key. Every key has a
//! documented range ([`KEYS`] and the tables of the other sections, gathered by
//! [`all_keys`]; docs/scenario_keys.md lists them).
//!
//! Units: every field carries its unit in its name (`_mm`, `_s`, `_hz`, …). Paths to models are
//! relative to the scenario file.

use crate::disturbance::{HandImpedance, OperatorParams, RespirationParams};
use crate::output::{unreadable, UserError};
use crate::sensors::TrackerParams;
use crate::validate::{check_structure, closed, number, open, Key, Kind, Problem, Problems};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A whole scenario file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in reports and output file names.
    pub name: String,
    /// What the scenario reproduces or tests.
    #[serde(default)]
    pub description: String,
    /// Seed of the first repetition; repetition k uses seed + k.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Repetitions (the paper: 5).
    #[serde(default = "default_repeats")]
    pub repeats: u32,
    /// Simulated time per repetition (s). The paper's 20 mm path at 2 mm/s takes 10 s.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Write a rerun recording here (relative to the working directory), if set.
    #[serde(default)]
    pub record: Option<PathBuf>,
    /// The world: every error source on (`as_built`, the default) or off (`ideal`).
    #[serde(default)]
    pub world: crate::sources::WorldKind,
    /// The robot.
    #[serde(default)]
    pub robot: RobotSection,
    /// The robot as built: its unit's deviations, play and compliance.
    #[serde(default)]
    pub unit: crate::sources::UnitSection,
    /// The pivot calibration's and the probe registration's errors.
    #[serde(default)]
    pub registration: crate::sources::RegistrationSection,
    /// The control law.
    pub controller: ControllerSection,
    /// The slider drives.
    #[serde(default)]
    pub servo: ServoSection,
    /// Solver settings.
    #[serde(default)]
    pub physics: PhysicsSection,
    /// The bone block.
    pub bone: BoneSection,
    /// The planned path Q₁Q₂ on the block (bone frame, mm).
    pub path: PathSection,
    /// The simulated surgeon.
    #[serde(default)]
    pub operator: OperatorParams,
    /// The surgeon's grip on the handle.
    #[serde(default)]
    pub hand: HandImpedance,
    /// A recorded hand trajectory to replay instead of the operator model (CSV
    /// `t_s,x_mm,y_mm,z_mm` of the reference point P_N in the task frame; relative to the
    /// scenario file). The replayed hand does not react to what it sees.
    #[serde(default)]
    pub hand_replay: Option<PathBuf>,
    /// The optical tracker.
    #[serde(default)]
    pub tracker: TrackerParams,
    /// The handle's IMU (`imu_fusion`).
    #[serde(default)]
    pub imu: crate::sensors::imu::ImuParams,
    /// The safety guard.
    #[serde(default)]
    pub guard: crate::safety::GuardSection,
    /// Injected faults.
    #[serde(default)]
    pub faults: crate::safety::faults::FaultsSection,
    /// Respiration-induced motion of the bone (off by default, as in the paper's bench test).
    #[serde(default)]
    pub respiration: RespirationParams,
    /// The master arm (teleoperation only).
    #[serde(default)]
    pub master: Option<MasterSection>,
    /// The teleoperation control law (teleoperation only).
    #[serde(default)]
    pub teleop: Option<TeleopSection>,
}

/// `[master]`: the master arm M of docs/references.md §5 as the operator's input device.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MasterSection {
    /// URDF of the master arm (written by `surgbench model master`).
    pub urdf: PathBuf,
    /// The arm's configuration (θ1, θ2, θ3; degrees) whose wrist point corresponds to the
    /// middle of the planned path. Default (0, −75, 90): the middle of Table 1's ranges.
    #[serde(default = "default_master_reference")]
    pub reference_deg: [f64; 3],
    /// The capstan drives of J1, J2, J3 (one set of parameters for the three).
    #[serde(default)]
    pub capstan: crate::actuators::capstan::CapstanParams,
    /// How the arm is integrated: its own coordinates, the couplings exact (the default), or
    /// rapier's multibody with its parallelogram closed by impulse joints.
    #[serde(default = "default_master_solver")]
    pub solver: Backend,
    /// Sub-steps of each physics step; `None`: the solver's default
    /// ([`MasterSection::substeps`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub substeps: Option<usize>,
}

impl MasterSection {
    /// rapier's default: 2 substeps × 32 PGS (`MasterWorld::solver_settings`).
    pub const RAPIER_SUBSTEPS: usize = 2;
    /// The reduced arm's default sub-steps: the drives' and cables' implicit response depends
    /// on the sub-step (first order). At 8, `teleop_haptic`'s path errors keep within
    /// 0.006 mm of 64 sub-steps' per seed (rapier's 2 × 32: 0.027 mm; the seeds' spread is
    /// 0.039 mm) and `teleop_no_haptic`'s within 0.014 mm of 16 sub-steps'. From 32 sub-steps
    /// on, in either solver and at a 4 kHz physics step too, `teleop_no_haptic`'s runs degrade
    /// (seeds run past the joint ranges): the cables have no damping of their own and the
    /// coarser sub-steps' numerical damping stands in for it (a diagnostic with a cable
    /// damping removes the effect; BENCHMARKS.md, issue 13).
    pub const REDUCED_SUBSTEPS: usize = 8;

    /// The substeps in force: the file's, or the solver's default.
    pub fn substeps(&self) -> usize {
        self.substeps.unwrap_or(
            self.solver
                .pick(Self::RAPIER_SUBSTEPS, Self::REDUCED_SUBSTEPS),
        )
    }
}

fn default_master_solver() -> Backend {
    Backend::Reduced
}

fn default_master_reference() -> [f64; 3] {
    [0.0, -75.0, 90.0]
}

/// `[teleop]`: master → slave mapping and the haptic rendering. Defaults are
/// `controller::teleop::TeleopParams::default()`'s, where each is justified.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TeleopSection {
    /// Motion scaling s (master displacement / slave displacement). Default 3 ("1:3").
    pub scale: f64,
    /// Cutoff of the tremor filter on the master position (Hz; 0 = off). Default 0 (off).
    pub tremor_filter_hz: f64,
    /// Render the haptic fixture and the cutting-force feedback. Default true.
    pub haptic: bool,
    /// Fixture stiffness in master space (N/m). Default 1000: a 1 mm slave deviation is felt
    /// as 3 N; stable on every seed (from 2000 N/m on, some seeds limit-cycle: docs/teleoperation.md).
    pub fixture_stiffness_n_m: f64,
    /// Fixture damping across the path (N·s/m). Default 5.
    pub fixture_damping_n_s_m: f64,
    /// Master force per newton of cutting force. Default: 1 / scale (power-consistent).
    pub force_feedback_scale: Option<f64>,
}

impl Default for TeleopSection {
    fn default() -> Self {
        let d = controller::teleop::TeleopParams::default();
        TeleopSection {
            scale: d.scale,
            tremor_filter_hz: d.tremor_filter_hz.unwrap_or(0.0),
            haptic: true,
            fixture_stiffness_n_m: d.fixture_stiffness_n_m,
            fixture_damping_n_s_m: d.fixture_damping_n_s_m,
            force_feedback_scale: None,
        }
    }
}

fn default_seed() -> u64 {
    1
}
fn default_repeats() -> u32 {
    5
}
fn default_duration() -> f64 {
    10.0
}

/// `[robot]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// URDF of the handheld robot; or name it by geometry ([`Self::r_mm`], …).
    #[serde(default)]
    pub urdf: Option<PathBuf>,
    /// Moving-platform radius r (mm): with `R_mm` and `L_mm` instead of `urdf`, the model is
    /// generated for this geometry (`surgbench model handheld`) and cached per geometry.
    #[serde(default)]
    pub r_mm: Option<f64>,
    /// Base radius R (mm).
    #[serde(default, rename = "R_mm")]
    pub big_r_mm: Option<f64>,
    /// Link length L (mm).
    #[serde(default, rename = "L_mm")]
    pub l_mm: Option<f64>,
    /// Burr diameter (mm); the paper's grinder takes a spherical burr, 3 mm by default.
    #[serde(default = "default_burr")]
    pub burr_diameter_mm: f64,
    /// The unit's identified kinematics (`surgbench experiment calibration --out FILE`): the
    /// controller's IK uses them instead of the nominal geometry.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
}

fn default_burr() -> f64 {
    3.0
}

impl Default for RobotSection {
    fn default() -> Self {
        RobotSection {
            urdf: None,
            r_mm: None,
            big_r_mm: None,
            l_mm: None,
            burr_diameter_mm: default_burr(),
            calibration: None,
        }
    }
}

impl RobotSection {
    /// The geometry the section names by `r_mm`, `R_mm`, `L_mm` (all three given), if it does.
    pub fn geometry(&self) -> Option<controller::handheld::HandheldGeometry> {
        Some(controller::handheld::HandheldGeometry::from_mm(
            self.r_mm?,
            self.big_r_mm?,
            self.l_mm?,
        ))
    }
}

/// Which control law runs.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The robot locked at home, no display (the paper's unassisted condition).
    Locked,
    /// The paper's position-based virtual fixture (eq. 24) with the P_N display.
    VirtualFixture,
    /// The virtual fixture with velocity feed-forward over the tracker latency (the paper's
    /// future work).
    VirtualFixtureFeedForward,
    /// The virtual fixture acting at every servo tick on constant-velocity Kalman predictions
    /// of the base and bone poses: the tracker's latency compensated.
    PredictiveFixture,
    /// The virtual fixture acting on the handle's pose from a 1 kHz IMU (`[imu]`) fused with
    /// the tracker by an error-state Kalman filter.
    ImuFusion,
    /// Teleoperation (docs/references.md §5): the operator moves the master arm's handle, the robot of
    /// `[robot]` is the slave on a fixed mount; needs `[master]` and `[teleop]`.
    Teleoperation,
}

/// `[controller]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// The law.
    pub kind: ControllerKind,
    /// Compensation workspace radius (mm; docs/references.md §1: 10).
    #[serde(default = "default_ws")]
    pub workspace_radius_mm: f64,
    /// Slider command rate limit (mm/s).
    #[serde(default = "default_rate")]
    pub max_rate_mm_s: f64,
    /// The constant-velocity filters' white-acceleration density ((m/s²)²/Hz;
    /// `predictive_fixture`, `imu_fusion`'s bone filter, the guard's). Default 0.004: the
    /// tremor's acceleration, 0.27 m/s² RMS (0.15 mm at 8 Hz, docs/references.md §4's 50–250 µm), over a
    /// 20 Hz frame, σ²·T; a prior 4e-4–0.04.
    #[serde(default = "default_accel_psd")]
    pub accel_psd: f64,
    /// Its angular counterpart ((rad/s²)²/Hz). Default 0.1: a prior (the hand's tremor turns
    /// the handle by a few mrad at 8 Hz).
    #[serde(default = "default_angular_psd")]
    pub angular_accel_psd: f64,
    /// The bone marker's constant-velocity filter's white-acceleration density ((m/s²)²/Hz;
    /// `predictive_fixture`, `imu_fusion`, the guard). The bone is not held by a trembling
    /// hand: it moves with respiration, docs/references.md §6's 1.96 ± 1.32 mm at 0.17–0.33 Hz. Default 1e-5:
    /// the largest of those motions (3.3 mm peak to peak at 0.33 Hz, 5 mm/s² RMS) with its
    /// waveform's harmonics (×3), 0.015 m/s² RMS, over a 20 Hz frame, σ²·T; a prior 1e-6–1e-3
    /// (the upper end is the hand's own tremor scaled down tenfold in amplitude).
    #[serde(default = "default_bone_accel_psd")]
    pub bone_accel_psd: f64,
    /// Its angular counterpart ((rad/s²)²/Hz). Default 0.004: the translational density over
    /// (0.05 m)², a rotation that moves the path 5 cm from the marker as much as the
    /// translation does (no figure for the vertebra's respiratory rotation); a prior
    /// 4e-4–0.04.
    #[serde(default = "default_bone_angular_psd")]
    pub bone_angular_accel_psd: f64,
    /// Longest prediction without a sample of the base marker (s); beyond it the law holds
    /// its target (a bone marker lost that long is held at its last estimate). Default 0.2.
    #[serde(default = "default_horizon")]
    pub horizon_s: f64,
    /// Cut-off (Hz) of the estimator laws' tremor filter along the path (`predictive_fixture`,
    /// `imu_fusion`): the target follows P_N's along-path position through two cascaded
    /// first-order low-passes, so the voluntary advance (2 mm/s, below 1 Hz) passes and the
    /// 6–12 Hz tremor does not (eq. 24 alone passes it along the path): at 2 Hz the filter is
    /// −25 dB at 8 Hz for a 0.16 s lag of the advance (0.3 mm along the path, where no error is
    /// measured). Default 0 = none (eq. 24's projection): on paper_assisted's 20 seeds of
    /// sweeps/tremor_drives.toml with the paper's 23.7 mm/s drives 2 Hz lowers imu_fusion's
    /// attenuation from 5.9 to 2.7 dB (the extra slider motion asks saturated drives for
    /// more); with drives three times as fast (models/handheld/handheld_geared_6.urdf) and
    /// `max_rate_mm_s` = 100 it raises it from 7.2 to 12.6 dB (docs/scenarios.md).
    #[serde(default)]
    pub tremor_cutoff_hz: f64,
}

fn default_accel_psd() -> f64 {
    0.004
}
fn default_angular_psd() -> f64 {
    0.1
}
fn default_bone_accel_psd() -> f64 {
    1e-5
}
fn default_bone_angular_psd() -> f64 {
    0.004
}
fn default_horizon() -> f64 {
    0.2
}

fn default_ws() -> f64 {
    10.0
}
fn default_rate() -> f64 {
    50.0
}

/// `[servo]`: the embedded position loop and the drives' inner loop. The drive hardware
/// (motor, gearbox, ball screw) comes from the URDF's `surgbench:actuator` elements.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ServoSection {
    /// Servo (position-loop) rate (Hz; docs/references.md §3: EtherCAT at 1000 Hz).
    pub rate_hz: f64,
    /// Position-loop gain (1/s): 150/s puts the loop's bandwidth (24 Hz) at the drive's
    /// acceleration limit for the 20 Hz command steps.
    pub kp_per_s: f64,
    /// Derivative gain (dimensionless).
    pub kd: f64,
    /// Stiffness of the drive's inner velocity loop (N per m/s).
    pub velocity_gain_n_s_m: f64,
    /// Encoder counts per motor revolution (after quadrature; 2048-line encoder × 4).
    pub encoder_counts_per_rev: u32,
}

impl Default for ServoSection {
    fn default() -> Self {
        ServoSection {
            rate_hz: 1000.0,
            kp_per_s: 150.0,
            kd: 0.0,
            velocity_gain_n_s_m: 5000.0,
            encoder_counts_per_rev: 8192,
        }
    }
}

/// `[physics]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSection {
    /// Physics step rate (Hz, ≥ 1000).
    pub rate_hz: f64,
    /// Substeps of each physics step: rapier's (`num_solver_iterations`), or the reduced
    /// chain's sub-steps; `None`: the solver's default ([`PhysicsSection::substeps`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub substeps: Option<usize>,
    /// PGS iterations per substep (`num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
    /// How the handheld mechanism is integrated: rapier's impulse joints or its own reduced
    /// coordinates.
    pub solver: Backend,
}

impl PhysicsSection {
    /// rapier's default substeps: 8 × 4 PGS keeps every joint within 10 µm through a whole
    /// grinding run (BENCHMARKS.md, issue 13).
    pub const RAPIER_SUBSTEPS: usize = 8;
    /// The reduced chain's default sub-steps: its joints hold exactly at any count; at 2 the
    /// burr's path keeps within 4.4 µm of 64 sub-steps' through servo moves at up to 90 mm/s
    /// (tests/reduced_chain.rs; BENCHMARKS.md, issue 13).
    pub const REDUCED_SUBSTEPS: usize = 2;

    /// The substeps in force: the file's, or the solver's default.
    pub fn substeps(&self) -> usize {
        self.substeps.unwrap_or(
            self.solver
                .pick(Self::RAPIER_SUBSTEPS, Self::REDUCED_SUBSTEPS),
        )
    }
}

impl Default for PhysicsSection {
    fn default() -> Self {
        // The reduced chain: every joint exact, rapier's PGS not needed, and 5–6× fewer
        // instructions than rapier at 8 × 4, which leaves the loops at 4.8 µm and lags the
        // converged motion by up to 0.9 mm in fast servo moves (tests/reduced_chain.rs).
        // BENCHMARKS.md, issue 13.
        PhysicsSection {
            rate_hz: 1000.0,
            substeps: None,
            pgs_iterations: 4,
            solver: Backend::Reduced,
        }
    }
}

/// How a mechanism is integrated (`physics.solver`, `master.solver`): rapier's joints, or the
/// mechanism in its own coordinates (`crate::world` builds either).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// rapier's impulse joints: 15 joints (5 loop closures, 3 sliders, 6 ball joints, the
    /// support) iterated `substeps` × `pgs_iterations` times a step.
    #[default]
    Rapier,
    /// The chain in its own coordinates (`world::reduced::ReducedChain`): the base's translation
    /// and the three sliders, Kane's equations, the joints exact; `substeps` sub-steps, no
    /// iterations.
    Reduced,
}

impl Backend {
    /// `rapier` or `reduced`, as this backend is.
    pub fn pick<T>(self, rapier: T, reduced: T) -> T {
        match self {
            Backend::Rapier => rapier,
            Backend::Reduced => reduced,
        }
    }
}

/// `[bone]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoneSection {
    /// Triangle mesh of the block (STL), bone frame: top face at z = 0.
    pub mesh: PathBuf,
    /// Voxel edge (mm, ≤ 0.2).
    #[serde(default = "default_voxel")]
    pub voxel_mm: f64,
    /// Lamina thickness (mm; docs/references.md §1: 2–6).
    #[serde(default = "default_lamina")]
    pub lamina_thickness_mm: f64,
    /// Bone left above the far side of the lamina (mm; docs/references.md §1: about 1).
    #[serde(default = "default_margin")]
    pub safety_margin_mm: f64,
    /// Specific cutting energy u (J/mm³) of eq. "force × feed speed ≈ u × removal rate".
    #[serde(default)]
    pub specific_energy_j_per_mm3: Option<f64>,
    /// Friction ("walking") coefficient of the burr.
    #[serde(default)]
    pub friction_coefficient: Option<f64>,
    /// Spindle speed (rpm; the paper: 15 000).
    #[serde(default = "default_rpm")]
    pub spindle_rpm: f64,
    /// Stiffness (N/mm) of the bone against a burr that does not spin (the guard stopped the
    /// spindle): a prior, see `src/bone/contact.rs`. Default 300.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_stiffness_n_per_mm: Option<f64>,
}

fn default_voxel() -> f64 {
    0.2
}
fn default_lamina() -> f64 {
    5.0
}
fn default_margin() -> f64 {
    1.0
}
fn default_rpm() -> f64 {
    15_000.0
}

/// `[path]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PathSection {
    /// Q₁ in the bone frame (mm).
    pub q1_mm: [f64; 3],
    /// Q₂ in the bone frame (mm).
    pub q2_mm: [f64; 3],
}

/// Largest scenario file read (bytes): a scenario is a page of TOML; the bound keeps
/// `surgbench run /dev/zero` or a mistyped huge file from filling the memory.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Largest solver work of one repetition, in solver iterations (steps × substeps × PGS
/// iterations): 1500 times the paper's run (10 s at 1 kHz, 16 × 4), about an hour of CPU.
pub const MAX_SOLVER_ITERATIONS: f64 = 1e9;

/// Choices of `controller.kind`, as the file writes them.
const KINDS: &[&str] = &[
    "locked",
    "virtual_fixture",
    "virtual_fixture_feed_forward",
    "predictive_fixture",
    "imu_fusion",
    "teleoperation",
];

/// The keys of the top level and of `[robot]`, `[controller]`, `[servo]`, `[physics]`,
/// `[bone]` and `[path]`, with the range of each (see [`crate::validate`]).
pub const KEYS: &[Key] = &[
    NAME,
    DESCRIPTION,
    SEED,
    REPEATS,
    DURATION,
    RECORD,
    HAND_REPLAY,
    ROBOT_URDF,
    ROBOT_R,
    ROBOT_BIG_R,
    ROBOT_L,
    BURR,
    ROBOT_CALIBRATION,
    KIND,
    WORKSPACE,
    MAX_RATE,
    ACCEL_PSD,
    ANGULAR_PSD,
    BONE_ACCEL_PSD,
    BONE_ANGULAR_PSD,
    HORIZON,
    TREMOR_CUTOFF,
    SERVO_RATE,
    SERVO_KP,
    SERVO_KD,
    SERVO_VELOCITY_GAIN,
    SERVO_COUNTS,
    PHYSICS_RATE,
    SUBSTEPS,
    PGS,
    SOLVER,
    BONE_MESH,
    VOXEL,
    LAMINA,
    MARGIN,
    SPECIFIC_ENERGY,
    FRICTION,
    SPINDLE,
    CONTACT_STIFFNESS,
    Q1,
    Q2,
];

const NAME: Key = Key::other(
    "name",
    "—",
    Kind::Text { nonempty: true },
    "names the scenario's row in the reports",
)
.required();
const DESCRIPTION: Key = Key::other(
    "description",
    "\"\"",
    Kind::Text { nonempty: false },
    "free text (the file holds at most 1 MiB)",
);
const SEED: Key = Key::integer(
    "seed",
    "",
    "1",
    0,
    i64::MAX as i128,
    "any seed (TOML integers end at 2⁶³ − 1); repetition k runs seed + k",
)
.rule("with --seed, seed + repeats − 1 ≤ 2⁶⁴ − 1");
pub const REPEATS: Key = Key::integer(
    "repeats",
    "",
    "5",
    1,
    10_000,
    "the paper runs 5; 10 000 puts the standard error of a mean at 1 % of its sd, about 7 CPU-hours of the paper's run (2.5 s each)",
);
const DURATION: Key = Key::number(
    "duration_s",
    "s",
    "10",
    closed(0.001),
    closed(600.0),
    "the paper's pass takes 10 s; a lamina is ground in minutes; 600 s of simulation costs about 2.5 CPU-minutes at the defaults",
)
.rule("duration_s × physics.rate_hz × physics.substeps × physics.pgs_iterations ≤ 1e9 solver iterations");
const RECORD: Key = Key::other(
    "record",
    "(none)",
    Kind::OutputFile,
    "a rerun recording of the first repetition",
);
pub const HAND_REPLAY: Key = Key::other(
    "hand_replay",
    "(none)",
    Kind::File,
    "a CSV `t_s,x_mm,y_mm,z_mm` of at most 64 MiB; every row is checked at load",
)
.rule("not with teleoperation");
pub const ROBOT_CALIBRATION: Key = Key::other(
    "robot.calibration",
    "(none)",
    Kind::File,
    "a unit's identified kinematics (`surgbench experiment calibration --out FILE`), checked at load",
)
.rule("its nominal geometry equals the robot's");
pub const ROBOT_URDF: Key = Key::other(
    "robot.urdf",
    "(none)",
    Kind::File,
    "the handheld robot's URDF (`surgbench model handheld`), checked at load",
)
.rule("either robot.urdf or all of robot.r_mm, robot.R_mm, robot.L_mm");
/// The robot by geometry: twice the paper's design box (docs/references.md §2, eq. 22–23: 20 ≤ r ≤ 30,
/// 30 ≤ R ≤ 50, 40 ≤ L ≤ 60 mm) on either side.
pub const ROBOT_R: Key = Key::number(
    "robot.r_mm",
    "mm",
    "(none)",
    closed(10.0),
    closed(60.0),
    "the paper optimises 20 ≤ r ≤ 30 mm (docs/references.md §2); half and twice that box; the model is generated and cached per geometry",
);
const ROBOT_BIG_R: Key = Key::number(
    "robot.R_mm",
    "mm",
    "(none)",
    closed(15.0),
    closed(100.0),
    "the paper optimises 30 ≤ R ≤ 50 mm; the prototype's base is 100 mm across (docs/references.md §2)",
)
.rule("R − r < L (the links reach the platform)");
const ROBOT_L: Key = Key::number(
    "robot.L_mm",
    "mm",
    "(none)",
    closed(20.0),
    closed(120.0),
    "the paper optimises 40 ≤ L ≤ 60 mm; half and twice that range",
);
const BURR: Key = Key::number(
    "robot.burr_diameter_mm",
    "mm",
    "3",
    closed(0.5),
    closed(10.0),
    "laminectomy burrs are 2–6 mm; each cut scans the voxels of the burr's cube, (d / voxel)³ of them",
);
const KIND: Key = Key::other(
    "controller.kind",
    "—",
    Kind::Choice(KINDS),
    "the control laws the bench has",
)
.required()
.rule("\"teleoperation\" needs [master]; [master] and [teleop] only with it");
const WORKSPACE: Key = Key::number(
    "controller.workspace_radius_mm",
    "mm",
    "10",
    closed(0.1),
    closed(50.0),
    "docs/references.md §1: 10 mm; the mechanism's strokes end well before 50 mm, and below 0.1 mm the fixture has no room to act",
);
const MAX_RATE: Key = Key::number(
    "controller.max_rate_mm_s",
    "mm/s",
    "50",
    closed(0.1),
    closed(1000.0),
    "above the shipped drives' 23.7 mm/s; keep it above faster drives' top speed (50 throttles the 71 mm/s of handheld_geared_6.urdf: docs/scenarios.md); beyond 1 m/s the limit never acts, below 0.1 mm/s the sliders cannot follow a 2 mm/s hand",
);
const ACCEL_PSD: Key = Key::number(
    "controller.accel_psd",
    "(m/s²)²/Hz",
    "0.004",
    open(0.0),
    closed(100.0),
    "a prior 4e-4–0.04 (the tremor's acceleration over a frame); 100 trusts no model at all",
);
const ANGULAR_PSD: Key = Key::number(
    "controller.angular_accel_psd",
    "(rad/s²)²/Hz",
    "0.1",
    open(0.0),
    closed(1e4),
    "a prior 0.01–1; 1e4 trusts no model at all",
);
const BONE_ACCEL_PSD: Key = Key::number(
    "controller.bone_accel_psd",
    "(m/s²)²/Hz",
    "1e-5",
    open(0.0),
    closed(100.0),
    "a prior 1e-6–1e-3 (respiration's acceleration over a frame, docs/references.md §6); 100 trusts no model at all",
);
const BONE_ANGULAR_PSD: Key = Key::number(
    "controller.bone_angular_accel_psd",
    "(rad/s²)²/Hz",
    "0.004",
    open(0.0),
    closed(1e4),
    "a prior 4e-4–0.04; 1e4 trusts no model at all",
);
const HORIZON: Key = Key::number(
    "controller.horizon_s",
    "s",
    "0.2",
    closed(0.0),
    closed(5.0),
    "four frames at 20 Hz; a hand extrapolated for seconds is anywhere",
);
const TREMOR_CUTOFF: Key = Key::number(
    "controller.tremor_cutoff_hz",
    "Hz",
    "0",
    closed(0.0),
    closed(6.0),
    "0 = eq. 24 along the path; at 6 Hz and above the filter passes the tremor band",
);
const SERVO_RATE: Key = Key::number(
    "servo.rate_hz",
    "Hz",
    "1000",
    closed(200.0),
    closed(100_000.0),
    "docs/references.md §3: EtherCAT at 1 kHz; the teleoperation's 50 Hz velocity filter needs 200 Hz to stay well below Nyquist",
)
.rule("≤ physics.rate_hz");
const SERVO_KP: Key = Key::number(
    "servo.kp_per_s",
    "1/s",
    "150",
    closed(1.0),
    closed(5000.0),
    "150/s puts the loop's bandwidth at the drive's acceleration limit; 5000/s is far past the drives' bandwidth",
);
const SERVO_KD: Key = Key::number(
    "servo.kd",
    "",
    "0",
    closed(0.0),
    closed(10.0),
    "a dimensionless derivative gain (0 by default); a large one only amplifies the encoder's quantisation",
);
const SERVO_VELOCITY_GAIN: Key = Key::number(
    "servo.velocity_gain_n_s_m",
    "N·s/m",
    "5000",
    closed(10.0),
    closed(100_000.0),
    "the drives' inner velocity loop as a rapier motor; 20× the default is far stiffer than a ball-screw drive",
);
const SERVO_COUNTS: Key = Key::integer(
    "servo.encoder_counts_per_rev",
    "",
    "8192",
    1,
    1 << 24,
    "a 2048-line encoder read ×4; 24 bits is the finest motor encoder sold",
);
const PHYSICS_RATE: Key = Key::number(
    "physics.rate_hz",
    "Hz",
    "1000",
    closed(1000.0),
    closed(100_000.0),
    "the servo runs at 1 kHz; every step costs solver time, 100 kHz is 100× the default's",
);
const SUBSTEPS: Key = Key::integer(
    "physics.substeps",
    "",
    "8 (rapier), 2 (reduced)",
    1,
    256,
    "rapier: 8 × 4 PGS keeps every joint within 10 µm; reduced: its joints are exact, and 2 keeps the burr's path within 4.4 µm of 64 sub-steps' (BENCHMARKS.md); time grows linearly",
);
const PGS: Key = Key::integer(
    "physics.pgs_iterations",
    "",
    "4",
    1,
    64,
    "rapier's, 4 per substep (BENCHMARKS.md); time grows linearly; the reduced chain does not iterate",
);
const SOLVER: Key = Key::other(
    "physics.solver",
    "\"reduced\"",
    Kind::Choice(&["rapier", "reduced"]),
    "rapier: the mechanism's 15 impulse joints, iterated substeps × pgs_iterations times a step; reduced: its six coordinates (base and sliders), every joint exact, substeps sub-steps (BENCHMARKS.md, issue 13)",
);
pub const BONE_MESH: Key = Key::other(
    "bone.mesh",
    "—",
    Kind::File,
    "the block's STL (`surgbench model bone`), checked at load",
)
.required()
.rule("its bounding box holds at most 2e8 voxels of bone.voxel_mm");
pub const VOXEL: Key = Key::number(
    "bone.voxel_mm",
    "mm",
    "0.2",
    closed(0.1),
    closed(0.2),
    "the bench's resolution requirement is 0.2 mm; memory and time grow as 1/voxel³: at 0.1 mm the 40 × 20 × 15 mm block is 12 M voxels, 180 MB per repetition in flight (0.05 mm: 1.3 GB, 15 s to voxelize)",
)
.rule("≤ the block's smallest dimension");
pub const LAMINA: Key = Key::number(
    "bone.lamina_thickness_mm",
    "mm",
    "5",
    closed(0.5),
    closed(20.0),
    "docs/references.md §1: 2–6 mm; no lamina is thicker than 20 mm or thinner than 0.5 mm",
)
.rule("≤ the block's depth (the mesh's z extent)");
pub const MARGIN: Key = Key::number(
    "bone.safety_margin_mm",
    "mm",
    "1",
    closed(0.0),
    closed(20.0),
    "docs/references.md §1: about 1 mm of bone is left above the dura",
)
.rule("< bone.lamina_thickness_mm");
const SPECIFIC_ENERGY: Key = Key::number(
    "bone.specific_energy_j_per_mm3",
    "J/mm³",
    "0.00025",
    closed(0.0),
    closed(0.01),
    "0.25 N/mm² gives the reported 1–1.7 N; at 40× the force sits at its 10 N clamp anyway",
);
const FRICTION: Key = Key::number(
    "bone.friction_coefficient",
    "",
    "0.3",
    closed(0.0),
    closed(2.0),
    "the burr's walking force per feed force; above 2 no dry contact behaves so",
);
const SPINDLE: Key = Key::number(
    "bone.spindle_rpm",
    "rpm",
    "15000",
    closed(0.0),
    closed(100_000.0),
    "the paper: 15 000 rpm; high-speed surgical drills stop near 100 000 rpm (0 = stopped)",
);
const CONTACT_STIFFNESS: Key = Key::number(
    "bone.contact_stiffness_n_per_mm",
    "N/mm",
    "300",
    closed(100.0),
    closed(10_000.0),
    "a stopped burr's contact with the bone (a prior, 200–500 N/mm: Hertz of the 3 mm burr on bone foam at 1–10 N); softer settles too slowly (40 N / (k · 3 mm/s): 0.13 s at 100)",
);
const Q1: Key = Key::number(
    "path.q1_mm",
    "mm",
    "—",
    closed(-100.0),
    closed(100.0),
    "bone frame; a vertebra-sized block lies within 100 mm of its top face's centre",
)
.array(3)
.required();
const Q2: Key = Key::number(
    "path.q2_mm",
    "mm",
    "—",
    closed(-100.0),
    closed(100.0),
    "bone frame, as Q1",
)
.array(3)
.required()
.rule("at least 1 mm from Q1 in x, y");

/// The `[master]` keys (teleoperation).
pub const MASTER_KEYS: &[Key] = &[
    MASTER_URDF,
    MASTER_REFERENCE,
    MASTER_SOLVER,
    MASTER_SUBSTEPS,
];

const MASTER_SOLVER: Key = Key::other(
    "master.solver",
    "\"reduced\"",
    Kind::Choice(&["rapier", "reduced"]),
    "reduced: its six active joints, the couplings exact; rapier: the multibody, its double parallelogram closed by impulse joints (2 substeps × 32 PGS); the two agree within 0.2 % of a 55 mm move at equal sub-steps (tests/reduced_master.rs; BENCHMARKS.md, issue 13)",
);
const MASTER_SUBSTEPS: Key = Key::integer(
    "master.substeps",
    "",
    "8 (reduced), 2 (rapier)",
    1,
    256,
    "the motors' and cables' implicit response converges with it (first order): at 8 teleop_haptic's path errors keep within 0.006 mm of 64 sub-steps' per seed; from 32 on, in either solver, teleop_no_haptic's runs degrade (BENCHMARKS.md); time grows linearly",
);

pub const MASTER_URDF: Key = Key::other(
    "master.urdf",
    "—",
    Kind::File,
    "the master arm's URDF (`surgbench model master`), checked at load",
)
.required();
pub const MASTER_REFERENCE: Key = Key::number(
    "master.reference_deg",
    "°",
    "[0, -75, 90]",
    closed(-180.0),
    closed(180.0),
    "joint angles; Table 1 bounds each joint",
)
.array(3)
.rule("θ1 −80…80°, θ2 −120…−30°, θ3 45…135° (Table 1); the path's start must map inside the master's reach and ranges for every seed");

/// The `[teleop]` keys (teleoperation).
pub const TELEOP_KEYS: &[Key] = &[
    TELEOP_SCALE,
    TELEOP_TREMOR_FILTER,
    TELEOP_HAPTIC,
    TELEOP_STIFFNESS,
    TELEOP_DAMPING,
    TELEOP_FORCE_SCALE,
];

const TELEOP_SCALE: Key = Key::number(
    "teleop.scale",
    "",
    "3",
    closed(0.2),
    closed(10.0),
    "1:3 by default; at 1:10 the 20 mm path spans 200 mm of the master's reach",
);
const TELEOP_TREMOR_FILTER: Key = Key::number(
    "teleop.tremor_filter_hz",
    "Hz",
    "0",
    closed(0.0),
    closed(100.0),
    "0 = off; 3 Hz filters 6–12 Hz tremor; a cutoff above the tremor band filters nothing",
)
.rule("0 or 0.1 ≤ x < servo.rate_hz / 2");
const TELEOP_HAPTIC: Key = Key::other(
    "teleop.haptic",
    "true",
    Kind::Bool,
    "renders the fixture and the force feedback",
);
const TELEOP_STIFFNESS: Key = Key::number(
    "teleop.fixture_stiffness_n_m",
    "N/m",
    "1000",
    closed(0.0),
    closed(20_000.0),
    "stable up to 1000 N/m; the sweep of docs/teleoperation.md goes to 20 000 N/m, where every seed is unstable",
);
const TELEOP_DAMPING: Key = Key::number(
    "teleop.fixture_damping_n_s_m",
    "N·s/m",
    "5",
    closed(0.0),
    closed(100.0),
    "5 N·s/m against the hand's 6 (docs/teleoperation.md: passivity); 100 is 20 times the rendered default",
);
const TELEOP_FORCE_SCALE: Key = Key::number(
    "teleop.force_feedback_scale",
    "",
    "1 / teleop.scale",
    closed(0.0),
    closed(10.0),
    "power-consistent at 1 / scale; 10 turns a 1 N cut into 10 N at the hand, past the motors",
);

impl Scenario {
    /// `[robot]`: a URDF or a geometry (all three of r, R, L), never both; the geometry within
    /// its ranges and one whose links reach the platform.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn robot_problems(&self, p: &mut Problems) {
        let r = &self.robot;
        let given = [
            (ROBOT_R, r.r_mm),
            (ROBOT_BIG_R, r.big_r_mm),
            (ROBOT_L, r.l_mm),
        ];
        let any_geometry = given.iter().any(|(_, v)| v.is_some());
        if r.urdf.is_none() && !any_geometry {
            p.push(Problem::new(
                ROBOT_URDF.key,
                "(missing)",
                "given: a URDF path, or the geometry robot.r_mm, robot.R_mm, robot.L_mm",
            ));
            return;
        }
        if let (Some(u), true) = (&r.urdf, any_geometry) {
            p.push(Problem::new(
                ROBOT_URDF.key,
                format!("{:?}", u.display().to_string()),
                "not given with robot.r_mm, robot.R_mm, robot.L_mm (the geometry names the robot)",
            ));
        }
        for (k, v) in &given {
            match v {
                Some(v) => p.num(k, *v),
                None if any_geometry => p.push(Problem::new(
                    k.key,
                    "(missing)",
                    "given with the other two of robot.r_mm, robot.R_mm, robot.L_mm",
                )),
                None => {}
            }
        }
        if let (Some(sr), Some(br), Some(l)) = (r.r_mm, r.big_r_mm, r.l_mm) {
            if given.iter().all(|(k, v)| v.is_some_and(|v| k.contains(v))) {
                p.check(
                    ROBOT_BIG_R.key,
                    number(br),
                    !(br - sr >= l),
                    format!(
                        "R − r < L = {} mm (here R − r = {} mm)",
                        number(l),
                        number(br - sr)
                    ),
                );
            }
        }
    }

    /// Every problem of the scenario (empty when valid): each key's range, and the rules that
    /// link keys. The model files are checked by [`parse`].
    // The rules are written `!(a < b)` so that a NaN, reported by its key's own range, does
    // not break a rule as well.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.check(
            NAME.key,
            format!("{:?}", self.name),
            !self.name.trim().is_empty(),
            NAME.allowed(),
        );
        p.int(&REPEATS, self.repeats);
        p.num(&DURATION, self.duration_s);
        let ph = &self.physics;
        let work = self.duration_s * ph.rate_hz * ph.substeps() as f64 * ph.pgs_iterations as f64;
        let solver_in_range = PHYSICS_RATE.contains(ph.rate_hz)
            && SUBSTEPS.contains_integer(ph.substeps() as i128)
            && PGS.contains_integer(ph.pgs_iterations as i128);
        p.check(
            DURATION.key,
            format!(
                "{} (× physics.rate_hz {} × {} substeps × {} iterations = {} solver iterations)",
                number(self.duration_s),
                number(ph.rate_hz),
                ph.substeps(),
                ph.pgs_iterations,
                number(work)
            ),
            !solver_in_range || !(work > MAX_SOLVER_ITERATIONS),
            format!(
                "short enough for ≤ {} solver iterations per repetition (about an hour of CPU)",
                number(MAX_SOLVER_ITERATIONS)
            ),
        );
        self.robot_problems(&mut p);
        p.num(&BURR, self.robot.burr_diameter_mm);
        p.num(&WORKSPACE, self.controller.workspace_radius_mm);
        p.num(&ACCEL_PSD, self.controller.accel_psd);
        p.num(&ANGULAR_PSD, self.controller.angular_accel_psd);
        p.num(&BONE_ACCEL_PSD, self.controller.bone_accel_psd);
        p.num(&BONE_ANGULAR_PSD, self.controller.bone_angular_accel_psd);
        p.num(&HORIZON, self.controller.horizon_s);
        p.num(&TREMOR_CUTOFF, self.controller.tremor_cutoff_hz);
        p.num(&MAX_RATE, self.controller.max_rate_mm_s);
        let s = &self.servo;
        p.num(&SERVO_RATE, s.rate_hz);
        p.check(
            SERVO_RATE.key,
            number(s.rate_hz),
            !(s.rate_hz > ph.rate_hz),
            format!("≤ physics.rate_hz = {}", number(ph.rate_hz)),
        );
        p.num(&SERVO_KP, s.kp_per_s);
        p.num(&SERVO_KD, s.kd);
        p.num(&SERVO_VELOCITY_GAIN, s.velocity_gain_n_s_m);
        p.int(&SERVO_COUNTS, s.encoder_counts_per_rev);
        p.num(&PHYSICS_RATE, ph.rate_hz);
        p.int(&SUBSTEPS, ph.substeps() as u64);
        p.int(&PGS, ph.pgs_iterations as u64);
        let b = &self.bone;
        p.num(&VOXEL, b.voxel_mm);
        p.num(&LAMINA, b.lamina_thickness_mm);
        p.num(&MARGIN, b.safety_margin_mm);
        p.check(
            MARGIN.key,
            number(b.safety_margin_mm),
            !(b.safety_margin_mm >= b.lamina_thickness_mm),
            format!(
                "< bone.lamina_thickness_mm = {}",
                number(b.lamina_thickness_mm)
            ),
        );
        if let Some(u) = b.specific_energy_j_per_mm3 {
            p.num(&SPECIFIC_ENERGY, u);
        }
        if let Some(mu) = b.friction_coefficient {
            p.num(&FRICTION, mu);
        }
        p.num(&SPINDLE, b.spindle_rpm);
        if let Some(k) = b.contact_stiffness_n_per_mm {
            p.num(&CONTACT_STIFFNESS, k);
        }
        p.nums(&Q1, &self.path.q1_mm);
        p.nums(&Q2, &self.path.q2_mm);
        let len: f64 = (0..3)
            .map(|i| (self.path.q2_mm[i] - self.path.q1_mm[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        p.check(
            "path",
            format!("{} mm between Q1 and Q2", number(len)),
            !(len <= 1.0),
            "Q1 and Q2 at least 1 mm apart",
        );
        let across = (self.path.q2_mm[0] - self.path.q1_mm[0])
            .hypot(self.path.q2_mm[1] - self.path.q1_mm[1]);
        p.check(
            "path",
            format!("{} mm between Q1 and Q2 in x, y", number(across)),
            !(across < 1.0),
            "Q1 and Q2 at least 1 mm apart horizontally (the task frame's Z_s is the bone's up made orthogonal to the path)",
        );
        let teleop = self.controller.kind == ControllerKind::Teleoperation;
        p.check(
            "master",
            if self.master.is_some() {
                "[master]"
            } else {
                "(missing)"
            },
            teleop == self.master.is_some(),
            if teleop {
                "given: controller.kind = \"teleoperation\" needs a [master] section"
            } else {
                "left out: [master] only with controller.kind = \"teleoperation\""
            },
        );
        p.check(
            "teleop",
            "[teleop]",
            teleop || self.teleop.is_none(),
            "left out: [teleop] only with controller.kind = \"teleoperation\"",
        );
        if teleop {
            p.check(
                "respiration.amplitude_m",
                number(self.respiration.amplitude_m),
                self.respiration.amplitude_m == 0.0,
                "0 with teleoperation (the fixed-mount slave has no tracker in its loop)",
            );
            p.check(
                "hand_replay",
                self.hand_replay
                    .as_ref()
                    .map_or(String::new(), |h| format!("{:?}", h.display().to_string())),
                self.hand_replay.is_none(),
                "left out with teleoperation (not supported)",
            );
        }
        if let Some(m) = &self.master {
            p.nums(&MASTER_REFERENCE, &m.reference_deg);
            for (i, deg) in m.reference_deg.iter().enumerate() {
                let r = controller::master::JOINT_RANGES[i];
                let rad = deg.to_radians();
                p.check(
                    &format!("{}[{i}]", MASTER_REFERENCE.key),
                    number(*deg),
                    !rad.is_finite() || r.contains(rad),
                    format!(
                        "within Table 1's range of θ{}: {:.0} ≤ x ≤ {:.0}°",
                        i + 1,
                        r.min.to_degrees(),
                        r.max.to_degrees()
                    ),
                );
            }
            p.0.extend(m.capstan.problems().0);
        }
        if let Some(t) = &self.teleop {
            p.num(&TELEOP_SCALE, t.scale);
            p.num(&TELEOP_TREMOR_FILTER, t.tremor_filter_hz);
            let fc = t.tremor_filter_hz;
            p.check(
                TELEOP_TREMOR_FILTER.key,
                number(fc),
                !(fc > 0.0 && (fc < 0.1 || fc >= 0.5 * s.rate_hz)),
                format!(
                    "0 (off) or 0.1 ≤ x < {} Hz (below the Nyquist frequency of servo.rate_hz)",
                    number(0.5 * s.rate_hz)
                ),
            );
            p.num(&TELEOP_STIFFNESS, t.fixture_stiffness_n_m);
            p.num(&TELEOP_DAMPING, t.fixture_damping_n_s_m);
            if let Some(f) = t.force_feedback_scale {
                p.num(&TELEOP_FORCE_SCALE, f);
            }
        }
        p.0.extend(self.unit.problems().0);
        p.0.extend(self.registration.problems().0);
        p.0.extend(self.operator.problems().0);
        p.0.extend(self.hand.problems().0);
        p.0.extend(self.tracker.problems().0);
        p.0.extend(self.imu.problems().0);
        p.0.extend(self.guard.problems().0);
        p.0.extend(self.faults.problems().0);
        p.0.extend(self.respiration.problems().0);
        if teleop {
            self.teleop_problems(&mut p);
        }
        p
    }

    /// Teleoperation: the operator's hand-space parameters and the controller crate's own
    /// checks of the parameters the run gives it, each reported once, under the scenario key
    /// the user sets (a problem already found for that key is not repeated).
    fn teleop_problems(&self, p: &mut Problems) {
        let t = self.teleop.clone().unwrap_or_default();
        if !TELEOP_SCALE.contains(t.scale) {
            return;
        }
        let reported = |p: &Problems, key: &str| p.0.iter().any(|q| q.key == key);
        // The run scales the voluntary motion, the start offset and the dead zone by s.
        let hand = hand_space(&self.operator, t.scale);
        for q in hand.problems().0 {
            let user = match q.key.as_str() {
                "operator.speed_m_s" => Some(self.operator.speed_m_s),
                "operator.visual_threshold_m" => Some(self.operator.visual_threshold_m),
                k => (0..3)
                    .find(|i| k == format!("operator.start_offset_m[{i}]"))
                    .map(|i| self.operator.start_offset_m[i]),
            };
            if let Some(v) = user {
                if !reported(p, &q.key) {
                    let allowed = format!(
                        "{} after × teleop.scale = {} (the hand moves scale × as far: {})",
                        q.allowed,
                        number(t.scale),
                        q.value
                    );
                    p.push(Problem::new(q.key, number(v), allowed));
                }
            }
        }
        let cap = self.master.as_ref().map(|m| m.capstan).unwrap_or_default();
        for q in controller_params(&t, &self.servo, &cap).problems() {
            let key = match q.key.as_str() {
                "rate_hz" | "velocity_filter_hz" => SERVO_RATE.key,
                "scale" => TELEOP_SCALE.key,
                "tremor_filter_hz" => TELEOP_TREMOR_FILTER.key,
                "fixture_stiffness_n_m" => TELEOP_STIFFNESS.key,
                "fixture_damping_n_s_m" => TELEOP_DAMPING.key,
                "force_feedback_scale" => TELEOP_FORCE_SCALE.key,
                _ => "master.capstan.max_motor_torque_nm",
            };
            let capstan = |k: &str| k.starts_with("master.capstan");
            if !p
                .0
                .iter()
                .any(|r| r.key == key || (capstan(key) && capstan(&r.key)))
            {
                p.push(Problem::new(
                    key,
                    q.value,
                    format!("{} (teleoperation controller's {})", q.allowed, q.key),
                ));
            }
        }
    }
}

/// The operator in hand space, as the teleoperated run builds it (`teleop::run_teleop`): the
/// voluntary speed, the start offset and the visual dead zone scaled by the motion scaling s.
pub fn hand_space(op: &OperatorParams, scale: f64) -> OperatorParams {
    let mut o = op.clone();
    o.speed_m_s *= scale;
    o.start_offset_m = o.start_offset_m.map(|v| v * scale);
    o.visual_threshold_m *= scale;
    o
}

/// The teleoperation controller's parameters as the teleoperated run builds them from the
/// scenario (`run::model`).
pub fn controller_params(
    t: &TeleopSection,
    servo: &ServoSection,
    cap: &crate::actuators::capstan::CapstanParams,
) -> controller::teleop::TeleopParams {
    controller::teleop::TeleopParams {
        rate_hz: servo.rate_hz,
        scale: t.scale,
        tremor_filter_hz: (t.tremor_filter_hz > 0.0).then_some(t.tremor_filter_hz),
        fixture_stiffness_n_m: t.fixture_stiffness_n_m,
        fixture_damping_n_s_m: t.fixture_damping_n_s_m,
        force_feedback_scale: t.force_feedback_scale.unwrap_or(1.0 / t.scale),
        torque_limits_nm: [cap.joint_torque_limit_nm(); 3],
        ..controller::teleop::TeleopParams::default()
    }
}

/// Model parameters rejected in scenario `file`, as an input error listing every problem (one
/// line each, naming the file). `_section` is kept for the callers: the problems carry their
/// full keys.
pub fn param_error(file: &Path, _section: &str, e: &crate::disturbance::ParamError) -> UserError {
    UserError::input(e.lines(&file.display().to_string()))
}

/// Every key of a scenario file, in the order of the documentation: the top level, then each
/// section.
pub fn all_keys() -> Vec<&'static Key> {
    let sections: [&'static [Key]; 12] = [
        KEYS,
        crate::sources::KEYS,
        crate::disturbance::operator::KEYS,
        crate::disturbance::operator::HAND_KEYS,
        crate::sensors::tracker::KEYS,
        crate::sensors::imu::KEYS,
        crate::safety::GUARD_KEYS,
        crate::safety::faults::KEYS,
        crate::disturbance::respiration::KEYS,
        MASTER_KEYS,
        crate::actuators::capstan::KEYS,
        TELEOP_KEYS,
    ];
    sections
        .into_iter()
        .flat_map(|s: &'static [Key]| s.iter())
        .collect()
}

/// The table of every key, as Markdown (`docs/scenario_keys.md` holds it between markers).
pub fn keys_markdown() -> String {
    let mut out = String::from(
        "| key | unit | default | allowed | also | why this range |\n|---|---|---|---|---|---|\n",
    );
    for k in all_keys() {
        let cell = |s: &str| s.replace('|', "\\|");
        let required = if k.required { " (required)" } else { "" };
        out += &format!(
            "| `{}`{required} | {} | {} | {} | {} | {} |\n",
            k.key,
            cell(k.unit),
            cell(k.default),
            cell(&k.allowed()),
            cell(k.rule),
            cell(k.why)
        );
    }
    out
}

/// The stand-in of a required key in error, so that the rest of the file can still be checked:
/// the kind `teleoperation` when the file has a `[master]` or `[teleop]` section (else
/// `locked`), Q1 at the origin and Q2 10 mm along x, placeholder strings for the rest.
fn placeholder(k: &Key, doc: &toml::Table) -> toml::Value {
    use toml::Value;
    match k.key {
        "controller.kind" => {
            let teleop = doc.contains_key("master") || doc.contains_key("teleop");
            Value::String(if teleop { "teleoperation" } else { "locked" }.into())
        }
        "path.q2_mm" => Value::Array(vec![
            Value::Float(10.0),
            Value::Float(0.0),
            Value::Float(0.0),
        ]),
        _ => match k.kind {
            Kind::Number { .. } if k.len == 1 => Value::Float(0.0),
            Kind::Number { .. } => Value::Array(vec![Value::Float(0.0); k.len]),
            _ => Value::String("(invalid)".into()),
        },
    }
}

/// Reads scenario `file` (at most [`MAX_SCENARIO_BYTES`]): its text, or an error naming it.
pub fn read(file: &Path) -> Result<String, UserError> {
    if let Some(why) = unreadable(file, MAX_SCENARIO_BYTES) {
        return Err(UserError::input(format!(
            "{}: cannot read: the scenario file {why}",
            file.display()
        )));
    }
    std::fs::read_to_string(file)
        .map_err(|e| UserError::input(format!("{}: cannot read: {e}", file.display())))
}

/// Parses scenario `text` as TOML (as if read from `file`): a syntax error names the file and
/// the dotted key of the line it is on.
pub fn parse_toml(file: &Path, text: &str) -> Result<toml::Table, UserError> {
    toml::from_str(text).map_err(|e| {
        let key = e
            .span()
            .and_then(|span| key_at(text, span.start))
            .map(|k| format!("{k}: "))
            .unwrap_or_default();
        UserError::input(format!("{}: {key}{}", file.display(), e.to_string().trim()))
    })
}

/// A scenario document checked key by key: each key's type and range and the rules that link
/// keys. No model file is read here: the compile stage ([`crate::compile`]) reads them.
#[derive(Clone, Debug)]
pub struct Checked {
    /// The scenario (placeholders stand in for required keys in error).
    pub scenario: Scenario,
    /// Every problem found, in the file's order of keys (empty when valid).
    pub problems: Problems,
    structure: crate::validate::Structure,
}

impl Checked {
    /// Whether `key`'s value passed the structural checks (so that it can be checked further,
    /// e.g. as a model file).
    pub fn ok(&self, key: &str) -> bool {
        !self.structure.touches_bad(key)
    }
}

/// Checks the scenario document `doc` key by key: every problem of the file, found at once.
pub fn check(doc: toml::Table) -> Result<Checked, Problems> {
    let keys = all_keys();
    let structure = check_structure(doc, &keys, &placeholder);
    let scenario: Scenario = match toml::Value::Table(structure.table.clone()).try_into() {
        Ok(s) => s,
        Err(e) => {
            // Not reached when the key table matches the structs (a test checks it): serde's
            // own message, with the structural problems found.
            let mut p = structure.problems.clone();
            p.push(Problem::new(
                "(file)",
                "the scenario",
                e.to_string().trim().to_string(),
            ));
            return Err(p);
        }
    };
    let mut problems = structure.problems.clone();
    for q in scenario.problems().0 {
        if !structure.touches_bad(&q.key) {
            problems.push(q);
        }
    }
    Ok(Checked {
        scenario,
        problems,
        structure,
    })
}

/// The dotted key (`tracker.rate_hz`) of the TOML line holding byte `offset` of `text`: the
/// line's key under the last `[table]` header above it, or the table of a header line. `None`
/// where the line has neither (e.g. inside a multi-line array).
fn key_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = text[start..end].trim();
    // `[table]` or `[[array]]` (not a line of a multi-line array).
    let header = |l: &str| {
        let (h, rest) = l.strip_prefix('[')?.split_once(']')?;
        let rest = rest.trim_start_matches(']').trim();
        let h = h.trim_matches(|c| c == '[' || c == ' ');
        let key_char = |c: char| c.is_ascii_alphanumeric() || "_-.\" ".contains(c);
        let whole_line = rest.is_empty() || rest.starts_with('#');
        (whole_line && !h.is_empty() && h.chars().all(key_char)).then(|| h.to_string())
    };
    if line.starts_with('[') {
        return header(line);
    }
    let key = line.split_once('=')?.0.trim().trim_matches('"');
    if key.is_empty() {
        return None;
    }
    let table = text[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .and_then(header);
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::key_at;

    #[test]
    fn key_at_names_the_dotted_key_of_a_line() {
        let text = "name = \"x\"\n[tracker]\nrate_hz = \"fast\"\nq = [\n  [1.0],\n]\n[[runs]]\n";
        let at = |s: &str| key_at(text, text.find(s).unwrap());
        assert_eq!(at("name").as_deref(), Some("name"));
        assert_eq!(at("\"fast\"").as_deref(), Some("tracker.rate_hz"));
        assert_eq!(at("[tracker]").as_deref(), Some("tracker"));
        assert_eq!(at("[1.0]"), None);
        assert_eq!(at("[[runs]]").as_deref(), Some("runs"));
        assert_eq!(key_at(text, text.len()), None);
    }
}
