//! The simulated surgeon of one repetition: where it intends the tool to be (the operator model
//! or a replayed trajectory) and the hand that holds the handle on that course (docs/references.md §6: its
//! impedance, the handle's inertia along the intended motion, the learned steady load).
//!
//! In a handheld run the hand holds the robot's base (its reference point P_N); in a
//! teleoperated run it holds the master's handle (the wrist point P) and the operator works in
//! hand space (see [`super::model::TeleopModel::operator`]).

use crate::disturbance::{HandImpedance, Operator, Replay};
use crate::world::handheld::HandheldWorld;
use crate::world::master::MasterWorld;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

/// Where the intended trajectory comes from.
#[derive(Clone)]
pub enum Intent {
    /// The operator model (it reacts to what it sees).
    Operator(Box<Operator>),
    /// A recorded trajectory replayed as it is (central differences for the velocity).
    Replay(Replay),
}

impl Intent {
    /// The intended position of the reference point in the task (or hand) frame and its
    /// velocity at time `t`, a step of `dt` after the last, having seen the error `seen`.
    pub fn at(
        &mut self,
        t: f64,
        dt: f64,
        seen: Option<Vector3<f64>>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Intent::Replay(r) => {
                let h = dt.max(1e-4);
                (r.at(t), (r.at(t + h) - r.at(t - h)) / (2.0 * h))
            }
            Intent::Operator(op) => {
                let p = op.step(t, dt, seen);
                (p, op.velocity())
            }
        }
    }
}

/// What the hand holds.
#[derive(Clone)]
pub enum Grip {
    /// The handheld robot's base: the intended trajectory is P_N's in the task frame at the
    /// bone's rest pose `task_world`; the hand carries the tool's weight `gravity` (N) and its
    /// mass `mass_kg` along the intended motion; `p_home_base` is P_N in the base frame.
    Base {
        /// The task frame in the world at the bone's rest pose.
        task_world: Isometry3<f64>,
        /// Robot + hand mass (kg).
        mass_kg: f64,
        /// The weight the hand holds up (N, world).
        gravity: Vector3<f64>,
        /// P_N in the base frame.
        p_home_base: Point3<f64>,
    },
    /// The master's handle: the intended trajectory is P's in hand space, placed in the master
    /// frame at `origin` with the task axes `rotation`; the hand carries its own mass
    /// `mass_kg` along and its weight is carried by the arm, not by the master.
    Handle {
        /// Where the hand is when the slave's burr is at Q₁ (master frame).
        origin: Vector3<f64>,
        /// The task axes in the master frame.
        rotation: UnitQuaternion<f64>,
        /// The hand's mass (kg).
        mass_kg: f64,
    },
}

/// The surgeon's hand.
#[derive(Clone)]
pub struct Hand {
    /// The intended trajectory.
    pub intent: Intent,
    /// The grip's impedance.
    pub impedance: HandImpedance,
    /// What it holds.
    grip: Option<Grip>,
    /// The intended position and velocity (task or hand frame) now.
    target: (Vector3<f64>, Vector3<f64>),
    prev_velocity: Vector3<f64>,
    /// The learned counter-force to the steady load (world, N).
    load_comp: Vector3<f64>,
    /// The surgeon's reaction to the spindle stopping (handheld, operator model only).
    pause: Pause,
}

/// A handheld surgeon hears the burr stop (a guard stops it) and holds the handle where it is
/// until it runs again: each change is acted upon once it has lasted the operator's
/// `visual_delay_s` (docs/references.md §6: an effective delay of 0.1–0.3 s; a simple auditory reaction is
/// within it), so a stop shorter than that goes unnoticed. Without it the model's intent walks
/// on and its corrections of the deviation it sees accumulate while the bone holds the burr:
/// the grip's spring winds up (13 mm, 7 N sideways after 1.5 s of intermittent stops,
/// `predictive_fixture` IMU-fault seed 71) and flings the tool at 100 mm/s when the burr cuts
/// again. After a hold the intended course goes on from where the hand held (the operator
/// corrects what is left through what it sees, as any deviation).
#[derive(Clone, Copy, Debug)]
struct Pause {
    /// The spindle is stopped now.
    stopped: bool,
    /// Since when it has been in that state (s).
    since: f64,
    /// Where the hand holds the handle (P_N, task frame), while it holds.
    hold: Option<Vector3<f64>>,
    /// What the intended course is shifted by after the holds so far (task frame, m).
    offset: Vector3<f64>,
}

impl Default for Pause {
    fn default() -> Pause {
        Pause {
            stopped: false,
            since: f64::NEG_INFINITY,
            hold: None,
            offset: Vector3::zeros(),
        }
    }
}

/// What the hand did in one step.
#[derive(Clone, Copy, Debug)]
pub struct HandAction {
    /// The intended position of the held point (world or master frame).
    pub target: Point3<f64>,
    /// The hand's force on what it holds (N), without the weight it holds up.
    pub force: Vector3<f64>,
}

impl Hand {
    /// A hand with the intended start (`intent` at t = 0 with nothing seen) taken, holding
    /// nothing yet ([`Hand::hold`]).
    pub fn new(mut intent: Intent, impedance: HandImpedance) -> Hand {
        let target = intent.at(0.0, 0.0, None);
        Hand {
            intent,
            impedance,
            grip: None,
            target,
            prev_velocity: Vector3::zeros(),
            load_comp: Vector3::zeros(),
            pause: Pause::default(),
        }
    }

    /// The hand holding `grip`. The acceleration of the intended motion starts from the
    /// intended start velocity (handheld), or from rest (teleoperated: the positioning phase
    /// starts at rest).
    pub fn hold(mut self, grip: Grip) -> Hand {
        self.prev_velocity = match grip {
            Grip::Base { .. } => self.target.1,
            Grip::Handle { .. } => Vector3::zeros(),
        };
        self.grip = Some(grip);
        self
    }

    /// The intended start (task or hand frame).
    pub fn start(&self) -> Vector3<f64> {
        self.target.0
    }

    /// The held handle's intended start in the master frame (teleoperated runs; in the task
    /// frame before the hand holds anything).
    pub fn start_point(&self) -> Point3<f64> {
        match &self.grip {
            Some(Grip::Base { task_world, .. }) => task_world * Point3::from(self.target.0),
            Some(Grip::Handle {
                origin, rotation, ..
            }) => Point3::from(origin + rotation * self.target.0),
            None => Point3::from(self.target.0),
        }
    }

    /// One step of a handheld run at time `t`: the operator, having seen `seen`, moves on and
    /// pushes the base of `robot` along its intention, resisting deviations with its impedance
    /// and the learned share of the steady load `felt` (the last step's cutting force); with
    /// the spindle `stopped` it holds the handle ([`Pause`]).
    pub fn push_base(
        &mut self,
        t: f64,
        dt: f64,
        seen: Option<Vector3<f64>>,
        felt: &Vector3<f64>,
        stopped: bool,
        robot: &mut HandheldWorld,
    ) -> HandAction {
        let Some(Grip::Base {
            task_world,
            mass_kg,
            gravity,
            p_home_base,
        }) = self.grip
        else {
            unreachable!("push_base on a handheld grip")
        };
        let p_n = robot.base_pose() * p_home_base;
        let held = task_world.inverse() * p_n;
        let (target_task, target_vel_task, switched) = self.intended(t, dt, seen, stopped, &held);
        let target_acc_task = if switched {
            // The hold starts or ends: no impulse of the intended motion's step.
            Vector3::zeros()
        } else {
            (target_vel_task - self.prev_velocity) / dt
        };
        self.prev_velocity = target_vel_task;
        // The operator moves the handle along its intended trajectory (voluntary + drift +
        // correction + tremor; docs/references.md §6's tremor figure is for a held tool): the hand's force
        // carries the handle's inertia along it (M a, the human's internal model of the tool),
        // and its impedance (K, B of docs/references.md §6) resists deviations from it, i.e. it sets how far
        // the cutting force pushes the handle off the intended path. The steady part of that
        // force is learned and pushed against (`load_adaptation_time_s`), as the tool's weight.
        let target = task_world * Point3::from(target_task);
        let target_vel = task_world.rotation * target_vel_task;
        let target_acc = task_world.rotation * target_acc_task;
        let v_n = robot.base_velocity();
        adapt(&mut self.load_comp, &self.impedance, felt, dt);
        let f_hand = self
            .impedance
            .force(&target.coords, &target_vel, &p_n.coords, &v_n)
            + target_acc * mass_kg
            + self.load_comp
            + gravity;
        robot.set_base_force(&f_hand);
        HandAction {
            target,
            force: f_hand - gravity,
        }
    }

    /// The intended position and velocity of P_N (task frame) at `t`, the spindle `stopped`
    /// and the handle's P_N at `held`, and whether a hold starts or ends at this step.
    fn intended(
        &mut self,
        t: f64,
        dt: f64,
        seen: Option<Vector3<f64>>,
        stopped: bool,
        held: &Point3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>, bool) {
        let op = match &mut self.intent {
            Intent::Operator(op) if op.params().holds_when_stopped => op,
            // A replayed trajectory is what it is.
            intent => {
                let (p, v) = intent.at(t, dt, seen);
                return (p, v, false);
            }
        };
        let pause = &mut self.pause;
        if stopped != pause.stopped {
            pause.stopped = stopped;
            pause.since = t;
        }
        let holding = if t - pause.since >= op.params().visual_delay_s {
            pause.stopped
        } else {
            !pause.stopped
        };
        // Holding, it neither moves on nor corrects what it sees; its tremor goes on.
        let p = op.step(t, dt, if holding { None } else { seen });
        if holding {
            let starts = pause.hold.is_none();
            let h = *pause.hold.get_or_insert(held.coords);
            let (tremor, tremor_vel) = op.tremor_at(t);
            return (h + tremor, tremor_vel, starts);
        }
        let ends = match pause.hold.take() {
            Some(h) => {
                pause.offset = h + op.tremor() - p;
                true
            }
            None => false,
        };
        (p + pause.offset, op.velocity(), ends)
    }

    /// One step of a teleoperated run at time `t`: the operator (moving on only while
    /// `measuring`: it holds its start during the positioning phase), having seen `seen`,
    /// pushes the master's handle along its intention against the learned share of the
    /// steady force feedback `felt`.
    pub fn push_handle(
        &mut self,
        t: f64,
        dt: f64,
        seen: Option<Option<Vector3<f64>>>,
        felt: &Vector3<f64>,
        master: &mut MasterWorld,
    ) -> HandAction {
        if let Some(seen) = seen {
            self.target = self.intent.at(t, dt, seen);
        }
        let (target_task, target_vel_task) = self.target;
        let Some(Grip::Handle {
            origin,
            rotation,
            mass_kg,
        }) = &self.grip
        else {
            unreachable!("push_handle on a master grip")
        };
        let target_acc = rotation * (target_vel_task - self.prev_velocity) / dt;
        self.prev_velocity = target_vel_task;
        let target = Point3::from(origin + rotation * target_task);
        let target_vel = rotation * target_vel_task;
        // The hand on the handle: impedance, the hand's own inertia along its intended motion
        // and its weight (carried by the arm, not by the master), and the learned
        // counter-force to the steady force feedback.
        let p = master.wrist_point();
        let v = master.wrist_velocity();
        adapt(&mut self.load_comp, &self.impedance, felt, dt);
        let f_hand = self
            .impedance
            .force(&target.coords, &target_vel, &p.coords, &v)
            + target_acc * *mass_kg
            + self.load_comp;
        let g_world = Vector3::new(0.0, 0.0, -9.81);
        master.set_handle_force(&(f_hand - g_world * *mass_kg));
        HandAction {
            target,
            force: f_hand,
        }
    }
}

/// The learned counter-force `load_comp` to the steady load `felt`: learned over the grip's
/// `load_adaptation_time_s` and pushed against.
fn adapt(load_comp: &mut Vector3<f64>, grip: &HandImpedance, felt: &Vector3<f64>, dt: f64) {
    let tau = grip.load_adaptation_time_s;
    if tau > 0.0 {
        *load_comp += (-felt - *load_comp) * (dt / tau).min(1.0);
    }
}
