//! The slider drives' embedded position loops (docs/references.md §3: EtherCAT servo at 1 kHz): from the
//! slider command and the encoder reading to the velocity command of each drive. The loop law
//! itself is the controller crate's [`SliderServo`] (it would run on the drive).

use controller::fixture::SliderServo;
use nalgebra::Vector3;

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
