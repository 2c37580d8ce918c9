//! Seeded random helpers of the disturbance models: a Gaussian sampler and a counter hash.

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

    /// Three N(0, 1) variates (x, y, z drawn in that order) scaled by `sd`: an isotropic
    /// per-axis error.
    pub(crate) fn vector3<R: rand::Rng>(&mut self, rng: &mut R, sd: f64) -> nalgebra::Vector3<f64> {
        let z: [f64; 3] = std::array::from_fn(|_| self.sample(rng));
        nalgebra::Vector3::from(z) * sd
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
