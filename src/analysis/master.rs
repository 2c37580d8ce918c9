//! Dexterity indices of the master manipulator M over its workspace (docs/references.md §5, eq. 13–19).
//!
//! κ = σ_max/σ_min of a Jacobian at the wrist point P; the global conditioning index
//! η = mean of 1/κ over the workspace (Gosselin); the fluctuation σ of 1/κ (eq. 19, printed
//! ambiguously: standard deviation or variance); the comprehensive index f = η − σ.
//! Every model choice the paper leaves open is an explicit option ([`MasterIndexOptions`]):
//!
//! * [`JacobianForm`]: the 3×3 positional Jacobian ∂p/∂(θ1, θ2, θ3) or the 6×6 Jacobian over
//!   all active joints;
//! * [`LengthUnit`]: how the translational rows of the 6×6 Jacobian are scaled against the
//!   angular ones (irrelevant for the 3×3 form, whose κ is scale-free);
//! * [`SigmaReading`]: σ as standard deviation or variance;
//! * [`Sampling`]: mean over joint space or over the Cartesian workspace.
//!
//! **Structure used for speed** (every shortcut is checked against the general Jacobian of
//! `controller::master` and nalgebra's SVD by the tests below):
//!
//! * 3×3: `Jp = Rz(θ1)·[[0, ∂ρ/∂θ2, ∂ρ/∂θ3], [ρ, 0, 0], [0, ∂z/∂θ2, ∂z/∂θ3]]`, so its singular
//!   values are |ρ| (ρ = a4 + a2 c2 + a3 c23) and those of the planar two-link Jacobian, whose
//!   squares have sum a2² + 2a3² + 2a2a3 c3 and product (a2a3 s3)². κ depends on θ2, θ3 only.
//! * 6×6: with translational rows scaled by k (see [`LengthUnit`]), JᵀJ is block diagonal over
//!   the joint groups {θ2, θ3} (k²× the planar Gram matrix), {θ6} (eigenvalue 1: z6 ⟂ z1, z5,
//!   z7) and {θ1, θ5, θ7} with Gram matrix `H = [[s+1, −1, c], [−1, 1, −c], [c, −c, 1]]`,
//!   s = k²ρ², c = ±cos θ6 (z5 = −z1 is vertical, z7·z1 = −cos θ6). H has trace s + 3, second
//!   invariant 2(s + sin²θ6) and determinant s·sin²θ6. κ depends on θ2, θ3, θ6 only: an
//!   orthogonal change of the translational or of the angular rows alone leaves JᵀJ unchanged,
//!   and θ1, θ5 only rotate those row blocks about the vertical; the Jacobian never depends on θ7.
//!
//! The joints on which κ does not depend are not drawn by [`master_indices`] (their uniform
//! distribution integrates out exactly).

use controller::master::{
    fk_position, symmetric_eigenvalues_3_with_invariants, MasterGeometry, JOINT_RANGES,
};
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// Which Jacobian κ is computed from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum JacobianForm {
    /// The 3×3 positional Jacobian ∂p/∂(θ1, θ2, θ3) of eq. 3 (the decoupled position part that
    /// the link lengths a2, a3, a4 design). Dimensionally homogeneous: [`LengthUnit`] is ignored.
    #[value(name = "3x3")]
    Pos3x3,
    /// The 6×6 geometric Jacobian at P over (θ1, θ2, θ3, θ5, θ6, θ7); mixes m/rad and rad/rad
    /// entries, so its κ depends on [`LengthUnit`].
    #[value(name = "6x6")]
    Full6x6,
}

/// Unit of the translational rows of the 6×6 Jacobian (angular rows stay in rad/rad).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum LengthUnit {
    /// Millimetres (the paper gives its lengths in mm): rows ×1000 relative to metres.
    #[value(name = "mm")]
    Millimetre,
    /// Metres.
    #[value(name = "m")]
    Metre,
    /// Divided by the characteristic length L_c = a2 + a3 + a4 (dimensionless rows; the usual
    /// remedy for a Jacobian of mixed units). Note that L_c changes with the design.
    #[value(name = "characteristic")]
    Characteristic,
}

/// Reading of the fluctuation σ of eq. 19.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum SigmaReading {
    /// Standard deviation of 1/κ over the workspace (population form, divided by N).
    #[value(name = "std")]
    Std,
    /// Variance of 1/κ (the square of [`SigmaReading::Std`]).
    #[value(name = "variance")]
    Variance,
}

/// Measure over which the workspace means are taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Sampling {
    /// Active joints uniform in their Table-1 ranges (mean over joint space).
    #[value(name = "joint")]
    Joint,
    /// Wrist points uniform in the bounding box of the reachable workspace, kept when the
    /// position IK succeeds within the ranges (mean over the Cartesian workspace volume, i.e.
    /// Gosselin's workspace integral); with the 6×6 form the orientation joints θ5…θ7 are drawn
    /// uniform in their ranges at each point.
    #[value(name = "cartesian")]
    Cartesian,
}

/// All choices of one dexterity evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MasterIndexOptions {
    /// Jacobian form.
    pub jacobian: JacobianForm,
    /// Length unit of the 6×6 translational rows (ignored by the 3×3 form).
    pub length_unit: LengthUnit,
    /// Reading of σ.
    pub sigma: SigmaReading,
    /// Joint-space or Cartesian sampling.
    pub sampling: Sampling,
    /// Number of draws: joint samples (all used), or points drawn in the bounding box (those
    /// outside the workspace are rejected). The volume estimates always use this many box draws.
    pub samples: usize,
    /// Seed of the deterministic random streams.
    pub seed: u64,
}

impl Default for MasterIndexOptions {
    /// * `jacobian = Pos3x3`: M decouples position and orientation mechanically and the design
    ///   variables a2, a3, a4 only shape the position part; the 3×3 κ is dimensionally
    ///   homogeneous, so it needs no arbitrary length unit (the 6×6 κ does, and its wrist block
    ///   does not depend on the design at all).
    /// * `length_unit = Millimetre`: the paper's unit, used only if the 6×6 form is selected.
    /// * `sigma = Std`: σ then has the unit of η, so that f = η − σ compares like with like;
    ///   the variance is the other reading of the printed eq. 19.
    /// * `sampling = Joint`: uniform over the Table-1 joint box, the domain the paper's joint
    ///   ranges define. The box does not depend on the design, so with a fixed seed every design
    ///   is evaluated on the same joint samples (common random numbers), which keeps the GA's
    ///   objective smooth. Cartesian sampling (Gosselin's workspace integral) is available.
    /// * `samples = 200_000`: the same N₀ = 2×10⁵ the handheld paper uses for its Monte Carlo
    ///   estimate; the standard error of η is then ≈ σ/√N ≈ 3×10⁻⁴ or less, below the fourth
    ///   decimal the paper prints for f.
    /// * `seed = 1`: any fixed value; results are deterministic for a seed.
    fn default() -> Self {
        Self {
            jacobian: JacobianForm::Pos3x3,
            length_unit: LengthUnit::Millimetre,
            sigma: SigmaReading::Std,
            sampling: Sampling::Joint,
            samples: 200_000,
            seed: 1,
        }
    }
}

/// Lower limit of the "medium" dexterity class: 1/κ < 0.2 is poor.
pub const POOR_BELOW: f64 = 0.2;
/// Lower limit of the "good" dexterity class: 1/κ ≥ 0.5 is good, 0.2 ≤ 1/κ < 0.5 medium.
pub const GOOD_FROM: f64 = 0.5;

/// The paper's search box for (a2, a3, a4), millimetres (docs/references.md §5).
pub const PAPER_BOUNDS_MM: [(f64, f64); 3] = [(200.0, 300.0), (150.0, 200.0), (90.0, 110.0)];

/// The paper's comprehensive index at the initial design (250/175/100 mm): f_b = 0.3315.
pub const PAPER_F_INITIAL: f64 = 0.3315;

/// Result of [`master_indices`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MasterIndices {
    /// Global conditioning index η = mean(1/κ) over the samples.
    pub gci: f64,
    /// Fluctuation σ under the selected [`SigmaReading`].
    pub sigma: f64,
    /// Comprehensive index f = η − σ.
    pub f: f64,
    /// Standard deviation of 1/κ (population form), whatever the reading.
    pub std_inv_kappa: f64,
    /// Variance of 1/κ, whatever the reading.
    pub var_inv_kappa: f64,
    /// Fraction of the samples with 1/κ < 0.2.
    pub frac_poor: f64,
    /// Fraction of the samples with 0.2 ≤ 1/κ < 0.5.
    pub frac_medium: f64,
    /// Fraction of the samples with 1/κ ≥ 0.5.
    pub frac_good: f64,
    /// Volume (mm³) of the wrist-point region where 1/κ ≥ 0.5, by Cartesian Monte Carlo over
    /// the reachable bounding box (with the 6×6 form: ∫ P(1/κ ≥ 0.5 | p) dV over uniform
    /// orientation joints).
    pub good_volume_mm3: f64,
    /// Volume (mm³) of the reachable wrist-point workspace, by the same Monte Carlo.
    pub reachable_volume_mm3: f64,
    /// Volume (mm³) of the bounding box the Monte Carlo draws from.
    pub box_volume_mm3: f64,
    /// Samples entering η, σ and the fractions (Joint: all draws; Cartesian: the accepted ones).
    pub samples_used: usize,
    /// Points drawn in the bounding box for the volume estimates.
    pub volume_draws: usize,
    /// The options these figures were computed with.
    pub options: MasterIndexOptions,
}

/// One sample for dexterity pictures (X–Y and X–Z projections).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DexSample {
    /// Wrist point P in the base frame, millimetres.
    pub p_mm: [f64; 3],
    /// 1/κ at that sample.
    pub inv_kappa: f64,
}

/// Rejects non-finite or non-positive link lengths and a non-finite d5 (the CLI maps an `Err`
/// to exit code 2). Lengths are in metres in `geom`; the message quotes millimetres.
pub fn validate(geom: &MasterGeometry) -> Result<(), String> {
    for (name, v) in [("a2", geom.a2_m), ("a3", geom.a3_m), ("a4", geom.a4_m)] {
        if !v.is_finite() {
            return Err(format!("{name} must be finite, got {v}"));
        }
        if v <= 0.0 {
            return Err(format!("{name} must be positive, got {} mm", v * 1e3));
        }
    }
    if !geom.d5_m.is_finite() {
        return Err(format!("d5 must be finite, got {}", geom.d5_m));
    }
    Ok(())
}

/// [`validate`] plus the paper's search box [`PAPER_BOUNDS_MM`] (200 ≤ a2 ≤ 300,
/// 150 ≤ a3 ≤ 200, 90 ≤ a4 ≤ 110 mm), which contains the minimum link lengths of docs/references.md §5.
pub fn validate_paper_bounds(geom: &MasterGeometry) -> Result<(), String> {
    validate(geom)?;
    for ((name, v), (lo, hi)) in [("a2", geom.a2_m), ("a3", geom.a3_m), ("a4", geom.a4_m)]
        .into_iter()
        .zip(PAPER_BOUNDS_MM)
    {
        let mm = v * 1e3;
        // A relative tolerance lets the decimal bounds themselves pass after mm → m → mm.
        let tol = 1e-9 * hi;
        if mm < lo - tol || mm > hi + tol {
            return Err(format!(
                "{name} = {mm} mm outside the paper's range [{lo}, {hi}] mm"
            ));
        }
    }
    Ok(())
}

/// Scale factor k (per metre) of the 6×6 translational rows.
fn length_scale(geom: &MasterGeometry, unit: LengthUnit) -> f64 {
    match unit {
        LengthUnit::Millimetre => 1e3,
        LengthUnit::Metre => 1.0,
        LengthUnit::Characteristic => 1.0 / geom.characteristic_length_m(),
    }
}

/// Precomputed constants of one geometry and Jacobian form (trig-free kernels).
#[derive(Clone, Copy, Debug)]
struct Kernel {
    a2: f64,
    a3: f64,
    a4: f64,
    /// a2², a3², a2·a3: the planar Gram matrix is
    /// `[[a2² + a3² + 2a2a3 c3, a3² + a2a3 c3], [·, a3²]]`, its determinant (a2a3 s3)².
    a2sq: f64,
    a3sq: f64,
    a2a3: f64,
    /// k² (6×6 only).
    k2: f64,
    full: bool,
}

impl Kernel {
    fn new(geom: &MasterGeometry, jacobian: JacobianForm, unit: LengthUnit) -> Self {
        let (a2, a3) = (geom.a2_m, geom.a3_m);
        let k = length_scale(geom, unit);
        Self {
            a2,
            a3,
            a4: geom.a4_m,
            a2sq: a2 * a2,
            a3sq: a3 * a3,
            a2a3: a2 * a3,
            k2: k * k,
            full: jacobian == JacobianForm::Full6x6,
        }
    }

    /// ρ = a4 + a2 c2 + a3 c23.
    #[inline(always)]
    fn rho(&self, c2: f64, s2: f64, c3: f64, s3: f64) -> f64 {
        self.a4 + self.a2 * c2 + self.a3 * (c2 * c3 - s2 * s3)
    }

    /// 1/κ from cos/sin of θ2, θ3 and sin²θ6 (ignored by the 3×3 form). 0 at a singularity.
    #[inline(always)]
    fn inv_kappa(&self, c2: f64, s2: f64, c3: f64, s3: f64, s6sq: f64) -> f64 {
        let rho = self.rho(c2, s2, c3, s3);
        // Planar two-link block: eigenvalues of its Gram matrix G; the gap
        // λ1 − λ2 = √((g11 − g22)² + 4 g12²) is formed without cancellation.
        let g12 = self.a3sq + self.a2a3 * c3;
        let g11_m_g22 = self.a2sq + 2.0 * self.a2a3 * c3;
        let tr = g11_m_g22 + 2.0 * self.a3sq;
        let det = self.a2a3 * s3;
        let det2 = det * det;
        let gap = (g11_m_g22 * g11_m_g22 + 4.0 * g12 * g12).sqrt();
        let p_big = 0.5 * (tr + gap);
        let p_small = if p_big > 0.0 { det2 / p_big } else { 0.0 };
        let rho2 = rho * rho;
        let (lmax, lmin) = if !self.full {
            (p_big.max(rho2), p_small.min(rho2))
        } else {
            let s = self.k2 * rho2;
            let c = (1.0 - s6sq).max(0.0).sqrt();
            let h = Matrix3::new(s + 1.0, -1.0, c, -1.0, 1.0, -c, c, -c, 1.0);
            let [h_max, _, h_min] =
                symmetric_eigenvalues_3_with_invariants(&h, 2.0 * (s + s6sq), s * s6sq);
            (
                (self.k2 * p_big).max(1.0).max(h_max),
                (self.k2 * p_small).min(1.0).min(h_min),
            )
        };
        if lmax > 0.0 && lmin > 0.0 {
            (lmin / lmax).sqrt()
        } else {
            0.0
        }
    }
}

/// 1/κ of the 3×3 positional Jacobian at (θ2, θ3) (κ does not depend on θ1). Fast closed form;
/// equals `1 / condition_number_3(&jacobian_position(..))`.
pub fn inv_kappa_position(geom: &MasterGeometry, theta2: f64, theta3: f64) -> f64 {
    let k = Kernel::new(geom, JacobianForm::Pos3x3, LengthUnit::Metre);
    let (s2, c2) = theta2.sin_cos();
    let (s3, c3) = theta3.sin_cos();
    k.inv_kappa(c2, s2, c3, s3, 0.0)
}

/// 1/κ of the 6×6 Jacobian with translational rows in `unit`, at (θ2, θ3, θ6) (κ does not
/// depend on θ1, θ5, θ7). Fast closed form; equals `1 / condition_number_6` of the row-scaled
/// `jacobian(..)`.
pub fn inv_kappa_full(
    geom: &MasterGeometry,
    unit: LengthUnit,
    theta2: f64,
    theta3: f64,
    theta6: f64,
) -> f64 {
    let k = Kernel::new(geom, JacobianForm::Full6x6, unit);
    let (s2, c2) = theta2.sin_cos();
    let (s3, c3) = theta3.sin_cos();
    let s6 = theta6.sin();
    k.inv_kappa(c2, s2, c3, s3, s6 * s6)
}

/// Axis-aligned bounding box of the reachable wrist-point workspace (metres) and the
/// constants of the trig-free membership test.
#[derive(Clone, Copy, Debug)]
struct Workspace {
    lo: [f64; 3],
    hi: [f64; 3],
    a2: f64,
    a3: f64,
    a4: f64,
    d5: f64,
    inv_2a2a3: f64,
    a2sq_a3sq: f64,
    /// tan of the θ1 limit (80°).
    tan_t1: f64,
    /// |cos θ3| limit: θ3 ∈ [45°, 135°] ⟺ |c3| ≤ cos 45° (with s3 > 0).
    c3_lim: f64,
}

/// Checks that the Table-1 ranges have the shape the trig-free test relies on.
fn ranges_are_as_assumed() -> bool {
    let r = JOINT_RANGES;
    let close = |a: f64, b: f64| (a - b.to_radians()).abs() < 1e-12;
    close(r[0].min, -80.0)
        && close(r[0].max, 80.0)
        && close(r[1].min, -120.0)
        && close(r[1].max, -30.0)
        && close(r[2].min, 45.0)
        && close(r[2].max, 135.0)
}

impl Workspace {
    fn new(geom: &MasterGeometry) -> Self {
        debug_assert!(ranges_are_as_assumed());
        // Extremes of ρ and z over the (θ2, θ3) rectangle lie on its edges (no interior
        // critical point within the ranges); the edges are sampled densely and a margin added.
        let (r2, r3) = (JOINT_RANGES[1], JOINT_RANGES[2]);
        let n = 256;
        let (mut rmin, mut rmax, mut zmin, mut zmax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for i in 0..=n {
            let u = i as f64 / n as f64;
            for (t2, t3) in [
                (r2.lerp(u), r3.min),
                (r2.lerp(u), r3.max),
                (r2.min, r3.lerp(u)),
                (r2.max, r3.lerp(u)),
            ] {
                let p = fk_position(geom, 0.0, t2, t3);
                rmin = rmin.min(p.x);
                rmax = rmax.max(p.x);
                zmin = zmin.min(p.z);
                zmax = zmax.max(p.z);
            }
        }
        // Sampling error of an edge extreme ≤ L_c·Δ²/8 ≈ 5e-6·L_c for Δ = 90°/256.
        let margin = 1e-4 * geom.characteristic_length_m();
        let (c1, s1) = (JOINT_RANGES[0].max.cos(), JOINT_RANGES[0].max.sin());
        let xs = [rmin, rmin * c1, rmax, rmax * c1];
        let xlo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let xhi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let ymax = rmin.abs().max(rmax.abs()) * s1;
        let (a2, a3) = (geom.a2_m, geom.a3_m);
        Self {
            lo: [xlo - margin, -ymax - margin, zmin - margin],
            hi: [xhi + margin, ymax + margin, zmax + margin],
            a2,
            a3,
            a4: geom.a4_m,
            d5: geom.d5_m,
            inv_2a2a3: 1.0 / (2.0 * a2 * a3),
            a2sq_a3sq: a2 * a2 + a3 * a3,
            tan_t1: JOINT_RANGES[0].max.tan(),
            c3_lim: JOINT_RANGES[2].min.cos(),
        }
    }

    fn box_volume_m3(&self) -> f64 {
        (0..3).map(|i| self.hi[i] - self.lo[i]).product()
    }

    /// The point of the box at unit coordinates `u`.
    #[inline(always)]
    fn point(&self, u: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| self.lo[i] + u[i] * (self.hi[i] - self.lo[i]))
    }

    /// Trig-free position IK with the Table-1 ranges: `Some((c2, s2, c3, s3))` when the point is
    /// reachable. Equals `ik_position(..).is_ok()` (checked by a test) up to rounding at the
    /// range limits.
    #[inline(always)]
    fn solve(&self, p: [f64; 3]) -> Option<(f64, f64, f64, f64)> {
        let [x, y, z] = p;
        // θ1 ∈ [−80°, 80°]: cos θ1 > 0, so ρ has the sign of x and |y| ≤ tan 80°·|x|.
        if y.abs() > self.tan_t1 * x.abs() || y.is_nan() {
            return None;
        }
        let r = (x * x + y * y).sqrt();
        let rho = if x >= 0.0 { r } else { -r };
        let u = rho - self.a4;
        let w = z + self.d5;
        let d2 = u * u + w * w;
        let c3 = (d2 - self.a2sq_a3sq) * self.inv_2a2a3;
        // θ3 ∈ [45°, 135°] ⟺ |c3| ≤ cos 45° on the elbow branch s3 > 0 (the only one in range).
        if c3.abs() > self.c3_lim || c3.is_nan() {
            return None;
        }
        let s3 = (1.0 - c3 * c3).sqrt();
        let k1 = self.a2 + self.a3 * c3;
        let k2 = self.a3 * s3;
        let inv = 1.0 / d2;
        let c2 = (k1 * u + k2 * w) * inv;
        let s2 = (k1 * w - k2 * u) * inv;
        // θ2 ∈ [−120°, −30°] ⟺ s2 ≤ −1/2 and c2 ≥ −1/2.
        if s2 <= -0.5 && c2 >= -0.5 {
            Some((c2, s2, c3, s3))
        } else {
            None
        }
    }
}

/// Seed offset of the Cartesian stream (so that the joint and Cartesian draws differ).
const CARTESIAN_STREAM: u64 = 0x9E37_79B9_7F4A_7C15;
/// Seed offset of the orientation stream (θ6 for the 6×6 form). A stream of its own keeps the
/// position draws, hence the volumes, identical for both Jacobian forms at equal seed.
const ORIENTATION_STREAM: u64 = 0xBF58_476D_1CE4_E5B9;

/// The orientation stream of `seed`.
fn orientation_rng(seed: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed.wrapping_add(ORIENTATION_STREAM))
}

/// Running statistics of 1/κ (shifted sums for accuracy, class counts).
#[derive(Clone, Copy, Debug, Default)]
struct Stats {
    n: usize,
    shift: f64,
    sum: f64,
    sum2: f64,
    poor: usize,
    good: usize,
}

impl Stats {
    #[inline(always)]
    fn push(&mut self, v: f64) {
        if self.n == 0 {
            self.shift = v;
        }
        let d = v - self.shift;
        self.n += 1;
        self.sum += d;
        self.sum2 += d * d;
        self.poor += (v < POOR_BELOW) as usize;
        self.good += (v >= GOOD_FROM) as usize;
    }

    /// (mean, variance, frac_poor, frac_medium, frac_good); NaN when empty.
    fn finish(&self) -> (f64, f64, f64, f64, f64) {
        if self.n == 0 {
            return (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN);
        }
        let n = self.n as f64;
        let m = self.sum / n;
        let var = (self.sum2 / n - m * m).max(0.0);
        let poor = self.poor as f64 / n;
        let good = self.good as f64 / n;
        (self.shift + m, var, poor, 1.0 - poor - good, good)
    }
}

#[inline(always)]
fn unit3(rng: &mut Pcg64Mcg) -> [f64; 3] {
    [
        rng.random::<f64>(),
        rng.random::<f64>(),
        rng.random::<f64>(),
    ]
}

/// sin² of a θ6 drawn uniform in its range (θ6 ∈ [0°, 180°]).
#[inline(always)]
fn draw_s6sq(rng: &mut Pcg64Mcg) -> f64 {
    let s6 = JOINT_RANGES[4].lerp(rng.random::<f64>()).sin();
    s6 * s6
}

/// The geometry-independent random draws of one (seed, n): joint samples as cos/sin of θ2, θ3;
/// unit-cube points for the Cartesian box; sin²θ6 of the orientation stream (the k-th value
/// goes with the k-th joint sample or the k-th accepted box point). Precomputing them once
/// removes all trigonometry and random-number generation from the per-design loops; the
/// values are exactly those the streams would give on the fly.
struct SampleTable {
    seed: u64,
    joint: Vec<[f64; 4]>,
    unit: Vec<[f64; 3]>,
    s6sq: Vec<f64>,
}

impl SampleTable {
    fn build(seed: u64, n: usize) -> Self {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let (r2, r3) = (JOINT_RANGES[1], JOINT_RANGES[2]);
        let joint = (0..n)
            .map(|_| {
                let (s2, c2) = r2.lerp(rng.random::<f64>()).sin_cos();
                let (s3, c3) = r3.lerp(rng.random::<f64>()).sin_cos();
                [c2, s2, c3, s3]
            })
            .collect();
        let mut rng = Pcg64Mcg::seed_from_u64(seed.wrapping_add(CARTESIAN_STREAM));
        let unit = (0..n).map(|_| unit3(&mut rng)).collect();
        let mut orng = orientation_rng(seed);
        let s6sq = (0..n).map(|_| draw_s6sq(&mut orng)).collect();
        Self {
            seed,
            joint,
            unit,
            s6sq,
        }
    }

    fn len(&self) -> usize {
        self.joint.len()
    }
}

/// How many sample tables are kept (each is 64 bytes per sample: 12.8 MB at 200 000).
const TABLE_CACHE_SIZE: usize = 3;

/// Cache of the most recently used sample tables, shared by all threads.
static TABLE_CACHE: Mutex<Vec<Arc<SampleTable>>> = Mutex::new(Vec::new());

/// The sample table of (seed, n), built on first use.
fn sample_table(seed: u64, n: usize) -> Arc<SampleTable> {
    let mut cache = TABLE_CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(i) = cache.iter().position(|t| t.seed == seed && t.len() == n) {
        let t = cache.remove(i);
        cache.push(Arc::clone(&t));
        return t;
    }
    let t = Arc::new(SampleTable::build(seed, n));
    if cache.len() >= TABLE_CACHE_SIZE {
        cache.remove(0);
    }
    cache.push(Arc::clone(&t));
    t
}

/// Cartesian pass over the table's box points; statistics over the accepted ones.
fn cartesian_pass(ws: &Workspace, k: &Kernel, table: &SampleTable) -> Stats {
    let mut st = Stats::default();
    for u in &table.unit {
        if let Some((c2, s2, c3, s3)) = ws.solve(ws.point(*u)) {
            let s6sq = if k.full { table.s6sq[st.n] } else { 0.0 };
            st.push(k.inv_kappa(c2, s2, c3, s3, s6sq));
        }
    }
    st
}

/// Joint pass over the table's joint samples (θ2, θ3, and θ6 for 6×6, uniform in their ranges).
fn joint_pass(k: &Kernel, table: &SampleTable) -> Stats {
    let mut st = Stats::default();
    if k.full {
        for (&[c2, s2, c3, s3], &s6sq) in table.joint.iter().zip(&table.s6sq) {
            st.push(k.inv_kappa(c2, s2, c3, s3, s6sq));
        }
    } else {
        for &[c2, s2, c3, s3] in &table.joint {
            st.push(k.inv_kappa(c2, s2, c3, s3, 0.0));
        }
    }
    st
}

/// Dexterity indices of M for `geom` under `opts`. Deterministic for a seed, single-threaded
/// (parallelise across designs, not inside) and allocation-free in its loops: the random draws
/// do not depend on the design and are precomputed once per (seed, samples) in a small shared
/// cache of sample tables. NaN figures when no sample is usable (e.g. `samples = 0`).
///
/// With joint sampling η, σ and the fractions come from `samples` joint draws, and the volumes
/// from a separate Cartesian pass of `samples` box draws; with Cartesian sampling one pass of
/// `samples` box draws gives everything (so the volumes, and `good_volume_mm3 =
/// frac_good · reachable_volume_mm3`, are the same for both sampling options at equal seed).
pub fn master_indices(geom: &MasterGeometry, opts: &MasterIndexOptions) -> MasterIndices {
    let k = Kernel::new(geom, opts.jacobian, opts.length_unit);
    let ws = Workspace::new(geom);
    let table = sample_table(opts.seed, opts.samples);
    let cart = cartesian_pass(&ws, &k, &table);
    let accepted = cart.n;
    let stats = match opts.sampling {
        Sampling::Joint => joint_pass(&k, &table),
        Sampling::Cartesian => cart,
    };
    let (gci, var, poor, medium, good) = stats.finish();
    let std = var.sqrt();
    let sigma = match opts.sigma {
        SigmaReading::Std => std,
        SigmaReading::Variance => var,
    };
    let box_mm3 = ws.box_volume_m3() * 1e9;
    let (reach, good_vol) = if opts.samples == 0 {
        (f64::NAN, f64::NAN)
    } else {
        let d = opts.samples as f64;
        (
            box_mm3 * accepted as f64 / d,
            box_mm3 * cart.good as f64 / d,
        )
    };
    MasterIndices {
        gci,
        sigma,
        f: gci - sigma,
        std_inv_kappa: std,
        var_inv_kappa: var,
        frac_poor: poor,
        frac_medium: medium,
        frac_good: good,
        good_volume_mm3: good_vol,
        reachable_volume_mm3: reach,
        box_volume_mm3: box_mm3,
        samples_used: stats.n,
        volume_draws: opts.samples,
        options: *opts,
    }
}

/// `n` samples of (wrist point, 1/κ) for dexterity pictures, drawn as `opts.sampling` says
/// (joint: θ1, θ2, θ3 and, for 6×6, θ5…θ7 uniform, P by eq. 3; Cartesian: the first `n`
/// accepted box points, at most `1000·n + 1000` draws). `opts.samples` is not used; `opts.seed`
/// seeds the draws (they differ from those of [`master_indices`]).
pub fn dexterity_samples(
    geom: &MasterGeometry,
    opts: &MasterIndexOptions,
    n: usize,
) -> Vec<DexSample> {
    let k = Kernel::new(geom, opts.jacobian, opts.length_unit);
    let mut rng = Pcg64Mcg::seed_from_u64(opts.seed ^ 0xD1B5_4A32_D192_ED03);
    let mut orng = orientation_rng(opts.seed ^ 0xD1B5_4A32_D192_ED03);
    let mut out = Vec::with_capacity(n);
    match opts.sampling {
        Sampling::Joint => {
            for _ in 0..n {
                let t1 = JOINT_RANGES[0].lerp(rng.random::<f64>());
                let t2 = JOINT_RANGES[1].lerp(rng.random::<f64>());
                let t3 = JOINT_RANGES[2].lerp(rng.random::<f64>());
                let s6sq = if k.full { draw_s6sq(&mut orng) } else { 0.0 };
                let (s2, c2) = t2.sin_cos();
                let (s3, c3) = t3.sin_cos();
                let p = fk_position(geom, t1, t2, t3) * 1e3;
                out.push(DexSample {
                    p_mm: [p.x, p.y, p.z],
                    inv_kappa: k.inv_kappa(c2, s2, c3, s3, s6sq),
                });
            }
        }
        Sampling::Cartesian => {
            let ws = Workspace::new(geom);
            let cap = n.saturating_mul(1000).saturating_add(1000);
            let mut draws = 0usize;
            while out.len() < n && draws < cap {
                draws += 1;
                let p = ws.point(unit3(&mut rng));
                if let Some((c2, s2, c3, s3)) = ws.solve(p) {
                    let s6sq = if k.full { draw_s6sq(&mut orng) } else { 0.0 };
                    out.push(DexSample {
                        p_mm: [p[0] * 1e3, p[1] * 1e3, p[2] * 1e3],
                        inv_kappa: k.inv_kappa(c2, s2, c3, s3, s6sq),
                    });
                }
            }
        }
    }
    out
}

/// Reachable wrist-point volume (mm³) by quadrature, a cross-check of the Monte Carlo:
/// by Pappus, `V = Δθ1 · ∬ |ρ| · a2a3·sin θ3 dθ2 dθ3` over the Table-1 ranges (the map
/// (θ2, θ3) → (ρ, z) is one-to-one with Jacobian determinant a2a3·sin θ3 on θ3 ∈ (0, π)).
/// Composite 8 × 8-point Gauss–Legendre on a 64 × 64 grid of cells.
pub fn reachable_volume_quadrature_mm3(geom: &MasterGeometry) -> f64 {
    // 8-point Gauss–Legendre nodes/weights on [−1, 1].
    const X: [f64; 4] = [
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    let nodes: Vec<(f64, f64)> = X
        .iter()
        .zip(W.iter())
        .flat_map(|(&x, &w)| [(-x, w), (x, w)])
        .collect();
    let (r2, r3) = (JOINT_RANGES[1], JOINT_RANGES[2]);
    let cells = 64;
    let (h2, h3) = (r2.width() / cells as f64, r3.width() / cells as f64);
    let mut acc = 0.0;
    for i in 0..cells {
        for j in 0..cells {
            let (m2, m3) = (
                r2.min + (i as f64 + 0.5) * h2,
                r3.min + (j as f64 + 0.5) * h3,
            );
            for &(x2, w2) in &nodes {
                for &(x3, w3) in &nodes {
                    let t2 = m2 + 0.5 * h2 * x2;
                    let t3 = m3 + 0.5 * h3 * x3;
                    let rho = geom.a4_m + geom.a2_m * t2.cos() + geom.a3_m * (t2 + t3).cos();
                    acc += w2 * w3 * rho.abs() * t3.sin();
                }
            }
        }
    }
    acc *= 0.25 * h2 * h3;
    JOINT_RANGES[0].width() * geom.a2_m * geom.a3_m * acc * 1e9
}

/// The design space of docs/references.md §5 (a2, a3, a4 in mm), as used by the optimiser.
pub const DESIGN_BOUNDS_MM: [(f64, f64); 3] = PAPER_BOUNDS_MM;

/// A one-line description of the model choices, for reports.
pub fn describe(o: &MasterIndexOptions) -> String {
    let jac = match o.jacobian {
        JacobianForm::Pos3x3 => "3x3 positional J".to_string(),
        JacobianForm::Full6x6 => format!(
            "6x6 J, translational rows in {}",
            match o.length_unit {
                LengthUnit::Millimetre => "mm",
                LengthUnit::Metre => "m",
                LengthUnit::Characteristic => "units of L_c = a2+a3+a4",
            }
        ),
    };
    let sampling = match o.sampling {
        Sampling::Joint => "joint-space sampling",
        Sampling::Cartesian => "Cartesian sampling",
    };
    let sigma = match o.sigma {
        SigmaReading::Std => "σ = std of 1/κ",
        SigmaReading::Variance => "σ = variance of 1/κ",
    };
    format!(
        "{jac}, {sampling}, {sigma}, {} samples, seed {}",
        o.samples, o.seed
    )
}

/// GA fitness: −f (the optimiser minimises), or `None` for an invalid geometry.
pub fn fitness(x_mm: &[f64], opts: &MasterIndexOptions) -> Option<f64> {
    let g = MasterGeometry::from_mm(x_mm[0], x_mm[1], x_mm[2]);
    validate(&g).ok()?;
    Some(-master_indices(&g, opts).f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::master::{
        condition_number_3, condition_number_6, ik_position, jacobian, jacobian_position,
        ActiveJoints,
    };
    use nalgebra::Vector3;

    fn opts(j: JacobianForm, s: Sampling) -> MasterIndexOptions {
        MasterIndexOptions {
            jacobian: j,
            sampling: s,
            samples: 50_000,
            ..Default::default()
        }
    }

    fn random_joints(rng: &mut Pcg64Mcg) -> ActiveJoints {
        std::array::from_fn(|i| JOINT_RANGES[i].lerp(rng.random::<f64>()))
    }

    fn designs() -> [MasterGeometry; 4] {
        [
            MasterGeometry::paper_initial(),
            MasterGeometry::paper_optimum(),
            MasterGeometry::from_mm(200.0, 200.0, 110.0),
            MasterGeometry::from_mm(300.0, 150.0, 90.0),
        ]
    }

    #[test]
    fn fast_kappa_3x3_matches_general() {
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        for g in designs() {
            for _ in 0..5000 {
                let q = random_joints(&mut rng);
                let fast = inv_kappa_position(&g, q[1], q[2]);
                let jp = jacobian_position(&g, q[0], q[1], q[2]);
                let general = 1.0 / condition_number_3(&jp);
                let sv = jp.svd(false, false).singular_values;
                let svd = sv.min() / sv.max();
                assert!(
                    (fast - svd).abs() < 1e-12,
                    "{fast} vs svd {svd} ({general})"
                );
                // The general closed form loses accuracy (to ~1e-8) where the two largest
                // singular values nearly coincide.
                assert!((fast - general).abs() < 1e-8, "{fast} vs {general}");
            }
        }
    }

    #[test]
    fn fast_kappa_6x6_matches_svd_for_every_unit() {
        let mut rng = Pcg64Mcg::seed_from_u64(4);
        for g in designs() {
            for unit in [
                LengthUnit::Millimetre,
                LengthUnit::Metre,
                LengthUnit::Characteristic,
            ] {
                let k = length_scale(&g, unit);
                for _ in 0..2000 {
                    let q = random_joints(&mut rng);
                    let mut j = jacobian(&g, &q);
                    for r in 0..3 {
                        for c in 0..6 {
                            j[(r, c)] *= k;
                        }
                    }
                    let reference = 1.0 / condition_number_6(&j);
                    let fast = inv_kappa_full(&g, unit, q[1], q[2], q[4]);
                    assert!(
                        (fast - reference).abs() < 1e-9 * reference.max(1e-3),
                        "{unit:?} {q:?}: {fast} vs {reference}"
                    );
                }
            }
        }
    }

    #[test]
    fn trig_free_membership_equals_ik() {
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        for mut g in designs() {
            g.d5_m = 0.02;
            let ws = Workspace::new(&g);
            let mut accepted = 0;
            for _ in 0..200_000 {
                let p = ws.point(unit3(&mut rng));
                let fast = ws.solve(p);
                let ik = ik_position(&g, &Vector3::new(p[0], p[1], p[2]));
                assert_eq!(fast.is_some(), ik.is_ok(), "{p:?}: {ik:?}");
                if let (Some((c2, s2, c3, s3)), Ok(t)) = (fast, ik) {
                    accepted += 1;
                    assert!((c2 - t[1].cos()).abs() < 1e-12 && (s2 - t[1].sin()).abs() < 1e-12);
                    assert!((c3 - t[2].cos()).abs() < 1e-12 && (s3 - t[2].sin()).abs() < 1e-12);
                }
            }
            assert!(accepted > 10_000);
        }
    }

    #[test]
    fn bounding_box_contains_the_workspace() {
        let mut rng = Pcg64Mcg::seed_from_u64(6);
        for g in designs() {
            let ws = Workspace::new(&g);
            for _ in 0..100_000 {
                let q = random_joints(&mut rng);
                let p = fk_position(&g, q[0], q[1], q[2]);
                for i in 0..3 {
                    assert!(ws.lo[i] <= p[i] && p[i] <= ws.hi[i]);
                }
            }
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let g = MasterGeometry::paper_initial();
        for j in [JacobianForm::Pos3x3, JacobianForm::Full6x6] {
            for s in [Sampling::Joint, Sampling::Cartesian] {
                let o = opts(j, s);
                let a = master_indices(&g, &o);
                assert_eq!(a, master_indices(&g, &o));
                let b = master_indices(&g, &MasterIndexOptions { seed: 2, ..o });
                assert_ne!(a.gci, b.gci);
                assert!((a.gci - b.gci).abs() < 0.01);
                let d1 = dexterity_samples(&g, &o, 500);
                assert_eq!(d1.len(), 500);
                assert_eq!(d1, dexterity_samples(&g, &o, 500));
            }
        }
    }

    #[test]
    fn joint_and_cartesian_differ_but_are_finite() {
        for g in designs() {
            for j in [JacobianForm::Pos3x3, JacobianForm::Full6x6] {
                let a = master_indices(&g, &opts(j, Sampling::Joint));
                let b = master_indices(&g, &opts(j, Sampling::Cartesian));
                for m in [a, b] {
                    for v in [
                        m.gci,
                        m.sigma,
                        m.f,
                        m.good_volume_mm3,
                        m.reachable_volume_mm3,
                    ] {
                        assert!(v.is_finite());
                    }
                    assert!(m.gci > 0.0 && m.gci < 1.0);
                    let fr = m.frac_poor + m.frac_medium + m.frac_good;
                    assert!((fr - 1.0).abs() < 1e-12);
                }
                assert!((a.gci / b.gci - 1.0).abs() > 0.01, "{} {}", a.gci, b.gci);
                assert_eq!(a.samples_used, 50_000);
                assert!(b.samples_used < 50_000);
                // Volumes come from the same Cartesian stream.
                assert_eq!(a.reachable_volume_mm3, b.reachable_volume_mm3);
                assert_eq!(a.good_volume_mm3, b.good_volume_mm3);
            }
            // ... and the orientation draws have a stream of their own.
            let p = master_indices(&g, &opts(JacobianForm::Pos3x3, Sampling::Cartesian));
            let f = master_indices(&g, &opts(JacobianForm::Full6x6, Sampling::Cartesian));
            assert_eq!(p.reachable_volume_mm3, f.reachable_volume_mm3);
            assert_eq!(p.samples_used, f.samples_used);
        }
    }

    #[test]
    fn variance_reading_not_above_std() {
        let g = MasterGeometry::paper_optimum();
        for j in [JacobianForm::Pos3x3, JacobianForm::Full6x6] {
            let o = opts(j, Sampling::Joint);
            let s = master_indices(&g, &o);
            let v = master_indices(
                &g,
                &MasterIndexOptions {
                    sigma: SigmaReading::Variance,
                    ..o
                },
            );
            assert!(s.sigma < 1.0);
            assert!(v.sigma <= s.sigma);
            assert!((v.sigma - s.sigma * s.sigma).abs() < 1e-15);
            assert_eq!(v.gci, s.gci);
            assert!(v.f >= s.f);
        }
    }

    #[test]
    fn good_fraction_consistent_with_good_volume() {
        for g in designs() {
            let m = master_indices(&g, &opts(JacobianForm::Pos3x3, Sampling::Cartesian));
            let expect = m.frac_good * m.reachable_volume_mm3;
            assert!((m.good_volume_mm3 - expect).abs() <= 1e-9 * m.reachable_volume_mm3);
            assert!(m.good_volume_mm3 <= m.reachable_volume_mm3);
        }
    }

    #[test]
    fn monte_carlo_volume_matches_quadrature() {
        for g in designs() {
            let o = MasterIndexOptions {
                samples: 200_000,
                ..Default::default()
            };
            let m = master_indices(&g, &o);
            let exact = reachable_volume_quadrature_mm3(&g);
            // Binomial standard error of the hit fraction, times the box volume.
            let p = m.reachable_volume_mm3 / m.box_volume_mm3;
            let se = m.box_volume_mm3 * (p * (1.0 - p) / 200_000.0).sqrt();
            assert!(
                (m.reachable_volume_mm3 - exact).abs() < 4.0 * se,
                "{} vs {exact} (se {se})",
                m.reachable_volume_mm3
            );
        }
    }

    #[test]
    fn joint_statistics_match_a_direct_reference() {
        // Reference: the general Jacobian and SVD on the same joint draws (θ1 fixed at 0).
        let g = MasterGeometry::paper_initial();
        let o = MasterIndexOptions {
            samples: 3000,
            ..Default::default()
        };
        let m = master_indices(&g, &o);
        let mut rng = Pcg64Mcg::seed_from_u64(o.seed);
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..o.samples {
            let t2 = JOINT_RANGES[1].lerp(rng.random::<f64>());
            let t3 = JOINT_RANGES[2].lerp(rng.random::<f64>());
            let sv = jacobian_position(&g, 0.0, t2, t3)
                .svd(false, false)
                .singular_values;
            let v = sv.min() / sv.max();
            s += v;
            s2 += v * v;
        }
        let n = o.samples as f64;
        let mean = s / n;
        let std = (s2 / n - mean * mean).sqrt();
        assert!((m.gci - mean).abs() < 1e-12);
        assert!((m.sigma - std).abs() < 1e-9);
    }

    #[test]
    fn indices_independent_of_d5() {
        let g0 = MasterGeometry::paper_initial();
        let mut g1 = g0;
        g1.d5_m = 0.05;
        for j in [JacobianForm::Pos3x3, JacobianForm::Full6x6] {
            for s in [Sampling::Joint, Sampling::Cartesian] {
                let a = master_indices(&g0, &opts(j, s));
                let b = master_indices(&g1, &opts(j, s));
                assert!((a.gci - b.gci).abs() < 1e-12);
                assert!((a.sigma - b.sigma).abs() < 1e-12);
                assert!((a.reachable_volume_mm3 / b.reachable_volume_mm3 - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn validation() {
        assert!(validate(&MasterGeometry::paper_initial()).is_ok());
        assert!(validate_paper_bounds(&MasterGeometry::paper_optimum()).is_ok());
        assert!(validate_paper_bounds(&MasterGeometry::from_mm(200.0, 150.0, 90.0)).is_ok());
        assert!(validate_paper_bounds(&MasterGeometry::from_mm(300.0, 200.0, 110.0)).is_ok());
        assert!(validate(&MasterGeometry::from_mm(-1.0, 150.0, 90.0)).is_err());
        assert!(validate(&MasterGeometry::from_mm(f64::NAN, 150.0, 90.0)).is_err());
        let mut g = MasterGeometry::paper_initial();
        g.d5_m = f64::INFINITY;
        assert!(validate(&g).is_err());
        assert!(validate_paper_bounds(&MasterGeometry::from_mm(310.0, 150.0, 90.0)).is_err());
        assert!(validate_paper_bounds(&MasterGeometry::from_mm(250.0, 149.0, 90.0)).is_err());
        let empty = master_indices(
            &MasterGeometry::paper_initial(),
            &MasterIndexOptions {
                samples: 0,
                ..Default::default()
            },
        );
        assert!(empty.gci.is_nan());
    }

    /// Timing and the figure table for the report: `cargo test --release --lib
    /// master_report -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn master_report() {
        for (name, g) in [
            ("initial", MasterGeometry::paper_initial()),
            ("optimum", MasterGeometry::paper_optimum()),
        ] {
            for j in [JacobianForm::Pos3x3, JacobianForm::Full6x6] {
                for s in [Sampling::Joint, Sampling::Cartesian] {
                    let o = MasterIndexOptions {
                        jacobian: j,
                        sampling: s,
                        ..Default::default()
                    };
                    let t = std::time::Instant::now();
                    let m = master_indices(&g, &o);
                    let dt = t.elapsed();
                    println!(
                        "{name} {j:?} {s:?}: eta {:.4} sigma {:.4} var {:.4} f {:.4} \
                         poor/med/good {:.3}/{:.3}/{:.3} good {:.3e} reach {:.3e} mm3 \
                         used {} [{:.1} ms]",
                        m.gci,
                        m.sigma,
                        m.var_inv_kappa,
                        m.f,
                        m.frac_poor,
                        m.frac_medium,
                        m.frac_good,
                        m.good_volume_mm3,
                        m.reachable_volume_mm3,
                        m.samples_used,
                        dt.as_secs_f64() * 1e3
                    );
                }
            }
            for u in [LengthUnit::Metre, LengthUnit::Characteristic] {
                let o = MasterIndexOptions {
                    jacobian: JacobianForm::Full6x6,
                    length_unit: u,
                    ..Default::default()
                };
                let m = master_indices(&g, &o);
                println!(
                    "{name} 6x6 {u:?} joint: eta {:.4} sigma {:.4} f {:.4}",
                    m.gci, m.sigma, m.f
                );
            }
        }
        let g = MasterGeometry::paper_initial();
        let o = MasterIndexOptions::default();
        let t = std::time::Instant::now();
        let reps = 20;
        for _ in 0..reps {
            std::hint::black_box(master_indices(std::hint::black_box(&g), &o));
        }
        println!(
            "default (3x3, joint, 200k): {:.2} ms per evaluation",
            t.elapsed().as_secs_f64() * 1e3 / reps as f64
        );
    }
}
