//! The paper's grinding-accuracy metrics (docs/references.md §4): the mean distance between the recorded
//! burr-centre trajectory and the planned path, in the X_sZ_s projection (depth), the X_sY_s
//! projection (horizontal), and combined (the 3-D distance to the path line).
//!
//! Reading used: with task-frame coordinates (x_s, y_s, z_s) of the burr centre, the depth error
//! is mean |z_s|, the horizontal error mean |y_s| and the combined error mean sqrt(y_s² + z_s²),
//! over the samples whose x_s lies within the path (0 ≤ x_s ≤ |Q₁Q₂|). The paper's own figures
//! are consistent with this reading: the combined 1.380 mm exceeds sqrt(0.77² + 1.08²) = 1.326 mm,
//! as a mean of norms must exceed the norm of the means.

use serde::Serialize;

/// Accumulates the errors of one repetition.
#[derive(Clone, Debug, Default)]
pub struct ErrorAccumulator {
    n: usize,
    sum_depth: f64,
    sum_horizontal: f64,
    sum_combined: f64,
    sum_depth2: f64,
    sum_horizontal2: f64,
    sum_combined2: f64,
    max_combined: f64,
}

/// The errors of one repetition (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PathErrors {
    /// Mean |z_s| (mm).
    pub depth_mm: f64,
    /// Mean |y_s| (mm).
    pub horizontal_mm: f64,
    /// Mean sqrt(y_s² + z_s²) (mm).
    pub combined_mm: f64,
    /// Standard deviation of |z_s| over the samples (mm).
    pub depth_sd_mm: f64,
    /// Standard deviation of |y_s| over the samples (mm).
    pub horizontal_sd_mm: f64,
    /// Standard deviation of the combined distance over the samples (mm).
    pub combined_sd_mm: f64,
    /// Largest combined distance (mm).
    pub max_combined_mm: f64,
    /// Samples used.
    pub samples: usize,
}

/// Whether a task-frame sample `x_m` along the path (m) counts in the path errors: the paper's
/// metric takes the samples between Q₁ and Q₂, 0 ≤ x ≤ the path's length.
pub fn on_path(x_m: f64, path_length_m: f64) -> bool {
    (0.0..=path_length_m).contains(&x_m)
}

impl ErrorAccumulator {
    /// Adds one sample: the burr centre in the task frame (m) and the path length (m).
    /// Samples outside 0 ≤ x_s ≤ length are ignored; returns whether it counted.
    pub fn add(&mut self, task: [f64; 3], path_length_m: f64) -> bool {
        if !on_path(task[0], path_length_m) {
            return false;
        }
        let d = task[2].abs() * 1e3;
        let h = task[1].abs() * 1e3;
        let c = (d * d + h * h).sqrt();
        self.n += 1;
        self.sum_depth += d;
        self.sum_horizontal += h;
        self.sum_combined += c;
        self.sum_depth2 += d * d;
        self.sum_horizontal2 += h * h;
        self.sum_combined2 += c * c;
        self.max_combined = self.max_combined.max(c);
        true
    }

    /// The errors so far (zeros when no sample counted).
    pub fn errors(&self) -> PathErrors {
        let n = self.n.max(1) as f64;
        let sd = |s: f64, s2: f64| ((s2 / n) - (s / n).powi(2)).max(0.0).sqrt();
        PathErrors {
            depth_mm: self.sum_depth / n,
            horizontal_mm: self.sum_horizontal / n,
            combined_mm: self.sum_combined / n,
            depth_sd_mm: sd(self.sum_depth, self.sum_depth2),
            horizontal_sd_mm: sd(self.sum_horizontal, self.sum_horizontal2),
            combined_sd_mm: sd(self.sum_combined, self.sum_combined2),
            max_combined_mm: self.max_combined,
            samples: self.n,
        }
    }
}

/// Mean and standard deviation (sample, n − 1) of a set of values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for a single value).
    pub sd: f64,
}

impl MeanSd {
    /// Of `values` (empty gives zeros).
    pub fn of(values: &[f64]) -> MeanSd {
        let n = values.len();
        if n == 0 {
            return MeanSd { mean: 0.0, sd: 0.0 };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        MeanSd { mean, sd }
    }
}

impl std::fmt::Display for MeanSd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.3} ± {:.3}", self.mean, self.sd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_follow_the_definitions() {
        let mut a = ErrorAccumulator::default();
        assert!(a.add([0.001, 0.003e-3 * 1e3 * 1e-3, 0.0], 0.02));
        let mut a2 = ErrorAccumulator::default();
        a2.add([0.001, 0.0003, -0.0004], 0.02);
        a2.add([0.002, -0.0003, 0.0004], 0.02);
        assert!(!a2.add([0.03, 1.0, 1.0], 0.02), "beyond Q2 is ignored");
        let e = a2.errors();
        assert!((e.depth_mm - 0.4).abs() < 1e-12);
        assert!((e.horizontal_mm - 0.3).abs() < 1e-12);
        assert!((e.combined_mm - 0.5).abs() < 1e-12);
        assert!(e.depth_sd_mm.abs() < 1e-9);
        assert_eq!(e.samples, 2);
        assert!(a.errors().samples == 1);
    }

    #[test]
    fn mean_sd_uses_n_minus_1() {
        let m = MeanSd::of(&[1.0, 2.0, 3.0]);
        assert_eq!(m.mean, 2.0);
        assert!((m.sd - 1.0).abs() < 1e-12);
        assert_eq!(MeanSd::of(&[4.0]).sd, 0.0);
    }
}
