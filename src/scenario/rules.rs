//! The checks of a scenario as a whole: each key's range, and the rules that link keys (a
//! geometry that reaches its platform, the servo below the physics rate, the teleoperated
//! parameters the controller crate accepts).

use super::keys::*;
use super::sections::{AnatomySection, ControllerKind, Scenario, ServoSection, TeleopSection};
use crate::actuators::servo::SERVO_RATE;
use crate::disturbance::OperatorParams;
use crate::validate::{number, Problem, Problems};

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
        p.0.extend(s.problems(ph.rate_hz).0);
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
        if let Some(a) = &self.anatomy {
            anatomy_problems(a, &mut p);
        }
        p.nums(&Q1, &self.path.q1_mm);
        p.nums(&Q2, &self.path.q2_mm);
        let len: f64 = (0..3)
            .map(|i| (self.path.q2_mm[i] - self.path.q1_mm[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        // A plan's segments are checked one by one when it is read (compile::plan).
        let plan = self.path.plan.is_some();
        p.check(
            "path",
            format!("{} mm between Q1 and Q2", number(len)),
            plan || !(len <= 1.0),
            "Q1 and Q2 at least 1 mm apart",
        );
        let across = (self.path.q2_mm[0] - self.path.q1_mm[0])
            .hypot(self.path.q2_mm[1] - self.path.q1_mm[1]);
        p.check(
            "path",
            format!("{} mm between Q1 and Q2 in x, y", number(across)),
            plan || !(across < 1.0),
            "Q1 and Q2 at least 1 mm apart horizontally (the task frame's Z_s is the bone's up made orthogonal to the path)",
        );
        let teleop = self.controller.kind == ControllerKind::Teleoperation;
        if let (true, Some(f)) = (teleop, &self.path.plan) {
            p.check(
                PATH_PLAN.key,
                format!("{:?}", f.display().to_string()),
                false,
                "not with controller.kind = \"teleoperation\": the master's operator follows the paper's straight course",
            );
        }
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
        p.0.extend(self.force_sensor.problems().0);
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

/// The `[anatomy]` keys' ranges and the rules that link them.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn anatomy_problems(a: &AnatomySection, p: &mut Problems) {
    let shown = |o: &Option<std::path::PathBuf>| {
        o.as_ref().map_or("(missing)".to_string(), |f| {
            format!("{:?}", f.display().to_string())
        })
    };
    p.check(
        ANATOMY_SLICES.key,
        shown(&a.slices),
        !(a.volume.is_some() && a.slices.is_some()),
        "left out with anatomy.volume (one label volume)",
    );
    if a.slices.is_some() || a.slices_size_mm.is_some() {
        p.check(
            ANATOMY_SLICES_SIZE.key,
            a.slices_size_mm
                .map_or("(missing)".to_string(), |s| format!("{s:?}")),
            a.slices.is_some() && a.slices_size_mm.is_some(),
            "given together with anatomy.slices (a PNG has no voxel size)",
        );
    }
    if let Some(s) = &a.slices_size_mm {
        p.nums(&ANATOMY_SLICES_SIZE, s);
    }
    let volume = a.volume.is_some() || a.slices.is_some();
    let critical = !a.critical().is_empty();
    p.check(
        ANATOMY_CRITICAL_MESH.key,
        shown(&a.critical_mesh),
        a.critical_mesh.is_some() || (volume && critical),
        "given, or a volume with a critical label: the safety boundary is the critical structures' surface",
    );
    let bone = [a.cortical_label, a.cancellous_label];
    p.check(
        ANATOMY_CRITICAL_LABELS.key,
        format!("{:?}", a.critical_labels),
        !a.critical_labels
            .iter()
            .any(|l| *l != 0 && bone.contains(l)),
        format!("none of them a bone label ({bone:?})"),
    );
    p.check(
        ANATOMY_CANCELLOUS_LABEL.key,
        a.cancellous_label.to_string(),
        a.cancellous_label != a.cortical_label && a.cancellous_label != 0 && a.cortical_label != 0,
        "not 0 (background) and not anatomy.cortical_label",
    );
    p.num(&ANATOMY_SHELL, a.cortical_shell_mm);
    p.num(&ANATOMY_ENERGY_RATIO, a.cortical_energy_ratio);
}
