//! The robot on a fixed mount, tool down, driven by its own servo loops at the controller's rate
//! to slider commands, with nothing in contact: the setting of the paper's workspace and
//! positioning experiments and of the kinematic calibration's measurements.

use crate::output::UserError;
use crate::run::plant::Plant;
use crate::run::Model;
use nalgebra::{Point3, Vector3};

/// Seconds a commanded move is given before its end point is measured: the drives cover the
/// largest move of the experiments (12.5 mm at 23.7 mm/s) in 0.53 s, and the position loop
/// (150/s) then settles within 1 µm in 0.1 s.
pub const SETTLE_S: f64 = 0.7;

/// A unit on the bench.
pub struct Bench<'a> {
    model: &'a Model,
    plant: Plant,
    q_cmd: Vector3<f64>,
    step: usize,
}

impl<'a> Bench<'a> {
    /// The unit of `model` on the mount after the homing of stream `homing_seed`, every slider
    /// at mid-stroke.
    pub fn new(model: &'a Model, homing_seed: u64) -> Result<Bench<'a>, UserError> {
        let mut plant = Plant::new(model, &Point3::origin(), model.drive_train(homing_seed))?;
        plant.robot.fix_base();
        Ok(Bench {
            model,
            plant,
            q_cmd: controller::fixture::home_q(&model.geometry),
            step: 0,
        })
    }

    /// The slider encoders (m).
    pub fn encoders(&self) -> Vector3<f64> {
        self.model
            .encoder
            .read3(&self.plant.robot.motor_positions())
    }

    /// Runs the servo towards `q_cmd` for `seconds`, the command ramped at the controller's
    /// rate limit as the device would.
    pub fn hold(&mut self, q_cmd: &Vector3<f64>, seconds: f64) {
        let rates = self.model.rates;
        let n = (seconds / rates.dt).round() as usize;
        let limits = self.model.limits;
        for _ in 0..n {
            if rates.servo.due(self.step) {
                self.q_cmd = controller::fixture::limit_command(
                    &self.model.geometry,
                    &limits,
                    &self.q_cmd,
                    q_cmd,
                    rates.servo_dt(),
                );
                let enc = self.encoders();
                let q = self.q_cmd;
                self.plant.servo(&q, &enc, rates.servo_dt(), None, None);
            }
            self.plant.step();
            self.step += 1;
        }
    }

    /// Moves to `q_cmd` and returns where the burr centre settles (base frame, m, the truth).
    pub fn move_to(&mut self, q_cmd: &Vector3<f64>) -> Vector3<f64> {
        self.hold(q_cmd, SETTLE_S);
        self.burr()
    }

    /// The burr centre now (base frame, m).
    pub fn burr(&self) -> Vector3<f64> {
        self.plant.robot.burr_in_base().coords
    }

    /// The robot's world (its link poses, its joints' swivels).
    pub fn robot(&self) -> &crate::world::handheld::HandheldWorld {
        &self.plant.robot
    }

    /// The base's pose in the world (the tracker's frame).
    pub fn base_pose(&self) -> nalgebra::Isometry3<f64> {
        self.plant.robot.base_pose()
    }
}
