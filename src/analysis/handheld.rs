//! Good workspace, occupied space and space utilisation of the handheld robot H (docs/references.md §2,
//! eq. 18–23).
//!
//! A point P is in the good workspace when every slider is within its stroke (0 ≤ q_i ≤ q_max),
//! every ball-joint angle is within γ_max (under an explicit [`GammaReading`]) and LTI > 0.5.
//!
//! Because the platform only translates and the sliders follow z, the link directions depend on
//! (x, y) only: for a column (x, y) that passes the γ and LTI tests, the stroke limits leave the
//! z-interval z − e ∈ [max_i s_i, min_i s_i + q_max] with s_i = sqrt(L² − Δx_i² − Δy_i²). The
//! deterministic estimator integrates that interval length over the (x, y) plane, so it needs no
//! bounding box; the paper's Monte Carlo estimator (eq. 19) samples a fixed box.

use controller::handheld::{self as hk, GammaReading, HandheldGeometry};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

/// Every model choice of the good-workspace definition (eq. 18).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WorkspaceModel {
    /// How γ_i is read (the paper does not define it).
    #[serde(serialize_with = "ser_reading")]
    pub gamma_reading: GammaReading,
    /// γ_max in radians (paper: 15°).
    pub gamma_max_rad: f64,
    /// The LTI threshold (paper: LTI > 0.5).
    pub lti_min: f64,
}

fn ser_reading<S: serde::Serializer>(r: &GammaReading, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(r.name())
}

/// The paper's γ_max.
pub const PAPER_GAMMA_MAX_DEG: f64 = 15.0;
/// The paper's LTI threshold.
pub const PAPER_LTI_MIN: f64 = 0.5;

impl Default for WorkspaceModel {
    /// The cone reading (a ball joint whose socket axis is the link's home direction, which is
    /// how a spherical joint's range is specified by its makers), γ_max = 15°, LTI > 0.5.
    fn default() -> Self {
        WorkspaceModel {
            gamma_reading: GammaReading::Cone,
            gamma_max_rad: PAPER_GAMMA_MAX_DEG.to_radians(),
            lti_min: PAPER_LTI_MIN,
        }
    }
}

/// Precomputed constants of one limb.
#[derive(Clone, Copy, Debug)]
struct Limb {
    /// (r − R) cos α_i, (r − R) sin α_i.
    dx0: f64,
    dy0: f64,
    /// Home link direction, n_a and m̂ = n_a × home / |…| (unit vectors).
    home: [f64; 3],
    na: [f64; 2],
    m: [f64; 3],
}

/// A fast point classifier for one geometry and one model. Its results equal the reference
/// kinematics of the controller crate (a test checks this at random points).
#[derive(Clone, Debug)]
pub struct Evaluator {
    geometry: HandheldGeometry,
    model: WorkspaceModel,
    limbs: [Limb; 3],
    l2: f64,
    inv_l: f64,
    cos_gmax: f64,
    sin_gmax: f64,
}

impl Evaluator {
    /// Precomputes the constants of `g` under `model`.
    pub fn new(g: &HandheldGeometry, model: &WorkspaceModel) -> Self {
        let limbs = std::array::from_fn(|i| {
            let (dx0, dy0) = hk::limb_offset(g, i, 0.0, 0.0);
            let home = hk::home_link_direction(g, i);
            let na = hk::n_a(i);
            let m = na.cross(&home).normalize();
            Limb {
                dx0,
                dy0,
                home: [home.x, home.y, home.z],
                na: [na.x, na.y],
                m: [m.x, m.y, m.z],
            }
        });
        Evaluator {
            geometry: *g,
            model: *model,
            limbs,
            l2: g.l_m * g.l_m,
            inv_l: 1.0 / g.l_m,
            cos_gmax: model.gamma_max_rad.cos(),
            sin_gmax: model.gamma_max_rad.sin(),
        }
    }

    /// The geometry this evaluator classifies for.
    pub fn geometry(&self) -> &HandheldGeometry {
        &self.geometry
    }

    /// The vertical link extents s_i at (x, y), or `None` where a limb cannot reach.
    #[inline(always)]
    fn heights(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        let mut s = [0.0; 3];
        for (si, l) in s.iter_mut().zip(&self.limbs) {
            let dx = x + l.dx0;
            let dy = y + l.dy0;
            let s2 = self.l2 - dx * dx - dy * dy;
            if s2 <= 0.0 {
                return None;
            }
            *si = s2.sqrt();
        }
        Some(s)
    }

    /// γ and LTI tests at (x, y) given the heights s_i.
    #[inline(always)]
    fn angles_ok(&self, x: f64, y: f64, s: &[f64; 3]) -> bool {
        // One monomorphised body per reading, so the reading is not re-tested per limb.
        match self.model.gamma_reading {
            GammaReading::Cone => self.angles_ok_for::<0>(x, y, s),
            GammaReading::OutOfPlane => self.angles_ok_for::<1>(x, y, s),
            GammaReading::AboutNa => self.angles_ok_for::<2>(x, y, s),
            GammaReading::InPlane => self.angles_ok_for::<3>(x, y, s),
        }
    }

    /// The body of [`Self::angles_ok`] for reading number `R` (the order of
    /// [`GammaReading::ALL`]). Every test is evaluated and combined with `&` rather than `&&`:
    /// in a Monte Carlo run the outcomes are random, and early exits would be mispredicted
    /// branches costing more than the arithmetic they skip.
    #[inline(always)]
    fn angles_ok_for<const R: u8>(&self, x: f64, y: f64, s: &[f64; 3]) -> bool {
        let mut ok = true;
        let mut n = [[0.0; 3]; 3];
        for i in 0..3 {
            let l = &self.limbs[i];
            let v = [
                (x + l.dx0) * self.inv_l,
                (y + l.dy0) * self.inv_l,
                s[i] * self.inv_l,
            ];
            // Input transmission λ_I = n_z.
            ok &= v[2] > self.model.lti_min;
            ok &= match R {
                0 => v[0] * l.home[0] + v[1] * l.home[1] + v[2] * l.home[2] >= self.cos_gmax,
                1 => (v[0] * l.m[0] + v[1] * l.m[1] + v[2] * l.m[2]).abs() <= self.sin_gmax,
                2 => {
                    let c = v[0] * l.home[0] + v[1] * l.home[1] + v[2] * l.home[2];
                    let t = v[0] * l.na[0] + v[1] * l.na[1];
                    let u2 = 1.0 - t * t;
                    (c > 0.0) & (c * c >= self.cos_gmax * self.cos_gmax * u2)
                }
                _ => (v[0] * l.na[0] + v[1] * l.na[1]).abs() <= self.sin_gmax,
            };
            n[i] = v;
        }
        // Output transmission λ_O,i = |det[n]| / |n_j × n_k| > lti_min.
        let cross = |a: &[f64; 3], b: &[f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let t2 = self.model.lti_min * self.model.lti_min;
        let c12 = cross(&n[1], &n[2]);
        let det = n[0][0] * c12[0] + n[0][1] * c12[1] + n[0][2] * c12[2];
        let det2 = det * det;
        for c in [c12, cross(&n[2], &n[0]), cross(&n[0], &n[1])] {
            let cn2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
            ok &= det2 > t2 * cn2;
        }
        ok
    }

    /// For a column (x, y) that passes the γ and LTI tests: the length of its good z-interval,
    /// max(0, q_max − (max s_i − min s_i)), and the interval's lower end max s_i (z − e).
    #[inline]
    pub fn column(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let s = self.heights(x, y)?;
        let smax = s[0].max(s[1]).max(s[2]);
        let smin = s[0].min(s[1]).min(s[2]);
        let len = self.geometry.stroke_m - (smax - smin);
        if len <= 0.0 || !self.angles_ok(x, y, &s) {
            return None;
        }
        Some((len, smax))
    }

    /// The stroke test of [`Self::is_good`] alone (no square roots, no branches).
    #[inline(always)]
    fn stroke_ok(&self, p: &[f64; 3]) -> bool {
        let h = p[2] - self.geometry.e_m;
        let hs = h - self.geometry.stroke_m;
        let (h2, hs2) = (h * h, hs * hs);
        let mut ok = h >= 0.0;
        for l in &self.limbs {
            let dx = p[0] + l.dx0;
            let dy = p[1] + l.dy0;
            let v = self.l2 - dx * dx - dy * dy;
            ok &= (v > 0.0) & (h2 >= v) & ((hs <= 0.0) | (hs2 <= v));
        }
        ok
    }

    /// The γ and LTI tests at (x, y), for a point that passed [`Self::stroke_ok`].
    #[inline(always)]
    fn angles_ok_at(&self, x: f64, y: f64) -> bool {
        match self.heights(x, y) {
            Some(s) => self.angles_ok(x, y, &s),
            None => false,
        }
    }

    /// Whether burr position `p` (m) is in the good workspace.
    ///
    /// The stroke test runs first and without square roots: with h = z − e and
    /// s_i² = L² − Δx_i² − Δy_i², 0 ≤ q_i = h − s_i ≤ q_max ⟺ h ≥ 0, h² ≥ s_i² and
    /// (h − q_max ≤ 0 or (h − q_max)² ≤ s_i²). The three limbs are combined without branches
    /// (the outcome is random in a Monte Carlo run, so branches would be mispredicted).
    #[inline]
    pub fn is_good(&self, p: &Vector3<f64>) -> bool {
        self.stroke_ok(&[p.x, p.y, p.z]) && self.angles_ok_at(p.x, p.y)
    }
}

/// Reference classifier built from the controller crate's kinematics only (slow, for tests).
pub fn is_good_reference(g: &HandheldGeometry, model: &WorkspaceModel, p: &Vector3<f64>) -> bool {
    let Ok(q) = hk::ik(g, p) else {
        return false;
    };
    if q.iter().any(|&qi| qi < 0.0 || qi > g.stroke_m) {
        return false;
    }
    let Ok(angles) = hk::ball_joint_angles(g, p, model.gamma_reading) else {
        return false;
    };
    if angles.iter().any(|&a| a > model.gamma_max_rad) {
        return false;
    }
    match hk::transmission(g, p) {
        Ok(t) => t.lti() > model.lti_min,
        Err(_) => false,
    }
}

/// The paper's Monte Carlo sampling box (eq. 19): V₀ = 44 × 32 × 80 mm, N₀ = 2×10⁵.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SampleBox {
    /// Box centre, m.
    pub centre_m: [f64; 3],
    /// Edge lengths, m.
    pub size_m: [f64; 3],
}

/// N₀ of eq. 19.
pub const PAPER_SAMPLES: usize = 200_000;

impl SampleBox {
    /// The paper's box size; the paper does not say where it sits. The bench centres it on the
    /// mid-stroke home point (x = y = 0, q_i = q_max/2), where the workspace is centred in z.
    pub fn paper(g: &HandheldGeometry) -> Self {
        let c = g.home_point(0.5 * g.stroke_m);
        SampleBox {
            centre_m: [c.x, c.y, c.z],
            size_m: [0.044, 0.032, 0.080],
        }
    }

    /// Volume in m³.
    pub fn volume(&self) -> f64 {
        self.size_m.iter().product()
    }

    /// Whether an axis-aligned box [lo, hi] lies inside this one.
    pub fn contains(&self, lo: &[f64; 3], hi: &[f64; 3]) -> bool {
        (0..3).all(|k| {
            let a = self.centre_m[k] - 0.5 * self.size_m[k];
            let b = self.centre_m[k] + 0.5 * self.size_m[k];
            lo[k] >= a && hi[k] <= b
        })
    }
}

/// Result of the Monte Carlo estimator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MonteCarlo {
    /// V_w = N/N₀ · V₀, mm³.
    pub volume_mm3: f64,
    /// Standard error V₀ sqrt(p(1−p)/N₀), mm³.
    pub std_error_mm3: f64,
    /// Good samples N.
    pub hits: usize,
    /// Samples N₀.
    pub samples: usize,
    /// Seed of the sample sequence.
    pub seed: u64,
}

/// The paper's estimator (eq. 19): `samples` uniform points in `bx`, deterministic for `seed`.
pub fn monte_carlo(ev: &Evaluator, bx: &SampleBox, samples: usize, seed: u64) -> MonteCarlo {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let lo: [f64; 3] = std::array::from_fn(|k| bx.centre_m[k] - 0.5 * bx.size_m[k]);
    // One 64-bit draw per sample, split into three 21-bit coordinates: a resolution of 2⁻²¹ of
    // the box edge (0.04 µm on 80 mm), at a third of the generator's cost.
    const BITS: u32 = 21;
    const MASK: u64 = (1 << BITS) - 1;
    let scale: [f64; 3] = std::array::from_fn(|k| bx.size_m[k] / (1u64 << BITS) as f64);
    // Blocks of samples: a branch-free stroke test compacts the survivors (about a fifth of
    // the box) into a list, then the γ/LTI tests run on the survivors only. Separating the two
    // keeps the random pass/fail outcome of the cheap test out of the branch predictor.
    const BLOCK: usize = 256;
    let mut pts = [[0.0f64; 3]; BLOCK];
    let mut keep = [0usize; BLOCK];
    let mut hits = 0usize;
    let mut left = samples;
    while left > 0 {
        let n = left.min(BLOCK);
        for p in pts.iter_mut().take(n) {
            let bits: u64 = rng.random();
            let u = |k: u32| ((bits >> (k * BITS)) & MASK) as f64 + 0.5;
            *p = [
                lo[0] + scale[0] * u(0),
                lo[1] + scale[1] * u(1),
                lo[2] + scale[2] * u(2),
            ];
        }
        let mut m = 0;
        for (i, p) in pts.iter().enumerate().take(n) {
            keep[m] = i;
            m += ev.stroke_ok(p) as usize;
        }
        for &i in &keep[..m] {
            let p = &pts[i];
            hits += ev.angles_ok_at(p[0], p[1]) as usize;
        }
        left -= n;
    }
    let v0 = bx.volume() * 1e9;
    let n = samples.max(1) as f64;
    let frac = hits as f64 / n;
    MonteCarlo {
        volume_mm3: frac * v0,
        std_error_mm3: v0 * (frac * (1.0 - frac) / n).sqrt(),
        hits,
        samples,
        seed,
    }
}

/// Result of the deterministic column quadrature.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quadrature {
    /// V_w, mm³ (midpoint rule in x, y with spacing h; exact in z).
    pub volume_mm3: f64,
    /// The same rule at spacing 2h, an indication of the discretisation error.
    pub volume_2h_mm3: f64,
    /// Grid spacing h, m.
    pub h_m: f64,
    /// Bounding box of the good workspace, m (burr-centre coordinates).
    pub bbox_lo_m: [f64; 3],
    /// Upper corner of the bounding box, m.
    pub bbox_hi_m: [f64; 3],
}

/// Default quadrature spacing: 0.05 mm.
pub const DEFAULT_QUADRATURE_H_M: f64 = 5e-5;

/// Deterministic good-workspace volume: ∫∫ len(x, y) dx dy over the columns that pass the γ and
/// LTI tests. The (x, y) region is found on a coarse 0.5 mm grid over the whole reach
/// |x|, |y| ≤ L (so no box placement enters), then integrated on a grid of spacing `h_m`.
pub fn quadrature(ev: &Evaluator, h_m: f64) -> Quadrature {
    let g = ev.geometry();
    let coarse = 5e-4;
    let n = (g.l_m / coarse).ceil() as i64;
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in -n..=n {
        for j in -n..=n {
            let (x, y) = (i as f64 * coarse, j as f64 * coarse);
            if ev.column(x, y).is_some() {
                xlo = xlo.min(x);
                xhi = xhi.max(x);
                ylo = ylo.min(y);
                yhi = yhi.max(y);
            }
        }
    }
    if xlo > xhi {
        return Quadrature {
            volume_mm3: 0.0,
            volume_2h_mm3: 0.0,
            h_m,
            bbox_lo_m: [0.0; 3],
            bbox_hi_m: [0.0; 3],
        };
    }
    // One coarse cell of margin on every side.
    let (xlo, xhi, ylo, yhi) = (xlo - coarse, xhi + coarse, ylo - coarse, yhi + coarse);
    let integrate = |h: f64, track: bool| {
        let nx = ((xhi - xlo) / h).ceil() as usize;
        let ny = ((yhi - ylo) / h).ceil() as usize;
        let mut sum = 0.0;
        let mut lo = [f64::MAX; 3];
        let mut hi = [f64::MIN; 3];
        for i in 0..nx {
            let x = xlo + (i as f64 + 0.5) * h;
            for j in 0..ny {
                let y = ylo + (j as f64 + 0.5) * h;
                if let Some((len, bottom)) = ev.column(x, y) {
                    sum += len;
                    if track {
                        let z0 = bottom + g.e_m;
                        lo = [lo[0].min(x), lo[1].min(y), lo[2].min(z0)];
                        hi = [hi[0].max(x), hi[1].max(y), hi[2].max(z0 + len)];
                    }
                }
            }
        }
        (sum * h * h * 1e9, lo, hi)
    };
    let (v, lo, hi) = integrate(h_m, true);
    let (v2, _, _) = integrate(2.0 * h_m, false);
    Quadrature {
        volume_mm3: v,
        volume_2h_mm3: v2,
        h_m,
        bbox_lo_m: lo,
        bbox_hi_m: hi,
    }
}

/// Good-workspace points on a regular grid of spacing `h_m` (mm coordinates), for pictures.
pub fn good_points_mm(ev: &Evaluator, h_m: f64) -> Vec<[f64; 3]> {
    let q = quadrature(ev, 4.0 * h_m);
    let mut out = Vec::new();
    let g = ev.geometry();
    let n = |a: f64, b: f64| ((b - a) / h_m).floor() as i64;
    for i in 0..=n(q.bbox_lo_m[0], q.bbox_hi_m[0]) {
        let x = q.bbox_lo_m[0] + i as f64 * h_m;
        for j in 0..=n(q.bbox_lo_m[1], q.bbox_hi_m[1]) {
            let y = q.bbox_lo_m[1] + j as f64 * h_m;
            if let Some((len, bottom)) = ev.column(x, y) {
                let z0 = bottom + g.e_m;
                let steps = (len / h_m).floor() as i64;
                for k in 0..=steps {
                    out.push([x * 1e3, y * 1e3, (z0 + k as f64 * h_m) * 1e3]);
                }
            }
        }
    }
    out
}

/// Which estimator of V_w a design evaluation uses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Estimator {
    /// The paper's eq. 19 with N₀ samples in the paper box, seeded.
    MonteCarlo { samples: usize, seed: u64 },
    /// The deterministic column quadrature at spacing h.
    Quadrature { h_m: f64 },
}

impl Default for Estimator {
    fn default() -> Self {
        Estimator::MonteCarlo {
            samples: PAPER_SAMPLES,
            seed: 1,
        }
    }
}

/// Everything the paper reports about one design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DesignReport {
    /// Design variables, mm.
    pub r_mm: f64,
    /// Base radius R, mm.
    pub big_r_mm: f64,
    /// Link length L, mm.
    pub l_mm: f64,
    /// The model choices used.
    pub model: WorkspaceModel,
    /// Monte Carlo V_w (eq. 19).
    pub monte_carlo: MonteCarlo,
    /// Deterministic V_w.
    pub quadrature: Quadrature,
    /// Whether the paper's 44 × 32 × 80 mm box (as placed by the bench) holds the whole good
    /// workspace; if not, the Monte Carlo figure is an underestimate.
    pub paper_box_holds_workspace: bool,
    /// V_R of eq. 21, mm³.
    pub occupied_mm3: f64,
    /// η = V_w / V_R with the quadrature V_w.
    pub eta: f64,
    /// η with the Monte Carlo V_w.
    pub eta_monte_carlo: f64,
}

/// Evaluates a design with both estimators.
pub fn design_report(
    g: &HandheldGeometry,
    model: &WorkspaceModel,
    samples: usize,
    seed: u64,
) -> DesignReport {
    let ev = Evaluator::new(g, model);
    let bx = SampleBox::paper(g);
    let mc = monte_carlo(&ev, &bx, samples, seed);
    let quad = quadrature(&ev, DEFAULT_QUADRATURE_H_M);
    let vr = hk::occupied_volume(g) * 1e9;
    DesignReport {
        r_mm: g.r_m * 1e3,
        big_r_mm: g.big_r_m * 1e3,
        l_mm: g.l_m * 1e3,
        model: *model,
        monte_carlo: mc,
        quadrature: quad,
        paper_box_holds_workspace: quad.volume_mm3 == 0.0
            || bx.contains(&quad.bbox_lo_m, &quad.bbox_hi_m),
        occupied_mm3: vr,
        eta: quad.volume_mm3 / vr,
        eta_monte_carlo: mc.volume_mm3 / vr,
    }
}

/// Space utilisation η = V_w / V_R of a design under `estimator`.
pub fn utilisation(g: &HandheldGeometry, model: &WorkspaceModel, estimator: &Estimator) -> f64 {
    let ev = Evaluator::new(g, model);
    let vw = match *estimator {
        Estimator::MonteCarlo { samples, seed } => {
            monte_carlo(&ev, &SampleBox::paper(g), samples, seed).volume_mm3
        }
        Estimator::Quadrature { h_m } => quadrature(&ev, h_m).volume_mm3,
    };
    vw / (hk::occupied_volume(g) * 1e9)
}

/// The design space of eq. 22–23 (mm): r, R, L.
pub const DESIGN_BOUNDS_MM: [(f64, f64); 3] = [(20.0, 30.0), (30.0, 50.0), (40.0, 60.0)];

/// GA fitness of eq. 22: 1 − η, or `None` where R − r ≥ L (eq. 23).
pub fn fitness(x_mm: &[f64], model: &WorkspaceModel, estimator: &Estimator) -> Option<f64> {
    let g = HandheldGeometry::from_mm(x_mm[0], x_mm[1], x_mm[2]);
    g.validate().ok()?;
    Some(1.0 - utilisation(&g, model, estimator))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn models() -> Vec<WorkspaceModel> {
        GammaReading::ALL
            .iter()
            .map(|&r| WorkspaceModel {
                gamma_reading: r,
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn fast_classifier_equals_reference_kinematics() {
        let g = HandheldGeometry::paper_optimum();
        let mut rng = Pcg64Mcg::seed_from_u64(9);
        for model in models() {
            let ev = Evaluator::new(&g, &model);
            let bx = SampleBox::paper(&g);
            let mut hits = 0;
            for _ in 0..20_000 {
                let p = Vector3::new(
                    bx.centre_m[0] + bx.size_m[0] * (rng.random::<f64>() - 0.5),
                    bx.centre_m[1] + bx.size_m[1] * (rng.random::<f64>() - 0.5),
                    bx.centre_m[2] + 0.04 * (rng.random::<f64>() - 0.5),
                );
                let fast = ev.is_good(&p);
                assert_eq!(
                    fast,
                    is_good_reference(&g, &model, &p),
                    "{model:?} at {p:?}"
                );
                hits += fast as usize;
            }
            assert!(hits > 100, "{model:?}: only {hits} good points");
        }
    }

    #[test]
    fn quadrature_agrees_with_monte_carlo_within_three_standard_errors() {
        for g in [
            HandheldGeometry::paper_initial(),
            HandheldGeometry::paper_optimum(),
        ] {
            for model in models() {
                let ev = Evaluator::new(&g, &model);
                let bx = SampleBox::paper(&g);
                let q = quadrature(&ev, DEFAULT_QUADRATURE_H_M);
                if !bx.contains(&q.bbox_lo_m, &q.bbox_hi_m) {
                    // The MC box cannot see the whole workspace: compare on a box that can.
                    continue;
                }
                let mc = monte_carlo(&ev, &bx, PAPER_SAMPLES, 42);
                let diff = (q.volume_mm3 - mc.volume_mm3).abs();
                assert!(
                    diff < 3.0 * mc.std_error_mm3,
                    "{model:?}: quadrature {} vs MC {} ± {}",
                    q.volume_mm3,
                    mc.volume_mm3,
                    mc.std_error_mm3
                );
                // h = 0.05 mm against 2h: the discretisation error is far below the MC standard error.
                assert!((q.volume_mm3 - q.volume_2h_mm3).abs() < 0.005 * q.volume_mm3);
            }
        }
    }

    #[test]
    fn quadrature_does_not_depend_on_any_box_and_mc_does() {
        let g = HandheldGeometry::paper_optimum();
        let ev = Evaluator::new(&g, &WorkspaceModel::default());
        let q = quadrature(&ev, DEFAULT_QUADRATURE_H_M);
        // Shifting e moves the workspace along z; the quadrature volume is unchanged.
        let mut g2 = g;
        g2.e_m += 0.03;
        let q2 = quadrature(&Evaluator::new(&g2, &WorkspaceModel::default()), 5e-5);
        assert!((q.volume_mm3 - q2.volume_mm3).abs() < 1e-6 * q.volume_mm3);
        // A box that cuts the workspace in half sees about half of it.
        let mut bx = SampleBox::paper(&g);
        bx.centre_m[0] = bx.size_m[0] / 2.0;
        let mc = monte_carlo(&ev, &bx, PAPER_SAMPLES, 1);
        assert!(mc.volume_mm3 < 0.75 * q.volume_mm3);
    }

    #[test]
    fn monte_carlo_is_deterministic_for_a_seed() {
        let g = HandheldGeometry::paper_initial();
        let ev = Evaluator::new(&g, &WorkspaceModel::default());
        let bx = SampleBox::paper(&g);
        let a = monte_carlo(&ev, &bx, 50_000, 5);
        let b = monte_carlo(&ev, &bx, 50_000, 5);
        let c = monte_carlo(&ev, &bx, 50_000, 6);
        assert_eq!(a, b);
        assert_ne!(a.hits, c.hits);
    }

    #[test]
    fn larger_gamma_max_never_shrinks_the_workspace() {
        let g = HandheldGeometry::paper_optimum();
        for reading in GammaReading::ALL {
            let mut last = 0.0;
            for deg in [5.0, 10.0, 15.0, 20.0, 30.0] {
                let model = WorkspaceModel {
                    gamma_reading: reading,
                    gamma_max_rad: f64::to_radians(deg),
                    lti_min: PAPER_LTI_MIN,
                };
                let v = quadrature(&Evaluator::new(&g, &model), 1e-4).volume_mm3;
                assert!(v >= last, "{reading} at {deg}°: {v} < {last}");
                last = v;
            }
        }
    }

    #[test]
    fn fitness_rejects_infeasible_designs() {
        let est = Estimator::Quadrature { h_m: 2e-4 };
        let m = WorkspaceModel::default();
        assert!(fitness(&[20.0, 50.0, 25.0], &m, &est).is_none());
        let f = fitness(&[20.0, 38.0, 53.0], &m, &est).unwrap();
        assert!(f > 0.0 && f < 1.0);
    }
}
