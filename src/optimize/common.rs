//! What both optimisers share: the problem and result types, fitness ordering, the history CSV, the progress bar.

use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// A fitness function over a box: `None` marks an infeasible point. Smaller is better.
pub type Problem<'a> = &'a (dyn Fn(&[f64]) -> Option<f64> + Sync);

/// The search box: `lo[i] ≤ x[i] ≤ hi[i]`, with a name per variable (for reports).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub names: Vec<String>,
}

impl Bounds {
    /// Build from `(name, lo, hi)` triples.
    pub fn new(vars: &[(&str, f64, f64)]) -> Self {
        Self {
            lo: vars.iter().map(|v| v.1).collect(),
            hi: vars.iter().map(|v| v.2).collect(),
            names: vars.iter().map(|v| v.0.to_string()).collect(),
        }
    }

    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    /// Panics with a clear message when the box is malformed (length mismatch, empty, lo > hi,
    /// non-finite bound). Called by both optimisers before they start.
    pub fn validate(&self) {
        assert!(self.dim() > 0, "Bounds: at least one variable is required");
        assert_eq!(
            self.lo.len(),
            self.hi.len(),
            "Bounds: lo/hi length mismatch"
        );
        assert!(
            self.names.is_empty() || self.names.len() == self.lo.len(),
            "Bounds: names length mismatch"
        );
        for (i, (l, h)) in self.lo.iter().zip(&self.hi).enumerate() {
            assert!(
                l.is_finite() && h.is_finite() && l <= h,
                "Bounds: variable {i} has an invalid range [{l}, {h}]"
            );
        }
    }
}

/// Statistics of one generation (see the module docs for the conventions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GenStats {
    pub generation: usize,
    pub best: f64,
    pub mean: f64,
    pub evaluations: usize,
}

/// Outcome of an optimisation run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptResult {
    /// Best point found (if nothing feasible was found: the first individual evaluated).
    pub best_x: Vec<f64>,
    /// Its fitness; `+inf` if no feasible point was found.
    pub best_f: f64,
    pub history: Vec<GenStats>,
    /// Total number of calls to the problem.
    pub evaluations: usize,
    /// `"GA"` or `"DE"`.
    pub optimizer: String,
    pub seed: u64,
}

/// Write the history as CSV with the header `generation,best,mean,evaluations`.
/// Floats are written in Rust's shortest round-trip form (`inf` when nothing was feasible).
/// The file is written atomically (to `<path>.tmp`, then renamed).
pub fn write_history_csv(path: impl AsRef<Path>, result: &OptResult) -> std::io::Result<()> {
    let path = path.as_ref();
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let write = || -> std::io::Result<()> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        writeln!(out, "generation,best,mean,evaluations")?;
        for g in &result.history {
            writeln!(
                out,
                "{},{},{},{}",
                g.generation, g.best, g.mean, g.evaluations
            )?;
        }
        out.into_inner().map_err(|e| e.into_error())?.sync_all()
    };
    match write() {
        Ok(()) => std::fs::rename(&tmp, path),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// Feasible fitness value or `None` (infeasible, or non-finite).
#[inline]
pub(crate) fn sanitize(f: Option<f64>) -> Option<f64> {
    f.filter(|v| v.is_finite())
}

/// Total order on evaluated individuals: feasible by value, infeasible after all feasible.
#[inline]
pub(crate) fn cmp_fitness(a: &Option<f64>, b: &Option<f64>) -> std::cmp::Ordering {
    use std::cmp::Ordering::*;
    match (a, b) {
        (Some(x), Some(y)) => x.total_cmp(y),
        (Some(_), None) => Less,
        (None, Some(_)) => Greater,
        (None, None) => Equal,
    }
}

/// Minimum and mean over the feasible values (`+inf` for both if there are none).
pub(crate) fn feasible_min_mean<I: IntoIterator<Item = Option<f64>>>(values: I) -> (f64, f64) {
    let (mut min, mut sum, mut n) = (f64::INFINITY, 0.0, 0usize);
    for v in values.into_iter().flatten() {
        min = min.min(v);
        sum += v;
        n += 1;
    }
    if n == 0 {
        (f64::INFINITY, f64::INFINITY)
    } else {
        (min, sum / n as f64)
    }
}

/// A progress bar on stderr, or a hidden one.
pub(crate) fn progress_bar(show: bool, len: u64, label: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(len),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{prefix} [{elapsed_precise}] {bar:40} {pos}/{len} gen  {msg}",
    ) {
        bar.set_style(style);
    }
    bar.set_prefix(label.to_string());
    bar
}
