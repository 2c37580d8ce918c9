//! Grinding scenarios: TOML files parsed with serde (unknown keys rejected), validated as a
//! whole so that every bad key is reported at once, with the file and the key.
//!
//! Units: every field carries its unit in its name (`_mm`, `_s`, `_hz`, …). Paths to models are
//! relative to the scenario file.

use crate::disturbance::{HandImpedance, OperatorParams, RespirationParams};
use crate::output::UserError;
use crate::sensors::TrackerParams;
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
    /// The robot.
    pub robot: RobotSection,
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

/// `[master]`: the master arm M of SPEC §5 as the operator's input device.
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
    /// as 3 N; stable on every seed (from 2000 N/m on, some seeds limit-cycle: README).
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
    /// URDF of the handheld robot.
    pub urdf: PathBuf,
    /// Burr diameter (mm); the paper's grinder takes a spherical burr, 3 mm by default.
    #[serde(default = "default_burr")]
    pub burr_diameter_mm: f64,
}

fn default_burr() -> f64 {
    3.0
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
    /// Teleoperation (SPEC §5): the operator moves the master arm's handle, the robot of
    /// `[robot]` is the slave on a fixed mount; needs `[master]` and `[teleop]`.
    Teleoperation,
}

/// `[controller]`
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// The law.
    pub kind: ControllerKind,
    /// Compensation workspace radius (mm; SPEC §1: 10).
    #[serde(default = "default_ws")]
    pub workspace_radius_mm: f64,
    /// Slider command rate limit (mm/s).
    #[serde(default = "default_rate")]
    pub max_rate_mm_s: f64,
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
    /// Servo (position-loop) rate (Hz; SPEC §3: EtherCAT at 1000 Hz).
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
    /// rapier substeps (`num_solver_iterations`).
    pub substeps: usize,
    /// PGS iterations per substep (`num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
}

impl Default for PhysicsSection {
    fn default() -> Self {
        // 16 × 4 keeps every loop closed within 10 µm through a whole grinding run (4 × 4:
        // 44 µm at the cutting-force peaks, though 21× faster than real time); see BENCHMARKS.md.
        PhysicsSection {
            rate_hz: 1000.0,
            substeps: 16,
            pgs_iterations: 4,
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
    /// Lamina thickness (mm; SPEC §1: 2–6).
    #[serde(default = "default_lamina")]
    pub lamina_thickness_mm: f64,
    /// Bone left above the far side of the lamina (mm; SPEC §1: about 1).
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

/// A loaded scenario with the paths resolved against its file.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    /// The file it came from.
    pub file: PathBuf,
    /// The scenario text as read (recorded with every run).
    pub text: String,
    /// The parsed, validated scenario.
    pub scenario: Scenario,
    /// The robot URDF, resolved.
    pub urdf_path: PathBuf,
    /// The bone mesh, resolved.
    pub bone_mesh_path: PathBuf,
    /// The master arm's URDF, resolved (teleoperation only).
    pub master_urdf_path: Option<PathBuf>,
    /// The hand trajectory to replay, loaded.
    pub hand_replay: Option<crate::disturbance::Replay>,
}

/// Collects validation messages as `key: message`.
#[derive(Default)]
struct Problems(Vec<String>);

impl Problems {
    fn finite_positive(&mut self, key: &str, v: f64) {
        if !v.is_finite() {
            self.0
                .push(format!("{key}: must be a finite number (got {v})"));
        } else if v <= 0.0 {
            self.0.push(format!("{key}: must be positive (got {v})"));
        }
    }
    fn finite_non_negative(&mut self, key: &str, v: f64) {
        if !v.is_finite() {
            self.0
                .push(format!("{key}: must be a finite number (got {v})"));
        } else if v < 0.0 {
            self.0
                .push(format!("{key}: must not be negative (got {v})"));
        }
    }
    fn finite(&mut self, key: &str, v: &[f64]) {
        if v.iter().any(|x| !x.is_finite()) {
            self.0
                .push(format!("{key}: must be finite numbers (got {v:?})"));
        }
    }
    fn check(&mut self, key: &str, ok: bool, msg: &str) {
        if !ok {
            self.0.push(format!("{key}: {msg}"));
        }
    }
}

impl Scenario {
    /// Every problem of the scenario, as `key: message` lines (empty when valid).
    pub fn problems(&self) -> Vec<String> {
        let mut p = Problems::default();
        p.check("name", !self.name.trim().is_empty(), "must not be empty");
        p.check("repeats", self.repeats >= 1, "must be at least 1");
        p.finite_positive("duration_s", self.duration_s);
        p.finite_positive("robot.burr_diameter_mm", self.robot.burr_diameter_mm);
        p.finite_positive(
            "controller.workspace_radius_mm",
            self.controller.workspace_radius_mm,
        );
        p.finite_positive("controller.max_rate_mm_s", self.controller.max_rate_mm_s);
        let s = &self.servo;
        p.finite_positive("servo.rate_hz", s.rate_hz);
        p.finite_positive("servo.kp_per_s", s.kp_per_s);
        p.finite_positive("servo.velocity_gain_n_s_m", s.velocity_gain_n_s_m);
        p.finite_non_negative("servo.kd", s.kd);
        p.check(
            "servo.encoder_counts_per_rev",
            s.encoder_counts_per_rev > 0,
            "must be positive",
        );
        let ph = &self.physics;
        p.finite_positive("physics.rate_hz", ph.rate_hz);
        p.check(
            "physics.rate_hz",
            ph.rate_hz.is_nan() || ph.rate_hz >= 1000.0,
            "must be at least 1000 Hz (the servo runs at 1 kHz)",
        );
        p.check(
            "servo.rate_hz",
            s.rate_hz.is_nan() || s.rate_hz <= ph.rate_hz,
            "must not exceed physics.rate_hz",
        );
        p.check("physics.substeps", ph.substeps >= 1, "must be at least 1");
        p.check(
            "physics.pgs_iterations",
            ph.pgs_iterations >= 1,
            "must be at least 1",
        );
        let b = &self.bone;
        p.finite_positive("bone.voxel_mm", b.voxel_mm);
        p.check(
            "bone.voxel_mm",
            b.voxel_mm.is_nan() || b.voxel_mm <= 0.2,
            "must be at most 0.2 mm",
        );
        p.finite_positive("bone.lamina_thickness_mm", b.lamina_thickness_mm);
        p.finite_non_negative("bone.safety_margin_mm", b.safety_margin_mm);
        p.check(
            "bone.safety_margin_mm",
            b.safety_margin_mm.is_nan() || b.safety_margin_mm < b.lamina_thickness_mm,
            "must be smaller than bone.lamina_thickness_mm",
        );
        if let Some(u) = b.specific_energy_j_per_mm3 {
            p.finite_non_negative("bone.specific_energy_j_per_mm3", u);
        }
        if let Some(mu) = b.friction_coefficient {
            p.finite_non_negative("bone.friction_coefficient", mu);
        }
        p.finite_non_negative("bone.spindle_rpm", b.spindle_rpm);
        p.finite("path.q1_mm", &self.path.q1_mm);
        p.finite("path.q2_mm", &self.path.q2_mm);
        let len: f64 = (0..3)
            .map(|i| (self.path.q2_mm[i] - self.path.q1_mm[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        p.check("path", len > 1.0, "Q1 and Q2 must be at least 1 mm apart");
        let teleop = self.controller.kind == ControllerKind::Teleoperation;
        p.check(
            "master",
            teleop == self.master.is_some(),
            if teleop {
                "controller.kind = \"teleoperation\" needs a [master] section"
            } else {
                "only with controller.kind = \"teleoperation\""
            },
        );
        p.check(
            "teleop",
            teleop || self.teleop.is_none(),
            "only with controller.kind = \"teleoperation\"",
        );
        if teleop {
            p.check(
                "respiration.amplitude_m",
                self.respiration.amplitude_m == 0.0,
                "must be 0 with teleoperation (the fixed-mount slave has no tracker in its loop)",
            );
            p.check(
                "hand_replay",
                self.hand_replay.is_none(),
                "not supported with teleoperation",
            );
        }
        if let Some(m) = &self.master {
            p.finite("master.reference_deg", &m.reference_deg);
            for (i, deg) in m.reference_deg.iter().enumerate() {
                let r = controller::master::JOINT_RANGES[i];
                let rad = deg.to_radians();
                if rad.is_finite() && !r.contains(rad) {
                    p.0.push(format!(
                        "master.reference_deg: θ{} = {deg}° is outside Table 1's range {:.0}…{:.0}°",
                        i + 1,
                        r.min.to_degrees(),
                        r.max.to_degrees()
                    ));
                }
            }
            for e in m.capstan.problems() {
                p.0.push(format!("master.capstan.{e}"));
            }
        }
        if let Some(t) = &self.teleop {
            p.finite_positive("teleop.scale", t.scale);
            p.finite_non_negative("teleop.tremor_filter_hz", t.tremor_filter_hz);
            p.check(
                "teleop.tremor_filter_hz",
                t.tremor_filter_hz.is_nan() || t.tremor_filter_hz < 0.5 * self.servo.rate_hz,
                "must be below the Nyquist frequency of servo.rate_hz",
            );
            p.finite_non_negative("teleop.fixture_stiffness_n_m", t.fixture_stiffness_n_m);
            p.finite_non_negative("teleop.fixture_damping_n_s_m", t.fixture_damping_n_s_m);
            if let Some(f) = t.force_feedback_scale {
                p.finite_non_negative("teleop.force_feedback_scale", f);
            }
        }
        let mut out = p.0;
        let sections = [
            ("operator", self.operator.validate()),
            ("hand", self.hand.validate()),
            ("tracker", self.tracker.validate()),
            ("respiration", self.respiration.validate()),
        ];
        for (section, result) in sections {
            if let Err(e) = result {
                out.push(param_problem(section, &e));
            }
        }
        out
    }
}

/// A model parameter's error as a `section.field: reason` problem line.
fn param_problem(section: &str, e: &crate::disturbance::ParamError) -> String {
    format!("{section}.{}: {}", e.field, e.reason)
}

/// A model parameter's error in `[section]` of scenario `file`, as an input error naming the
/// file and the key.
pub fn param_error(file: &Path, section: &str, e: &crate::disturbance::ParamError) -> UserError {
    UserError::input(format!("{}: {}", file.display(), param_problem(section, e)))
}

/// Reads, parses and validates a scenario file. Every error names the file; validation errors
/// are all reported together, one per line, each with its key.
pub fn load(file: &Path) -> Result<LoadedScenario, UserError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| UserError::input(format!("{}: cannot read: {e}", file.display())))?;
    parse(file, text)
}

/// Parses and validates scenario `text` as if read from `file`.
pub fn parse(file: &Path, text: String) -> Result<LoadedScenario, UserError> {
    let scenario: Scenario = toml::from_str(&text).map_err(|e| {
        let key = e
            .span()
            .and_then(|span| key_at(&text, span.start))
            .map(|k| format!("{k}: "))
            .unwrap_or_default();
        UserError::input(format!("{}: {key}{}", file.display(), e.to_string().trim()))
    })?;
    let mut problems = scenario.problems();
    let dir = file.parent().unwrap_or(Path::new("."));
    let urdf_path = dir.join(&scenario.robot.urdf);
    let bone_mesh_path = dir.join(&scenario.bone.mesh);
    for (key, p) in [("robot.urdf", &urdf_path), ("bone.mesh", &bone_mesh_path)] {
        if !p.is_file() {
            problems.push(format!("{key}: file {} does not exist", p.display()));
        }
    }
    // The model files' content too, so that a broken URDF or mesh fails here, before any
    // run or calibration starts (the messages name the model file and where in it).
    if urdf_path.is_file() {
        if let Err(e) = check_urdf(&urdf_path) {
            problems.push(format!("robot.urdf: {e}"));
        }
    }
    if bone_mesh_path.is_file() {
        if let Err(e) = crate::mesh::read_stl(&bone_mesh_path) {
            problems.push(format!("bone.mesh: {e}"));
        }
    }
    let master_urdf_path = scenario.master.as_ref().map(|m| dir.join(&m.urdf));
    if let Some(p) = &master_urdf_path {
        if !p.is_file() {
            problems.push(format!("master.urdf: file {} does not exist", p.display()));
        } else if let Err(e) = crate::models::master_geometry_of(p) {
            problems.push(format!("master.urdf: {e}"));
        }
    }
    let hand_replay = match &scenario.hand_replay {
        Some(p) => match crate::disturbance::Replay::from_csv_file(dir.join(p)) {
            Ok(r) => Some(r),
            Err(e) => {
                problems.push(format!("hand_replay: {e}"));
                None
            }
        },
        None => None,
    };
    if !problems.is_empty() {
        let lines: Vec<String> = problems
            .iter()
            .map(|m| format!("{}: {m}", file.display()))
            .collect();
        return Err(UserError::input(lines.join("\n")));
    }
    Ok(LoadedScenario {
        file: file.to_path_buf(),
        text,
        scenario,
        urdf_path,
        bone_mesh_path,
        master_urdf_path,
        hand_replay,
    })
}

/// Checks that `urdf` is a handheld-robot URDF the simulation can load: well-formed, its meshes
/// present, its `surgbench:geometry` valid and a `surgbench:actuator` for the sliders.
fn check_urdf(urdf: &Path) -> Result<(), String> {
    let (_, ext) = crate::models::load_urdf(urdf).map_err(|e| e.to_string())?;
    crate::models::handheld_geometry_of(urdf).map_err(|e| e.to_string())?;
    if ext.actuators.is_empty() {
        return Err(format!(
            "{}: the URDF has no surgbench:actuator for the sliders",
            urdf.display()
        ));
    }
    Ok(())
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
