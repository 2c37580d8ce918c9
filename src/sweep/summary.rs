//! The result folder's manifest (`sweep.json`) and summary (`summary.json`, `summary.csv`):
//! per cell, n, mean, sd and the 95 % confidence interval of every metric, the safety
//! crossings and a 95 % upper bound of the per-run crossing probability.
//!
//! * The interval of a mean is Student's t: mean ± t₀.₉₇₅,ₙ₋₁ · sd / √n (none for n < 2).
//! * The crossing probability's bound is one-sided 95 %: 3 / n when no run crossed (the rule of
//!   three, −ln 0.05 / n rounded), else the exact Clopper–Pearson bound, the 0.95 quantile of
//!   Beta(k + 1, n − k) for k crossing runs of n.
//!
//! Both are computed from the lines in run order, so a sharded and merged sweep gives the
//! same bytes as an unsharded one.

use super::lines::{read_line, Entry};
use crate::output::{write_atomic, UserError};
use serde::{Deserialize, Serialize};
use statrs::distribution::{Beta, ContinuousCDF, StudentsT};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The manifest's format tag.
pub const FORMAT: &str = "surgbench-sweep/1";
/// The manifest's file name.
pub const MANIFEST_FILE: &str = "sweep.json";

/// An axis as the manifest holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisInfo {
    /// As written in the sweep file.
    pub name: String,
    /// The scenario keys it sets.
    pub keys: Vec<String>,
    /// Its values.
    pub values: Vec<serde_json::Value>,
}

/// A cell as the manifest holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellInfo {
    /// Position in the cell list.
    pub index: usize,
    /// Which value of each axis.
    pub at: Vec<usize>,
    /// `axis = value, …`
    pub label: String,
    /// The axis values by axis name.
    pub params: BTreeMap<String, serde_json::Value>,
    /// SHA-256 of the cell's scenario text.
    pub scenario_hash: String,
}

/// The part of the run list a shard takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// 0-based shard number.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
    /// First run of the shard.
    pub first_run: usize,
    /// One past its last run.
    pub end_run: usize,
}

/// `sweep.json`: what a result folder holds runs of. No paths: an unsharded run and merged
/// shards write the same manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub sweep: String,
    /// Its description.
    pub description: String,
    /// SHA-256 of the sweep file and the base scenario.
    pub sweep_hash: String,
    /// SHA-256 of the base scenario.
    pub scenario_hash: String,
    /// The seeds of every cell.
    pub seeds: Vec<u64>,
    /// The axes.
    pub axes: Vec<AxisInfo>,
    /// The fixed settings.
    pub set: BTreeMap<String, serde_json::Value>,
    /// Every cell.
    pub cells: Vec<CellInfo>,
    /// Runs of the whole sweep.
    pub runs: usize,
    /// The shard this folder holds (none: the whole sweep).
    pub shard: Option<ShardInfo>,
    /// The sweep's refit of each cell's operator drift (`[refit]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refit: Option<super::def::Refit>,
    /// surgbench version of the run.
    pub version: String,
    /// git commit of its build.
    pub commit: String,
}

impl Manifest {
    /// The runs this folder is for.
    pub fn range(&self) -> std::ops::Range<usize> {
        match &self.shard {
            Some(s) => s.first_run..s.end_run,
            None => 0..self.runs,
        }
    }

    /// Reads `dir/sweep.json`.
    pub fn read(dir: &Path) -> Result<Manifest, UserError> {
        let p = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&p).map_err(|e| {
            UserError::input(format!(
                "{}: cannot read the sweep manifest: {e}",
                p.display()
            ))
        })?;
        let m: Manifest = serde_json::from_str(&text)
            .map_err(|e| UserError::input(format!("{}: not a sweep manifest: {e}", p.display())))?;
        if m.format != FORMAT {
            return Err(UserError::input(format!(
                "{}: format {:?}, this surgbench reads {FORMAT:?}",
                p.display(),
                m.format
            )));
        }
        Ok(m)
    }

    /// Writes `dir/sweep.json`.
    pub fn write(&self, dir: &Path) -> Result<(), UserError> {
        write_json(&dir.join(MANIFEST_FILE), self)
    }
}

/// Writes `value` as pretty JSON with a final newline, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), UserError> {
    let mut s = serde_json::to_string_pretty(value)
        .map_err(|e| UserError::failure(format!("cannot encode {}: {e}", path.display())))?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// n, mean, sd and the 95 % confidence interval of the mean.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Runs with the metric.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1; none for n < 2).
    pub sd: Option<f64>,
    /// 95 % confidence interval of the mean (Student's t; none for n < 2).
    pub ci95: Option<[f64; 2]>,
}

impl Stat {
    /// The statistics of `v` (in the given order).
    pub fn of(v: &[f64]) -> Stat {
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Stat {
                n,
                mean,
                sd: None,
                ci95: None,
            };
        }
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        let sd = var.sqrt();
        let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
            .map(|d| d.inverse_cdf(0.975))
            .unwrap_or(f64::NAN);
        let h = t * sd / (n as f64).sqrt();
        Stat {
            n,
            mean,
            sd: Some(sd),
            ci95: Some([mean - h, mean + h]),
        }
    }
}

/// The safety figures of a cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Safety {
    /// Entries beyond the boundary, summed over the runs.
    pub crossings_total: u64,
    /// Runs with at least one entry.
    pub runs_with_crossings: usize,
    /// One-sided 95 % upper bound of the probability that a run crosses: 3 / n with none,
    /// else Clopper–Pearson.
    pub crossing_probability_upper95: Option<f64>,
}

/// The one-sided 95 % upper bound of a probability with `k` events in `n` trials.
pub fn upper95(k: usize, n: usize) -> Option<f64> {
    if n == 0 {
        return None;
    }
    if k == 0 {
        return Some((3.0 / n as f64).min(1.0));
    }
    if k == n {
        return Some(1.0);
    }
    Beta::new(k as f64 + 1.0, (n - k) as f64)
        .ok()
        .map(|b| b.inverse_cdf(0.95))
}

/// One cell's summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    /// Cell index.
    pub index: usize,
    /// `axis = value, …`
    pub label: String,
    /// The axis values.
    pub params: BTreeMap<String, serde_json::Value>,
    /// Runs of the cell summarised.
    pub runs: usize,
    /// Runs that finished.
    pub ok: usize,
    /// Runs that diverged (stopped, no metrics).
    pub diverged: usize,
    /// Safety-boundary crossings.
    pub safety: Safety,
    /// Every metric, dotted (`errors.depth_mm`, `teleop.max_torque_nm[0]`); flags as 0 / 1.
    pub metrics: BTreeMap<String, Stat>,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The sweep's name.
    pub sweep: String,
    /// SHA-256 of the sweep file and the base scenario.
    pub sweep_hash: String,
    /// The axes.
    pub axes: Vec<AxisInfo>,
    /// The shard summarised (none: the whole sweep).
    pub shard: Option<ShardInfo>,
    /// Runs summarised.
    pub runs: usize,
    /// Of them, diverged.
    pub diverged: usize,
    /// How the intervals and bounds are computed.
    pub method: String,
    /// Per cell.
    pub cells: Vec<CellSummary>,
}

/// The metrics of a run's JSON, flattened to dotted names; booleans as 0 / 1, arrays by index;
/// `teleop.unstable` = 1 when the loop went unstable. The seed is not a metric.
pub fn flatten(v: &serde_json::Value) -> BTreeMap<String, f64> {
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, f64>) {
        use serde_json::Value;
        match v {
            Value::Number(n) => {
                if let Some(x) = n.as_f64() {
                    out.insert(prefix.to_string(), x);
                }
            }
            Value::Bool(b) => {
                out.insert(prefix.to_string(), if *b { 1.0 } else { 0.0 });
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(&format!("{prefix}[{i}]"), x, out);
                }
            }
            Value::Object(o) => {
                for (k, x) in o {
                    if prefix.is_empty() && k == "seed" {
                        continue;
                    }
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&name, x, out);
                }
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    walk("", v, &mut out);
    if let Some(t) = v.get("teleop").and_then(|t| t.as_object()) {
        let unstable = t.get("unstable_at_s").is_some_and(|u| !u.is_null());
        out.insert("teleop.unstable".into(), if unstable { 1.0 } else { 0.0 });
    }
    out
}

/// The summary of the lines `entries` (sorted by run) of `files`, for manifest `m`.
pub fn summarize(m: &Manifest, files: &[PathBuf], entries: &[Entry]) -> Result<Summary, UserError> {
    let mut readers = files
        .iter()
        .map(std::fs::File::open)
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(|e| UserError::failure(format!("cannot read the runs: {e}")))?;
    let per_cell = m.seeds.len().max(1);
    let mut cells = Vec::new();
    let mut diverged_all = 0;
    let mut i = 0;
    while i < entries.len() {
        let cell = entries[i].run / per_cell;
        let mut values: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let (mut runs, mut ok, mut diverged, mut crossings, mut crossing_runs) = (0, 0, 0, 0u64, 0);
        while i < entries.len() && entries[i].run / per_cell == cell {
            let e = &entries[i];
            let line = read_line(&mut readers, e).map_err(|err| {
                UserError::failure(format!("{}: run {}: {err}", files[e.file].display(), e.run))
            })?;
            runs += 1;
            match &line.metrics {
                Some(metrics) if line.status == "ok" => {
                    ok += 1;
                    let flat = flatten(metrics);
                    let c = flat.get("safety_crossings").copied().unwrap_or(0.0);
                    crossings += c as u64;
                    if c > 0.0 {
                        crossing_runs += 1;
                    }
                    for (k, x) in flat {
                        if x.is_finite() {
                            values.entry(k).or_default().push(x);
                        }
                    }
                }
                _ => diverged += 1,
            }
            i += 1;
        }
        diverged_all += diverged;
        let info = m.cells.get(cell);
        cells.push(CellSummary {
            index: cell,
            label: info.map(|c| c.label.clone()).unwrap_or_default(),
            params: info.map(|c| c.params.clone()).unwrap_or_default(),
            runs,
            ok,
            diverged,
            safety: Safety {
                crossings_total: crossings,
                runs_with_crossings: crossing_runs,
                crossing_probability_upper95: upper95(crossing_runs, ok),
            },
            metrics: values
                .iter()
                .map(|(k, v)| (k.clone(), Stat::of(v)))
                .collect(),
        });
    }
    Ok(Summary {
        sweep: m.sweep.clone(),
        sweep_hash: m.sweep_hash.clone(),
        axes: m.axes.clone(),
        shard: m.shard,
        runs: entries.len(),
        diverged: diverged_all,
        method: "per cell over its finished runs: mean, sample sd (n − 1), 95 % CI of the mean by Student's t; crossing probability: one-sided 95 % upper bound, 3/n with no crossing run, else Clopper–Pearson".into(),
        cells,
    })
}

/// CSV text of a number ("" for none).
fn num(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite())
        .map_or(String::new(), |x| x.to_string())
}

/// A CSV field, quoted when it holds a comma, quote or newline.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `summary.csv`: one row per cell; the axes, the counts and safety figures, then mean, sd and
/// interval of every metric.
pub fn csv(s: &Summary) -> String {
    let mut metrics: Vec<&String> = s.cells.iter().flat_map(|c| c.metrics.keys()).collect();
    metrics.sort();
    metrics.dedup();
    let mut head: Vec<String> = vec!["cell".into()];
    head.extend(s.axes.iter().map(|a| field(&a.name)));
    head.extend(
        [
            "runs",
            "ok",
            "diverged",
            "crossings_total",
            "runs_with_crossings",
            "crossing_probability_upper95",
        ]
        .map(String::from),
    );
    for m in &metrics {
        for suffix in ["n", "mean", "sd", "ci95_lo", "ci95_hi"] {
            head.push(field(&format!("{m}.{suffix}")));
        }
    }
    let mut out = head.join(",");
    out.push('\n');
    for c in &s.cells {
        let mut row: Vec<String> = vec![c.index.to_string()];
        for a in &s.axes {
            let v = c
                .params
                .get(&a.name)
                .map(|v| v.to_string())
                .unwrap_or_default();
            row.push(field(&v));
        }
        row.push(c.runs.to_string());
        row.push(c.ok.to_string());
        row.push(c.diverged.to_string());
        row.push(c.safety.crossings_total.to_string());
        row.push(c.safety.runs_with_crossings.to_string());
        row.push(num(c.safety.crossing_probability_upper95));
        for m in &metrics {
            match c.metrics.get(*m) {
                Some(st) => {
                    row.push(st.n.to_string());
                    row.push(num(Some(st.mean)));
                    row.push(num(st.sd));
                    row.push(num(st.ci95.map(|c| c[0])));
                    row.push(num(st.ci95.map(|c| c[1])));
                }
                None => row.extend(std::iter::repeat_n(String::new(), 5)),
            }
        }
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// Writes `summary.json` and `summary.csv` into `dir`.
pub fn write(dir: &Path, s: &Summary) -> Result<(), UserError> {
    write_json(&dir.join("summary.json"), s)?;
    write_atomic(&dir.join("summary.csv"), csv(s).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_use_students_t() {
        // n = 5: t(0.975, 4) = 2.776.
        let s = Stat::of(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(s.mean, 3.0);
        let sd = s.sd.unwrap();
        assert!((sd - 2.5f64.sqrt()).abs() < 1e-12);
        let h = s.ci95.unwrap()[1] - 3.0;
        assert!((h - 2.776445 * sd / 5f64.sqrt()).abs() < 1e-5, "{h}");
        assert!(Stat::of(&[2.0]).ci95.is_none());
    }

    #[test]
    fn crossing_bounds() {
        assert_eq!(upper95(0, 20), Some(0.15));
        assert_eq!(upper95(0, 0), None);
        // k of n: at the exact bound, seeing k or fewer crossing runs has probability 0.05.
        for (k, n) in [(1usize, 20usize), (3, 50), (7, 10)] {
            let p = upper95(k, n).unwrap();
            let choose = |i: usize| (0..i).fold(1.0, |c, j| c * (n - j) as f64 / (j + 1) as f64);
            let cdf: f64 = (0..=k)
                .map(|i| choose(i) * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32))
                .sum();
            assert!(
                (cdf - 0.05).abs() < 1e-6,
                "k {k} n {n}: bound {p}, cdf {cdf}"
            );
        }
        assert_eq!(upper95(20, 20), Some(1.0));
    }

    #[test]
    fn metrics_flatten_with_dotted_names() {
        let v = serde_json::json!({"seed": 3, "errors": {"depth_mm": 0.5},
            "samples": {"short": true}, "teleop": {"max_torque_nm": [1.0, 2.0], "unstable_at_s": null}});
        let f = flatten(&v);
        assert_eq!(f.get("errors.depth_mm"), Some(&0.5));
        assert_eq!(f.get("samples.short"), Some(&1.0));
        assert_eq!(f.get("teleop.max_torque_nm[1]"), Some(&2.0));
        assert_eq!(f.get("teleop.unstable"), Some(&0.0));
        assert!(!f.contains_key("seed"));
    }
}
