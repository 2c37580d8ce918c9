//! Disturbances acting on the handheld robot H: the simulated surgeon's hand ([`operator`]) and
//! the respiration-induced motion of the vertebra ([`respiration`]).
//!
//! Every model is seeded and deterministic, works in SI units (m, s, rad) with `f64` and
//! nalgebra types, allocates only at construction and does no I/O, except the CSV loader of
//! [`operator::Replay`]. The figures behind every default are those of SPEC.md §6 (literature)
//! and §4 (the paper's unassisted grinding result); each default cites its source.

pub mod operator;
pub mod respiration;

pub use operator::{HandImpedance, Operator, OperatorParams, Replay, ReplayError};
pub use respiration::{Respiration, RespirationParams};

/// Invalid model parameters: every problem found, each naming its key as in a scenario file
/// (`operator.drift_rms_m[1]`), the value and the range it must lie in. The models share the
/// scenario's one vocabulary ([`crate::validate`]).
pub type ParamError = crate::validate::Problems;

/// A standard-normal sampler by the Box–Muller transform (rand_distr is not a dependency). It
/// keeps the second variate of each pair, so draws come in a fixed, seed-determined sequence.
#[derive(Clone, Debug, Default)]
pub(crate) struct Gaussian {
    spare: Option<f64>,
}

impl Gaussian {
    /// One N(0, 1) variate.
    pub(crate) fn sample<R: rand::Rng>(&mut self, rng: &mut R) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// SplitMix64 finaliser: a stateless hash from a counter to 64 well-mixed bits, for random
/// values indexed by (seed, k) without storing a table.
pub(crate) fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A uniform variate in [0, 1) from 64 random bits (53-bit mantissa).
pub(crate) fn unit_f64(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn box_muller_has_unit_variance() {
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        let mut g = Gaussian::default();
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = g.sample(&mut rng);
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "var {var}");
    }

    #[test]
    fn param_error_lists_every_field() {
        let p = OperatorParams {
            drift_rms_m: [0.0, -1.0, 0.0],
            correction_interval_s: 1e-9,
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        let keys: Vec<&str> = e.0.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            ["operator.drift_rms_m[1]", "operator.correction_interval_s"]
        );
        assert!(e
            .to_string()
            .contains("operator.correction_interval_s = 1e-9: must be"));
    }
}
