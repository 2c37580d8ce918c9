//! The slider drives' embedded position loops (docs/references.md §3: EtherCAT servo at 1 kHz): from the
//! slider command and the encoder reading to the velocity command of each drive. The loop law
//! itself is the controller crate's [`SliderServo`] (it would run on the drive).

use crate::validate::{closed, number, Key, Problems};
use controller::fixture::SliderServo;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// `[servo]`: the embedded position loop and the drives' inner loop. The drive hardware
/// (motor, gearbox, ball screw) comes from the URDF's `surgbench:actuator` elements.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ServoSection {
    /// Servo (position-loop) rate (Hz; docs/references.md §3: EtherCAT at 1000 Hz).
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

impl ServoSection {
    /// Every key's range, and the servo's rate at most the physics rate `physics_hz` (the
    /// loops run on physics steps).
    // Written `!(a > b)` so that a NaN, reported by its key's own range, does not break the
    // rule as well.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn problems(&self, physics_hz: f64) -> Problems {
        let mut p = Problems::new();
        p.num(&SERVO_RATE, self.rate_hz);
        p.check(
            SERVO_RATE.key,
            number(self.rate_hz),
            !(self.rate_hz > physics_hz),
            format!("≤ physics.rate_hz = {}", number(physics_hz)),
        );
        p.num(&SERVO_KP, self.kp_per_s);
        p.num(&SERVO_KD, self.kd);
        p.num(&SERVO_VELOCITY_GAIN, self.velocity_gain_n_s_m);
        p.int(&SERVO_COUNTS, self.encoder_counts_per_rev);
        p
    }
}

/// `[servo]`'s keys (in the scenario's top-level table, `scenario::KEYS`).
pub const SERVO_RATE: Key = Key::number(
    "servo.rate_hz",
    "Hz",
    "1000",
    closed(200.0),
    closed(100_000.0),
    "docs/references.md §3: EtherCAT at 1 kHz; the teleoperation's 50 Hz velocity filter needs 200 Hz to stay well below Nyquist",
)
.rule("≤ physics.rate_hz");
pub const SERVO_KP: Key = Key::number(
    "servo.kp_per_s",
    "1/s",
    "150",
    closed(1.0),
    closed(5000.0),
    "150/s puts the loop's bandwidth at the drive's acceleration limit; 5000/s is far past the drives' bandwidth",
);
pub const SERVO_KD: Key = Key::number(
    "servo.kd",
    "",
    "0",
    closed(0.0),
    closed(10.0),
    "a dimensionless derivative gain (0 by default); a large one only amplifies the encoder's quantisation",
);
pub const SERVO_VELOCITY_GAIN: Key = Key::number(
    "servo.velocity_gain_n_s_m",
    "N·s/m",
    "5000",
    closed(10.0),
    closed(100_000.0),
    "the drives' inner velocity loop as a rapier motor; 20× the default is far stiffer than a ball-screw drive",
);
pub const SERVO_COUNTS: Key = Key::integer(
    "servo.encoder_counts_per_rev",
    "",
    "8192",
    1,
    1 << 24,
    "a 2048-line encoder read ×4; 24 bits is the finest motor encoder sold",
);

/// The three position loops.
#[derive(Clone, Copy, Debug)]
pub struct PositionLoops {
    loops: [SliderServo; 3],
}

impl PositionLoops {
    /// Loops of gain `kp_per_s` (1/s) and derivative gain `kd`, their velocity commands
    /// limited to `max_speed_m_s`.
    pub fn new(kp_per_s: f64, kd: f64, max_speed_m_s: f64) -> Self {
        PositionLoops {
            loops: [SliderServo::new(kp_per_s, kd, max_speed_m_s); 3],
        }
    }

    /// One tick towards `q_cmd` (m) from the encoder readings `enc` (m), the command held for
    /// `dt` seconds: the drives' velocity commands (m/s).
    pub fn update(&mut self, q_cmd: &Vector3<f64>, enc: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.loops[i].update(q_cmd[i], enc[i], dt))
    }

    /// The same with the law's velocity offsets `v` (m/s) added (CiA 402 object 0x60B1).
    pub fn update_with(
        &mut self,
        q_cmd: &Vector3<f64>,
        v: &Vector3<f64>,
        enc: &Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.loops[i].update_with(q_cmd[i], v[i], enc[i], dt))
    }
}
