//! Respiration-induced motion of the vertebra (the bone block), in the world (tracker) frame.
//!
//! Shape: Lujan's model z(t) = z₀ − b cos^{2n}(πt/τ − φ) (Lujan et al., Med. Phys. 1999), which
//! dwells at end-exhale and peaks briefly at inhalation. Here each breathing cycle k, from
//! boundary t_k to t_{k+1}, is
//!
//! ```text
//! d(t) = A_k · u · cos^{2n}(θ),  θ = π/2 + π (t − t_k)/(t_{k+1} − t_k)
//! ```
//!
//! so the displacement is 0 at end-exhale (cycle boundaries, where velocity is 0 too: cycles
//! join smoothly whatever their amplitudes) and A_k at mid-cycle. `amplitude_m` is therefore the
//! peak-to-peak 3-D excursion along the unit direction u; the mean displacement is
//! A·(2n−1)!!/(2n)!! (3/8 A for n = 2), not 0.
//!
//! Cycle-to-cycle variation (seeded): the boundaries are jittered around the nominal clock,
//! t_k = k·T + j_k with j_k ~ N(0, (cv_T·T)²/2) (clipped to ±0.3 T, j₀ = 0 so d(0) = 0), so each
//! period has relative sd `period_cv` and the mean rate is exact, as with a ventilator (periods
//! of consecutive cycles are anti-correlated, −0.5). Amplitudes are A_k = A·max(0, 1 + cv_A·N).
//! The random values are a stateless hash of (seed, k), so `displacement(t)` is a pure function
//! of t: no table, no allocation, any t.

use super::random::{splitmix64, unit_f64};
use crate::validate::Problems as ParamError;
use crate::validate::{closed, number, Key, Problems};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Parameters of the respiration model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RespirationParams {
    /// Peak-to-peak 3-D excursion (m). Default 0 (off). docs/references.md §6: 1.96 ± 1.32 mm 3-D (10 open
    /// posterior cases, prone, ventilated), 1.3–2.3 mm by level; docs/references.md §1: up to about 3 mm.
    pub amplitude_m: f64,
    /// Breathing rate (breaths/min). Default 15: mid-range of docs/references.md §6's 10–20 breaths/min.
    pub rate_bpm: f64,
    /// Direction of the motion in the world frame (normalised at construction). Default
    /// [0.1, 0.2, 1.0]: mostly vertical (world z is up), with a small cranio-caudal and lateral
    /// part; a model choice, docs/references.md gives no direction.
    pub direction: [f64; 3],
    /// Lujan's exponent n in cos^{2n} (≥ 1; n = 1 is a sinusoid). Default 2 (Lujan et al.'s
    /// typical value).
    pub waveform_exponent: u32,
    /// Relative sd of the cycle period. Default 0.05: a model choice (the brief's 5–10 %;
    /// a mechanical ventilator is more regular, so this errs on the irregular side).
    pub period_cv: f64,
    /// Relative sd of the cycle amplitude. Default 0.10: a model choice (the brief's 5–10 %).
    pub amplitude_cv: f64,
}

impl Default for RespirationParams {
    fn default() -> Self {
        RespirationParams {
            amplitude_m: 0.0,
            rate_bpm: 15.0,
            direction: [0.1, 0.2, 1.0],
            waveform_exponent: 2,
            period_cv: 0.05,
            amplitude_cv: 0.10,
        }
    }
}

/// The `[respiration]` keys of a scenario, with the range of each.
pub const KEYS: &[Key] = &[
    AMPLITUDE,
    RATE,
    DIRECTION,
    EXPONENT,
    PERIOD_CV,
    AMPLITUDE_CV,
];

const AMPLITUDE: Key = Key::number(
    "respiration.amplitude_m",
    "m",
    "0",
    closed(0.0),
    closed(0.01),
    "docs/references.md §6: 1.96 ± 1.32 mm, docs/references.md §1: up to about 3 mm; 10 mm is past any ventilated prone patient",
)
.rule("0 with teleoperation");
const RATE: Key = Key::number(
    "respiration.rate_bpm",
    "1/min",
    "15",
    closed(1.0),
    closed(60.0),
    "docs/references.md §6: 10–20 breaths/min under ventilation; 60 is a newborn's rate",
);
const DIRECTION: Key = Key::number(
    "respiration.direction",
    "",
    "[0.1, 0.2, 1]",
    closed(-1000.0),
    closed(1000.0),
    "normalised at construction; the bound keeps its norm finite",
)
.array(3)
.rule("not the zero vector (norm ≥ 1e-6)");
const EXPONENT: Key = Key::integer(
    "respiration.waveform_exponent",
    "",
    "2",
    1,
    50,
    "Lujan's n in cos^2n (typically 1–3); cos^100 is already a spike",
);
const PERIOD_CV: Key = Key::number(
    "respiration.period_cv",
    "",
    "0.05",
    closed(0.0),
    closed(0.2),
    "cycle boundaries are jittered by at most ±0.3 periods, so they stay ordered up to 20 % variation",
);
const AMPLITUDE_CV: Key = Key::number(
    "respiration.amplitude_cv",
    "",
    "0.1",
    closed(0.0),
    closed(0.5),
    "the brief's 5–10 %; at 50 % a cycle already reaches 3 × the amplitude now and then",
);

impl RespirationParams {
    /// Every problem of the parameters, each with its `respiration.` key (empty when valid).
    // The rules are written `!(a < b)` so that a NaN, reported by its key's own range, does
    // not break a rule as well.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&AMPLITUDE, self.amplitude_m);
        p.num(&RATE, self.rate_bpm);
        p.nums(&DIRECTION, &self.direction);
        let norm = Vector3::from(self.direction).norm();
        p.check(
            DIRECTION.key,
            format!("[{}]", self.direction.map(number).join(", ")),
            !(norm < 1e-6),
            "a direction: not the zero vector (norm ≥ 1e-6)",
        );
        p.int(&EXPONENT, self.waveform_exponent);
        p.num(&PERIOD_CV, self.period_cv);
        p.num(&AMPLITUDE_CV, self.amplitude_cv);
        p
    }

    /// `Ok` when [`RespirationParams::problems`] finds none; the error lists them all.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.problems().into_result()
    }
}

/// The seeded respiration model (see the module documentation).
#[derive(Clone, Debug)]
pub struct Respiration {
    params: RespirationParams,
    seed: u64,
    period: f64,
    direction: Vector3<f64>,
}

impl Respiration {
    /// A new model; `seed` fixes the cycle-to-cycle variation.
    pub fn new(params: RespirationParams, seed: u64) -> Result<Respiration, ParamError> {
        params.validate()?;
        Ok(Respiration {
            period: 60.0 / params.rate_bpm,
            direction: Vector3::from(params.direction).normalize(),
            params,
            seed,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RespirationParams {
        &self.params
    }

    /// Nominal period 60 / rate (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The unit direction of the motion (world frame).
    pub fn direction(&self) -> Vector3<f64> {
        self.direction
    }

    /// A standard normal for (cycle k, stream), by Box–Muller on two hashed uniforms.
    fn normal(&self, k: i64, stream: u64) -> f64 {
        let base =
            splitmix64(self.seed ^ splitmix64((k as u64).wrapping_mul(4).wrapping_add(stream)));
        let u1 = 1.0 - unit_f64(base);
        let u2 = unit_f64(splitmix64(base));
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }

    /// Boundary t_k between cycles k − 1 and k (s).
    pub fn cycle_start(&self, k: i64) -> f64 {
        let t = self.period;
        if k == 0 {
            return 0.0;
        }
        let sd = self.params.period_cv * t / std::f64::consts::SQRT_2;
        let j = (sd * self.normal(k, 0)).clamp(-0.3 * t, 0.3 * t);
        k as f64 * t + j
    }

    /// Peak-to-peak amplitude A_k of cycle k (m).
    pub fn cycle_amplitude(&self, k: i64) -> f64 {
        self.params.amplitude_m * (1.0 + self.params.amplitude_cv * self.normal(k, 1)).max(0.0)
    }

    /// The cycle containing `t` and its start and end.
    fn cycle(&self, t: f64) -> (i64, f64, f64) {
        let mut k = (t / self.period).floor() as i64;
        let mut t0 = self.cycle_start(k);
        if t < t0 {
            k -= 1;
            t0 = self.cycle_start(k);
        } else {
            let t1 = self.cycle_start(k + 1);
            if t >= t1 {
                k += 1;
                t0 = t1;
            }
        }
        (k, t0, self.cycle_start(k + 1))
    }

    /// Displacement and velocity of the bone block at `t`.
    fn state(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        if self.params.amplitude_m == 0.0 || !t.is_finite() {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let (k, t0, t1) = self.cycle(t);
        let a = self.cycle_amplitude(k);
        let dtheta = PI / (t1 - t0);
        let theta = PI / 2.0 + (t - t0) * dtheta;
        let (s, c) = theta.sin_cos();
        let n2 = 2 * self.params.waveform_exponent as i32;
        let pos = a * c.powi(n2);
        let vel = -a * n2 as f64 * c.powi(n2 - 1) * s * dtheta;
        (self.direction * pos, self.direction * vel)
    }

    /// Displacement of the vertebra / bone block at `t` (m, world frame); 0 at end-exhale.
    pub fn displacement(&self, t: f64) -> Vector3<f64> {
        self.state(t).0
    }

    /// Velocity of the vertebra / bone block at `t` (m/s, world frame).
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        self.state(t).1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on() -> RespirationParams {
        RespirationParams {
            amplitude_m: 1.96e-3,
            ..RespirationParams::default()
        }
    }

    #[test]
    fn off_when_the_amplitude_is_zero() {
        let r = Respiration::new(RespirationParams::default(), 1).unwrap();
        for k in 0..1000 {
            let t = k as f64 * 0.037;
            assert_eq!(r.displacement(t), Vector3::zeros());
            assert_eq!(r.velocity(t), Vector3::zeros());
        }
    }

    #[test]
    fn period_and_amplitude() {
        let p = on();
        let r = Respiration::new(p.clone(), 3).unwrap();
        assert!(r.displacement(0.0).norm() < 1e-30);
        assert!((r.period() - 4.0).abs() < 1e-12);
        // Sample 200 cycles at 1 kHz: per cycle, the peak of |d| and the period between
        // end-exhale minima.
        let dt = 1e-3;
        let n_cycles = 200;
        let (mut peaks, mut periods) = (vec![], vec![]);
        for k in 0..n_cycles {
            let (t0, t1) = (r.cycle_start(k), r.cycle_start(k + 1));
            periods.push(t1 - t0);
            let mut peak: f64 = 0.0;
            let mut t = t0;
            while t < t1 {
                peak = peak.max(r.displacement(t).norm());
                t += dt;
            }
            peaks.push(peak);
            // Zero at the boundaries.
            assert!(r.displacement(t0).norm() < 1e-12);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let sd = |v: &[f64]| {
            let m = mean(v);
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        };
        let (mp, sp) = (mean(&periods), sd(&periods));
        let (ma, sa) = (mean(&peaks), sd(&peaks));
        assert!((mp - 4.0).abs() < 0.01, "mean period {mp}");
        assert!((sp / 4.0 - p.period_cv).abs() < 0.015, "period sd {sp}");
        assert!((ma / p.amplitude_m - 1.0).abs() < 0.03, "mean peak {ma}");
        assert!(
            (sa / p.amplitude_m - p.amplitude_cv).abs() < 0.03,
            "amplitude sd {sa}"
        );
        // Direction: mostly vertical.
        let d = r.displacement(r.cycle_start(5) + 2.0);
        assert!(d.z > 0.9 * d.norm());
    }

    #[test]
    fn velocity_is_the_derivative_and_the_model_is_seeded() {
        let r = Respiration::new(on(), 8).unwrap();
        let h = 1e-6;
        for &t in &[0.3, 1.7, 2.2, 13.9, 55.5] {
            let fd = (r.displacement(t + h) - r.displacement(t - h)) / (2.0 * h);
            assert!((r.velocity(t) - fd).norm() < 1e-8, "t = {t}");
        }
        let same = Respiration::new(on(), 8).unwrap();
        let other = Respiration::new(on(), 9).unwrap();
        assert_eq!(r.displacement(21.3), same.displacement(21.3));
        assert_ne!(r.displacement(21.3), other.displacement(21.3));
    }

    #[test]
    fn validation_names_the_field() {
        let bad = [
            (
                RespirationParams {
                    amplitude_m: -1.0,
                    ..Default::default()
                },
                "amplitude_m",
            ),
            (
                RespirationParams {
                    rate_bpm: 0.0,
                    ..Default::default()
                },
                "rate_bpm",
            ),
            (
                RespirationParams {
                    rate_bpm: f64::NAN,
                    ..Default::default()
                },
                "rate_bpm",
            ),
            (
                RespirationParams {
                    direction: [0.0; 3],
                    ..Default::default()
                },
                "direction",
            ),
            (
                RespirationParams {
                    waveform_exponent: 0,
                    ..Default::default()
                },
                "waveform_exponent",
            ),
            (
                RespirationParams {
                    period_cv: 0.5,
                    ..Default::default()
                },
                "period_cv",
            ),
        ];
        for (p, field) in bad {
            let e = Respiration::new(p, 0).unwrap_err();
            assert_eq!(e.0[0].key, format!("respiration.{field}"), "{e}");
        }
    }
}
