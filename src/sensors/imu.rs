//! A 6-axis IMU on the handle (the robot base), for the `imu_fusion` law: an Analog Devices
//! ADIS16470 (data sheet Rev. C, 2019), read at 1 kHz over SPI.
//!
//! Per sample, over the interval since the last one, each axis reads the mean angular rate
//! (gyro) and the mean specific force (accelerometer: acceleration less gravity) of the base
//! frame, in the base frame, plus
//!
//! * white noise of the data sheet's density, sd = density / √(sample interval);
//! * a bias: a first-order Gauss–Markov process per axis whose sd is the data sheet's in-run
//!   bias stability and whose correlation time is `bias_time_s` (no figure: a prior), started
//!   from its stationary distribution;
//! * saturation at the data sheet's range.
//!
//! The truth comes from the base's poses at the physics rate (finite differences of the
//! simulated motion: the rate from the rotation increment, the acceleration from the velocity
//! increment), so the IMU sees exactly what the rapier world does. An IMU fault (a bias jump)
//! adds to the bias while it lasts. Seeded and deterministic.

use crate::disturbance::Gaussian;
use crate::validate::{closed, open, Key, Problems};
use controller::estimator::{ImuSample, GRAVITY};
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Standard gravity (m/s²) for the data sheet's g and µg.
const G0: f64 = 9.80665;

/// `[imu]`: the handle's IMU (used by `controller.kind = "imu_fusion"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuParams {
    /// Sample rate (Hz). Default 1000: the servo rate (the ADIS16470 samples at 2 kHz and
    /// decimates).
    pub rate_hz: f64,
    /// Gyro rate noise density (°/s/√Hz). Default 0.008: ADIS16470 data sheet, features.
    pub gyro_noise_dps_rthz: f64,
    /// Gyro in-run bias stability (°/h). Default 8: ADIS16470 data sheet, features.
    pub gyro_bias_dph: f64,
    /// Accelerometer noise density (µg/√Hz). Default 63: the data sheet's velocity random walk
    /// 0.037 m/s/√h (Table 1, as read; not in the copy the bench could check) as a white-noise
    /// density; a prior 20–200 µg/√Hz (MEMS IMUs of this class span it).
    pub accel_noise_ug_rthz: f64,
    /// Accelerometer in-run bias stability (µg). Default 13: ADIS16470 data sheet, features.
    pub accel_bias_ug: f64,
    /// Correlation time of both biases (s). Default 100: no figure (the Allan minimum of such
    /// parts lies at 10–1000 s); a prior.
    pub bias_time_s: f64,
    /// Gyro range (°/s). Default 2000: ADIS16470 data sheet.
    pub gyro_range_dps: f64,
    /// Accelerometer range (g). Default 40: ADIS16470 data sheet.
    pub accel_range_g: f64,
}

impl Default for ImuParams {
    fn default() -> Self {
        ImuParams {
            rate_hz: 1000.0,
            gyro_noise_dps_rthz: 0.008,
            gyro_bias_dph: 8.0,
            accel_noise_ug_rthz: 63.0,
            accel_bias_ug: 13.0,
            bias_time_s: 100.0,
            gyro_range_dps: 2000.0,
            accel_range_g: 40.0,
        }
    }
}

/// The `[imu]` keys.
pub const KEYS: &[Key] = &[
    Key::number(
        "imu.rate_hz",
        "Hz",
        "1000",
        closed(10.0),
        closed(10_000.0),
        "ADIS16470: 2 kHz internal; at most one sample a physics step is delivered, the rest averaged",
    ),
    Key::number(
        "imu.gyro_noise_dps_rthz",
        "°/s/√Hz",
        "0.008",
        closed(0.0),
        closed(1.0),
        "ADIS16470 data sheet; 1 °/s/√Hz is a consumer part's hundredfold",
    ),
    Key::number(
        "imu.gyro_bias_dph",
        "°/h",
        "8",
        closed(0.0),
        closed(36_000.0),
        "ADIS16470 data sheet; 10 °/s of bias is a broken gyro",
    ),
    Key::number(
        "imu.accel_noise_ug_rthz",
        "µg/√Hz",
        "63",
        closed(0.0),
        closed(10_000.0),
        "a prior 20–200 (the data sheet's velocity random walk); 10 mg/√Hz is no navigation sensor",
    ),
    Key::number(
        "imu.accel_bias_ug",
        "µg",
        "13",
        closed(0.0),
        closed(100_000.0),
        "ADIS16470 data sheet; 0.1 g of bias is a broken accelerometer",
    ),
    Key::number(
        "imu.bias_time_s",
        "s",
        "100",
        open(0.0),
        closed(1e6),
        "a prior 10–1000 s; the bias is a Gauss–Markov process with this correlation time",
    ),
    Key::number(
        "imu.gyro_range_dps",
        "°/s",
        "2000",
        open(0.0),
        closed(10_000.0),
        "ADIS16470: ±2000 °/s; readings beyond the range saturate",
    ),
    Key::number(
        "imu.accel_range_g",
        "g",
        "40",
        open(0.0),
        closed(1000.0),
        "ADIS16470: ±40 g; readings beyond the range saturate",
    ),
];

impl ImuParams {
    /// Every problem, each with its `imu.` key.
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        let v = [
            self.rate_hz,
            self.gyro_noise_dps_rthz,
            self.gyro_bias_dph,
            self.accel_noise_ug_rthz,
            self.accel_bias_ug,
            self.bias_time_s,
            self.gyro_range_dps,
            self.accel_range_g,
        ];
        for (k, x) in KEYS.iter().zip(v) {
            p.num(k, x);
        }
        p
    }

    /// Gyro white noise (rad/s/√Hz).
    pub fn gyro_noise(&self) -> f64 {
        self.gyro_noise_dps_rthz.to_radians()
    }
    /// Accelerometer white noise (m/s²/√Hz).
    pub fn accel_noise(&self) -> f64 {
        self.accel_noise_ug_rthz * 1e-6 * G0
    }
    /// Gyro bias sd (rad/s).
    pub fn gyro_bias_sd(&self) -> f64 {
        (self.gyro_bias_dph / 3600.0).to_radians()
    }
    /// Accelerometer bias sd (m/s²).
    pub fn accel_bias_sd(&self) -> f64 {
        self.accel_bias_ug * 1e-6 * G0
    }
}

/// The IMU of one repetition.
#[derive(Clone)]
pub struct Imu {
    params: ImuParams,
    rng: Pcg64Mcg,
    gauss: Gaussian,
    period: f64,
    /// The base's previous pose and velocity (physics steps).
    prev: Option<(Isometry3<f64>, Option<Vector3<f64>>)>,
    /// Sums over the sample interval being measured: rate, specific force, time.
    sum_w: Vector3<f64>,
    sum_f: Vector3<f64>,
    sum_t: f64,
    bias_g: Vector3<f64>,
    bias_a: Vector3<f64>,
    /// Extra biases of an IMU fault (rad/s, m/s²).
    pub fault_bias: (Vector3<f64>, Vector3<f64>),
    ready: Option<ImuSample>,
}

impl Imu {
    /// An IMU with `params`, seeded with `seed`.
    pub fn new(params: ImuParams, seed: u64) -> Imu {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut gauss = Gaussian::default();
        let bias_g = gauss.vector3(&mut rng, params.gyro_bias_sd());
        let bias_a = gauss.vector3(&mut rng, params.accel_bias_sd());
        Imu {
            period: 1.0 / params.rate_hz,
            params,
            rng,
            gauss,
            prev: None,
            sum_w: Vector3::zeros(),
            sum_f: Vector3::zeros(),
            sum_t: 0.0,
            bias_g,
            bias_a,
            fault_bias: (Vector3::zeros(), Vector3::zeros()),
            ready: None,
        }
    }

    /// One physics step of length `dt` ending at `t`, the base now at `pose`.
    pub fn step(&mut self, t: f64, dt: f64, pose: &Isometry3<f64>) {
        let Some((p0, v0)) = self.prev else {
            self.prev = Some((*pose, None));
            return;
        };
        let v1 = (pose.translation.vector - p0.translation.vector) / dt;
        self.prev = Some((*pose, Some(v1)));
        let Some(v0) = v0 else {
            return;
        };
        // Body-frame rate from the rotation increment, specific force from the velocity
        // increment (world), both over this step.
        let w = (p0.rotation.inverse() * pose.rotation).scaled_axis() / dt;
        let a = (v1 - v0) / dt;
        let f = pose.rotation.inverse() * (a - GRAVITY);
        self.sum_w += w * dt;
        self.sum_f += f * dt;
        self.sum_t += dt;
        if self.sum_t + 1e-12 < self.period {
            return;
        }
        let n = self.sum_t;
        let (w, f) = (self.sum_w / n, self.sum_f / n);
        self.sum_w = Vector3::zeros();
        self.sum_f = Vector3::zeros();
        self.sum_t = 0.0;
        // The biases' Gauss–Markov step over the sample interval, then the white noise.
        let p = &self.params;
        let phi = (-n / p.bias_time_s).exp();
        let s = (1.0 - phi * phi).sqrt();
        let dg = self.gauss.vector3(&mut self.rng, p.gyro_bias_sd() * s);
        let da = self.gauss.vector3(&mut self.rng, p.accel_bias_sd() * s);
        self.bias_g = self.bias_g * phi + dg;
        self.bias_a = self.bias_a * phi + da;
        let ng = self.gauss.vector3(&mut self.rng, p.gyro_noise() / n.sqrt());
        let na = self
            .gauss
            .vector3(&mut self.rng, p.accel_noise() / n.sqrt());
        let (rg, ra) = (p.gyro_range_dps.to_radians(), p.accel_range_g * G0);
        let gyro = (w + self.bias_g + self.fault_bias.0 + ng).map(|x| x.clamp(-rg, rg));
        let accel = (f + self.bias_a + self.fault_bias.1 + na).map(|x| x.clamp(-ra, ra));
        self.ready = Some(ImuSample {
            t,
            dt: n,
            gyro,
            accel,
        });
    }

    /// The sample completed since the last call, if any.
    pub fn take(&mut self) -> Option<ImuSample> {
        self.ready.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn a_handle_at_rest_reads_gravity_and_the_noise_of_the_data_sheet() {
        let p = ImuParams::default();
        let mut imu = Imu::new(p.clone(), 3);
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let pose = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.1), down);
        let mut samples = Vec::new();
        for k in 0..20_000 {
            imu.step(k as f64 * 1e-3, 1e-3, &pose);
            samples.extend(imu.take());
        }
        assert_eq!(samples.len(), 20_000 - 2);
        let n = samples.len() as f64;
        let mean_z = samples.iter().map(|s| s.accel.z).sum::<f64>() / n;
        // Tool down: the body z axis points down, so the specific force reads −g on it.
        assert!((mean_z + 9.81).abs() < 1e-3, "{mean_z}");
        let sd_x = (samples.iter().map(|s| s.accel.x.powi(2)).sum::<f64>() / n).sqrt();
        let want = p.accel_noise() / 1e-3f64.sqrt();
        assert!((sd_x / want - 1.0).abs() < 0.05, "{sd_x} vs {want}");
        let sd_g = (samples.iter().map(|s| s.gyro.y.powi(2)).sum::<f64>() / n).sqrt();
        let want = p.gyro_noise() / 1e-3f64.sqrt();
        assert!((sd_g / want - 1.0).abs() < 0.05, "{sd_g} vs {want}");
    }

    #[test]
    fn the_imu_reads_the_motion_of_the_base() {
        let p = ImuParams {
            gyro_noise_dps_rthz: 0.0,
            accel_noise_ug_rthz: 0.0,
            gyro_bias_dph: 0.0,
            accel_bias_ug: 0.0,
            ..ImuParams::default()
        };
        let mut imu = Imu::new(p, 1);
        // Spinning at 0.5 rad/s about z, accelerating at 0.2 m/s² along x, upright.
        for k in 0..100 {
            let t = k as f64 * 1e-3;
            let pose = Isometry3::from_parts(
                Translation3::new(0.1 * t * t, 0.0, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 * t),
            );
            imu.step(t, 1e-3, &pose);
            if let (Some(s), true) = (imu.take(), k > 10) {
                assert!((s.gyro - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-9);
                let want = pose.rotation.inverse() * Vector3::new(0.2, 0.0, 9.81);
                assert!((s.accel - want).norm() < 1e-3, "{:?}", s.accel);
            }
        }
    }
}
