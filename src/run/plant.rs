//! The plant of one repetition: the mechanisms (the handheld robot, and in a teleoperated run
//! the master arm, each behind `world::Mechanism`), their actuators (slider drives and position loops, capstans), the bone and
//! the cutting model. It is the only part that holds the simulation's true state.

use crate::actuators::capstan::Capstan;
use crate::actuators::servo::PositionLoops;
use crate::actuators::slider::DriveTrain;
use crate::bone::{Bone, Cut, CuttingForce};
use crate::compile::{Mode, Model};
use crate::output::UserError;
use crate::world::handheld::HandheldWorld;
use crate::world::master::MasterWorld;
use nalgebra::{Isometry3, Point3, Vector3};

/// Wrist joints θ5, θ6, θ7 are held at these angles (rad) by their motors: the slave takes
/// the position of P only. θ6 = 90° keeps the wrist away from its singular ends.
pub const WRIST_HOLD: [f64; 3] = [0.0, std::f64::consts::FRAC_PI_2, 0.0];

/// The active joint angles (θ1, θ2, θ3, θ5, θ6, θ7) of a master at `theta0` (θ1–θ3) with its
/// wrist held at [`WRIST_HOLD`].
pub fn with_wrist_held(theta0: &[f64; 3]) -> [f64; 6] {
    [
        theta0[0],
        theta0[1],
        theta0[2],
        WRIST_HOLD[0],
        WRIST_HOLD[1],
        WRIST_HOLD[2],
    ]
}

/// Gains of the wrist motors (rapier's acceleration-based motors: √K ≈ 50 Hz, critically
/// damped), as in `tests/master_world.rs`.
const WRIST_STIFFNESS: f64 = 1e5;
const WRIST_DAMPING: f64 = 632.5;

/// The master arm with its capstan drives.
#[derive(Clone)]
pub struct MasterPlant {
    /// The master's rapier world.
    pub world: MasterWorld,
    /// The capstan drives of J1–J3.
    pub capstans: [Capstan; 3],
    /// The torques (N·m) that hold J1–J3 against the arm's weight at the start: the first
    /// command before the controller's first tick.
    pub start_torque: [f64; 3],
}

impl MasterPlant {
    /// The master of `model` (its base fixed at the master world's origin, z up) at the active
    /// joint angles `theta0` (θ1–θ3), the wrist held at [`WRIST_HOLD`], the capstans preloaded
    /// against the arm's weight there, the operator's hand mass `hand_mass_kg` at P.
    pub fn new(model: &Model, theta0: [f64; 3], hand_mass_kg: f64) -> Result<Self, UserError> {
        let Mode::Teleop(tm) = &model.mode else {
            unreachable!("a master plant is built for teleoperated runs only")
        };
        let master_urdf = &tm.urdf.path;
        let mut world = MasterWorld::from_urdf(&tm.urdf, &Isometry3::identity(), &tm.solver)
            .map_err(|e| {
                crate::compile::model::model_error(model.file(), "master.urdf", master_urdf, e)
            })?;
        world.add_handle_mass(hand_mass_kg);
        let theta6 = with_wrist_held(&theta0);
        world.set_configuration(&theta6);
        world.set_targets(&theta6, WRIST_STIFFNESS, WRIST_DAMPING);
        // The arm starts at rest: the cables pre-stretched by the weight they carry there.
        let g0 = world.gravity_torques();
        let cap = tm.capstan;
        let capstans: [Capstan; 3] =
            std::array::from_fn(|i| Capstan::preloaded(cap, theta0[i], g0[i]));
        world.set_cable_springs(
            cap.cable_stiffness_nm_per_rad,
            &capstans.map(|c| c.mean_angle),
        );
        Ok(MasterPlant {
            world,
            capstans,
            start_torque: [g0[0], g0[1], g0[2]],
        })
    }

    /// One physics step of the capstans under the motor torques `tau` (N·m): each rotor moves
    /// against its cable while the joint moves as the bodies say; the cables' rest angles
    /// follow. `angles` are the joint angles read from the bodies before the step.
    pub fn drive(&mut self, tau: &[f64; 3], angles: &[f64; 7], dt: f64) {
        let omega = self.world.position_joint_velocities();
        for i in 0..3 {
            self.capstans[i].step(tau[i], angles[i], omega[i], dt);
        }
        let k = self.capstans[0].params.cable_stiffness_nm_per_rad;
        self.world
            .set_cable_springs(k, &self.capstans.map(|c| c.mean_angle));
    }
}

/// The plant of one repetition.
#[derive(Clone)]
pub struct Plant {
    /// The handheld robot (or the slave) and the bone's kinematic body.
    pub robot: HandheldWorld,
    /// The slider drives' position loops.
    pub loops: PositionLoops,
    /// The bone block being cut.
    pub bone: Bone,
    /// The cutting-force model's state.
    pub cutting: CuttingForce,
    /// The bone's contact stiffness against a stopped burr (N/m).
    contact_stiffness_n_per_m: f64,
    /// Its friction coefficient (the cutting model's, steel on bone).
    contact_friction: f64,
    /// Where the bone's patch under a stopped burr was taken (bone frame) and the bone's
    /// removed-voxel count then.
    patch: Option<(Vector3<f64>, usize)>,
    /// The master arm (teleoperated runs).
    pub master: Option<MasterPlant>,
    /// The unit's play and compliance, when the burr deflects under load.
    compliance: Option<crate::sources::UnitSection>,
}

/// How far (m, along any axis) a stopped burr moves before the patch of bone it rests on is
/// taken again about it (the patch reaches this far beyond the burr, and two voxels more).
const PATCH_SLACK_M: f64 = 1.0e-3;

impl Plant {
    /// The robot of `model` with drive train `train`, its burr at home at `home_burr_world`,
    /// with a fresh copy of the bone.
    pub fn new(
        model: &Model,
        home_burr_world: &Point3<f64>,
        train: DriveTrain,
    ) -> Result<Plant, UserError> {
        let mut robot = HandheldWorld::from_urdf(
            &model.robot,
            &model.geometry,
            home_burr_world,
            &model.solver,
            &model.drive,
        )
        .map_err(|e| {
            crate::compile::model::model_error(model.file(), "robot.urdf", &model.robot_urdf, e)
        })?;
        robot.set_drive_train(train);
        robot.set_swivel_stops(crate::world::stops::SwivelStops::new(
            model.truth,
            &controller::fixture::home_q(&model.geometry),
            model.parts.unit.swivel_range_deg.to_radians(),
        ));
        let p = &model.parts;
        Ok(Plant {
            robot,
            loops: PositionLoops::new(p.servo_kp_per_s, p.servo_kd, model.drive.max_speed_m_s),
            bone: model.bone.clone(),
            cutting: CuttingForce::new(model.cutting),
            contact_stiffness_n_per_m: model.contact_stiffness_n_per_m,
            contact_friction: model.cutting.friction_coefficient,
            patch: None,
            master: None,
            compliance: p.unit.deflects().then(|| p.unit.clone()),
        })
    }

    /// One tick of the position loops towards `q_cmd` from the encoder readings `enc`, the
    /// drives' velocity commands held for `dt` seconds; the drive `stalled` (0–2), if any, does
    /// not move (a stall: its motor blocked whatever the loop asks).
    pub fn servo(
        &mut self,
        q_cmd: &Vector3<f64>,
        enc: &Vector3<f64>,
        dt: f64,
        stalled: Option<usize>,
        offset: Option<&Vector3<f64>>,
    ) {
        let mut v = match offset {
            Some(o) => self.loops.update_with(q_cmd, o, enc, dt),
            None => self.loops.update(q_cmd, enc, dt),
        };
        if let Some(i) = stalled {
            v[i] = 0.0;
        }
        self.robot.set_drive_velocities(&v, dt);
    }

    /// The pass starts from an entry hole at the burr's position: the surgeon's first plunge
    /// is not part of the measured pass (and a plunge in one time step would be an artificial
    /// force impulse).
    pub fn entry_hole(&mut self, radius: f64) {
        // In the bone's rest frame (the world's), whatever respiration does at the start.
        let burr_bone = self.robot.burr_centre();
        self.bone.cut(&burr_bone.coords, radius);
    }

    /// Cutting at the burr's present pose (removing bone only when `remove`) on the bone at
    /// `bone_pose`; when `press`, the burr does not spin and rests on the bone
    /// ([`crate::world::handheld::HandheldWorld::rest_on_bone`]). The force is applied to the tool for the next
    /// step. Returns the cut, the force on the tool (world, N: the cutting model's and the
    /// surface's push on a resting burr), the cutting model's share of it alone (world, N) and
    /// the burr's penetration beyond the safety boundary (m).
    pub fn cut(
        &mut self,
        bone_pose: &Isometry3<f64>,
        spindle_on: bool,
        radius: f64,
        dt: f64,
        remove: bool,
        press: bool,
    ) -> (Cut, Vector3<f64>, Vector3<f64>, f64) {
        let burr_bone = bone_pose.inverse() * self.robot.burr_centre();
        let cut = if remove {
            self.bone.cut(&burr_bone.coords, radius)
        } else {
            Cut::default()
        };
        let v_rel = bone_pose.rotation.inverse() * self.robot.burr_velocity();
        let spin = if spindle_on { 1.0 } else { 0.0 };
        let spindle_axis =
            bone_pose.rotation.inverse() * (self.robot.base_pose().rotation * Vector3::z()) * spin;
        let f_bone = self.cutting.step(
            &self.bone,
            &burr_bone.coords,
            radius,
            remove,
            dt,
            &v_rel,
            &spindle_axis,
        );
        // A burr that does not spin rests on the material about it.
        if press {
            let c = burr_bone.coords;
            let stale = match self.patch {
                Some((at, removed)) => {
                    (at - c).amax() > PATCH_SLACK_M || removed != self.bone.removed_count()
                }
                None => true,
            };
            let patch = if stale {
                self.patch = Some((c, self.bone.removed_count()));
                self.bone
                    .patch(&c, radius + PATCH_SLACK_M + 2.0 * self.bone.voxel_m())
            } else {
                None
            };
            let (_, centroid) = self.bone.overlap(&c, radius);
            let normal = crate::bone::contact_normal(centroid, &c).unwrap_or_else(Vector3::z);
            // The contact holds the ball, the burr without its deflection, less the voxels'
            // half diagonal: a cut removes the voxels whose centres lie inside the burr, so the
            // voxels left can reach that far into it, and the ball then touches just the
            // material the cut sees (by voxel centres), not a surface the burr just cut.
            let d_bone = bone_pose.rotation.inverse() * self.robot.deflection();
            let ball = radius - 0.5 * 3f64.sqrt() * self.bone.voxel_m();
            self.robot.rest_on_bone(
                patch,
                &-d_bone,
                &normal,
                ball,
                self.contact_stiffness_n_per_m,
                self.contact_friction,
            );
        } else {
            self.robot.leave_bone();
        }
        let f_cutting = bone_pose.rotation * f_bone;
        self.robot.set_burr_force(&f_cutting);
        // What the burr feels: the applied forces and the surface's push of the last step.
        let f_world = match self.robot.bone_surface_force() {
            Some(f) => f_cutting + f,
            None => f_cutting,
        };
        if let Some(u) = &self.compliance {
            // The force acts on the tool; the burr gives way along it.
            let d = crate::sources::unit::deflection(u, &f_world);
            self.robot.set_deflection(&d);
        }
        let penetration = self.bone.penetration(&burr_bone.coords, radius);
        (cut, f_world, f_cutting, penetration)
    }

    /// Advances every world by one physics step.
    pub fn step(&mut self) {
        self.robot.step();
        if let Some(m) = &mut self.master {
            m.world.step();
        }
    }
}
