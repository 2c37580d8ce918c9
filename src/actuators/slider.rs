//! The slider drives of the handheld robot H (docs/references.md §2: "servo motor + planetary gearbox + ball
//! screw"): each realises its velocity command within its speed and acceleration limits; the
//! world turns the realised velocity into rapier's force-limited joint motor (the drive's inner
//! velocity loop).

use nalgebra::Vector3;

/// A slider drive's limits as the world uses them: the drive's inner velocity loop, modelled as a stiff
/// velocity motor on the prismatic joint, limited by what motor, gearbox and ball screw can do
/// (from the URDF's `surgbench:actuator`). The position loop runs in the controller crate
/// ([`controller::fixture::SliderServo`]).
///
/// The rotor's inertia seen through gearbox and screw (J·(2π·gear/lead)², 235 kg for the
/// shipped drive) acts on the slider's motion relative to the base only; rapier cannot attach a
/// mass to a joint coordinate, so it enters as the drive's acceleration limit
/// (peak force / reflected mass) on the velocity command instead of as a body mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveParams {
    /// Largest slider force (N): continuous motor torque through gearbox and screw.
    pub max_force_n: f64,
    /// Largest slider speed (m/s): no-load motor speed through gearbox and screw.
    pub max_speed_m_s: f64,
    /// Largest slider acceleration (m/s²): stall force over the reflected rotor mass.
    pub max_accel_m_s2: f64,
    /// Velocity-loop stiffness of the drive (N per m/s of velocity error).
    pub velocity_gain_n_s_m: f64,
}

impl DriveParams {
    /// The drive of an actuator description, with the given velocity-loop stiffness.
    pub fn from_actuator(a: &crate::models::Actuator, velocity_gain_n_s_m: f64) -> Self {
        DriveParams {
            max_force_n: a.continuous_force_n(),
            max_speed_m_s: a.max_speed_m_s(),
            max_accel_m_s2: a.peak_force_n() / a.reflected_mass_kg().max(1e-9),
            velocity_gain_n_s_m,
        }
    }
}

/// The three slider drives' state: the velocity each realises.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliderDrives {
    /// Their limits.
    pub params: DriveParams,
    /// Velocities as the drives realise them (m/s, acceleration-limited).
    pub velocity: Vector3<f64>,
}

impl SliderDrives {
    /// Drives at rest.
    pub fn new(params: DriveParams) -> Self {
        SliderDrives {
            params,
            velocity: Vector3::zeros(),
        }
    }

    /// The velocities (m/s) the drives reach for `v_cmd` held for `dt` seconds: within the
    /// speed limit and within `max_accel · dt` of the previous ones.
    pub fn realise(&mut self, v_cmd: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        let d = self.params;
        let dv_max = d.max_accel_m_s2 * dt;
        for i in 0..3 {
            let v0 = self.velocity[i];
            self.velocity[i] = v_cmd[i]
                .clamp(-d.max_speed_m_s, d.max_speed_m_s)
                .clamp(v0 - dv_max, v0 + dv_max);
        }
        self.velocity
    }
}

/// The drive train between a slider's motor (where its encoder sits) and the slider: the ball
/// screw's lead error, the lost motion at reversal (the gearhead's backlash and the screw's
/// axial play) and where the homing put the encoder's zero (docs/references.md §7).
///
/// * The slider moves (1 + ε_i) times the travel the motor's encoder counts (the lead error).
/// * The motor side leads the slider by a gap g_i within ±h/2 (h the lost motion): while the
///   motor crosses the gap, after a reversal, the slider stays where it is (the screw's
///   friction holds it; the play is load-independent here, so a slider whose load never
///   reverses is taken to lose motion all the same: the pessimistic reading); outside it the
///   slider follows the motor.
/// * The encoder reads zero with the slider z_i from the unit's own zero (the homing's
///   repeatability).
///
/// So the encoder reads m_i = (s_i − z_i) / (1 + ε_i) + g_i for the slider at s_i. The world
/// starts every slider at the same position; the servo then takes up the few µm the drive train
/// puts between encoder and slider in its first milliseconds (a homed robot's move to home).
/// With every error zero the train passes positions and velocities through unchanged, bit for
/// bit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriveTrain {
    /// ε_i, the screws' relative lead errors.
    pub lead_error: [f64; 3],
    /// h, the lost motion at reversal (m).
    pub lost_motion_m: f64,
    /// z_i, where the homing left each encoder's zero (m of slider travel).
    pub zero_m: [f64; 3],
    /// g_i, the motor side's lead over the slider (m, within ±h/2). The homing's last move
    /// was towards +q (from the switch to mid-stroke), so the gap starts at +h/2.
    gap_m: [f64; 3],
}

impl DriveTrain {
    /// A train with these errors, its gaps closed towards +q (the homing's last move).
    pub fn new(lead_error: [f64; 3], lost_motion_m: f64, zero_m: [f64; 3]) -> Self {
        DriveTrain {
            lead_error,
            lost_motion_m,
            zero_m,
            gap_m: [0.5 * lost_motion_m; 3],
        }
    }

    /// Whether the train passes everything through (no error at all).
    pub fn is_exact(&self) -> bool {
        self.lead_error == [0.0; 3] && self.lost_motion_m == 0.0 && self.zero_m == [0.0; 3]
    }

    /// The sliders' positions (m) at which the encoders read `m` with the gaps as they are:
    /// the inverse of [`DriveTrain::motor_positions`].
    pub fn slider_positions(&self, m: &Vector3<f64>) -> Vector3<f64> {
        if self.is_exact() {
            return *m;
        }
        Vector3::from_fn(|i, _| {
            self.zero_m[i] + (m[i] - self.gap_m[i]) * (1.0 + self.lead_error[i])
        })
    }

    /// Where the motors' encoders put the sliders at `s` (m): m_i (before quantisation).
    pub fn motor_positions(&self, s: &Vector3<f64>) -> Vector3<f64> {
        if self.is_exact() {
            return *s;
        }
        Vector3::from_fn(|i, _| {
            (s[i] - self.zero_m[i]) / (1.0 + self.lead_error[i]) + self.gap_m[i]
        })
    }

    /// The sliders' velocities (m/s) for the motors' realised velocities `v` (m/s of encoder
    /// travel) over `dt`: zero while a motor crosses its gap, the motor's beyond it.
    pub fn slider_velocities(&mut self, v: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        if self.is_exact() {
            return *v;
        }
        let half = 0.5 * self.lost_motion_m;
        Vector3::from_fn(|i, _| {
            let free = if half > 0.0 && dt > 0.0 {
                let g = self.gap_m[i] + v[i] * dt;
                let held = g.clamp(-half, half);
                self.gap_m[i] = held;
                (g - held) / dt
            } else {
                v[i]
            };
            free * (1.0 + self.lead_error[i])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exact_train_passes_everything_through() {
        let mut t = DriveTrain::default();
        let s = Vector3::new(0.0123456789, -3.3e-3, 1e-9);
        assert_eq!(t.motor_positions(&s), s);
        assert_eq!(t.slider_velocities(&s, 1e-3), s);
    }

    #[test]
    fn a_reversal_loses_the_lost_motion() {
        // 10 µm of lost motion: after a reversal the motor travels 10 µm before the slider moves.
        let h = 10e-6;
        let mut t = DriveTrain::new([0.0; 3], h, [0.0; 3]);
        let dt = 1e-3;
        let (mut motor, mut slider) = (0.0, 0.0);
        let mut step = |v: f64, motor: &mut f64, slider: &mut f64| {
            let vs = t.slider_velocities(&Vector3::new(v, 0.0, 0.0), dt);
            *motor += v * dt;
            *slider += vs.x * dt;
        };
        // Forwards (the gap already closed towards +q): the slider follows.
        for _ in 0..20 {
            step(1e-3, &mut motor, &mut slider);
        }
        assert!((slider - motor).abs() < 1e-12, "{slider} vs {motor}");
        // Backwards by 30 µm: the first 10 µm are lost.
        for _ in 0..30 {
            step(-1e-3, &mut motor, &mut slider);
        }
        assert!((motor - -10e-6).abs() < 1e-12);
        assert!((slider - (20e-6 - 20e-6)).abs() < 1e-12, "{slider}");
        // The encoder (motor side) reads the slider plus the gap, now −h/2.
        let m = t.motor_positions(&Vector3::new(slider, 0.0, 0.0));
        assert!((m.x - (slider - 0.5 * h)).abs() < 1e-15);
    }

    #[test]
    fn the_lead_error_scales_the_travel_and_the_zero_shifts_the_reading() {
        let mut t = DriveTrain::new([1e-4, 0.0, -1e-4], 0.0, [0.0, 2e-6, 0.0]);
        let v = t.slider_velocities(&Vector3::new(1e-3, 1e-3, 1e-3), 1e-3);
        assert!((v.x - 1.0001e-3).abs() < 1e-15 && (v.z - 0.9999e-3).abs() < 1e-15);
        let m = t.motor_positions(&Vector3::new(0.01, 0.01, 0.01));
        assert!((m.x - 0.01 / 1.0001).abs() < 1e-15);
        assert!((m.y - 0.009998).abs() < 1e-15);
    }
}
