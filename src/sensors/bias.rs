//! The optical tracker's volumetric accuracy: a smooth, position-dependent systematic error
//! (bias) field b(x) ∈ R³ per tracker unit, fixed for that unit by its seed, next to the
//! tracker's white noise (modelled in [`crate::sensors::tracker`]).
//!
//! # The field
//!
//! A random Fourier-feature Gaussian field with K = [`MODES`] = 64 modes,
//!
//! b(x) = s · Σ_j a_j cos(k_j·x + φ_j),
//!
//! with, per mode j, in this draw order from one `Pcg64Mcg::seed_from_u64(seed)` stream:
//! the wave vector k_j ~ N(0, I/ℓ²) (3 normals, ℓ the correlation length in m), the phase
//! φ_j ~ U(0, 2π) (1 uniform) and the amplitude a_j ~ N(0, I) (3 normals). Over the ensemble of
//! units the unscaled field is stationary with covariance
//! E[b(x) b(y)ᵀ] = (K/2)·exp(−|x−y|²/(2ℓ²))·I (a squared-exponential kernel of length ℓ); its
//! typical gradient is about rms/ℓ, so the error changes by ~0.2 % of the RMS per millimetre at
//! ℓ = 0.5 m.
//!
//! The vendor's accuracy figure is an RMS over the measurement volume, so one scale factor s is
//! fixed per unit such that the 3-D RMS of |b| over a regular 16 × 16 × 16 grid of the working
//! volume equals `rms_m` (to rounding). The working volume is a box given by its centre and
//! half-extents; the grid points are the centres of the 16³ equal cells of the box (the midpoint
//! rule of the volume average). `rms_m = 0` gives a field that is exactly zero everywhere: the
//! modes are drawn as usual (the construction stays deterministic) and the amplitudes are zero.
//!
//! # A marker's pose bias
//!
//! A tracked rigid body is fitted from its fiducial spheres. Each fiducial at p_j = T·f_j (T the
//! true marker pose, f_j the fiducial in the marker frame) is seen at p_j + b_j, b_j = b(p_j), so
//! the fitted pose is biased in translation and rotation. To first order in the (small) bias, the
//! fit moves the marker by a translation δ_c at the fiducials' centroid p̄ and a rotation vector
//! ω minimising
//!
//! Σ_j |δ_c + ω × r_j − b_j|²,  r_j = p_j − p̄.
//!
//! Since Σ r_j = 0 the two decouple: δ_c = b̄ (the mean bias), and with ω × r = −`[r]×` ω the
//! normal equations of ω are
//!
//! Σ_j (|r_j|² I − r_j r_jᵀ) ω = Σ_j r_j × (b_j − b̄)
//!
//! (solved by SVD with singular values below 1e-12 of the largest taken as zero, so collinear
//! fiducials give the minimum-norm ω, without the unobservable spin about their line, and a
//! single fiducial gives ω = 0). The biased pose rotates the true one by R_ω =
//! `from_scaled_axis(ω)` about the centroid and translates it by b̄: rotation R_ω·R and
//! translation t + δ_o, δ_o = b̄ + (R_ω − I)(t − p̄), the displacement of the marker origin t
//! (to first order δ_o = b̄ − ω × (p̄ − t)). It maps f_j to p̄ + b̄ + R_ω r_j ≈ p_j + b_j; when the
//! field is a rigid displacement over the marker (b(x) = c + ω₀ × x) the fit returns ω = ω₀ and
//! the match is exact up to the second-order term (R_ω − I − `[ω]×`) r_j of the finite rotation.
//!
//! # Default fiducial layout
//!
//! [`DEFAULT_FIDUCIALS_M`]: a planar 4-sphere passive marker in the marker's x–y plane, about
//! 90 mm across, with six distinct inter-sphere distances (30, 39.1, 51.5, 58.5, 65.0, 87.3 mm) as
//! optical tools need to be told apart. It is a model choice in the manner of NDI's standard
//! passive tool geometries, not the drawing of any product: (0, 0), (0, 30), (25, 60), (−20, 85)
//! mm, centroid (1.25, 43.75) mm subtracted, so the marker origin is the centroid.
//!
//! Nothing here allocates (the modes are a fixed array, the fit uses 3 × 3 stack matrices):
//! [`BiasField::at`] and [`BiasField::marker_pose`] run per tracker frame.

use crate::disturbance::Gaussian;
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::f64::consts::TAU;

/// Number of Fourier modes of a field.
pub const MODES: usize = 64;

/// Grid points per axis of the normalisation grid.
const GRID: usize = 16;

/// Singular values of the rotation fit below this fraction of the largest count as zero.
const FIT_RCOND: f64 = 1e-12;

/// The default fiducial layout (m, marker frame): a planar 4-sphere marker about 90 mm across,
/// (0, 0), (0, 30), (25, 60), (−20, 85) mm less their centroid (1.25, 43.75) mm. A model choice
/// (see the module documentation), not a product's drawing.
pub const DEFAULT_FIDUCIALS_M: [[f64; 3]; 4] = [
    [-0.00125, -0.04375, 0.0],
    [-0.00125, -0.01375, 0.0],
    [0.02375, 0.01625, 0.0],
    [-0.02125, 0.04125, 0.0],
];

/// One Fourier mode: a_j cos(k_j·x + φ_j), amplitude already scaled.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Mode {
    k: Vector3<f64>,
    phase: f64,
    amp: Vector3<f64>,
}

const ZERO_MODE: Mode = Mode {
    k: Vector3::new(0.0, 0.0, 0.0),
    phase: 0.0,
    amp: Vector3::new(0.0, 0.0, 0.0),
};

/// A tracker unit's systematic error field (see the module documentation).
#[derive(Clone, Debug)]
pub struct BiasField {
    modes: [Mode; MODES],
    zero: bool,
}

impl BiasField {
    /// rms_m ≥ 0 (3-D RMS over the box), length_m > 0, box centre and half-extents (m), seed.
    ///
    /// The field's 3-D RMS over the 16³ grid of the box (`centre` ± `half_extent_m`) is `rms_m`;
    /// `length_m` is its correlation length and `seed` fixes the unit.
    ///
    /// # Panics
    ///
    /// Unless rms_m ≥ 0, length_m > 0, the half-extents ≥ 0 and all of them finite.
    pub fn new(
        rms_m: f64,
        length_m: f64,
        centre: Vector3<f64>,
        half_extent_m: Vector3<f64>,
        seed: u64,
    ) -> BiasField {
        assert!(
            rms_m.is_finite() && rms_m >= 0.0,
            "bias field: rms_m = {rms_m} must be finite and ≥ 0"
        );
        assert!(
            length_m.is_finite() && length_m > 0.0,
            "bias field: length_m = {length_m} must be finite and > 0"
        );
        assert!(
            centre.iter().all(|c| c.is_finite()),
            "bias field: centre {centre:?} must be finite"
        );
        assert!(
            half_extent_m.iter().all(|h| h.is_finite() && *h >= 0.0),
            "bias field: half_extent_m {half_extent_m:?} must be finite and ≥ 0"
        );
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut gauss = Gaussian::default();
        let mut modes = [ZERO_MODE; MODES];
        for m in &mut modes {
            for i in 0..3 {
                m.k[i] = gauss.sample(&mut rng) / length_m;
            }
            m.phase = TAU * rng.random::<f64>();
            for i in 0..3 {
                m.amp[i] = gauss.sample(&mut rng);
            }
        }
        let mut field = BiasField { modes, zero: false };
        let raw = field.grid_rms(&centre, &half_extent_m);
        // raw = 0 only if every amplitude vanished on the whole grid (probability zero).
        let scale = if rms_m == 0.0 || raw == 0.0 {
            0.0
        } else {
            rms_m / raw
        };
        for m in &mut field.modes {
            m.amp *= scale;
        }
        field.zero = scale == 0.0;
        field
    }

    /// The field that is zero everywhere (a perfectly accurate tracker).
    pub fn zero() -> BiasField {
        BiasField {
            modes: [ZERO_MODE; MODES],
            zero: true,
        }
    }

    /// Whether the field is zero everywhere ([`zero`](Self::zero) or `rms_m = 0`).
    pub fn is_zero(&self) -> bool {
        self.zero
    }

    /// The bias at `p` (m, tracker frame). Does not allocate.
    pub fn at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        if self.zero {
            return Vector3::zeros();
        }
        let mut b = Vector3::zeros();
        for m in &self.modes {
            b += m.amp * (m.k.dot(p) + m.phase).cos();
        }
        b
    }

    /// The 3-D RMS of the field at n uniform random points of the box (seeded) — for checks.
    /// NaN for n = 0.
    pub fn rms_sampled(
        &self,
        centre: &Vector3<f64>,
        half_extent_m: &Vector3<f64>,
        n: usize,
        seed: u64,
    ) -> f64 {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut sum = 0.0;
        for _ in 0..n {
            let mut p = *centre;
            for i in 0..3 {
                p[i] += half_extent_m[i] * (2.0 * rng.random::<f64>() - 1.0);
            }
            sum += self.at(&p).norm_squared();
        }
        (sum / n as f64).sqrt()
    }

    /// The biased pose of a marker at `pose` with fiducials `fiducials_m` (marker frame): the
    /// small-angle rigid fit of the module documentation. The pose itself when the field is zero
    /// or there are no fiducials. Does not allocate.
    pub fn marker_pose(&self, pose: &Isometry3<f64>, fiducials_m: &[[f64; 3]]) -> Isometry3<f64> {
        self.pose_with(pose, fiducials_m, |p| self.at(p))
    }

    /// [`marker_pose`](Self::marker_pose) with the bias given by `bias` (tests use linear fields).
    fn pose_with(
        &self,
        pose: &Isometry3<f64>,
        fiducials_m: &[[f64; 3]],
        bias: impl Fn(&Vector3<f64>) -> Vector3<f64>,
    ) -> Isometry3<f64> {
        if self.zero || fiducials_m.is_empty() {
            return *pose;
        }
        let t = pose.translation.vector;
        let mut sums = FitSums::new();
        for f in fiducials_m {
            // Relative to the marker origin: no cancellation from the tracker-frame position.
            let s = pose.rotation * Vector3::new(f[0], f[1], f[2]);
            sums.add(&s, &bias(&(t + s)));
        }
        let (s_bar, b_bar, omega) = sums.solve();
        let r_omega = UnitQuaternion::from_scaled_axis(omega);
        // Origin relative to the centroid, t − p̄ = −s̄; δ_o = b̄ + (R_ω − I)(t − p̄).
        let d = -s_bar;
        let delta = b_bar + (r_omega * d - d);
        Isometry3::from_parts(Translation3::from(t + delta), r_omega * pose.rotation)
    }

    /// The 3-D RMS over the 16³ cell-centre grid of the box.
    fn grid_rms(&self, centre: &Vector3<f64>, half_extent_m: &Vector3<f64>) -> f64 {
        let u = |m: usize| -1.0 + (2 * m + 1) as f64 / GRID as f64;
        let mut sum = 0.0;
        for ix in 0..GRID {
            for iy in 0..GRID {
                for iz in 0..GRID {
                    let p =
                        centre + half_extent_m.component_mul(&Vector3::new(u(ix), u(iy), u(iz)));
                    let mut b = Vector3::zeros();
                    for m in &self.modes {
                        b += m.amp * (m.k.dot(&p) + m.phase).cos();
                    }
                    sum += b.norm_squared();
                }
            }
        }
        (sum / (GRID * GRID * GRID) as f64).sqrt()
    }
}

/// The small-angle rigid fit of displacements `biases` at `points` (see the module
/// documentation): returns (δ at the points' centroid, rotation vector ω). (0, 0) for no points.
///
/// # Panics
///
/// If the slices differ in length.
pub fn fit_rigid(points: &[Vector3<f64>], biases: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    assert_eq!(
        points.len(),
        biases.len(),
        "fit_rigid: {} points but {} biases",
        points.len(),
        biases.len()
    );
    let Some(origin) = points.first() else {
        return (Vector3::zeros(), Vector3::zeros());
    };
    let mut sums = FitSums::new();
    for (p, b) in points.iter().zip(biases) {
        sums.add(&(p - origin), b);
    }
    let (_, b_bar, omega) = sums.solve();
    (b_bar, omega)
}

/// One-pass sums of the rigid fit over (s_j, b_j), s_j = p_j − o for a reference point o near
/// the points (so that the centred sums do not cancel).
struct FitSums {
    n: f64,
    s: Vector3<f64>,
    ss: Matrix3<f64>,
    s2: f64,
    b: Vector3<f64>,
    s_cross_b: Vector3<f64>,
}

impl FitSums {
    fn new() -> FitSums {
        FitSums {
            n: 0.0,
            s: Vector3::zeros(),
            ss: Matrix3::zeros(),
            s2: 0.0,
            b: Vector3::zeros(),
            s_cross_b: Vector3::zeros(),
        }
    }

    fn add(&mut self, s: &Vector3<f64>, b: &Vector3<f64>) {
        self.n += 1.0;
        self.s += s;
        self.ss += s * s.transpose();
        self.s2 += s.norm_squared();
        self.b += b;
        self.s_cross_b += s.cross(b);
    }

    /// (s̄, b̄, ω) for at least one point. With r = s − s̄: Σ r rᵀ = Σ s sᵀ − n s̄ s̄ᵀ, Σ |r|² =
    /// Σ |s|² − n |s̄|² and Σ r × (b − b̄) = Σ s × b − n s̄ × b̄.
    fn solve(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let n = self.n;
        let s_bar = self.s / n;
        let b_bar = self.b / n;
        let rr = self.ss - s_bar * s_bar.transpose() * n;
        let r2 = self.s2 - n * s_bar.norm_squared();
        let m = Matrix3::identity() * r2 - rr;
        let rhs = self.s_cross_b - s_bar.cross(&b_bar) * n;
        let svd = m.svd(true, true);
        let sigma_max = svd.singular_values.max();
        let omega = if sigma_max > 0.0 {
            svd.solve(&rhs, FIT_RCOND * sigma_max)
                .unwrap_or_else(|_| Vector3::zeros())
        } else {
            Vector3::zeros()
        };
        (s_bar, b_bar, omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RMS: f64 = 0.11e-3;
    const ELL: f64 = 0.5;

    /// A 1 m cube centred 1.5 m in front of the tracker.
    fn cube() -> (Vector3<f64>, Vector3<f64>) {
        (Vector3::new(0.1, -0.05, -1.5), Vector3::new(0.5, 0.5, 0.5))
    }

    fn field(seed: u64) -> BiasField {
        let (c, h) = cube();
        BiasField::new(RMS, ELL, c, h, seed)
    }

    /// A spatially constant field b (test only): one mode with k = 0, φ = 0 and amplitude b.
    fn constant(b: Vector3<f64>) -> BiasField {
        let mut modes = [ZERO_MODE; MODES];
        modes[0].amp = b;
        BiasField { modes, zero: false }
    }

    fn uniform_point(rng: &mut Pcg64Mcg, c: &Vector3<f64>, h: &Vector3<f64>) -> Vector3<f64> {
        c + h.component_mul(&Vector3::from_fn(|_, _| 2.0 * rng.random::<f64>() - 1.0))
    }

    fn pose() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.2, 0.1, -1.4),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
        )
    }

    fn points(pose: &Isometry3<f64>, fiducials: &[[f64; 3]]) -> Vec<Vector3<f64>> {
        fiducials
            .iter()
            .map(|f| pose * Vector3::new(f[0], f[1], f[2]) + pose.translation.vector)
            .collect()
    }

    #[test]
    fn default_fiducials_are_centred_planar_and_about_90_mm_across() {
        let f = DEFAULT_FIDUCIALS_M.map(|x| Vector3::new(x[0], x[1], x[2]));
        assert!(f.iter().sum::<Vector3<f64>>().norm() < 1e-15);
        assert!(f.iter().all(|x| x.z == 0.0));
        let mut d: Vec<f64> = (0..4)
            .flat_map(|i| (i + 1..4).map(move |j| (i, j)))
            .map(|(i, j)| (f[i] - f[j]).norm() * 1e3)
            .collect();
        d.sort_by(f64::total_cmp);
        // Six distinct segment lengths (mm), the longest ≈ 87 mm.
        let expect = [30.0, 39.05, 51.48, 58.52, 65.0, 87.32];
        for (a, b) in d.iter().zip(expect) {
            assert!((a - b).abs() < 0.01, "{d:?}");
        }
    }

    #[test]
    fn grid_rms_is_exactly_the_parameter() {
        let (c, h) = cube();
        for seed in 0..3 {
            let g = field(seed).grid_rms(&c, &h);
            assert!((g / RMS - 1.0).abs() < 1e-12, "grid rms {g}");
        }
    }

    #[test]
    fn sampled_rms_matches_parameter_for_five_seeds() {
        let (c, h) = cube();
        for seed in [1, 2, 3, 42, 1234] {
            let f = field(seed);
            let r = f.rms_sampled(&c, &h, 100_000, seed ^ 0x5eed);
            eprintln!(
                "seed {seed}: sampled rms {:.5} mm ({:+.2} %)",
                r * 1e3,
                (r / RMS - 1.0) * 100.0
            );
            assert!((r / RMS - 1.0).abs() < 0.05, "seed {seed}: rms {r}");
        }
    }

    #[test]
    fn zero_rms_gives_exact_zeros_and_the_pose_unchanged() {
        let (c, h) = cube();
        let f = BiasField::new(0.0, ELL, c, h, 9);
        assert!(f.is_zero());
        assert!(BiasField::zero().is_zero());
        assert!(!field(9).is_zero());
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        for _ in 0..1000 {
            let p = uniform_point(&mut rng, &c, &h) * 3.0;
            for z in [&f, &BiasField::zero()] {
                let b = z.at(&p);
                assert!(b.iter().all(|x| x.to_bits() == 0), "{b:?}");
            }
        }
        let t = pose();
        for z in [&f, &BiasField::zero()] {
            let q = z.marker_pose(&t, &DEFAULT_FIDUCIALS_M);
            assert_eq!(
                q.translation.vector.map(f64::to_bits),
                t.translation.vector.map(f64::to_bits)
            );
            assert_eq!(
                q.rotation.coords.map(f64::to_bits),
                t.rotation.coords.map(f64::to_bits)
            );
        }
        // Zero fields at the same seed are drawn alike (deterministic construction).
        let g = BiasField::new(0.0, ELL, c, h, 9);
        assert_eq!(
            f.modes.map(|m| m.k.map(f64::to_bits)),
            g.modes.map(|m| m.k.map(f64::to_bits))
        );
    }

    #[test]
    fn same_seed_same_field_different_seed_different_field() {
        let (c, h) = cube();
        let (a, b, d) = (field(5), field(5), field(6));
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        let mut diff2 = 0.0;
        let n = 1000;
        for _ in 0..n {
            let p = uniform_point(&mut rng, &c, &h);
            assert_eq!(a.at(&p).map(f64::to_bits), b.at(&p).map(f64::to_bits));
            diff2 += (a.at(&p) - d.at(&p)).norm_squared();
        }
        // Independent fields of equal RMS differ by about √2 · RMS.
        let diff_rms = (diff2 / n as f64).sqrt();
        assert!(diff_rms > 0.5 * RMS, "seeds 5 and 6 differ by {diff_rms}");
    }

    #[test]
    fn field_is_smooth_at_the_millimetre_scale() {
        let (c, h) = cube();
        let mut rng = Pcg64Mcg::seed_from_u64(17);
        let mut worst: f64 = 0.0;
        for seed in 0..5 {
            let f = field(seed);
            for _ in 0..2000 {
                let p = uniform_point(&mut rng, &c, &h);
                let dir = Vector3::from_fn(|_, _| 2.0 * rng.random::<f64>() - 1.0).normalize();
                let step = (f.at(&(p + dir * 1e-3)) - f.at(&p)).norm();
                worst = worst.max(step / RMS);
            }
        }
        eprintln!(
            "largest |b(x) − b(x + 1 mm)| = {:.3} % of rms",
            worst * 100.0
        );
        assert!(worst < 0.02, "{worst}");
        // And not constant: a step of ℓ changes it by a sizeable fraction.
        let f = field(0);
        let p = c;
        assert!((f.at(&(p + Vector3::x() * ELL)) - f.at(&p)).norm() > 0.05 * RMS);
    }

    #[test]
    fn constant_field_gives_a_pure_translation() {
        let b = Vector3::new(0.08e-3, -0.05e-3, 0.03e-3);
        let f = constant(b);
        let t = pose();
        for fid in [
            &DEFAULT_FIDUCIALS_M[..],
            &[[0.1, 0.05, 0.02], [0.13, 0.05, 0.0], [0.1, 0.12, 0.0]],
        ] {
            let q = f.marker_pose(&t, fid);
            let dt = q.translation.vector - t.translation.vector - b;
            assert!(dt.norm() < 1e-15, "{dt:?}");
            let angle = q.rotation.angle_to(&t.rotation);
            assert!(angle < 1e-9, "{angle}");
        }
    }

    #[test]
    fn fit_rigid_recovers_a_linear_fields_rotation() {
        let omega0 = Vector3::new(3e-4, -1.2e-3, 0.7e-3);
        let x0 = Vector3::new(0.3, -0.2, -1.1);
        let b = |x: &Vector3<f64>| omega0.cross(&(x - x0));
        let t = pose();
        let p = points(&t, &DEFAULT_FIDUCIALS_M);
        let bs: Vec<_> = p.iter().map(b).collect();
        let (delta, omega) = fit_rigid(&p, &bs);
        assert!((omega - omega0).norm() < 1e-9, "{omega:?}");
        let centroid = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
        assert!((delta - b(&centroid)).norm() < 1e-15, "{delta:?}");
        // Two points: the spin about their line is unobservable; the rest is recovered.
        let (_, w2) = fit_rigid(&p[..2], &bs[..2]);
        let axis = (p[1] - p[0]).normalize();
        let perp = omega0 - axis * axis.dot(&omega0);
        assert!((w2 - perp).norm() < 1e-9, "{w2:?} vs {perp:?}");
        // One point: a translation only.
        let (d1, w1) = fit_rigid(&p[..1], &bs[..1]);
        assert_eq!((d1, w1), (bs[0], Vector3::zeros()));
        assert_eq!(fit_rigid(&[], &[]), (Vector3::zeros(), Vector3::zeros()));
    }

    #[test]
    fn marker_pose_follows_a_linear_field_with_an_offset_origin() {
        // Rigid displacement of the fiducials: the fitted pose must map each fiducial onto its
        // biased position, also when the marker origin is away from the fiducials' centroid.
        let omega0 = Vector3::new(2e-4, 1e-4, -3e-4);
        let c0 = Vector3::new(0.05e-3, 0.02e-3, -0.04e-3);
        let x0 = Vector3::new(0.0, 0.1, -1.6);
        let b = |x: &Vector3<f64>| c0 + omega0.cross(&(x - x0));
        let offset = [0.12, -0.08, 0.05];
        let fid =
            DEFAULT_FIDUCIALS_M.map(|f| [f[0] + offset[0], f[1] + offset[1], f[2] + offset[2]]);
        let t = pose();
        let q = field(1).pose_with(&t, &fid, b);
        let rot = (q.rotation * t.rotation.inverse()).scaled_axis();
        assert!((rot - omega0).norm() < 1e-9, "{rot:?}");
        for (p, f) in points(&t, &fid).iter().zip(&fid) {
            let seen = q * Vector3::new(f[0], f[1], f[2]) + q.translation.vector;
            let err = (seen - (p + b(p))).norm();
            // Second order in ω: |ω₀|²/2 · |r_j| ≈ 7e-8 · 0.05 m ≈ 3.5e-9 m.
            assert!(err < 1e-8, "{err}");
        }
    }

    #[test]
    fn marker_pose_is_a_least_squares_optimum() {
        // Perturbing the fitted pose in any of the six directions does not reduce the fiducials'
        // squared error against their biased positions (origin off the centroid).
        let f = field(3);
        let fid = DEFAULT_FIDUCIALS_M.map(|x| [x[0] + 0.1, x[1] + 0.05, x[2] - 0.03]);
        let t = pose();
        let p = points(&t, &fid);
        let cost = |q: &Isometry3<f64>| -> f64 {
            p.iter()
                .zip(&fid)
                .map(|(p, x)| {
                    let seen = q * Vector3::new(x[0], x[1], x[2]) + q.translation.vector;
                    (seen - p - f.at(p)).norm_squared()
                })
                .sum()
        };
        let q = f.marker_pose(&t, &fid);
        let c = cost(&q);
        assert!(c < cost(&t), "no better than no bias");
        for i in 0..6 {
            for sign in [-1.0, 1.0] {
                let mut e = Vector3::zeros();
                e[i % 3] = sign;
                let moved = if i < 3 {
                    Isometry3::from_parts(
                        Translation3::from(q.translation.vector + e * 5e-7),
                        q.rotation,
                    )
                } else {
                    let r = UnitQuaternion::from_scaled_axis(e * 1e-5);
                    // Rotate about the centroid of the fiducials' seen positions.
                    let centroid = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
                    let tq = q.translation.vector;
                    Isometry3::from_parts(
                        Translation3::from(centroid + r * (tq - centroid)),
                        r * q.rotation,
                    )
                };
                assert!(
                    cost(&moved) >= c,
                    "direction {i} sign {sign}: {} < {c}",
                    cost(&moved)
                );
            }
        }
    }
}
