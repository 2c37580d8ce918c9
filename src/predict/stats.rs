//! Statistics of a predictive study: the sample of the uncertain parameters' priors, the
//! summary of a predictive distribution and how much of its spread each parameter explains.
//!
//! * [`latin_hypercube`]: a stratified sample of the unit cube (McKay, Beckman & Conover
//!   1979) to map through the priors' inverse CDFs.
//! * [`percentile`], [`interval`]: order statistics by linear interpolation (Hyndman & Fan
//!   1996, type 7, numpy's default).
//! * [`first_order_index`]: first-order variance-based (Sobol') sensitivity indices from the
//!   sample already run, by the "given-data" correlation-ratio estimator (Plischke 2010) with
//!   a noise bias correction (Kelley's ε², 1935).
//! * [`pooled_sd`]: the run-to-run (seed) scatter at a fixed parameter sample, to set beside
//!   the spread the parameters cause.
//!
//! Everything is deterministic: the sample depends on its seed alone, the rest on the data
//! alone. Nothing panics on empty input.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

/// Latin hypercube sample (McKay, Beckman & Conover 1979): `n` points in [0, 1)^`d`.
///
/// Each dimension is stratified into `n` equal bins [k/n, (k+1)/n) with exactly one point
/// per bin, at a uniformly random position within its bin; the bins are assigned to the
/// points by a permutation drawn independently per dimension (Fisher–Yates).
///
/// The random stream is `Pcg64Mcg::seed_from_u64(seed)`, consumed dimension by dimension:
/// first the permutation (n − 1 draws), then the n positions within the bins. So the sample
/// is deterministic for a seed (and a given `n` and `d`).
///
/// `rows[i][j]` is dimension `j` of point `i`. `n = 0` gives no rows; `d = 0` gives `n`
/// empty rows.
pub fn latin_hypercube(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut rows: Vec<Vec<f64>> = (0..n).map(|_| Vec::with_capacity(d)).collect();
    let mut bins: Vec<usize> = Vec::with_capacity(n);
    for _ in 0..d {
        bins.clear();
        bins.extend(0..n);
        // Fisher–Yates: every permutation equally likely.
        for i in (1..n).rev() {
            let k = rng.random_range(0..=i);
            bins.swap(i, k);
        }
        for (row, &bin) in rows.iter_mut().zip(&bins) {
            let u: f64 = rng.random(); // [0, 1)
            row.push(in_bin((bin as f64 + u) / n as f64, bin, n));
        }
    }
    rows
}

/// `v` nudged by whole ulps, if rounding put it outside its bin, so that ⌊v·n⌋ = `bin` and
/// v < 1 hold in floating point too (e.g. (n − 1 + u) / n can round up to 1 for u near 1).
fn in_bin(mut v: f64, bin: usize, n: usize) -> f64 {
    let nf = n as f64;
    while v > 0.0 && (v >= 1.0 || (v * nf).floor() > bin as f64) {
        v = f64::from_bits(v.to_bits() - 1); // next down, v > 0
    }
    while v < 1.0 && (v * nf).floor() < bin as f64 {
        v = f64::from_bits(v.to_bits() + 1); // next up, v ≥ 0
    }
    v
}

/// Percentile `p` ∈ [0, 100] of `values` by linear interpolation between the order
/// statistics (Hyndman & Fan 1996, type 7; numpy's default): with the sorted values
/// v₀ ≤ … ≤ vₙ₋₁ and h = (n − 1)·p / 100, the result is v⌊h⌋ + (h − ⌊h⌋)·(v⌊h⌋₊₁ − v⌊h⌋).
///
/// So p = 0 gives the minimum, p = 100 the maximum and one value is every percentile of
/// itself. NaN-free input is assumed; `p` outside [0, 100] is clamped into it; an empty
/// slice or a NaN `p` gives NaN.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    percentile_sorted(&sorted(values), p)
}

/// A copy of `values` in ascending order (total order, so it never panics).
fn sorted(values: &[f64]) -> Vec<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// [`percentile`] of values already in ascending order.
fn percentile_sorted(v: &[f64], p: f64) -> f64 {
    if v.is_empty() || p.is_nan() {
        return f64::NAN;
    }
    let h = (v.len() - 1) as f64 * p.clamp(0.0, 100.0) / 100.0;
    let lo = h.floor() as usize;
    let frac = h - lo as f64;
    match v.get(lo + 1) {
        Some(&hi) if frac > 0.0 => v[lo] + frac * (hi - v[lo]),
        _ => v[lo],
    }
}

/// The median and the central 90 % interval of a predictive distribution, each a type 7
/// [`percentile`] of the sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// 50th percentile.
    pub median: f64,
    /// 5th percentile.
    pub p05: f64,
    /// 95th percentile.
    pub p95: f64,
}

/// The [`Interval`] (median, 5th and 95th percentiles, Hyndman & Fan type 7) of `values`;
/// all NaN for an empty slice. NaN-free input is assumed.
pub fn interval(values: &[f64]) -> Interval {
    let v = sorted(values);
    Interval {
        median: percentile_sorted(&v, 50.0),
        p05: percentile_sorted(&v, 5.0),
        p95: percentile_sorted(&v, 95.0),
    }
}

/// First-order variance-based sensitivity index S = Var(E[y|x]) / Var(y) of output `y` to
/// input `x`, from a given sample (any design in which `x` varies independently of the other
/// inputs, e.g. a [`latin_hypercube`] or plain Monte Carlo; no special Sobol' design).
///
/// The "given-data" estimator (Plischke 2010; Plischke, Borgonovo & Smith 2013): the pairs
/// are sorted by `x` and cut into `bins` classes of equal count (sizes differ by at most one;
/// tied `x` on a class boundary are split in input order). E[y|x] is estimated by the class
/// means ȳₖ, so with the n = `x.len()` pairs, overall mean ȳ and class sizes nₖ:
///
/// * SS_B = Σₖ nₖ (ȳₖ − ȳ)², the between-class sum of squares (n·Var(E[y|x]) estimated),
/// * SS_W = Σₖ Σ_{i∈k} (yᵢ − ȳₖ)², the within-class sum of squares,
/// * SS_T = SS_B + SS_W = Σᵢ (yᵢ − ȳ)² (n·Var(y) estimated).
///
/// The plain correlation ratio η² = SS_B / SS_T is biased upwards: even if y does not depend
/// on x at all, the class means scatter. Derivation of the correction: let the y of the K
/// classes be independent with a common variance σ² about their class's mean, i.e. (at the
/// null) y = c + ε. Then ȳₖ has variance σ²/nₖ about its expectation and the standard
/// one-way ANOVA identities give E[SS_B] = (K − 1)·σ² + (signal) and E[SS_W] = (n − K)·σ².
/// So MS_W = SS_W / (n − K) estimates σ² without bias and (K − 1)·MS_W is the part of SS_B
/// that within-class scatter alone produces. Subtracting it (Kelley's 1935 ε², the
/// bias-corrected correlation ratio):
///
/// S = (SS_B − (K − 1)/(n − K) · SS_W) / SS_T, clamped to [0, 1].
///
/// Without the correction a pure-noise input would get S ≈ (K − 1)/(n − 1) instead of 0
/// (≈ 0.022 for n = 2000, K = 45). What remains is the discretisation bias of treating
/// E[y|x] as constant within a class, small when the class width is small against the scale
/// on which E[y|x] changes.
///
/// `None` if n < 2·`bins` (fewer than two points per class), if `bins` < 2, if `x` and `y`
/// differ in length or if y is constant (0/0). NaN-free input is assumed.
pub fn first_order_index(x: &[f64], y: &[f64], bins: usize) -> Option<f64> {
    let s = class_sums(x, y, bins)?;
    Some(corrected(s, x.len(), bins).clamp(0.0, 1.0))
}

/// (SS_B − (K − 1)/(n − K) · SS_W) / SS_T of [`first_order_index`], before the clamp.
fn corrected(s: ClassSums, n: usize, bins: usize) -> f64 {
    let k = bins as f64;
    (s.between - (k - 1.0) / (n as f64 - k) * s.within) / s.total
}

/// The sums of squares of [`first_order_index`] (before the correction).
#[derive(Clone, Copy, Debug)]
struct ClassSums {
    /// SS_B, between the classes.
    between: f64,
    /// SS_W, within the classes.
    within: f64,
    /// SS_T = SS_B + SS_W, of y about its mean (> 0).
    total: f64,
}

/// SS_B, SS_W and SS_T of `y` in `bins` equal-count classes of ascending `x`; `None` where
/// [`first_order_index`] is.
fn class_sums(x: &[f64], y: &[f64], bins: usize) -> Option<ClassSums> {
    let n = x.len();
    if y.len() != n || bins < 2 || n < 2 * bins {
        return None;
    }
    let mut order: Vec<usize> = (0..n).collect();
    // Stable: ties keep their input order, so the classes are deterministic.
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mean = y.iter().sum::<f64>() / n as f64;
    let mut between = 0.0;
    let mut within = 0.0;
    for k in 0..bins {
        let class = &order[k * n / bins..(k + 1) * n / bins];
        let nk = class.len() as f64;
        let mean_k = class.iter().map(|&i| y[i]).sum::<f64>() / nk;
        between += nk * (mean_k - mean) * (mean_k - mean);
        within += class.iter().map(|&i| (y[i] - mean_k).powi(2)).sum::<f64>();
    }
    let total = between + within;
    (total > 0.0).then_some(ClassSums {
        between,
        within,
        total,
    })
}

/// A sensible default class count for [`first_order_index`] with `n` samples:
/// max(2, round(√n)) capped at 50 (so ≈ √n points per class for small samples and classes
/// of width ≤ 1/50 of the input's range for large ones).
pub fn default_bins(n: usize) -> usize {
    ((n as f64).sqrt().round() as usize).clamp(2, 50)
}

/// Pooled within-group standard deviation of repeated trials: each group holds the outputs
/// of runs (different seeds) at the same parameter sample. The result is the square root of
/// the unweighted mean of the groups' unbiased variances s² = Σ (yᵢ − ȳ)² / (m − 1); with
/// equal group sizes this is the classical pooled sd. Groups of fewer than two values are
/// skipped; `None` if no group is usable.
pub fn pooled_sd(groups: &[Vec<f64>]) -> Option<f64> {
    let variances: Vec<f64> = groups
        .iter()
        .filter(|g| g.len() >= 2)
        .map(|g| {
            let m = g.len() as f64;
            let mean = g.iter().sum::<f64>() / m;
            g.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1.0)
        })
        .collect();
    if variances.is_empty() {
        return None;
    }
    Some((variances.iter().sum::<f64>() / variances.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn lhs_has_one_point_per_bin_in_every_dimension() {
        for (n, d) in [(1usize, 3usize), (3, 2), (7, 5), (100, 4), (1000, 3)] {
            let rows = latin_hypercube(n, d, 42);
            assert_eq!(rows.len(), n);
            for j in 0..d {
                let mut hits = vec![0usize; n];
                for row in &rows {
                    assert_eq!(row.len(), d);
                    let v = row[j];
                    assert!((0.0..1.0).contains(&v), "n {n} dim {j}: {v}");
                    hits[(v * n as f64).floor() as usize] += 1;
                }
                assert!(hits.iter().all(|&h| h == 1), "n {n} dim {j}: {hits:?}");
            }
        }
    }

    #[test]
    fn lhs_dimensions_are_permuted_independently() {
        // Not the identity nor the same permutation in every dimension.
        let rows = latin_hypercube(50, 2, 1);
        let bin = |v: f64| (v * 50.0).floor() as usize;
        assert!(rows.iter().enumerate().any(|(i, r)| bin(r[0]) != i));
        assert!(rows.iter().any(|r| bin(r[0]) != bin(r[1])));
    }

    #[test]
    fn lhs_points_are_random_within_their_bins() {
        // The offsets v·n − bin are uniform on [0, 1): mean 1/2, sd √(1/12) = 0.289.
        let n = 1000;
        let rows = latin_hypercube(n, 2, 3);
        let offsets: Vec<f64> = rows
            .iter()
            .flatten()
            .map(|&v| v * n as f64 - (v * n as f64).floor())
            .collect();
        let m = offsets.len() as f64;
        let mean = offsets.iter().sum::<f64>() / m;
        let sd = (offsets.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
        assert!((mean - 0.5).abs() < 0.03, "mean {mean}");
        assert!((sd - (1.0f64 / 12.0).sqrt()).abs() < 0.02, "sd {sd}");
    }

    #[test]
    fn lhs_is_deterministic_per_seed() {
        assert_eq!(latin_hypercube(20, 3, 9), latin_hypercube(20, 3, 9));
        assert_ne!(latin_hypercube(20, 3, 9), latin_hypercube(20, 3, 10));
    }

    #[test]
    fn lhs_in_bin_fixes_rounding_at_the_top() {
        // (2 + (1 − 2⁻⁵³)) / 3 rounds to 1 in f64.
        let u = 1.0 - f64::EPSILON / 2.0;
        assert_eq!((2.0 + u) / 3.0, 1.0);
        let v = in_bin((2.0 + u) / 3.0, 2, 3);
        assert!(v < 1.0 && (v * 3.0).floor() == 2.0, "{v}");
        assert_eq!(in_bin(0.5, 1, 2), 0.5);
    }

    #[test]
    fn lhs_empty_shapes() {
        assert!(latin_hypercube(0, 3, 1).is_empty());
        assert_eq!(latin_hypercube(4, 0, 1), vec![Vec::<f64>::new(); 4]);
    }

    #[test]
    fn percentile_matches_numpy_type_7() {
        let v = [4.0, 1.0, 3.0, 2.0]; // order does not matter
        assert_eq!(percentile(&v, 25.0), 1.75);
        assert_eq!(percentile(&v, 50.0), 2.5);
        assert_eq!(percentile(&v, 75.0), 3.25);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 100.0), 4.0);
        // numpy.percentile(range(1, 11), 90) = 9.1; (…, 33) = 3.97.
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        assert!((percentile(&ten, 90.0) - 9.1).abs() < 1e-12);
        assert!((percentile(&ten, 33.0) - 3.97).abs() < 1e-12);
        for p in [0.0, 37.0, 100.0] {
            assert_eq!(percentile(&[2.5], p), 2.5);
        }
        assert_eq!(percentile(&v, -5.0), 1.0);
        assert_eq!(percentile(&v, 150.0), 4.0);
        assert!(percentile(&[], 50.0).is_nan());
        assert!(percentile(&v, f64::NAN).is_nan());
    }

    #[test]
    fn interval_is_median_and_central_90() {
        let v: Vec<f64> = (0..=100).rev().map(f64::from).collect();
        let i = interval(&v);
        assert_eq!((i.median, i.p05, i.p95), (50.0, 5.0, 95.0));
        let e = interval(&[]);
        assert!(e.median.is_nan() && e.p05.is_nan() && e.p95.is_nan());
    }

    /// LHS on [lo, hi]^d, as columns.
    fn columns(n: usize, d: usize, seed: u64, lo: f64, hi: f64) -> Vec<Vec<f64>> {
        let rows = latin_hypercube(n, d, seed);
        (0..d)
            .map(|j| rows.iter().map(|r| lo + (hi - lo) * r[j]).collect())
            .collect()
    }

    #[test]
    fn first_order_of_a_linear_model() {
        // y = x1 + 0.1·x2: S1 = 1/1.01 = 0.990, S2 = 0.01/1.01 = 0.0099.
        let n = 2000;
        let x = columns(n, 2, 11, 0.0, 1.0);
        let y: Vec<f64> = (0..n).map(|i| x[0][i] + 0.1 * x[1][i]).collect();
        let bins = default_bins(n);
        let s1 = first_order_index(&x[0], &y, bins).unwrap();
        let s2 = first_order_index(&x[1], &y, bins).unwrap();
        eprintln!("linear n {n} bins {bins}: S1 {s1:.4} S2 {s2:.4}");
        assert!((s1 - 0.99).abs() < 0.03, "S1 {s1}");
        assert!((s2 - 0.01).abs() < 0.03, "S2 {s2}");
    }

    #[test]
    fn first_order_of_the_ishigami_function() {
        // y = sin x1 + a sin² x2 + b x3⁴ sin x1 on [−π, π]³ with a = 7, b = 0.1:
        // S1 = 0.3139, S2 = 0.4424, S3 = 0 (Ishigami & Homma 1990; Saltelli et al. 2008).
        let (a, b) = (7.0, 0.1);
        let n = 10_000;
        let x = columns(n, 3, 5, -PI, PI);
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let s = x[0][i].sin();
                s + a * x[1][i].sin().powi(2) + b * x[2][i].powi(4) * s
            })
            .collect();
        let bins = default_bins(n);
        let s: Vec<f64> = (0..3)
            .map(|j| first_order_index(&x[j], &y, bins).unwrap())
            .collect();
        let s3_raw = corrected(class_sums(&x[2], &y, bins).unwrap(), n, bins);
        eprintln!(
            "ishigami n {n} bins {bins}: S1 {:.4} S2 {:.4} S3 {:.4} (unclamped {s3_raw:.5})",
            s[0], s[1], s[2]
        );
        for (got, want) in s.iter().zip([0.314, 0.442, 0.0]) {
            assert!((got - want).abs() < 0.05, "{s:?}");
        }
    }

    #[test]
    fn bias_correction_removes_the_noise_floor() {
        // y independent of x: the plain correlation ratio is ≈ (K − 1)/(n − 1) ≈ 0.022,
        // the corrected index ≈ 0 (mean over 20 samples) and so the clamped one small.
        let (n, bins) = (2000, 45);
        let (mut plain, mut corrected_mean, mut public) = (0.0, 0.0, 0.0);
        for seed in 0..20 {
            let c = columns(n, 2, seed, 0.0, 1.0);
            let s = class_sums(&c[0], &c[1], bins).unwrap();
            plain += s.between / s.total / 20.0;
            corrected_mean += corrected(s, n, bins) / 20.0;
            public += first_order_index(&c[0], &c[1], bins).unwrap() / 20.0;
        }
        eprintln!(
            "pure noise n {n} bins {bins}: plain {plain:.4}, corrected {corrected_mean:.5}, \
             clamped {public:.5}"
        );
        let floor = 44.0 / 1999.0;
        assert!((plain - floor).abs() < 0.004, "{plain}");
        assert!(corrected_mean.abs() < 0.003, "{corrected_mean}");
        assert!((0.0..0.006).contains(&public), "{public}");
    }

    #[test]
    fn first_order_none_and_clamp_cases() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| v * v).collect();
        assert!(first_order_index(&x, &y, 5).is_some()); // n = 2·bins
        assert_eq!(first_order_index(&x[..9], &y[..9], 5), None); // n < 2·bins
        assert_eq!(first_order_index(&[], &[], 2), None);
        assert_eq!(first_order_index(&x, &y[..9], 2), None); // lengths differ
        assert_eq!(first_order_index(&x, &y, 1), None);
        assert_eq!(first_order_index(&x, &y, 0), None);
        // Constant y: 0/0.
        assert_eq!(first_order_index(&x, &[3.0; 10], 2), None);
        // y a step function of x: between-class only, exactly 1.
        let step: Vec<f64> = x.iter().map(|&v| if v < 5.0 { 0.0 } else { 1.0 }).collect();
        assert_eq!(first_order_index(&x, &step, 2), Some(1.0));
        // Within-class only: the correction goes negative and is clamped to 0.
        let alt: Vec<f64> = (0..10).map(|i| (i % 2) as f64).collect();
        let s = class_sums(&x, &alt, 5).unwrap();
        assert!(s.between < 1e-12);
        assert_eq!(first_order_index(&x, &alt, 5), Some(0.0));
    }

    #[test]
    fn default_bins_values() {
        for (n, k) in [
            (0, 2),
            (1, 2),
            (6, 2),
            (7, 3),
            (100, 10),
            (2000, 45),
            (2500, 50),
            (10_000, 50),
        ] {
            assert_eq!(default_bins(n), k, "n {n}");
        }
    }

    #[test]
    fn pooled_sd_of_known_groups() {
        // [1, 2, 3]: s² = 1; [2, 4, 6, 8]: s² = 20/3; mean 23/6; singletons skipped.
        let groups = vec![
            vec![1.0, 2.0, 3.0],
            vec![2.0, 4.0, 6.0, 8.0],
            vec![5.0],
            vec![],
        ];
        let sd = pooled_sd(&groups).unwrap();
        assert!((sd - (23.0f64 / 6.0).sqrt()).abs() < 1e-12, "{sd}");
        assert_eq!(pooled_sd(&[vec![7.0, 7.0]]), Some(0.0));
        assert_eq!(pooled_sd(&[]), None);
        assert_eq!(pooled_sd(&[vec![1.0], vec![]]), None);
    }
}
