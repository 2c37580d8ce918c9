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
