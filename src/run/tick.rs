//! The one loop of a repetition, for handheld and teleoperated runs alike: [`RunState`] holds
//! everything it carries from tick to tick, [`RunState::step`] is one tick (the module
//! documentation of [`super`] says what runs at which rate).

use super::control::{Commands, Control, MasterMeasurements, Measurements, Plan};
use super::course::TaskPath;
use super::hand::{Grip, Hand, Intent};
use super::observe::{ControlState, Frame, MasterFrame, Metrics, Observer, RunResult};
use super::options::{
    diverged_error, interrupted_error, RunOptions, UNSTABLE_M, UNSTABLE_RANGE_RAD,
};
use super::plant::{MasterPlant, Plant};
use super::sensing::{MasterEncoders, Sensors};
use crate::compile::{Mode, Model, Seeds};
use crate::disturbance::{Operator, Respiration};
use crate::output::UserError;
use crate::safety::faults::{kind, Faults};
use crate::scenario::{param_error, ControllerKind};
use crate::sensors::force::ForceSensor;
use crate::sensors::imu::Imu;
use crate::sensors::tracker::RecordReading;
use crate::sensors::Tracker;
use crate::world::Mechanism;
use controller::fixture::{PlannedPath, ToolModel};
use controller::master as mk;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::sync::atomic::Ordering;

/// A body further than this from where it started (m) has left the bench: the whole scene
/// (block, robot, master arm) spans less than 0.5 m.
pub const MAX_EXCURSION_M: f64 = 0.5;

/// Loop closures of the handheld mechanism open by more than this (m) mean the solver has lost
/// the mechanism: 100 times the 10 µm the default solver settings keep (BENCHMARKS.md).
pub const MAX_LOOP_ERROR_M: f64 = 1e-3;

/// Physics steps between two progress reports.
const PROGRESS_EVERY: usize = 250;

/// The rate (Hz) at which a run checks its links' swivels and interference: the tracker's
/// 20 Hz (a check costs about 0.2 ms; the links move by at most 1.2 mm between checks at the
/// drives' 23.7 mm/s).
const CHECK_HZ: f64 = 20.0;

/// Watches the mechanisms after each step, through their seam ([`Mechanism`]): a solver that
/// failed, a non-finite velocity, a body far from its start or open loops stop the run as
/// diverged.
#[derive(Clone)]
struct Guard {
    /// Each watched body's start position, per mechanism (the robot, the master).
    starts: [Vec<Vector3<f64>>; 2],
}

impl Guard {
    fn new(plant: &Plant) -> Guard {
        let starts = |m: &dyn Mechanism| m.watched().into_iter().map(|w| w.position).collect();
        Guard {
            starts: [
                starts(plant.robot.mechanism()),
                plant
                    .master
                    .as_ref()
                    .map(|m| starts(&m.world))
                    .unwrap_or_default(),
            ],
        }
    }

    /// What is wrong with the worlds after a step, if anything.
    fn check(&self, plant: &Plant, loop_error: f64) -> Option<String> {
        let robot: &dyn Mechanism = plant.robot.mechanism();
        let master = plant.master.as_ref().map(|m| &m.world as &dyn Mechanism);
        for m in std::iter::once(robot).chain(master) {
            if let Some(why) = m.failure() {
                return Some(why.to_string());
            }
        }
        let mechanisms = [("", Some(robot)), ("master ", master)];
        for ((prefix, m), starts) in mechanisms.iter().zip(&self.starts) {
            let Some(m) = m else { continue };
            for (w, start) in m.watched().iter().zip(starts) {
                let (name, v, a) = (w.name, &w.linvel, &w.angvel);
                if !(v.iter().all(|x| x.is_finite()) && a.iter().all(|x| x.is_finite())) {
                    return Some(format!(
                        "{prefix}body '{name}' has a non-finite velocity: linear ({}, {}, {}) m/s, \
                         angular ({}, {}, {}) rad/s",
                        v.x, v.y, v.z, a.x, a.y, a.z
                    ));
                }
                let p = &w.position;
                let far = (p - start).norm();
                let within = far <= MAX_EXCURSION_M; // false for NaN too
                if !p.iter().all(|x| x.is_finite()) || !within {
                    return Some(format!(
                        "{prefix}body '{name}' is at ({:.4e}, {:.4e}, {:.4e}) m, {far:.3e} m from \
                         its start (bound {MAX_EXCURSION_M} m)",
                        p.x, p.y, p.z
                    ));
                }
            }
        }
        let closed = loop_error <= MAX_LOOP_ERROR_M; // false for NaN too
        if !closed {
            return Some(format!(
                "the mechanism's loop closures are open by {:.4e} mm (bound {} mm)",
                loop_error * 1e3,
                MAX_LOOP_ERROR_M * 1e3
            ));
        }
        None
    }
}

/// Runs one repetition of `model` with `seed`, `observer` seeing every measured step.
pub fn run_observed(
    model: &Model,
    seed: u64,
    opts: &RunOptions<'_>,
    observer: &mut dyn Observer,
) -> Result<RunResult, UserError> {
    let result = run(model, seed, opts, observer);
    observer.finish(result)
}

fn run(
    model: &Model,
    seed: u64,
    opts: &RunOptions<'_>,
    observer: &mut dyn Observer,
) -> Result<RunResult, UserError> {
    let mut state = RunState::start(model, seed)?;
    while !state.is_done(model) {
        state.step(model, opts, observer)?;
    }
    if let Some(sink) = opts.drilled.filter(|d| d.seed == seed) {
        let v = crate::anatomy::drilled_labels(&state.plant.bone, &model.bone, sink.labels);
        if let Ok(mut slot) = sink.volume.lock() {
            *slot = v;
        }
    }
    Ok(state.finish(model, opts))
}

/// What the parts hand on from one tick to the next: the commands in force, the forces of the
/// last step, the display.
#[derive(Clone, Debug)]
struct Carry {
    /// The slider commands the drives hold.
    q_cmd: Vector3<f64>,
    /// The spindle as the controller allows it (a guard stops it).
    spindle: bool,
    /// The drives' velocity offsets in force.
    v_offset: Option<Vector3<f64>>,
    /// What the controller did at its last tick (for the observers).
    control_state: ControlState,
    /// The deviation display shown to the operator.
    display: Option<Vector3<f64>>,
    /// The master's motor torques in force.
    tau_cmd: [f64; 3],
    /// The haptic force rendered on the master.
    haptic_force: Vector3<f64>,
    /// The slave's target (teleoperated runs).
    slave_target: Point3<f64>,
    /// The last step's force on the tool (the tool's force sensor reads it: the cutting
    /// model's and a resting burr's push from the bone).
    f_cut: Vector3<f64>,
    /// The cutting model's share alone, the load the handheld operator learns: a stopped
    /// burr's rest on the bone is a wall, not a load (learning the wall's reaction integrates
    /// the grip's pull into an ever harder push that flings the tool when the wall gives way).
    f_load: Vector3<f64>,
    /// The force feedback the teleoperated operator adapts to.
    f_feedback: Vector3<f64>,
}

/// What the first half of a tick ([`RunState::sense`]) hands to its second
/// ([`RunState::act`]).
#[derive(Clone, Debug)]
struct Pending {
    t: f64,
    measuring: bool,
    bone_pose: Isometry3<f64>,
    /// What the hand did.
    action: super::hand::HandAction,
    /// The tracker's sample of this step, if any.
    sample: Option<crate::sensors::TrackerSample>,
    /// The master's joints as the bodies held them before the step.
    angles: Option<[f64; 7]>,
    /// The task frame in the world.
    task_world: Isometry3<f64>,
    /// The controller's measurements, when it was due.
    measured: Option<Measurements>,
}

/// Everything one repetition carries from tick to tick (MuJoCo's `mjData` beside the
/// [`Model`]'s `mjModel`): the plant's true state, the hand, the sensors, the controller, the
/// guard and the metrics. The model is shared and never changes; a state can be cloned at any
/// step (a snapshot) and stepped on from there to the same bytes as the run it was taken from.
#[derive(Clone)]
pub struct RunState {
    seed: u64,
    /// The next physics step (positioning steps included).
    k: usize,
    /// The run stopped early (an unstable haptic loop): no further step.
    stopped: bool,
    respiration: Respiration,
    /// The registered path's task frame, inverted (the tracker's record is measured in it).
    registered_task_inv: Isometry3<f64>,
    /// The registered path in its task frame (the tracker's record is measured against it).
    registered_task: TaskPath,
    /// The planned path in the task frame (the operator follows it, the metrics measure
    /// against it).
    task_path: TaskPath,
    /// The tool the controller believes in.
    tool: ToolModel,
    plant: Plant,
    hand: Hand,
    sensors: Sensors,
    /// What the law was built from.
    plan: Plan,
    control: Control,
    /// Every tick's measurements and commands, when asked for ([`RunState::log_control`]).
    control_log: Option<Vec<(Measurements, Commands)>>,
    guard: Guard,
    /// The burr in the base frame at home.
    p_home_base: Point3<f64>,
    /// The tracker's record from the tool-side marker: the same tracker unit's frames of that
    /// marker and the bone's, and the marker-to-burr offset its pivot calibration measured.
    record: Option<(Tracker, Vector3<f64>)>,
    metrics: Metrics,
    carry: Carry,
    last_progress: usize,
    /// A tick between [`RunState::sense`] and [`RunState::act`].
    pending: Option<Pending>,
    /// Wall clock: the repetition's start and its measured phase's (`run --timing`).
    wall: std::time::Instant,
    measured_from: Option<std::time::Instant>,
}

impl RunState {
    /// The state of repetition `seed` of `model` before its first step.
    pub fn start(model: &Model, seed: u64) -> Result<RunState, UserError> {
        let wall = std::time::Instant::now();
        let p = &model.parts;
        let file = model.file();
        let seeds = Seeds::of(seed);
        let rates = model.rates;
        let dt = rates.dt;
        let teleop = model.teleop();

        // The operator: the model (in hand space when teleoperated) or a replayed trajectory.
        let operator_params = teleop.map_or(&p.operator, |tm| &tm.operator).clone();
        let task_path = TaskPath::new(&model.path, &model.task_in_bone);
        let intent = match &p.replay {
            Some(r) => Intent::Replay(r.clone()),
            None => {
                let op = Operator::new(operator_params.for_trial(seeds.trial), seeds.operator)
                    .map_err(|e| param_error(file, "operator", &e))?;
                // A handheld operator moves the handle along the plan; the teleoperated one's
                // hand space follows the paper's straight line.
                let op = match teleop {
                    None => op.with_course(task_path.path()),
                    Some(_) => op,
                };
                Intent::Operator(Box::new(op))
            }
        };
        let respiration = Respiration::new(p.respiration.clone(), seeds.respiration)
            .map_err(|e| param_error(file, "respiration", &e))?;

        // The trial's registration: the path as the probe picked it (what the controller
        // follows and the paper's metric measures against) and the pivot calibration's tool.
        let reg = crate::sources::Registration::draw(&p.registration, seeds.registration);
        let registered = registered_path(&model.path, &reg.q1, &reg.q2);
        let registered_len = registered.length();
        let train = model.drive_train(seeds.homing);
        let tool = model.tool_model(&reg.pivot, &train);
        let registered_frame = crate::compile::task_frame(&registered);
        let registered_task_inv = registered_frame.inverse();
        let registered_task = TaskPath::new(&registered, &registered_frame);

        // Data: the plant, the hand on it, the sensors and the controller.
        let bone_home = Isometry3::identity();
        let (mut plant, hand, sensors, plan);
        match teleop {
            None => {
                let task0_world = bone_home * model.task_in_bone;
                let start = Hand::new(intent, p.hand);
                // The operator starts with the reference point at Q₁ plus its start offset.
                let home_world = task0_world * Point3::from(start.start());
                plant = Plant::new(model, &home_world, train)?;
                plant.robot.add_hand_mass(p.hand.mass_kg);
                let total_mass = plant.robot.total_mass();
                let p_home_base = plant.robot.burr_in_base();
                hand = start.hold(Grip::Base {
                    task_world: task0_world,
                    mass_kg: total_mass,
                    gravity: Vector3::new(0.0, 0.0, 9.81 * total_mass),
                    p_home_base,
                });
                let tracker = model
                    .tracker(seeds.tracker)
                    .map_err(|e| param_error(file, "tracker", &e))?;
                // The handle's IMU, for the law that fuses it and for a guard that does.
                let imu = (matches!(model.mode, Mode::Handheld(ControllerKind::ImuFusion))
                    || (p.guard.enabled && p.guard.imu))
                    .then(|| Imu::new(p.imu.clone(), seeds.imu));
                let faults = Faults::draw(&p.faults, p.duration_s, seeds.faults);
                sensors = Sensors::new(Some(tracker), model.encoder, None).with(imu, faults);
                plan = Plan::handheld(model, registered, tool);
            }
            Some(tm) => {
                hand = Hand::new(intent, p.hand).hold(Grip::Handle {
                    origin: tm.hand_origin,
                    rotation: tm.hand_rotation,
                    mass_kg: p.hand.mass_kg,
                });
                // The slave: the handheld mechanism on a fixed mount, home burr at the path's
                // middle.
                plant = Plant::new(model, &tm.mapping.slave_ref, train)?;
                plant.robot.fix_base();
                let theta0 = crate::compile::master_start(&tm.geometry, &hand.start_point())
                    .map_err(|why| {
                        UserError::input(format!(
                            "{}: master.reference_deg: with seed {seed} the hand starts {why}",
                            file.display()
                        ))
                    })?;
                let master = MasterPlant::new(model, theta0, p.hand.mass_kg)?;
                let gravity = master.world.gravity_model();
                plant.master = Some(master);
                sensors = Sensors::new(
                    None,
                    model.encoder,
                    Some(MasterEncoders {
                        wrist_resolution_rad: tm.wrist_encoder_resolution_rad(),
                    }),
                )
                .with_force(ForceSensor::new(p.force_sensor.clone(), seeds.force));
                // What the system knows of the fixed slave: its base as the tracker
                // registered it at rest against the bone's marker before the trial (the
                // tracker unit's bias and the frames' noise; exact with no frames), and the
                // path as the probe picked it; not their true poses.
                let base_true = plant.robot.base_pose();
                let frames = p.registration.base_frames as usize;
                let base_known = if frames == 0 {
                    base_true
                } else {
                    model
                        .tracker(seeds.tracker)
                        .map_err(|e| param_error(file, "tracker", &e))?
                        .register_at_rest(&base_true, &bone_home, frames)
                        .map(|rel| bone_home * rel)
                        .ok_or_else(|| {
                            UserError::input(format!(
                                "{}: tracker.dropout_probability: with seed {seed} every frame of the slave base's registration (registration.base_frames) lost a marker",
                                file.display()
                            ))
                        })?
                };
                plan = Plan::teleop(model, registered, base_known, gravity);
            }
        }
        // The law, from the plan and the measurements before the trial only.
        let control = Control::new(&plan)?;
        // The tool-side marker: the grinder's frame (the `tool` link), its offset to the burr
        // measured at home by its own pivot calibration (the same method's error as the base
        // marker's, drawn from its own stream).
        let record = match (teleop, p.tracker.record, plant.robot.link_pose("tool")) {
            (None, RecordReading::ToolMarker, Some(tool)) => {
                let error = crate::sources::Registration::draw(&p.registration, seeds.record).pivot;
                let offset = (tool.inverse() * plant.robot.burr_centre()).coords + error;
                let tracker = model
                    .tracker(seeds.record)
                    .map_err(|e| param_error(file, "tracker", &e))?;
                Some((tracker, offset))
            }
            _ => None,
        };
        let guard = Guard::new(&plant);
        let p_home_base = plant.robot.burr_in_base();
        let mut metrics = Metrics::new(
            model.path_len_m,
            model.geometry,
            teleop.map(|tm| tm.capstan.joint_torque_limit_nm()),
            model.path_samples_expected,
        );
        metrics.enable_interference(
            model.interference.clone(),
            (model.rates.physics_hz / CHECK_HZ).round() as usize,
        );
        // The paper's protocol: the trajectory as the tracker records it (its frames of the base
        // and bone markers, the believed tool at the encoders' slider positions when the frame
        // was taken), against the registered path.
        if model.bone.safety_surface().is_some() {
            // The residual bone at every voxel's step along the planned path.
            let (q1, q2) = (model.path.q1, model.path.q2);
            let h = model.bone.voxel_m();
            let stations = if model.path.via.is_empty() {
                let n = ((q2 - q1).norm() / h).ceil().max(1.0) as usize;
                (0..=n)
                    .map(|i| {
                        let p = q1 + (q2 - q1) * (i as f64 / n as f64);
                        [p.x, p.y]
                    })
                    .collect()
            } else {
                let len = model.path.length();
                let n = (len / h).ceil().max(1.0) as usize;
                (0..=n)
                    .map(|i| {
                        let p = model.path.point_at(len * i as f64 / n as f64);
                        [p.x, p.y]
                    })
                    .collect()
            };
            metrics.enable_anatomy(model.bone.config().safety_margin_m, stations);
        }
        if !model.path.via.is_empty() {
            let lengths: Vec<f64> = model.path.segments().map(|(a, b)| (b - a).norm()).collect();
            metrics.enable_segments(&lengths);
        }
        if teleop.is_none() {
            metrics.enable_tracked(registered_len);
            metrics.enable_spectrum(rates.steps, dt);
        }
        let carry = Carry {
            q_cmd: controller::fixture::home_q(&model.geometry),
            spindle: true,
            v_offset: None,
            control_state: ControlState::default(),
            display: None,
            tau_cmd: plant
                .master
                .as_ref()
                .map(|m| m.start_torque)
                .unwrap_or([0.0; 3]),
            haptic_force: Vector3::zeros(),
            slave_target: teleop.map_or(Point3::origin(), |tm| tm.mapping.slave_ref),
            f_cut: Vector3::zeros(),
            f_load: Vector3::zeros(),
            f_feedback: Vector3::zeros(),
        };
        Ok(RunState {
            seed,
            k: 0,
            stopped: false,
            respiration,
            registered_task_inv,
            registered_task,
            task_path,
            tool,
            plant,
            hand,
            sensors,
            plan,
            control,
            control_log: None,
            guard,
            p_home_base,
            record,
            metrics,
            carry,
            last_progress: 0,
            pending: None,
            wall,
            measured_from: None,
        })
    }

    /// What the law was built from: the plan and the measurements before the trial.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Keeps every controller tick's measurements and commands from now on (for the test that
    /// replays them into a law built from [`RunState::plan`] alone).
    pub fn log_control(&mut self) {
        self.control_log.get_or_insert_with(Vec::new);
    }

    /// The ticks logged since [`RunState::log_control`] (empty when not asked for).
    pub fn control_log(&self) -> &[(Measurements, Commands)] {
        self.control_log.as_deref().unwrap_or(&[])
    }

    /// The physics steps taken (positioning steps included).
    pub fn steps_taken(&self) -> usize {
        self.k
    }

    /// Whether the repetition has ended: every step taken, or stopped early.
    pub fn is_done(&self, model: &Model) -> bool {
        self.stopped || self.k >= model.rates.total_steps()
    }

    /// Steps on until `k` steps are taken or the repetition ends.
    pub fn run_to(
        &mut self,
        model: &Model,
        k: usize,
        opts: &RunOptions<'_>,
        observer: &mut dyn Observer,
    ) -> Result<(), UserError> {
        while self.k < k && !self.is_done(model) {
            self.step(model, opts, observer)?;
        }
        Ok(())
    }

    /// The repetition's result (the progress bar completed).
    pub fn finish(self, model: &Model, opts: &RunOptions<'_>) -> RunResult {
        if let Some(p) = opts.progress {
            p.inc((model.rates.total_steps() - self.last_progress) as u64);
        }
        self.metrics
            .result(self.seed, &self.plant.bone, self.wall, self.measured_from)
    }

    /// One tick (one physics step), its parts in the order of the module documentation: the
    /// first half ([`RunState::sense`]), the built-in law when the controller is due, the
    /// second half ([`RunState::act`]).
    pub fn step(
        &mut self,
        model: &Model,
        opts: &RunOptions<'_>,
        observer: &mut dyn Observer,
    ) -> Result<(), UserError> {
        let measured = self.sense(model, opts)?;
        let cmd = measured.map(|m| self.law(&m));
        self.act(model, opts, observer, cmd)
    }

    /// The built-in law's commands for `m` (the law's state moves on, as at a tick of
    /// [`RunState::step`]). An external controller that calls it at every tick and sends what
    /// it returns runs the repetition [`RunState::step`] runs, bit for bit.
    pub fn law(&mut self, m: &Measurements) -> Commands {
        self.control.update(m)
    }

    /// The first half of a tick: respiration, the operator and hand, the tracker (parts 1–3),
    /// then the controller's measurements when it is due at this tick (`None` otherwise). The
    /// tick ends with [`RunState::act`], given the commands for these measurements (and
    /// `None` when there were none).
    pub fn sense(
        &mut self,
        model: &Model,
        opts: &RunOptions<'_>,
    ) -> Result<Option<Measurements>, UserError> {
        let k = self.k;
        let rates = model.rates;
        let dt = rates.dt;
        let teleop = model.teleop();
        let bone_home = Isometry3::identity();
        let assisted = !matches!(model.mode, Mode::Handheld(ControllerKind::Locked));
        let c = &mut self.carry;
        let plant = &mut self.plant;
        let sensors = &mut self.sensors;
        let metrics = &mut self.metrics;

        if k == rates.pre_steps {
            self.measured_from = Some(std::time::Instant::now());
        }
        if opts.interrupt.load(Ordering::Relaxed) {
            return Err(interrupted_error());
        }
        if k - self.last_progress >= PROGRESS_EVERY {
            if let Some(p) = opts.progress {
                p.inc((k - self.last_progress) as u64);
            }
            self.last_progress = k;
        }
        let measuring = k >= rates.pre_steps;
        let t = (k as f64 - rates.pre_steps as f64) * dt;
        // 1. Respiration moves the bone (and the path drawn on it).
        let bone_pose = if teleop.is_none() {
            let pose = Isometry3::from_parts(
                Translation3::from(self.respiration.displacement(t)),
                UnitQuaternion::identity(),
            ) * bone_home;
            plant.robot.set_bone_pose(&pose);
            pose
        } else {
            bone_home
        };
        // The task frame in the world (on the moving bone; the teleoperated bone rests).
        let task_world = if teleop.is_none() {
            bone_pose * model.task_in_bone
        } else {
            model.task_in_bone
        };
        // 2. What the operator sees, and where it moves its hand.
        let burr = plant.robot.burr_centre();
        let action = match &mut plant.master {
            None => {
                let perceived = if assisted {
                    c.display.map(|d| task_world.rotation.inverse() * d)
                } else {
                    Some(self.task_path.deviation(&(task_world.inverse() * burr)))
                };
                self.hand.push_base(
                    t,
                    dt,
                    perceived,
                    &c.f_load,
                    measuring && model.spindle_on && !c.spindle,
                    &mut plant.robot,
                )
            }
            Some(m) => {
                // It watches the slave's burr against the drawn path (as unassisted), judging
                // the error in hand units; during the positioning phase it holds its start.
                let seen = measuring.then(|| {
                    let e = task_world.inverse() * burr;
                    let scale = teleop.map_or(1.0, |tm| tm.mapping.scale);
                    Some(Vector3::new(0.0, e.y, e.z) * scale)
                });
                self.hand
                    .push_handle(t, dt, seen, &c.f_feedback, &mut m.world)
            }
        };
        // 3. The tracker, at its own frame times.
        let tracked = sensors.track(t, &plant.robot.base_pose(), &bone_pose, plant);
        let sample = tracked.map(|(smp, _)| smp);
        match &mut self.record {
            // The tool-side marker's frames (the same tracker's, recorded offline).
            Some((rec, offset)) => {
                let tool = plant
                    .robot
                    .link_pose("tool")
                    .unwrap_or_else(Isometry3::identity);
                if let (true, Some(smp)) = (measuring, rec.step(t, &tool, &bone_pose)) {
                    if let (Some(m), Some(bo)) = (smp.base, smp.bone) {
                        let burr = m * Point3::from(*offset);
                        let task = self.registered_task_inv * (bo.inverse() * burr);
                        let task = self.registered_task.local(&task);
                        metrics.observe_tracked([task.x, task.y, task.z]);
                    }
                }
            }
            // The base's marker and the believed FK at that frame's encoder readings.
            None => {
                if let (true, Some((smp, Some(q)))) = (measuring, tracked) {
                    if let (Some(b), Some(bo), Ok(p)) = (smp.base, smp.bone, self.tool.burr(&q)) {
                        let task =
                            self.registered_task_inv * (bo.inverse() * (b * Point3::from(p)));
                        let task = self.registered_task.local(&task);
                        metrics.observe_tracked([task.x, task.y, task.z]);
                    }
                }
            }
        }
        // The master's joints as the bodies hold them now (the capstans' joint side).
        let angles = plant.master.as_ref().map(|m| m.world.joint_angles());
        // 4a. The controller's measurements, when it is due.
        let measured = if rates.servo.due(k) {
            let sliders = sensors.slider_encoders(plant, t);
            let master = match (&plant.master, &sensors.master, &angles) {
                (Some(m), Some(enc), Some(a)) => {
                    let (theta, wrist) = enc.read(m, a, &c.tau_cmd);
                    Some(MasterMeasurements {
                        theta,
                        wrist,
                        tool_force: sensors.force_reading(),
                    })
                }
                _ => None,
            };
            let imu = sensors.take_imu();
            let measured = Measurements {
                t,
                tracker: sensors.take_sample(),
                sliders,
                imu,
                master,
            };
            Some(measured)
        } else {
            None
        };
        self.pending = Some(Pending {
            t,
            measuring,
            bone_pose,
            action,
            sample,
            angles,
            task_world,
            measured,
        });
        Ok(measured)
    }

    /// The second half of the tick begun by [`RunState::sense`]: the controller's commands
    /// `cmd` (for the measurements it returned; `None` when it returned none) to the drives,
    /// then the capstans, cutting, physics, the guard and the observers (parts 4–9).
    pub fn act(
        &mut self,
        model: &Model,
        opts: &RunOptions<'_>,
        observer: &mut dyn Observer,
        cmd: Option<Commands>,
    ) -> Result<(), UserError> {
        let Some(Pending {
            t,
            measuring,
            bone_pose,
            action,
            sample,
            angles,
            task_world,
            measured,
        }) = self.pending.take()
        else {
            return Err(UserError::failure("RunState::act without RunState::sense"));
        };
        let k = self.k;
        let seed = self.seed;
        let rates = model.rates;
        let dt = rates.dt;
        let radius = model.burr_radius_m;
        let teleop = model.teleop();
        let held_body = if teleop.is_some() { "link5" } else { "base" };
        let c = &mut self.carry;
        let plant = &mut self.plant;
        let sensors = &mut self.sensors;
        let metrics = &mut self.metrics;
        // 4b. The commands to the drives.
        let tick = match (measured, cmd) {
            (Some(measured), Some(cmd)) => {
                let (sliders, imu) = (measured.sliders, measured.imu);
                if let Some(log) = &mut self.control_log {
                    log.push((measured, cmd));
                }
                // A lost servo cycle (an EtherCAT frame) never reaches the drives: they keep the
                // last command they received.
                if !sensors.faults.active(kind::SERVO, t) {
                    c.q_cmd = cmd.q_cmd;
                    c.v_offset = cmd.velocity_offset;
                }
                c.display = cmd.display;
                c.spindle = cmd.spindle_on;
                c.control_state = ControlState {
                    estimate: cmd.estimate,
                    guard: cmd.guard,
                    guard_clearance: cmd.guard_clearance,
                    imu,
                    velocity_offset: cmd.velocity_offset,
                };
                if let Some(out) = &cmd.teleop {
                    c.slave_target = out.slave_target;
                    c.tau_cmd = out.master_torque;
                    c.haptic_force = out.haptic_force;
                    // The part of the rendered force that is cutting-force feedback, as the law
                    // renders it from the force sensor's reading (the operator adapts to it as to
                    // a tool's weight; not to the fixture's restoring force).
                    c.f_feedback = out.force_feedback * out.haptic_fraction;
                }
                let stalled = sensors
                    .faults
                    .section
                    .drive_stall
                    .filter(|_| sensors.faults.active(kind::STALL, t))
                    .map(|f| (f.slider as usize).clamp(1, 3) - 1);
                plant.servo(
                    &c.q_cmd,
                    &sliders,
                    rates.servo_dt(),
                    stalled,
                    c.v_offset.as_ref(),
                );
                Some(cmd.tick)
            }
            (None, None) => None,
            _ => {
                return Err(UserError::failure(
                    "RunState::act: commands without measurements, or none for them",
                ))
            }
        };
        // 5. The capstans carry the motor torques to the master's joints.
        if let (Some(m), Some(a)) = (&mut plant.master, &angles) {
            m.drive(&c.tau_cmd, a, dt);
        }
        // 6. Cutting at the burr's current pose (from the entry hole on); the force acts
        //    during the next step.
        if k == rates.pre_steps {
            plant.entry_hole(radius);
        }
        let (cut, f, f_cutting, penetration) = plant.cut(
            &bone_pose,
            model.spindle_on && c.spindle,
            radius,
            dt,
            measuring && c.spindle,
            measuring && !c.spindle,
        );
        c.f_cut = f;
        c.f_load = f_cutting;
        if opts.inject_nan_at_step == Some(k) {
            // A fault for testing the guard below: the cutting model returns a NaN force.
            c.f_cut = Vector3::repeat(f64::NAN);
            plant.robot.set_burr_force(&c.f_cut);
        }
        // The grinder's force sensor reads the force on the burr (teleoperated runs).
        sensors.sense_force(dt, &c.f_cut, plant);
        // rapier zeroes the velocities of a world given a non-finite force (it freezes rather
        // than fails), so what goes into the worlds is checked before they step.
        let inputs = [
            ("burr", "cutting force", &c.f_cut, "N"),
            (held_body, "hand force", &action.force, "N"),
            ("slider_1..3", "slider command", &c.q_cmd, "m"),
        ];
        for (body, what, v, unit) in inputs {
            if !v.iter().all(|x| x.is_finite()) {
                let msg = format!(
                    "the {what} on body '{body}' is ({}, {}, {}) {unit}",
                    v.x, v.y, v.z
                );
                return Err(diverged_error(model, seed, k, t, &msg));
            }
        }
        if !c.tau_cmd.iter().all(|x| x.is_finite()) {
            let msg = format!(
                "the master's motor torques on 'link1'..'link3' are {:?} N·m",
                c.tau_cmd
            );
            return Err(diverged_error(model, seed, k, t, &msg));
        }
        // 7. Physics; the IMU measures the step's motion.
        plant.step();
        sensors.sense_imu(t + dt, dt, &plant.robot.base_pose());
        // 8. A diverged run stops here and is never reported as a result.
        let loop_error = plant.robot.loop_error();
        if let Some(what) = self.guard.check(plant, loop_error) {
            return Err(diverged_error(model, seed, k, t + dt, &what));
        }
        // The master's mechanism as the solver holds it: an unstable haptic loop (a fixture
        // the hand's damping cannot keep passive) throws the arm about until rapier's chain
        // and loops come apart, or (the arm in its own coordinates) until it runs past its
        // joint ranges; the run stops there and says so.
        let master_frame = match (&plant.master, teleop) {
            (Some(m), Some(tm)) => {
                let a = m.world.joint_angles();
                let handle = m.world.wrist_point();
                let fk = mk::fk_position(&tm.geometry, a[0], a[1], a[2]);
                let fk_error = (handle.coords - fk).norm();
                let master_loop = m.world.loop_error();
                let run_away = (0..3).any(|i| {
                    !mk::JOINT_RANGES[i]
                        .widened(UNSTABLE_RANGE_RAD)
                        .contains(a[i])
                });
                if !(fk_error <= UNSTABLE_M && master_loop <= UNSTABLE_M) || run_away {
                    metrics.unstable_at(t + dt);
                    self.stopped = true;
                    return Ok(());
                }
                Some(MasterFrame {
                    world: &m.world,
                    handle,
                    hand_target: action.target,
                    hand_force: action.force,
                    haptic_force: c.haptic_force,
                    torque: c.tau_cmd,
                    slave_target: c.slave_target,
                    angles: a,
                    fk_error,
                    loop_error: master_loop,
                })
            }
            _ => None,
        };
        self.k = k + 1;
        if !measuring {
            // The joints' errors count over the whole run, the positioning phase too.
            metrics.joints_settling(plant.robot.joint_errors(loop_error));
            return Ok(());
        }
        // 9. Observers: the metrics and the caller's.
        let burr = plant.robot.burr_centre();
        let frame = Frame {
            step: k - rates.pre_steps,
            t: t + dt,
            burr,
            burr_task: self.task_path.local(&(task_world.inverse() * burr)),
            p_n: if teleop.is_none() {
                plant.robot.base_pose() * self.p_home_base
            } else {
                c.slave_target
            },
            hand_target: action.target,
            q: plant.robot.slider_positions(),
            q_cmd: c.q_cmd,
            cutting_force: c.f_cut,
            hand_force: action.force,
            tracker: sample,
            tick,
            base: plant.robot.base_pose(),
            bone: bone_pose,
            bone_model: &plant.bone,
            cut: &cut,
            penetration,
            loop_error,
            dt,
            world: &plant.robot,
            master: master_frame,
            spindle_on: c.spindle,
            control: c.control_state,
            faults: active_faults(&sensors.faults, t),
        };
        metrics.observe(&frame);
        observer.observe(&frame);
        Ok(())
    }
}

/// The faults active at `t`, one bit each in [`kind`]'s order.
fn active_faults(f: &Faults, t: f64) -> u8 {
    (0..kind::NAMES.len())
        .filter(|&k| f.active(k, t))
        .fold(0, |m, k| m | (1 << k))
}

/// The path as the probe registered it: its ends picked with errors `e1` at Q₁ and `e2` at
/// Q₂ (the paper's registration), the points between moved by the two errors blended by their
/// arc length along the path (a plan registered through its ends).
fn registered_path(path: &PlannedPath, e1: &Vector3<f64>, e2: &Vector3<f64>) -> PlannedPath {
    let len = path.length();
    let mut s = 0.0;
    let mut prev = path.q1;
    let via = path
        .via
        .iter()
        .map(|p| {
            s += (p - prev).norm();
            prev = *p;
            let f = if len > 0.0 { s / len } else { 0.0 };
            p + e1 * (1.0 - f) + e2 * f
        })
        .collect();
    PlannedPath {
        q1: path.q1 + e1,
        q2: path.q2 + e2,
        via,
    }
}
