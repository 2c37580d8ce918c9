//! Estimators of the handheld robot's base pose (and of the bone's) for the fixture laws beyond
//! the paper: each turns the tracker's delayed 20 Hz samples (and, for [`Eskf`], a 1 kHz IMU on
//! the handle) into a pose at the present servo tick.
//!
//! * [`PoseKf`]: a constant-velocity Kalman filter per translation axis and per rotation-vector
//!   axis (white-acceleration process noise, Bar-Shalom, *Estimation with Applications to
//!   Tracking and Navigation*, 2001, §6.2.2), updated at each sample's measurement time and
//!   extrapolated to the tick: the tracker's latency compensated.
//! * [`Eskf`]: an error-state Kalman filter on position, velocity, attitude and both IMU biases
//!   (Solà, *Quaternion kinematics for the error-state Kalman filter*, 2017, §5–7), propagated
//!   with every IMU sample and corrected by each tracker sample at the time it was taken (the
//!   filter's history is rewound to that time and propagated again: a delayed measurement
//!   handled exactly).
//!
//! Both see measurements only. Units SI; the world frame is the tracker's, z up.

use nalgebra::{Isometry3, Matrix2, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// Gravity in the tracker (world) frame, m/s² (the tracker is mounted level, z up).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// One IMU sample as the controller reads it: the mean angular rate and specific force over
/// the interval `dt` ending at `t` (the ADIS16470's delta-angle and delta-velocity outputs over
/// the interval), body (handle) frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// End of the interval (controller clock, s).
    pub t: f64,
    /// Length of the interval (s).
    pub dt: f64,
    /// Angular rate (rad/s).
    pub gyro: Vector3<f64>,
    /// Specific force (m/s²): acceleration less gravity.
    pub accel: Vector3<f64>,
}

/// What the estimators assume of their sensors (the datasheets' figures; set from the
/// scenario's `[tracker]` and `[imu]` sections, not from the simulated truth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorParams {
    /// Per-axis sd of a tracker position sample (m).
    pub position_sd_m: f64,
    /// Per-axis sd of a tracker rotation sample (rad).
    pub rotation_sd_rad: f64,
    /// The constant-velocity model's white-acceleration density, (m/s²)²/Hz.
    pub accel_psd: f64,
    /// Its angular counterpart, (rad/s²)²/Hz.
    pub angular_accel_psd: f64,
    /// The bone marker's white-acceleration density, (m/s²)²/Hz (the bone moves with
    /// respiration, not with the hand).
    pub bone_accel_psd: f64,
    /// Its angular counterpart, (rad/s²)²/Hz.
    pub bone_angular_accel_psd: f64,
    /// Longest extrapolation (s): beyond it the estimate is held (tracking lost).
    pub max_horizon_s: f64,
    /// Gyro white noise (rad/s/√Hz).
    pub gyro_noise: f64,
    /// Accelerometer white noise (m/s²/√Hz).
    pub accel_noise: f64,
    /// Gyro bias: sd (rad/s) and correlation time (s) of its first-order Gauss–Markov model.
    pub gyro_bias_sd: f64,
    /// Accelerometer bias sd (m/s²).
    pub accel_bias_sd: f64,
    /// Correlation time of both biases (s).
    pub bias_time_s: f64,
}

impl EstimatorParams {
    /// The parameters of the bone marker's filter: the bone's own process densities.
    pub fn for_bone(&self) -> EstimatorParams {
        EstimatorParams {
            accel_psd: self.bone_accel_psd,
            angular_accel_psd: self.bone_angular_accel_psd,
            ..*self
        }
    }
}

/// A scalar constant-velocity Kalman filter: state (x, ẋ) at the last measurement time.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cv {
    x: f64,
    v: f64,
    p: Matrix2<f64>,
    t: f64,
}

impl Cv {
    fn new(t: f64, x: f64, r: f64) -> Cv {
        Cv {
            x,
            v: 0.0,
            // The velocity is unknown at the first sample: a hand moves at up to ~0.1 m/s.
            p: Matrix2::new(r, 0.0, 0.0, 0.01),
            t,
        }
    }

    /// Predict to `t` and update with `z` (variance `r`), white-acceleration density `q`.
    fn update(&mut self, t: f64, z: f64, q: f64, r: f64) {
        let dt = (t - self.t).max(0.0);
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let qm = Matrix2::new(dt.powi(3) / 3.0, dt.powi(2) / 2.0, dt.powi(2) / 2.0, dt) * q;
        let (x, v) = (self.x + self.v * dt, self.v);
        let p = f * self.p * f.transpose() + qm;
        let s = p[(0, 0)] + r;
        let k = [p[(0, 0)] / s, p[(1, 0)] / s];
        let y = z - x;
        self.x = x + k[0] * y;
        self.v = v + k[1] * y;
        let i_kh = Matrix2::new(1.0 - k[0], 0.0, -k[1], 1.0);
        self.p = i_kh * p;
        self.t = t;
    }

    fn at(&self, t: f64, horizon: f64) -> f64 {
        self.x + self.v * (t - self.t).clamp(0.0, horizon)
    }

    /// The variance of [`Cv::at`]'s prediction to `t` under the white-acceleration density
    /// `q`: the state's covariance carried over the extrapolation, and the process noise in it.
    fn var_at(&self, t: f64, horizon: f64, q: f64) -> f64 {
        let dt = (t - self.t).clamp(0.0, horizon);
        let p = &self.p;
        p[(0, 0)] + 2.0 * dt * p[(0, 1)] + dt * dt * p[(1, 1)] + q * dt.powi(3) / 3.0
    }
}

/// A constant-velocity Kalman filter of one marker's pose: translation per axis, rotation as a
/// rotation vector per axis about the first sample's orientation (the hand turns a few degrees
/// at most during a pass, far inside the rotation vector's range).
#[derive(Clone, Debug, PartialEq)]
pub struct PoseKf {
    params: EstimatorParams,
    state: Option<([Cv; 3], [Cv; 3], UnitQuaternion<f64>)>,
}

impl PoseKf {
    /// An empty filter.
    pub fn new(params: EstimatorParams) -> PoseKf {
        PoseKf {
            params,
            state: None,
        }
    }

    /// The sample `pose` taken at `t`.
    pub fn update(&mut self, t: f64, pose: &Isometry3<f64>) {
        let p = &self.params;
        let (rp, rr) = (p.position_sd_m.powi(2), p.rotation_sd_rad.powi(2));
        let tr = pose.translation.vector;
        match &mut self.state {
            None => {
                let rot = std::array::from_fn(|_| Cv::new(t, 0.0, rr));
                let trans = std::array::from_fn(|i| Cv::new(t, tr[i], rp));
                self.state = Some((trans, rot, pose.rotation));
            }
            Some((trans, rot, r_ref)) => {
                if t <= trans[0].t {
                    return; // an out-of-order or repeated sample
                }
                let phi = (r_ref.inverse() * pose.rotation).scaled_axis();
                for i in 0..3 {
                    trans[i].update(t, tr[i], p.accel_psd, rp);
                    rot[i].update(t, phi[i], p.angular_accel_psd, rr);
                }
            }
        }
    }

    /// The pose predicted to `t` (held beyond `max_horizon_s` after the last sample).
    pub fn at(&self, t: f64) -> Option<Isometry3<f64>> {
        let (trans, rot, r_ref) = self.state.as_ref()?;
        let h = self.params.max_horizon_s;
        let tr = Vector3::from_fn(|i, _| trans[i].at(t, h));
        let phi = Vector3::from_fn(|i, _| rot[i].at(t, h));
        Some(Isometry3::from_parts(
            Translation3::from(tr),
            r_ref * UnitQuaternion::from_scaled_axis(phi),
        ))
    }

    /// Per-axis sd of [`PoseKf::at`]'s translation (m) and rotation vector (rad) at `t`.
    pub fn sd_at(&self, t: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (trans, rot, _) = self.state.as_ref()?;
        let (p, h) = (&self.params, self.params.max_horizon_s);
        Some((
            Vector3::from_fn(|i, _| trans[i].var_at(t, h, p.accel_psd).max(0.0).sqrt()),
            Vector3::from_fn(|i, _| rot[i].var_at(t, h, p.angular_accel_psd).max(0.0).sqrt()),
        ))
    }

    /// The translation's velocity estimate (m/s).
    pub fn velocity(&self) -> Option<Vector3<f64>> {
        let (trans, _, _) = self.state.as_ref()?;
        Some(Vector3::new(trans[0].v, trans[1].v, trans[2].v))
    }

    /// Time of the last sample.
    pub fn last_t(&self) -> Option<f64> {
        self.state.as_ref().map(|s| s.0[0].t)
    }
}

type Cov = SMatrix<f64, 15, 15>;

/// The ESKF's nominal state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nominal {
    /// Position of the IMU (the handle's base frame origin), world (m).
    pub p: Vector3<f64>,
    /// Velocity, world (m/s).
    pub v: Vector3<f64>,
    /// Attitude, world ← body.
    pub q: UnitQuaternion<f64>,
    /// Accelerometer bias (m/s², body).
    pub ba: Vector3<f64>,
    /// Gyro bias (rad/s, body).
    pub bg: Vector3<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Entry {
    /// The IMU sample that brought the state to `t` (`None` for the state the filter was
    /// started with).
    imu: Option<ImuSample>,
    t: f64,
    x: Nominal,
    p: Cov,
}

/// Samples kept for rewinding (s of IMU history): latency 14 ms, spikes up to 0.2 s.
const HISTORY: usize = 512;

/// χ² for 6 degrees of freedom at 99.9 %: a tracker sample whose normalised innovation exceeds
/// it says the IMU's biases moved (a bias jump): their covariance is reset so the filter
/// relearns them from the tracker within a few samples.
const NIS_RESET: f64 = 22.46;

/// The sd of a bias jump the filter relearns after a reset (its prior on a fault, not a
/// datasheet figure): 0.5 m/s² (≈ 50 mg) and 0.05 rad/s (≈ 3 °/s), a shock or a temperature step
/// far beyond the ADIS16470's in-run stability (13 µg, 8 °/h).
const BIAS_JUMP_ACCEL_SD: f64 = 0.5;
const BIAS_JUMP_GYRO_SD: f64 = 0.05;

/// The error-state Kalman filter of the handle's pose from a 6-axis IMU and the tracker.
#[derive(Clone, Debug)]
pub struct Eskf {
    params: EstimatorParams,
    history: VecDeque<Entry>,
    /// Pending IMU samples before the first tracker sample (they start the history).
    waiting: VecDeque<ImuSample>,
    /// Tracker samples too old to be fused (older than the history).
    pub stale: usize,
    /// Innovations that reset the bias covariance.
    pub resets: usize,
    /// The last normalised innovation squared (6 dof).
    pub last_nis: f64,
}

impl Eskf {
    /// An empty filter.
    pub fn new(params: EstimatorParams) -> Eskf {
        Eskf {
            params,
            history: VecDeque::with_capacity(HISTORY + 1),
            waiting: VecDeque::with_capacity(HISTORY + 1),
            stale: 0,
            resets: 0,
            last_nis: 0.0,
        }
    }

    fn initial_cov(&self) -> Cov {
        let p = &self.params;
        let mut c = Cov::zeros();
        let diag = [
            p.position_sd_m.powi(2),
            0.01,
            p.rotation_sd_rad.powi(2),
            (3.0 * p.accel_bias_sd).powi(2),
            (3.0 * p.gyro_bias_sd).powi(2),
        ];
        for (b, d) in diag.iter().enumerate() {
            for i in 0..3 {
                c[(3 * b + i, 3 * b + i)] = *d;
            }
        }
        c
    }

    /// After an innovation `y` the filter could not explain: the biases' covariance reset to
    /// the jump prior, and the position's widened by the innovation itself, so this sample
    /// re-anchors the position at once instead of a fraction of the error per frame while the
    /// new bias keeps integrating (the estimate is then as good as the tracker's sample, not a
    /// millimetre off for a frame or two).
    fn bias_reset(&self, p: &mut Cov, y: &SVector<f64, 6>) {
        for i in 9..15 {
            for j in 0..15 {
                p[(i, j)] = 0.0;
                p[(j, i)] = 0.0;
            }
            // A jump is far beyond the in-run stability: the filter's prior on one.
            p[(i, i)] = if i < 12 {
                BIAS_JUMP_ACCEL_SD.powi(2)
            } else {
                BIAS_JUMP_GYRO_SD.powi(2)
            };
        }
        // The velocity the wrong bias integrated is suspect too.
        for i in 3..6 {
            p[(i, i)] += 1e-4;
        }
        for i in 0..3 {
            p[(i, i)] += y[i] * y[i];
        }
    }

    /// One IMU sample.
    pub fn imu(&mut self, s: &ImuSample) {
        if self.history.is_empty() {
            if self.waiting.len() == HISTORY {
                self.waiting.pop_front();
            }
            self.waiting.push_back(*s);
            return;
        }
        let last = *self.history.back().expect("a started filter has a state");
        let (x, p) = self.propagate(&last.x, &last.p, s);
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(Entry {
            imu: Some(*s),
            t: s.t,
            x,
            p,
        });
    }

    fn propagate(&self, x: &Nominal, p: &Cov, s: &ImuSample) -> (Nominal, Cov) {
        let dt = s.dt;
        let r = x.q.to_rotation_matrix().into_inner();
        let a_b = s.accel - x.ba;
        let w_b = s.gyro - x.bg;
        let a_w = r * a_b + GRAVITY;
        let next = Nominal {
            p: x.p + x.v * dt + a_w * (0.5 * dt * dt),
            v: x.v + a_w * dt,
            q: x.q * UnitQuaternion::from_scaled_axis(w_b * dt),
            ba: x.ba,
            bg: x.bg,
        };
        // Error-state transition (Solà 2017, eq. 269), the biases as random walks.
        let mut f = Cov::identity();
        let i3 = nalgebra::Matrix3::<f64>::identity();
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(i3 * dt));
        f.fixed_view_mut::<3, 3>(3, 6)
            .copy_from(&(-r * a_b.cross_matrix() * dt));
        f.fixed_view_mut::<3, 3>(3, 9).copy_from(&(-r * dt));
        let rot_t = UnitQuaternion::from_scaled_axis(w_b * dt)
            .to_rotation_matrix()
            .into_inner()
            .transpose();
        f.fixed_view_mut::<3, 3>(6, 6).copy_from(&rot_t);
        f.fixed_view_mut::<3, 3>(6, 12).copy_from(&(-i3 * dt));
        let pr = &self.params;
        let walk = |sd: f64| 2.0 * sd * sd / pr.bias_time_s * dt;
        let mut q = SVector::<f64, 15>::zeros();
        for i in 0..3 {
            q[3 + i] = pr.accel_noise.powi(2) * dt;
            q[6 + i] = pr.gyro_noise.powi(2) * dt;
            q[9 + i] = walk(pr.accel_bias_sd);
            q[12 + i] = walk(pr.gyro_bias_sd);
        }
        let p = f * p * f.transpose() + Cov::from_diagonal(&q);
        (next, p)
    }

    /// A tracker sample of the handle's pose taken at `t`.
    pub fn tracker(&mut self, t: f64, pose: &Isometry3<f64>) {
        if self.history.is_empty() {
            self.start(t, pose);
            return;
        }
        // The last state at or before the sample's time.
        let Some(k) = self.history.iter().rposition(|e| e.t <= t + 1e-9) else {
            self.stale += 1;
            return;
        };
        let e = self.history[k];
        let (x, p) = self.correct(&e.x, &e.p, pose);
        self.history[k].x = x;
        self.history[k].p = p;
        for j in k + 1..self.history.len() {
            let prev = self.history[j - 1];
            let s = self.history[j]
                .imu
                .expect("every later state has its sample");
            let (x, p) = self.propagate(&prev.x, &prev.p, &s);
            self.history[j].x = x;
            self.history[j].p = p;
        }
    }

    fn start(&mut self, t: f64, pose: &Isometry3<f64>) {
        let x = Nominal {
            p: pose.translation.vector,
            v: Vector3::zeros(),
            q: pose.rotation,
            ba: Vector3::zeros(),
            bg: Vector3::zeros(),
        };
        self.history.push_back(Entry {
            imu: None,
            t,
            x,
            p: self.initial_cov(),
        });
        // IMU samples after the sample's time bring the state to the present.
        let later: Vec<ImuSample> = self.waiting.drain(..).filter(|s| s.t > t).collect();
        for s in later {
            self.imu(&s);
        }
    }

    fn correct(&mut self, x: &Nominal, p: &Cov, pose: &Isometry3<f64>) -> (Nominal, Cov) {
        let pr = &self.params;
        let mut y = SVector::<f64, 6>::zeros();
        y.fixed_rows_mut::<3>(0)
            .copy_from(&(pose.translation.vector - x.p));
        y.fixed_rows_mut::<3>(3)
            .copy_from(&(x.q.inverse() * pose.rotation).scaled_axis());
        let mut h = SMatrix::<f64, 6, 15>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&nalgebra::Matrix3::identity());
        h.fixed_view_mut::<3, 3>(3, 6)
            .copy_from(&nalgebra::Matrix3::identity());
        let mut r = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            r[(i, i)] = pr.position_sd_m.powi(2);
            r[(3 + i, 3 + i)] = pr.rotation_sd_rad.powi(2);
        }
        let mut p = *p;
        let mut s = h * p * h.transpose() + r;
        let Some(mut s_inv) = s.try_inverse() else {
            return (*x, p);
        };
        self.last_nis = (y.transpose() * s_inv * y)[(0, 0)];
        if self.last_nis > NIS_RESET {
            self.resets += 1;
            self.bias_reset(&mut p, &y);
            s = h * p * h.transpose() + r;
            match s.try_inverse() {
                Some(i) => s_inv = i,
                None => return (*x, p),
            }
        }
        let k = p * h.transpose() * s_inv;
        let dx = k * y;
        // Joseph form keeps P symmetric and positive.
        let i_kh = Cov::identity() - k * h;
        let p = i_kh * p * i_kh.transpose() + k * r * k.transpose();
        let p = (p + p.transpose()) * 0.5;
        let x = Nominal {
            p: x.p + dx.fixed_rows::<3>(0),
            v: x.v + dx.fixed_rows::<3>(3),
            q: x.q * UnitQuaternion::from_scaled_axis(dx.fixed_rows::<3>(6).into_owned()),
            ba: x.ba + dx.fixed_rows::<3>(9),
            bg: x.bg + dx.fixed_rows::<3>(12),
        };
        (x, p)
    }

    /// The present estimate (after the last IMU sample), if the filter has started.
    pub fn state(&self) -> Option<(f64, Nominal)> {
        self.history.back().map(|e| (e.t, e.x))
    }

    /// The handle's pose predicted to `t` from the present estimate (a constant-velocity step
    /// over the time since the last IMU sample, at most `max_horizon_s`).
    pub fn at(&self, t: f64) -> Option<Isometry3<f64>> {
        let (t0, x) = self.state()?;
        let dt = (t - t0).clamp(0.0, self.params.max_horizon_s);
        Some(Isometry3::from_parts(
            Translation3::from(x.p + x.v * dt),
            x.q,
        ))
    }

    /// Per-axis sd of the present position estimate (m).
    pub fn position_sd(&self) -> Option<Vector3<f64>> {
        let e = self.history.back()?;
        Some(Vector3::from_fn(|i, _| e.p[(i, i)].max(0.0).sqrt()))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::test_rng::Rng;

    impl Rng {
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.next_f64().max(1e-300), self.next_f64());
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        }
    }

    /// The ADIS16470 and the Polaris, as the tests of this crate assume them.
    pub(crate) fn params() -> EstimatorParams {
        EstimatorParams {
            position_sd_m: 5e-5,
            rotation_sd_rad: 2e-4,
            accel_psd: 4e-3,
            angular_accel_psd: 0.1,
            bone_accel_psd: 1e-5,
            bone_angular_accel_psd: 0.004,
            max_horizon_s: 0.2,
            gyro_noise: 0.008f64.to_radians(),
            accel_noise: 6.2e-4,
            gyro_bias_sd: (8.0f64 / 3600.0).to_radians(),
            accel_bias_sd: 13e-6 * 9.81,
            bias_time_s: 100.0,
        }
    }

    /// A handle oscillating 0.15 mm at 8 Hz along y, at rest otherwise, tool down.
    fn truth(t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let w = 2.0 * std::f64::consts::PI * 8.0;
        let a = 1.5e-4;
        (
            Vector3::new(0.0, a * (w * t).sin(), 0.1),
            Vector3::new(0.0, a * w * (w * t).cos(), 0.0),
            Vector3::new(0.0, -a * w * w * (w * t).sin(), 0.0),
        )
    }

    fn down() -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    }

    #[test]
    fn constant_velocity_filter_compensates_the_latency() {
        let mut kf = PoseKf::new(params());
        let v = Vector3::new(0.004, 0.0, 0.0);
        for k in 0..20 {
            let t = k as f64 * 0.05;
            kf.update(t, &Isometry3::from_parts(Translation3::from(v * t), down()));
        }
        // 14 ms after the last sample the filter is where the marker is now.
        let p = kf.at(0.95 + 0.014).unwrap().translation.vector;
        assert!((p - v * 0.964).norm() < 1e-7, "{p:?}");
        // And holds beyond its horizon.
        assert_eq!(kf.at(5.0), kf.at(0.95 + 0.2));
    }

    /// RMS error (m) of a pose filter's 1 kHz estimate of a still marker sampled at 20 Hz with
    /// `sd` per-axis noise, over the last 5 of 10 s.
    fn still_marker_error(p: EstimatorParams, sd: f64) -> f64 {
        let mut kf = PoseKf::new(p);
        let mut rng = Rng(11);
        let (mut sum_sq, mut n) = (0.0, 0.0);
        for k in 0..10_000 {
            let t = k as f64 * 1e-3;
            if k % 50 == 0 {
                let z = Vector3::from_fn(|_, _| rng.normal() * sd);
                kf.update(t, &Isometry3::from_parts(Translation3::from(z), down()));
            }
            if k >= 5_000 {
                sum_sq += kf.at(t).unwrap().translation.vector.norm_squared() / 3.0;
                n += 1.0;
            }
        }
        (sum_sq / n).sqrt()
    }

    #[test]
    fn the_bone_filter_passes_less_tracker_noise_than_the_hand_filter() {
        // The bone moves with respiration only: its filter's process density (1e-5) keeps
        // the 1 kHz estimate of a still marker within the tracker's 67 µm noise, where the
        // hand's (0.004, for tremor) extrapolates each frame's noise with a noisy velocity and
        // nearly doubles it (measured: 65 against 119 µm RMS), and passes it into the 6–12 Hz
        // band of the fixture's target.
        let sd = 6.7e-5;
        let bone = still_marker_error(params().for_bone(), sd);
        let hand = still_marker_error(params(), sd);
        assert!(bone < 0.6 * hand, "bone filter {bone}, hand filter {hand}");
        assert!(bone < 1.05 * sd, "bone filter {bone}");
    }

    #[test]
    fn eskf_follows_tremor_between_tracker_samples() {
        let mut f = Eskf::new(params());
        let mut rng = Rng(7);
        let dt = 1e-3;
        let (mut sum_sq, mut n, mut lag_sq) = (0.0, 0.0, 0.0);
        for k in 1..=2000 {
            let t = k as f64 * dt;
            // Mean specific force over the step: the exact mean acceleration less gravity.
            let (_, v1, _) = truth(t);
            let (_, v0, _) = truth(t - dt);
            let a = (v1 - v0) / dt;
            let accel = down().inverse() * (a - GRAVITY)
                + Vector3::from_fn(|_, _| rng.normal() * 6.2e-4 / dt.sqrt());
            f.imu(&ImuSample {
                t,
                dt,
                gyro: Vector3::from_fn(|_, _| rng.normal() * 1.4e-4 / dt.sqrt()),
                accel,
            });
            // Tracker frames every 50 ms, delivered 14 ms late.
            if k % 50 == 14 {
                let tm = t - 0.014;
                let (p, _, _) = truth(tm);
                let noisy = p + Vector3::from_fn(|_, _| rng.normal() * 5e-5);
                f.tracker(
                    tm,
                    &Isometry3::from_parts(Translation3::from(noisy), down()),
                );
            }
            if k > 1000 {
                let est = f.at(t).unwrap().translation.vector;
                sum_sq += (est - truth(t).0).norm_squared();
                // What the paper's fixture acts on: the last sample, 14–64 ms old.
                let held = truth(t - 0.014 - ((k + 36) % 50) as f64 * dt).0;
                lag_sq += (held - truth(t).0).norm_squared();
                n += 1.0;
            }
        }
        // The tracker's 0.05 mm noise passes in part (the accelerometer's noise bounds how
        // much the filter may average), but the tremor's lag is gone: the sample-and-hold of
        // the paper's fixture lags the 0.15 mm, 8 Hz tremor by 0.17 mm RMS.
        let (rms, lag) = ((sum_sq / n).sqrt(), (lag_sq / n).sqrt());
        assert!(lag > 1.5e-4, "{lag}");
        assert!(
            rms < 7.5e-5 && rms < lag / 2.0,
            "rms error {rms}, held {lag}"
        );
        assert_eq!(f.stale, 0);
    }

    #[test]
    fn eskf_relearns_an_accelerometer_bias_jump() {
        let mut f = Eskf::new(params());
        let dt = 1e-3;
        let mut after = 0.0f64;
        for k in 1..=4000 {
            let t = k as f64 * dt;
            let (_, v1, _) = truth(t);
            let (_, v0, _) = truth(t - dt);
            let a = (v1 - v0) / dt;
            let jump = if t > 1.0 {
                Vector3::new(0.3, 0.0, 0.0)
            } else {
                Vector3::zeros()
            };
            f.imu(&ImuSample {
                t,
                dt,
                gyro: Vector3::zeros(),
                accel: down().inverse() * (a - GRAVITY) + jump,
            });
            if k % 50 == 14 {
                let tm = t - 0.014;
                let (p, _, _) = truth(tm);
                f.tracker(tm, &Isometry3::from_parts(Translation3::from(p), down()));
            }
            if t > 2.0 {
                after = after.max((f.at(t).unwrap().translation.vector - truth(t).0).norm());
            }
        }
        assert!(f.resets >= 1, "the jump is detected");
        let (_, x) = f.state().unwrap();
        assert!((x.ba.x - 0.3).abs() < 0.03, "bias relearnt: {:?}", x.ba);
        assert!(
            after < 5e-5,
            "a second after the jump the estimate is back: {after}"
        );
    }
}
