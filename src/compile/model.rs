//! The model of a run: a scenario compiled once (as MuJoCo's `mjModel`), read-only and shared
//! by every repetition. Each repetition builds its own data from it (`run::tick::RunState`,
//! MuJoCo's `mjData`): worlds, sensor, controller and accumulator state.

use super::files::{planned_path, task_frame, teleop_mapping, LoadedScenario};
use crate::actuators::capstan::CapstanParams;
use crate::actuators::slider::{DriveParams, DriveTrain};
use crate::bone::{Bone, BoneConfig, CuttingModel};
use crate::disturbance::OperatorParams;
use crate::output::UserError;
use crate::scenario::{controller_params, hand_space, ControllerKind};
use crate::sensors::Encoder;
use crate::sources::unit::{BuiltGeometry, Deviations};
use crate::world::{SolverSettings, Urdf};
use controller::asbuilt::AsBuilt;
use controller::fixture::{CommandLimits, Kinematics, PlannedPath, ToolModel};
use controller::handheld::HandheldGeometry;
use controller::master::MasterGeometry;
use controller::teleop::{TeleopMapping, TeleopParams};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::path::Path;

/// Time (s) before the measured pass of a teleoperated run during which the slave moves from
/// its home to the path start with the bone out of reach (the surgeon positioning the tool);
/// not measured.
pub const POSITIONING_S: f64 = 0.5;

/// A part that runs every `n`-th physics step (its rate is the physics rate over `n`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Every(pub usize);

impl Every {
    /// The divider of `rate_hz` from `physics_hz` (at least 1: a part runs at most once a step).
    pub fn of(rate_hz: f64, physics_hz: f64) -> Every {
        Every((physics_hz / rate_hz).round().max(1.0) as usize)
    }

    /// Whether the part runs at physics step `k`.
    pub fn due(&self, k: usize) -> bool {
        k.is_multiple_of(self.0)
    }
}

/// The rates at which the parts of the tick run, declared in one place.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// Physics rate (Hz): the plant, the operator, the observers.
    pub physics_hz: f64,
    /// Physics step (s).
    pub dt: f64,
    /// Controller and servo (position loops) tick: every n-th physics step.
    pub servo: Every,
    /// The tracker's frame rate (Hz; handheld runs): the compiled tracker's
    /// ([`Parts::tracker`]). The tracker keeps its own clock (frame times, latency, dropouts)
    /// and is stepped at the physics rate; a sample delivered between two controller ticks
    /// waits for the next.
    pub tracker_hz: Option<f64>,
    /// Unmeasured steps before the pass (the teleoperated positioning phase; 0 handheld).
    pub pre_steps: usize,
    /// Measured steps.
    pub steps: usize,
}

impl Rates {
    /// Every step of a repetition, positioning included.
    pub fn total_steps(&self) -> usize {
        self.pre_steps + self.steps
    }

    /// The controller tick's period (s).
    pub fn servo_dt(&self) -> f64 {
        self.dt * self.servo.0 as f64
    }
}

/// The master arm's part of a teleoperated model (docs/references.md §5).
#[derive(Clone, Debug)]
pub struct TeleopModel {
    /// The master's URDF, read once.
    pub urdf: Urdf,
    /// Its D-H geometry (from the file's `surgbench:geometry`).
    pub geometry: MasterGeometry,
    /// Master base frame → slave world: the reference configuration maps to the path's middle.
    pub mapping: TeleopMapping,
    /// The control law's parameters.
    pub params: TeleopParams,
    /// Render the haptic fixture and the force feedback.
    pub haptic: bool,
    /// The capstan drives of J1–J3.
    pub capstan: CapstanParams,
    /// How the master's world is integrated (`[master] solver`, `substeps`).
    pub solver: SolverSettings,
    /// The operator in hand space: voluntary motion, start offset and visual dead zone
    /// scaled by s (drift and tremor keep their physical amplitudes).
    pub operator: OperatorParams,
    /// Hand space → master frame: where the hand is when the slave's burr is at Q₁ …
    pub hand_origin: Vector3<f64>,
    /// … and the task axes in the master frame.
    pub hand_rotation: UnitQuaternion<f64>,
}

impl TeleopModel {
    /// Resolution of the wrist's joint encoders (rad per count): the capstans' encoder
    /// (`encoder_counts_per_rev`, 4096 lines ×4) read at the joint, with no reduction (a model
    /// choice: docs/references.md gives no figure for the wrist); 0.38 mrad.
    pub fn wrist_encoder_resolution_rad(&self) -> f64 {
        std::f64::consts::TAU / self.capstan.encoder_counts_per_rev as f64
    }
}

/// What controls the robot.
#[derive(Clone, Debug)]
pub enum Mode {
    /// The handheld robot H in the surgeon's hand, under one of the fixture laws.
    Handheld(ControllerKind),
    /// H on a fixed mount as the slave of the master arm M.
    Teleop(Box<TeleopModel>),
}

/// The parameters of every part of a run, compiled from their scenario sections (the ideal
/// world applied): what the run reads instead of the scenario.
#[derive(Clone, Debug)]
pub struct Parts {
    /// The simulated surgeon (task space; a teleoperated run uses [`TeleopModel::operator`]).
    pub operator: crate::disturbance::OperatorParams,
    /// A recorded hand trajectory replayed instead of the operator model.
    pub replay: Option<crate::disturbance::Replay>,
    /// The surgeon's grip.
    pub hand: crate::disturbance::HandImpedance,
    /// The bone's respiratory motion.
    pub respiration: crate::disturbance::RespirationParams,
    /// The pivot calibration's and the probe registration's errors.
    pub registration: crate::sources::RegistrationSection,
    /// The unit as built (its compliance and play, its seed).
    pub unit: crate::sources::UnitSection,
    /// The optical tracker (its frame rate is [`Rates::tracker_hz`]).
    pub tracker: crate::sensors::TrackerParams,
    /// The handle's IMU.
    pub imu: crate::sensors::imu::ImuParams,
    /// The slave grinder's force sensor (teleoperated runs).
    pub force_sensor: crate::sensors::force::ForceSensorParams,
    /// The safety guard.
    pub guard: crate::safety::GuardSection,
    /// Injected faults.
    pub faults: crate::safety::faults::FaultsSection,
    /// Simulated time of a repetition (s; the faults' occurrences are drawn over it).
    pub duration_s: f64,
    /// The slider position loops' gains: kp (1/s) and kd.
    pub servo_kp_per_s: f64,
    /// See [`Parts::servo_kp_per_s`].
    pub servo_kd: f64,
    /// The estimator laws' tremor cut-off (Hz; 0 = none); their prediction horizon is
    /// [`Parts::estimator`]'s `max_horizon_s`.
    pub tremor_cutoff_hz: f64,
    /// What the estimators assume of their sensors.
    pub estimator: controller::estimator::EstimatorParams,
}

/// A scenario compiled once: every model file parsed, the bone voxelized, every derived
/// quantity computed.
#[derive(Clone, Debug)]
pub struct Model {
    /// The scenario as loaded: provenance for the recorder's static content and the reports.
    /// A run never reads it ([`Model::parts`] and the fields below are what it reads).
    loaded: LoadedScenario,
    /// The scenario's name.
    pub name: String,
    /// The robot's URDF file (named in the errors of building its world).
    pub robot_urdf: std::path::PathBuf,
    /// Every part's parameters.
    pub parts: Parts,
    /// The handheld robot's URDF, read once.
    pub robot: Urdf,
    /// Its geometry (from the file's `surgbench:geometry`).
    pub geometry: HandheldGeometry,
    /// The slider drives (URDF actuator + `[servo] velocity_gain_n_s_m`).
    pub drive: DriveParams,
    /// The slider encoders.
    pub encoder: Encoder,
    /// The slave world's solver settings (`[physics]`).
    pub solver: SolverSettings,
    /// The bone block, intact (cloned by every repetition).
    pub bone: Bone,
    /// How far the plan puts the safety boundary's plane below the planned path's midpoint
    /// (m): the path's planned depth and the lamina's planned thickness less the safety margin.
    /// The bone as simulated (`bone`) and the path on it (`path`) are the truth the metrics
    /// judge; the guard knows only this figure and the path as registered.
    pub planned_boundary_below_path_m: f64,
    /// The tracker unit's bias field (`tracker.unit_seed`: the same unit in every repetition,
    /// so built once; cloned by each); `None` in a teleoperated model (no tracker) or when
    /// `[tracker]` is invalid (the repetition's tracker then reports it).
    pub tracker_bias: Option<crate::sensors::bias::BiasField>,
    /// The cutting model.
    pub cutting: CuttingModel,
    /// Stiffness (N/m) of the bone's contact with a stopped burr (`src/bone/contact.rs`).
    pub contact_stiffness_n_per_m: f64,
    /// Whether the spindle turns.
    pub spindle_on: bool,
    /// The planned path Q₁Q₂ (bone frame, m).
    pub path: PlannedPath,
    /// |Q₁Q₂| (m).
    pub path_len_m: f64,
    /// The task frame S in the bone frame.
    pub task_in_bone: Isometry3<f64>,
    /// Burr radius (m).
    pub burr_radius_m: f64,
    /// Workspace and rate limits of every command.
    pub limits: CommandLimits,
    /// The parts' rates.
    pub rates: Rates,
    /// The path samples a repetition implies: the steps the intended motion takes to cover
    /// Q₁Q₂ at the operator's speed (every measured step when a replayed hand sets the pace),
    /// at most the measured steps ([`super::Samples::path_expected`]).
    pub path_samples_expected: usize,
    /// Handheld or teleoperated.
    pub mode: Mode,
    /// The unit's parts as built, when they deviate (the world is built from them).
    pub built: Option<BuiltGeometry>,
    /// The unit's true kinematics (the nominal ones for an exact unit).
    pub truth: AsBuilt,
    /// The kinematics the controller assumes: nominal, or identified (`robot.calibration`).
    pub kinematics: Kinematics,
    /// The interference check of the robot's links (shared by the repetitions).
    pub interference: std::sync::Arc<crate::world::interference::Interference>,
}

impl Model {
    /// Compiles a loaded scenario: reads the URDF(s) and the bone mesh once and voxelizes the
    /// bone. Errors name the scenario file, the key and the model file.
    pub fn compile(s: &LoadedScenario) -> Result<Model, UserError> {
        let mut effective = s.clone();
        super::files::apply_world(&mut effective.scenario);
        let s = &effective;
        let sc = &s.scenario;
        let robot = Urdf::load(&s.urdf_path)
            .map_err(|e| model_error(&s.file, "robot.urdf", &s.urdf_path, e))?;
        let urdf_error =
            |e: String| model_error(&s.file, "robot.urdf", &s.urdf_path, UserError::input(e));
        let geometry = crate::models::handheld_geometry_from(
            &robot.extensions,
            &s.urdf_path.display().to_string(),
        )
        .map_err(|e| urdf_error(e.to_string()))?;
        // The tool-side marker sits on the grinder's link; a robot without one cannot be read
        // so (and is not silently read from the base instead).
        if s.master_urdf_path.is_none()
            && sc.tracker.record == crate::sensors::tracker::RecordReading::ToolMarker
            && !robot.robot.links.iter().any(|l| l.name == "tool")
        {
            return Err(UserError::input(format!(
                "{}: tracker.record = \"tool_marker\": the robot {} has no link named `tool` (the grinder) to carry the marker; name the grinder's link `tool`, or set tracker.record = \"base_and_fk\"",
                s.file.display(),
                s.urdf_path.display()
            )));
        }
        // The drives are the user's URDF's (a unit as built deviates in its parts, not in its
        // motors; its generated model below carries the shipped drives).
        let actuator = robot.extensions.actuators.first().cloned().ok_or_else(|| {
            urdf_error("the URDF has no surgbench:actuator for the sliders".into())
        })?;
        // The unit as built: its own model, generated into the cache.
        let built = sc.unit.has_deviations().then(|| BuiltGeometry {
            nominal: geometry,
            dev: Deviations::draw(&sc.unit),
        });
        let robot = match &built {
            None => robot,
            Some(b) => {
                let unit = format!("unit{}", sc.unit.seed);
                let path = crate::models::cache::cached_unit_model(b, &unit).map_err(|e| {
                    UserError::input(format!(
                        "{}: unit: the unit as built cannot be generated: {e}",
                        s.file.display()
                    ))
                })?;
                Urdf::load(&path).map_err(|e| model_error(&s.file, "unit", &path, e))?
            }
        };
        let interference = std::sync::Arc::new(
            crate::world::interference::Interference::from_urdf(&robot)
                .map_err(|e| model_error(&s.file, "robot.urdf", &s.urdf_path, e))?,
        );
        let truth = built.map_or_else(|| AsBuilt::nominal(&geometry), |b| b.kinematics());
        let kinematics = s
            .calibration
            .map_or(Kinematics::Nominal(geometry), Kinematics::Identified);
        let servo = &sc.servo;
        let drive = DriveParams::from_actuator(&actuator, servo.velocity_gain_n_s_m);
        let encoder = Encoder {
            counts_per_rev: servo.encoder_counts_per_rev,
            gear_ratio: actuator.gear_ratio,
            lead_m: actuator.lead_m,
        };
        let solver = SolverSettings {
            rate_hz: sc.physics.rate_hz,
            substeps: sc.physics.substeps(),
            pgs_iterations: sc.physics.pgs_iterations,
            backend: sc.physics.solver,
            ..SolverSettings::default()
        };
        let path = planned_path(s);
        let path_len_m = path.length();
        let task_in_bone = task_frame(&path);
        let limits = CommandLimits {
            workspace_radius_m: sc.controller.workspace_radius_mm * 1e-3,
            max_rate_m_s: sc.controller.max_rate_mm_s * 1e-3,
        };
        let dt = 1.0 / sc.physics.rate_hz;
        let teleop = sc.controller.kind == ControllerKind::Teleoperation;
        // The tracker's frames at the declared rate (the tracker keeps its own frame clock:
        // latency, jitter, dropouts).
        let mut tracker = sc.tracker.clone();
        let rates = Rates {
            physics_hz: sc.physics.rate_hz,
            dt,
            servo: Every::of(servo.rate_hz, sc.physics.rate_hz),
            tracker_hz: (!teleop).then_some(sc.tracker.rate_hz),
            pre_steps: if teleop {
                (POSITIONING_S / dt).round() as usize
            } else {
                0
            },
            steps: (sc.duration_s / dt).round() as usize,
        };
        let speed = sc.operator.speed_m_s;
        let path_samples_expected = if s.hand_replay.is_none() && speed > 0.0 {
            ((path_len_m / speed * rates.physics_hz).floor() as usize).min(rates.steps)
        } else {
            rates.steps
        };
        let mode = if teleop {
            Mode::Teleop(Box::new(teleop_model(s, &path, &task_in_bone)?))
        } else {
            Mode::Handheld(sc.controller.kind)
        };
        if let Some(hz) = rates.tracker_hz {
            tracker.rate_hz = hz;
        }
        let parts = Parts {
            operator: sc.operator.clone(),
            replay: s.hand_replay.clone(),
            hand: sc.hand,
            respiration: sc.respiration.clone(),
            registration: sc.registration.clone(),
            unit: sc.unit.clone(),
            tracker,
            imu: sc.imu.clone(),
            force_sensor: sc.force_sensor.clone(),
            guard: sc.guard.clone(),
            faults: sc.faults.clone(),
            duration_s: sc.duration_s,
            servo_kp_per_s: servo.kp_per_s,
            servo_kd: servo.kd,
            tremor_cutoff_hz: sc.controller.tremor_cutoff_hz,
            estimator: estimator_params(sc),
        };
        let mut bone = voxelize_bone(s)?;
        if let Some(surface) = safety_surface(s)? {
            bone.set_safety_surface(surface);
        }
        Ok(Model {
            loaded: s.clone(),
            name: sc.name.clone(),
            robot_urdf: s.urdf_path.clone(),
            parts,
            robot,
            geometry,
            drive,
            encoder,
            solver,
            // The block is built as planned; the plan keeps its own copy of the figure.
            planned_boundary_below_path_m: nalgebra::center(&path.q1, &path.q2).z
                - bone.boundary_z(),
            bone,
            // (A teleoperated run has no tracker.)
            tracker_bias: (!teleop && sc.tracker.validate().is_ok())
                .then(|| sc.tracker.bias_field()),
            cutting: cutting_model(s),
            contact_stiffness_n_per_m: sc
                .bone
                .contact_stiffness_n_per_mm
                .map_or(crate::bone::DEFAULT_CONTACT_STIFFNESS_N_PER_M, |k| k * 1e3),
            spindle_on: sc.bone.spindle_rpm > 0.0,
            path,
            path_len_m,
            task_in_bone,
            burr_radius_m: 0.5 * sc.robot.burr_diameter_mm * 1e-3,
            limits,
            rates,
            path_samples_expected,
            mode,
            built,
            truth,
            kinematics,
            interference,
        })
    }

    /// The scenario's tracker unit (its bias field, when the scenario has one) with its frames'
    /// noise, dropouts and latency from stream `seed`.
    pub fn tracker(
        &self,
        seed: u64,
    ) -> Result<crate::sensors::Tracker, crate::disturbance::ParamError> {
        let params = self.parts.tracker.clone();
        match &self.tracker_bias {
            Some(bias) => crate::sensors::Tracker::with_bias(params, seed, bias.clone()),
            None => crate::sensors::Tracker::new(params, seed),
        }
    }

    /// The drive train of the unit after the homing of stream `homing_seed`: its screws' lead
    /// errors, its lost motion and where that homing left the encoders' zeros.
    pub fn drive_train(&self, homing_seed: u64) -> DriveTrain {
        let u = &self.parts.unit;
        DriveTrain::new(
            crate::sources::unit::lead_errors(u),
            u.lost_motion_m(self.encoder.lead_m),
            crate::sources::unit::homing_offsets(u, homing_seed),
        )
    }

    /// What the controller believes of the tool in a trial whose pivot calibration errs by
    /// `pivot_error` (base frame, m) on a robot with drive train `train`: its kinematics, and
    /// the offset the calibration measures at home, the unit's true burr there (unloaded, the
    /// sliders where the train puts them for the home readings) less the kinematics' plus the
    /// error.
    pub fn tool_model(&self, pivot_error: &Vector3<f64>, train: &DriveTrain) -> ToolModel {
        let q = controller::fixture::home_q(&self.geometry);
        let mut offset = *pivot_error;
        if self.built.is_some()
            || self.kinematics != Kinematics::Nominal(self.geometry)
            || !train.is_exact()
        {
            let s = train.slider_positions(&q);
            if let (Ok(t), Ok(m)) = (self.truth.fk(&s), self.kinematics.fk(&q)) {
                offset += t - m;
            }
        }
        ToolModel {
            kinematics: self.kinematics,
            tool_offset: offset,
        }
    }

    /// The scenario file the model was compiled from.
    pub fn file(&self) -> &Path {
        &self.loaded.file
    }

    /// The scenario as loaded (provenance: the recorder's static content, reports, the unit's
    /// seed); a run reads the compiled parts, never this.
    pub fn loaded(&self) -> &LoadedScenario {
        &self.loaded
    }

    /// The control law's kind (`controller.kind`).
    pub fn controller_kind(&self) -> ControllerKind {
        match &self.mode {
            Mode::Handheld(k) => *k,
            Mode::Teleop(_) => ControllerKind::Teleoperation,
        }
    }

    /// The master arm's part of a teleoperated model.
    pub fn teleop(&self) -> Option<&TeleopModel> {
        match &self.mode {
            Mode::Teleop(tm) => Some(tm.as_ref()),
            Mode::Handheld(_) => None,
        }
    }

    /// Whether the robot is teleoperated.
    pub fn is_teleop(&self) -> bool {
        matches!(self.mode, Mode::Teleop(_))
    }
}

/// The master arm's model: its URDF and geometry, the mapping, the law's parameters.
fn teleop_model(
    s: &LoadedScenario,
    path: &PlannedPath,
    task_in_bone: &Isometry3<f64>,
) -> Result<TeleopModel, UserError> {
    let sc = &s.scenario;
    let (Some(msec), Some(master_urdf)) = (&sc.master, &s.master_urdf_path) else {
        return Err(UserError::input(format!(
            "{}: master: controller.kind = \"teleoperation\" needs a [master] section",
            s.file.display()
        )));
    };
    let master_error = |e: UserError| model_error(&s.file, "master.urdf", master_urdf, e);
    let urdf = Urdf::load(master_urdf).map_err(master_error)?;
    let geometry =
        crate::models::master_geometry_from(&urdf.extensions, &master_urdf.display().to_string())
            .map_err(|e| master_error(UserError::input(e.to_string())))?;
    let tsec = sc.teleop.clone().unwrap_or_default();
    let mapping = teleop_mapping(&geometry, &msec.reference_deg, path, tsec.scale);
    let capstan = msec.capstan;
    let params = controller_params(&tsec, &sc.servo, &capstan);
    Ok(TeleopModel {
        hand_origin: mapping.to_master(&path.q1),
        hand_rotation: mapping.rotation.inverse() * task_in_bone.rotation,
        urdf,
        geometry,
        mapping,
        params,
        haptic: tsec.haptic,
        capstan,
        // The master steps with the physics (once a physics step, at its rate).
        solver: SolverSettings {
            backend: msec.solver,
            substeps: msec.substeps(),
            rate_hz: sc.physics.rate_hz,
            ..crate::world::master::MasterWorld::solver_settings()
        },
        operator: hand_space(&sc.operator, tsec.scale),
    })
}

/// What the estimators of a scenario's laws assume of their sensors: the tracker's and the
/// IMU's data-sheet figures as the scenario gives them, and the controller's model priors.
fn estimator_params(sc: &crate::scenario::Scenario) -> controller::estimator::EstimatorParams {
    let (tr, imu, c) = (&sc.tracker, &sc.imu, &sc.controller);
    controller::estimator::EstimatorParams {
        position_sd_m: tr.dynamic_noise_sd_m.max(1e-6),
        rotation_sd_rad: tr.rotation_noise_sd_rad.max(1e-6),
        accel_psd: c.accel_psd,
        angular_accel_psd: c.angular_accel_psd,
        bone_accel_psd: c.bone_accel_psd,
        bone_angular_accel_psd: c.bone_angular_accel_psd,
        max_horizon_s: c.horizon_s,
        gyro_noise: imu.gyro_noise().max(1e-7),
        accel_noise: imu.accel_noise().max(1e-6),
        gyro_bias_sd: imu.gyro_bias_sd().max(1e-9),
        accel_bias_sd: imu.accel_bias_sd().max(1e-8),
        bias_time_s: imu.bias_time_s,
    }
}

/// The cutting model of a scenario.
fn cutting_model(s: &LoadedScenario) -> CuttingModel {
    let b = &s.scenario.bone;
    let mut m = CuttingModel {
        spindle_rpm: b.spindle_rpm,
        ..CuttingModel::default()
    };
    if let Some(u) = b.specific_energy_j_per_mm3 {
        m.specific_energy_j_per_m3 = u * 1e9;
    }
    if let Some(mu) = b.friction_coefficient {
        m.friction_coefficient = mu;
    }
    m
}

/// Reads and voxelizes the bone mesh of a scenario (88 ms for the 1.5 M-voxel block).
fn voxelize_bone(s: &LoadedScenario) -> Result<Bone, UserError> {
    let b = &s.scenario.bone;
    let mesh = crate::mesh::read_stl(&s.bone_mesh_path)
        .map_err(|e| model_error(&s.file, "bone.mesh", &s.bone_mesh_path, e))?;
    let (lo, hi) = mesh.bounds();
    let config = BoneConfig {
        size_m: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
        voxel_m: b.voxel_mm * 1e-3,
        lamina_thickness_m: b.lamina_thickness_mm * 1e-3,
        safety_margin_m: b.safety_margin_mm * 1e-3,
    };
    let built = match &s.anatomy {
        None => Bone::from_trimesh(&mesh.vertices, &mesh.indices, &config),
        Some(a) => anatomy_bone(s, &mesh, a, &config),
    };
    built.map_err(|e| match e.field() {
        // The configuration's fields other than the size are checked by the scenario.
        Some(f) if !f.starts_with("size_m") => {
            UserError::input(format!("{}: bone: {e}", s.file.display()))
        }
        // The block's size is the mesh's bounding box.
        Some(_) => model_error(
            &s.file,
            "bone.mesh",
            &s.bone_mesh_path,
            UserError::input(format!("the mesh's bounding box is degenerate: {e}")),
        ),
        None => model_error(
            &s.file,
            "bone.mesh",
            &s.bone_mesh_path,
            UserError::input(e.to_string()),
        ),
    })
}

/// An error from loading the model file `model` that scenario key `key` names: the message
/// names the scenario file, the key and the model file.
pub(crate) fn model_error(scenario: &Path, key: &str, model: &Path, e: UserError) -> UserError {
    let model = model.display().to_string();
    let message = if e.message.contains(&model) {
        e.message
    } else {
        format!("{model}: {}", e.message)
    };
    UserError {
        code: e.code,
        message: format!("{}: {key}: {message}", scenario.display()),
    }
}

/// The bone of an `[anatomy]`: the label volume's, or the mesh's voxels with a cortical shell
/// by erosion, resampled onto the bone's lattice.
fn anatomy_bone(
    s: &LoadedScenario,
    mesh: &crate::mesh::TriMesh,
    loaded: &super::files::LoadedAnatomy,
    config: &BoneConfig,
) -> Result<Bone, crate::bone::BoneError> {
    let a = s
        .scenario
        .anatomy
        .as_ref()
        .expect("a loaded anatomy has its section");
    let tissues = crate::anatomy::Tissues {
        cortical: vec![a.cortical_label],
        cancellous: vec![a.cancellous_label],
        critical: a.critical(),
    };
    let identity = nalgebra::Isometry3::identity();
    match &loaded.volume {
        Some(vol) => {
            crate::anatomy::bone_of(vol, &identity, &tissues, a.cortical_energy_ratio, config)
        }
        None => {
            let h = config.voxel_m;
            let shell = (a.cortical_shell_mm * 1e-3 / h).round() as usize;
            let vol = crate::anatomy::label_meshes(mesh, &[], h, shell)?;
            let tissues = crate::anatomy::Tissues::default();
            crate::anatomy::bone_of(&vol, &identity, &tissues, a.cortical_energy_ratio, config)
        }
    }
}

/// The safety surface of an `[anatomy]`: `critical_mesh`'s, or the volume's critical labels'
/// voxel faces, `bone.safety_margin_mm` off the structures.
fn safety_surface(
    s: &LoadedScenario,
) -> Result<Option<std::sync::Arc<crate::anatomy::CriticalSurface>>, UserError> {
    let (Some(a), Some(loaded)) = (&s.scenario.anatomy, &s.anatomy) else {
        return Ok(None);
    };
    let margin = s.scenario.bone.safety_margin_mm * 1e-3;
    let surface = match (&loaded.critical_mesh, &loaded.volume) {
        (Some(m), _) => crate::anatomy::CriticalSurface::from_mesh(m, margin).map_err(|why| {
            UserError::input(format!(
                "{}: anatomy.critical_mesh: {why}",
                s.file.display()
            ))
        })?,
        (None, Some(vol)) => crate::anatomy::CriticalSurface::from_volume(
            vol,
            &a.critical(),
            &nalgebra::Isometry3::identity(),
            margin,
        )
        .map_err(|why| {
            UserError::input(format!(
                "{}: anatomy.critical_labels: {why}",
                s.file.display()
            ))
        })?,
        (None, None) => unreachable!("the scenario's rules ask for a critical surface"),
    };
    Ok(Some(std::sync::Arc::new(surface)))
}
