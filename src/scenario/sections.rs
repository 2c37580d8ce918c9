//! The scenario file's types: the whole file ([`Scenario`]) and the sections that configure
//! the run as a whole or the parts the schema may not import (the world, the bone, the
//! models): the other sections' types live beside their components (`sensors::TrackerParams`,
//! `disturbance::OperatorParams`, …).

use crate::disturbance::{HandImpedance, OperatorParams, RespirationParams};
use crate::sensors::TrackerParams;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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
    /// The anatomy (a segmented vertebra): the bone's voxels and tissues, and the critical
    /// structures whose surface is the safety boundary. Without it the bone is the block and
    /// the boundary a plane under it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anatomy: Option<AnatomySection>,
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
    /// The slave grinder's force sensor (teleoperated runs).
    #[serde(default)]
    pub force_sensor: crate::sensors::force::ForceSensorParams,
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
    /// rapier's default: 2 substeps × 32 PGS (`MasterWorld::rapier_settings`).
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

pub use crate::actuators::servo::ServoSection;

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
    Rapier,
    /// The chain in its own coordinates (`world::reduced::ReducedChain`): the base's translation
    /// and the three sliders, Kane's equations, the joints exact; `substeps` sub-steps, no
    /// iterations. The default, as in a scenario (`physics.solver`, `master.solver`).
    #[default]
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

/// `[anatomy]`: a segmented bone. The bone is `bone.mesh`'s voxels with a cortical shell
/// (`cortical_shell_mm`), or a label volume's (`volume` or `slices`); the critical structures
/// are `critical_mesh`, or the volume's `critical_labels`. Frames: the files are in the bone
/// frame (m for meshes; a volume's affine in its header's unit).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AnatomySection {
    /// A labelled NIfTI volume (`.nii`, `.nii.gz`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume: Option<PathBuf>,
    /// A folder of 8-bit grey PNG slices (AMBF's stack), grey value = label.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slices: Option<PathBuf>,
    /// The slice stack's whole extent along its columns, rows and slices (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slices_size_mm: Option<[f64; 3]>,
    /// The critical structures' closed surface (STL or OBJ, m, bone frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critical_mesh: Option<PathBuf>,
    /// The volume's label of cortical bone.
    #[serde(default = "default_cortical_label")]
    pub cortical_label: u8,
    /// The volume's label of cancellous bone.
    #[serde(default = "default_cancellous_label")]
    pub cancellous_label: u8,
    /// The volume's labels of critical structures (0 = none).
    #[serde(default = "default_critical_labels")]
    pub critical_labels: [u8; 2],
    /// Cortical shell over the mesh's bone (mm).
    #[serde(default = "default_shell")]
    pub cortical_shell_mm: f64,
    /// Cortical bone's specific cutting energy over cancellous bone's.
    #[serde(default = "default_energy_ratio")]
    pub cortical_energy_ratio: f64,
}

impl AnatomySection {
    /// The critical structures' labels, 0 (none) left out.
    pub fn critical(&self) -> Vec<u8> {
        self.critical_labels
            .iter()
            .copied()
            .filter(|&l| l != 0)
            .collect()
    }
}

fn default_cortical_label() -> u8 {
    1
}
fn default_cancellous_label() -> u8 {
    2
}
fn default_critical_labels() -> [u8; 2] {
    [3, 4]
}
fn default_shell() -> f64 {
    0.4
}
fn default_energy_ratio() -> f64 {
    1.87
}

/// `[path]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PathSection {
    /// Q₁ in the bone frame (mm).
    pub q1_mm: [f64; 3],
    /// Q₂ in the bone frame (mm).
    pub q2_mm: [f64; 3],
    /// A plan file listing the points between Q₁ and Q₂ (`path.plan`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<PathBuf>,
}
