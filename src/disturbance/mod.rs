//! Disturbances acting on the handheld robot H: the simulated surgeon's hand ([`operator`]) and
//! the respiration-induced motion of the vertebra ([`respiration`]).
//!
//! Every model is seeded and deterministic, works in SI units (m, s, rad) with `f64` and
//! nalgebra types, allocates only at construction and does no I/O, except the CSV loader of
//! [`operator::Replay`]. The figures behind every default are those of docs/references.md §6 (literature)
//! and §4 (the paper's unassisted grinding result); each default cites its source.

pub mod operator;
mod random;
pub mod respiration;

pub use operator::{HandImpedance, Operator, OperatorParams, Replay, ReplayError};
#[allow(unused_imports)]
pub(crate) use random::{splitmix64, unit_f64, Gaussian};
pub use respiration::{Respiration, RespirationParams};

/// Invalid model parameters: every problem found, each naming its key as in a scenario file
/// (`operator.drift_rms_m[1]`), the value and the range it must lie in. The models share the
/// scenario's one vocabulary ([`crate::validate`]).
pub type ParamError = crate::validate::Problems;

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
