//! One teleoperated grinding run (SPEC §5's master arm in use): the operator's hand moves the
//! master's handle, the master's wrist point drives the slave (the handheld mechanism of
//! `[robot]` on a fixed mount) through `controller::teleop`, and the master's capstan drives
//! render the haptic fixture and the scaled cutting force.
//!
//! ```text
//! operator ─► hand spring-damper ─► master handle (rapier multibody + capstans)
//!   ─► encoders ─► controller::teleop ─► slave servos ─► slave (rapier) ─► burr cuts bone
//!          ▲                         └─► motor torques (gravity + Jᵀ F, saturated) ─┘
//!          └────────────── cutting force (tool force sensor) ◄─────────────────────┘
//! ```
//!
//! Two rapier worlds step side by side at the physics rate: the master's (its own solver
//! settings, [`MasterWorld::solver_settings`]) and the slave's (the scenario's `[physics]`).
//!
//! The operator model of the handheld scenarios is reused in hand space: the voluntary motion,
//! its start offset and the visual dead zone are scaled by s (the hand moves s times the
//! path, the operator judges errors at the slave), while drift and tremor keep their physical
//! amplitudes (they are properties of the hand). Motion scaling therefore divides their effect
//! at the burr by s — the known benefit of scaled teleoperation, and a model choice.

use crate::bone::CuttingForce;
use crate::disturbance::Operator;
use crate::output::UserError;
use crate::scenario::{param_error, LoadedScenario};
use crate::sim::{self, Frame, RunResult, INTERRUPT};
use crate::world::capstan::Capstan;
use crate::world::master::MasterWorld;
use controller::fixture::{CommandLimits, PlannedPath};
use controller::master::{self as mk, MasterGeometry};
use controller::teleop::{TeleopInputs, TeleopMapping, TeleopParams, Teleoperation};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use serde::Serialize;

/// Time (s) before the measured pass during which the slave moves from its home to the path
/// start with the bone out of reach (the surgeon positioning the tool); not measured.
pub const POSITIONING_S: f64 = 0.5;

/// Wrist joints θ5, θ6, θ7 are held at these angles (rad) by their motors: the slave takes
/// the position of P only. θ6 = 90° keeps the wrist away from its singular ends.
const WRIST_HOLD: [f64; 3] = [0.0, std::f64::consts::FRAC_PI_2, 0.0];

/// Gains of the wrist motors (rapier's acceleration-based motors: √K ≈ 50 Hz, critically
/// damped), as in `tests/master_world.rs`.
const WRIST_STIFFNESS: f64 = 1e5;
const WRIST_DAMPING: f64 = 632.5;

/// A master whose wrist point strays this far (m) from the D-H FK of its joint angles, or
/// whose loops open this far, has come apart in the solver: 100 times the accuracy the
/// mechanism keeps in a stable run (tests/teleop.rs).
pub const UNSTABLE_M: f64 = 1e-4;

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
    /// apart in the solver (wrist point more than [`UNSTABLE_M`] from the D-H FK of its joint
    /// angles, or a loop open by more): the sign of an unstable haptic loop. `None` for a run
    /// that went to its end. The other figures cover the run up to there.
    pub unstable_at_s: Option<f64>,
}

/// The master's part of a [`Frame`].
#[derive(Clone, Copy)]
pub struct MasterFrame<'a> {
    /// The master's world (link poses: `world.robot.link_pose(&world.physics.bodies, name)`).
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
}

/// The mapping's reference: the master configuration of `[master] reference_deg` maps to
/// the middle of the path; master and slave axes are parallel (both z up).
pub(crate) fn mapping_of(
    geom: &MasterGeometry,
    reference_deg: &[f64; 3],
    path: &PlannedPath,
    s: f64,
) -> TeleopMapping {
    let r = reference_deg.map(f64::to_radians);
    TeleopMapping {
        master_ref: mk::fk_position(geom, r[0], r[1], r[2]),
        slave_ref: Point3::from((path.q1.coords + path.q2.coords) * 0.5),
        rotation: UnitQuaternion::identity(),
        scale: s,
    }
}

/// Runs one teleoperated repetition with `seed`.
pub fn run_teleop(
    s: &LoadedScenario,
    seed: u64,
    observer: &mut dyn FnMut(&Frame),
) -> Result<RunResult, UserError> {
    let wall = std::time::Instant::now();
    let sc = &s.scenario;
    let (Some(msec), Some(master_urdf)) = (&sc.master, &s.master_urdf_path) else {
        return Err(UserError::input(format!(
            "{}: master: controller.kind = \"teleoperation\" needs a [master] section",
            s.file.display()
        )));
    };
    let tsec = sc.teleop.clone().unwrap_or_default();
    let scale = tsec.scale;
    let geometry = sim::geometry_of(s)?;
    let master_error = |e: UserError| sim::model_error(s, "master.urdf", master_urdf, e);
    let mgeom = crate::models::master_geometry_of(master_urdf)
        .map_err(|e| master_error(UserError::input(e.to_string())))?;
    let path = sim::planned_path(s);
    let path_len = (path.q2 - path.q1).norm();
    let task = sim::task_frame(&path);
    let radius = sim::burr_radius(s);
    let mapping = mapping_of(&mgeom, &msec.reference_deg, &path, scale);

    // The operator in hand space (see the module documentation).
    let mut op_params = sc.operator.clone();
    op_params.speed_m_s *= scale;
    op_params.start_offset_m = op_params.start_offset_m.map(|v| v * scale);
    op_params.visual_threshold_m *= scale;
    let mut operator = Operator::new(op_params, seed.wrapping_mul(4).wrapping_add(1))
        .map_err(|e| param_error(&s.file, "operator", &e))?;
    let hand = sc.hand;
    // Hand space → master frame: where the hand is when the slave's burr is at Q₁, plus the
    // task axes.
    let hand_origin = mapping.to_master(&path.q1);
    let hand_rot = mapping.rotation.inverse() * task.rotation;
    let hand_point = |h: &Vector3<f64>| Point3::from(hand_origin + hand_rot * h);

    // Slave: the handheld mechanism on a fixed mount, home burr at the path's middle.
    let servo_cfg = &sc.servo;
    let mut robot = sim::Robot::new(s, &geometry, &mapping.slave_ref)?;
    robot.world.fix_base();
    let slave_base = robot.world.base_pose();

    // Master: base fixed at the master world's origin, z up.
    let mut master = MasterWorld::new(
        master_urdf,
        &Isometry3::identity(),
        &MasterWorld::solver_settings(),
    )
    .map_err(master_error)?;
    master.add_handle_mass(hand.mass_kg);
    let cap = msec.capstan;
    let limit = cap.joint_torque_limit_nm();
    let dt = 1.0 / sc.physics.rate_hz;
    let start_task = operator.step(0.0, 0.0, None);
    let start = hand_point(&start_task);
    let theta0 = mk::ik_position(&mgeom, &start.coords).map_err(|e| {
        UserError::input(format!(
            "{}: master.reference_deg: the path's start maps outside the master's reach: {e}",
            s.file.display()
        ))
    })?;
    let theta6 = [
        theta0[0],
        theta0[1],
        theta0[2],
        WRIST_HOLD[0],
        WRIST_HOLD[1],
        WRIST_HOLD[2],
    ];
    if !mk::within_ranges(&theta6) {
        return Err(UserError::input(format!(
            "{}: master.reference_deg: the path's start maps outside Table 1's joint ranges \
             (θ1..θ3 = {:.1}°, {:.1}°, {:.1}°)",
            s.file.display(),
            theta0[0].to_degrees(),
            theta0[1].to_degrees(),
            theta0[2].to_degrees()
        )));
    }
    master.set_configuration(&theta6);
    master.set_targets(&theta6, WRIST_STIFFNESS, WRIST_DAMPING);
    let g0 = master.gravity_torques();
    let mut capstans: [Capstan; 3] =
        std::array::from_fn(|i| Capstan::preloaded(cap, theta0[i], g0[i]));
    master.set_cable_springs(
        cap.cable_stiffness_nm_per_rad,
        &capstans.map(|c| c.mean_angle),
    );

    let params = TeleopParams {
        rate_hz: servo_cfg.rate_hz,
        scale,
        tremor_filter_hz: (tsec.tremor_filter_hz > 0.0).then_some(tsec.tremor_filter_hz),
        fixture_stiffness_n_m: tsec.fixture_stiffness_n_m,
        fixture_damping_n_s_m: tsec.fixture_damping_n_s_m,
        force_feedback_scale: tsec.force_feedback_scale.unwrap_or(1.0 / scale),
        torque_limits_nm: [limit; 3],
        ..TeleopParams::default()
    };
    let limits = CommandLimits {
        workspace_radius_m: sc.controller.workspace_radius_mm * 1e-3,
        max_rate_m_s: sc.controller.max_rate_mm_s * 1e-3,
    };
    let mut ctrl = Teleoperation::new(
        params,
        mgeom,
        geometry,
        slave_base,
        mapping,
        path,
        limits,
        tsec.haptic,
    )
    .map_err(|e| UserError::input(format!("{}: teleop: {e}", s.file.display())))?;

    let mut bone = sim::load_bone(s)?;
    let bone_pose = Isometry3::identity();
    let mut cutting = CuttingForce::new(sim::cutting_model(s));
    let spindle_on = sc.bone.spindle_rpm > 0.0;

    let servo_every = (sc.physics.rate_hz / servo_cfg.rate_hz).round().max(1.0) as usize;
    let pre_steps = (POSITIONING_S / dt).round() as usize;
    let steps = (sc.duration_s / dt).round() as usize;
    let mut tally = sim::Tally::default();
    let mut m = TeleopMetrics {
        torque_limit_nm: [limit; 3],
        ..TeleopMetrics::default()
    };
    let mut haptic_saturated = 0usize;
    let mut measured_steps = 0usize;
    let mut sum_haptic = 0.0;
    let mut sum_hand = 0.0;
    let mut tau_cmd = [g0[0], g0[1], g0[2]];
    let mut haptic_force = Vector3::zeros();
    let mut slave_target = mapping.slave_ref;
    let mut q_cmd = controller::fixture::home_q(&geometry);
    let mut f_cut = Vector3::zeros();
    let mut f_feedback = Vector3::zeros();
    let mut load_comp = Vector3::zeros();
    let mut prev_vel = Vector3::zeros();
    let g_world = Vector3::new(0.0, 0.0, -9.81);
    let (mut target_task, mut target_vel_task) = (start_task, operator.velocity());

    for k in 0..pre_steps + steps {
        if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(sim::interrupted_error());
        }
        let measuring = k >= pre_steps;
        let t = (k as f64 - pre_steps as f64) * dt;
        // 1. The operator: it watches the slave's burr against the drawn path (as unassisted),
        //    judging the error in hand units.
        if measuring {
            let e = task.inverse() * robot.world.burr_centre();
            let seen = Some(Vector3::new(0.0, e.y, e.z) * scale);
            target_task = operator.step(t, dt, seen);
            target_vel_task = operator.velocity();
        }
        let target_acc = hand_rot * (target_vel_task - prev_vel) / dt;
        prev_vel = target_vel_task;
        let target = hand_point(&target_task);
        let target_vel = hand_rot * target_vel_task;
        // 2. The hand on the handle: impedance, the hand's own inertia along its intended
        //    motion and its weight (carried by the arm, not by the master), and the learned
        //    counter-force to the steady force feedback.
        let p = master.wrist_point();
        let v = master.wrist_velocity();
        if hand.load_adaptation_time_s > 0.0 {
            load_comp += (-f_feedback - load_comp) * (dt / hand.load_adaptation_time_s).min(1.0);
        }
        let f_hand = hand.force(&target.coords, &target_vel, &p.coords, &v)
            + target_acc * hand.mass_kg
            + load_comp;
        master.set_handle_force(&(f_hand - g_world * hand.mass_kg));
        // The master's joints as the bodies hold them now (the wrist's encoders, and the
        // capstans' joint side, read them).
        let a = master.joint_angles();
        // 3. Controller at the servo rate: master encoders (on the motors, corrected for the
        //    cable's stretch under the last command), slave encoders, tool force sensor.
        if k % servo_every == 0 {
            let theta_enc: [f64; 3] = std::array::from_fn(|i| {
                capstans[i].encoder_angle() - tau_cmd[i] / cap.cable_stiffness_nm_per_rad
            });
            let enc = robot.encoders();
            // The arm's mass model at the measured angles (the wrist's encoders read their
            // joints directly: their motors hold them).
            let g = master.gravity_torques_at(&[
                theta_enc[0],
                theta_enc[1],
                theta_enc[2],
                a[4],
                a[5],
                a[6],
            ]);
            let out = ctrl.update(&TeleopInputs {
                t,
                master_theta: theta_enc,
                slave_encoders: enc,
                slave_force: f_cut,
                gravity_torques: [g[0], g[1], g[2]],
            });
            q_cmd = out.q_cmd;
            slave_target = out.slave_target;
            tau_cmd = out.master_torque;
            haptic_force = out.haptic_force;
            // The part of the rendered force that is cutting-force feedback (the operator
            // adapts to it as to a tool's weight; not to the fixture's restoring force).
            f_feedback = mapping.vector_to_master(&f_cut)
                * params.force_feedback_scale
                * out.haptic_fraction
                * if tsec.haptic { 1.0 } else { 0.0 };
            let sdt = dt * servo_every as f64;
            robot.servo(&q_cmd, &enc, sdt);
            if measuring {
                tally.tick(out.workspace_saturated);
                haptic_saturated += (out.haptic_fraction < 1.0) as usize;
                for (mx, tau) in m.max_torque_nm.iter_mut().zip(tau_cmd) {
                    *mx = mx.max(tau.abs());
                    m.max_torque_ratio = m.max_torque_ratio.max(tau.abs() / limit);
                }
                let hf = haptic_force.norm();
                sum_haptic += hf;
                m.max_haptic_force_n = m.max_haptic_force_n.max(hf);
            }
        }
        // 4. The capstans carry the motor torques to the joints.
        let omega = master.position_joint_velocities();
        for i in 0..3 {
            capstans[i].step(tau_cmd[i], a[i], omega[i], dt);
        }
        master.set_cable_springs(
            cap.cable_stiffness_nm_per_rad,
            &capstans.map(|c| c.mean_angle),
        );
        // 5. Cutting (only during the measured pass).
        if k == pre_steps {
            // The pass starts from an entry hole at the burr's position, as in the handheld
            // scenarios.
            let burr_bone = bone_pose.inverse() * robot.world.burr_centre();
            bone.cut(&burr_bone.coords, radius);
        }
        let (cut, f, penetration) = robot.cut(
            &mut bone,
            &mut cutting,
            &bone_pose,
            spindle_on,
            radius,
            dt,
            measuring,
        );
        f_cut = f;
        if measuring {
            tally.cutting(&f_cut, penetration, dt);
        }
        // 6. Physics.
        robot.world.step();
        master.step();
        // The master's mechanism as the solver holds it: an unstable haptic loop (a fixture
        // the hand's damping cannot keep passive) throws the arm about until the solver loses
        // its chain and loops; the run stops there and says so.
        let a = master.joint_angles();
        let handle = master.wrist_point();
        let fk = mk::fk_position(&mgeom, a[0], a[1], a[2]);
        let fk_error = (handle.coords - fk).norm();
        let master_loop = master.loop_error();
        if !(fk_error <= UNSTABLE_M && master_loop <= UNSTABLE_M) {
            m.unstable_at_s = Some(t + dt);
            break;
        }
        if !measuring {
            continue;
        }
        // 7. Measurements and observers.
        let burr = robot.world.burr_centre();
        let e = task.inverse() * burr;
        let (loop_error, q_now) = tally.after_step(&e, path_len, &robot.world, &geometry);
        m.max_master_fk_error_mm = m.max_master_fk_error_mm.max(fk_error * 1e3);
        if !(0..3).all(|i| mk::JOINT_RANGES[i].contains(a[i])) {
            m.steps_outside_joint_ranges += 1;
        }
        m.max_coupling_error_mrad = m
            .max_coupling_error_mrad
            .max((a[3] + a[1] + a[2]).abs() * 1e3);
        m.max_master_loop_error_mm = m.max_master_loop_error_mm.max(master_loop * 1e3);
        sum_hand += f_hand.norm();
        measured_steps += 1;
        observer(&Frame {
            step: k - pre_steps,
            t: t + dt,
            burr,
            burr_task: e,
            p_n: slave_target,
            hand_target: target,
            q: q_now,
            q_cmd,
            cutting_force: f_cut,
            hand_force: f_hand,
            tracker: None,
            base: slave_base,
            bone: bone_pose,
            bone_model: &bone,
            cut: &cut,
            penetration,
            loop_error,
            world: &robot.world,
            master: Some(MasterFrame {
                world: &master,
                handle,
                hand_target: target,
                hand_force: f_hand,
                haptic_force,
                torque: tau_cmd,
                slave_target,
            }),
        });
    }
    let ticks = tally.ticks().max(1) as f64;
    m.haptic_saturated_fraction = haptic_saturated as f64 / ticks;
    m.mean_haptic_force_n = sum_haptic / ticks;
    m.mean_hand_force_n = sum_hand / measured_steps.max(1) as f64;
    Ok(tally.result(seed, &bone, measured_steps, Some(m), wall))
}
