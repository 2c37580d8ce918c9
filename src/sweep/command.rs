//! `surgbench sweep FILE …` and `surgbench sweep merge DIR… --out DIR`.

use super::exec::{self, Shard};
use crate::output::{print_json, UserError};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Arguments of `surgbench sweep`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepSubcommand>,
    /// The sweep file (`sweeps/*.toml`).
    #[arg(required = true)]
    file: Option<PathBuf>,
    /// The result folder [default: results/<sweep file's stem>]; a shard writes into
    /// DIR/shard-I-of-N.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Runs at once [default: the cores available].
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Run shard I of N (0 ≤ I < N), a contiguous block of the run list. Without it, Slurm's
    /// SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT, or Kubernetes' JOB_COMPLETION_INDEX with
    /// --shards, choose the shard.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// The number of shards when JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) chooses the
    /// shard (the Job's completions); also SURGBENCH_SHARDS.
    #[arg(long, value_name = "N")]
    shards: Option<usize>,
    /// Continue the runs already in the result folder (after a kill, a Ctrl-C or a requeue).
    #[arg(long)]
    resume: bool,
    /// Record the first seed of every cell to DIR/rrd/cell-NNNN.rrd.
    #[arg(long)]
    record_first: bool,
    /// Rate of the recordings' decimated content (Hz).
    #[arg(long, default_value_t = crate::record::DEFAULT_RATE_HZ)]
    record_rate_hz: f64,
    /// Check the sweep file and print its cells; run nothing, write nothing.
    #[arg(long)]
    dry_run: bool,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand, Debug)]
enum SweepSubcommand {
    /// Merge the shards of one sweep into one result folder (the same files as an unsharded
    /// run); missing or overlapping runs, or shards of different sweeps, exit with code 2.
    Merge(MergeArgs),
}

/// Arguments of `surgbench sweep merge`.
#[derive(Args, Debug)]
struct MergeArgs {
    /// The shards' result folders.
    #[arg(required = true, num_args = 1..)]
    dirs: Vec<PathBuf>,
    /// The merged result folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// `I/N` as a shard.
fn parse_shard(s: &str) -> Result<Shard, UserError> {
    let bad = || {
        UserError::input(format!(
            "--shard = {s:?}: must be I/N with integers 0 ≤ I < N (e.g. 0/4)"
        ))
    };
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let index: usize = i.trim().parse().map_err(|_| bad())?;
    let count: usize = n.trim().parse().map_err(|_| bad())?;
    if count == 0 || index >= count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

/// The shard from `--shard`, else from the environment `env` (Slurm's array task, or
/// Kubernetes' completion index with `--shards`/`SURGBENCH_SHARDS`).
pub fn resolve_shard(
    shard: Option<&str>,
    shards: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Option<Shard>, UserError> {
    if let Some(s) = shard {
        return parse_shard(s).map(Some);
    }
    let int = |name: &str| -> Result<Option<usize>, UserError> {
        match env(name).filter(|v| !v.trim().is_empty()) {
            None => Ok(None),
            Some(v) => v.trim().parse().map(Some).map_err(|_| {
                UserError::input(format!("{name} = {v:?}: must be a non-negative integer"))
            }),
        }
    };
    if let Some(id) = int("SLURM_ARRAY_TASK_ID")? {
        let count = int("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
            UserError::input(
                "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: give --shard I/N",
            )
        })?;
        let min = int("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let step = int("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let index = id.checked_sub(min).map(|d| d / step);
        return match index {
            Some(index) if count > 0 && index < count => Ok(Some(Shard { index, count })),
            _ => Err(UserError::input(format!(
                "SLURM_ARRAY_TASK_ID = {id} (min {min}, step {step}) is not one of SLURM_ARRAY_TASK_COUNT = {count} tasks: submit the array as --array=0-{}",
                count.saturating_sub(1)
            ))),
        };
    }
    if let Some(index) = int("JOB_COMPLETION_INDEX")? {
        let count = match shards {
            Some(n) => Some(n),
            None => int("SURGBENCH_SHARDS")?,
        };
        let Some(count) = count else {
            return Err(UserError::input(
                "JOB_COMPLETION_INDEX is set: give the Job's completions with --shards N (or SURGBENCH_SHARDS)",
            ));
        };
        if count == 0 || index >= count {
            return Err(UserError::input(format!(
                "JOB_COMPLETION_INDEX = {index}: must be below --shards = {count}"
            )));
        }
        return Ok(Some(Shard { index, count }));
    }
    if let Some(n) = shards {
        return Err(UserError::input(format!(
            "--shards = {n} needs JOB_COMPLETION_INDEX (a Kubernetes Indexed Job); elsewhere give --shard I/{n}"
        )));
    }
    Ok(None)
}

/// Runs `surgbench sweep …`; `on_ctrl_c` makes Ctrl-C set `interrupt` (called only when runs
/// are about to start).
pub fn run(
    a: &SweepArgs,
    interrupt: &'static AtomicBool,
    on_ctrl_c: fn(),
) -> Result<(), UserError> {
    if let Some(SweepSubcommand::Merge(m)) = &a.merge {
        return run_merge(m);
    }
    let Some(file) = &a.file else {
        return Err(UserError::input(
            "sweep: give a sweep file (or `sweep merge`)",
        ));
    };
    let mut problems = Vec::new();
    if a.jobs == Some(0) {
        problems.push("--jobs = 0: must be at least 1".to_string());
    }
    if !(a.record_rate_hz.is_finite() && a.record_rate_hz > 0.0 && a.record_rate_hz <= 10_000.0) {
        problems.push(format!(
            "--record-rate-hz = {}: must be 0 < x ≤ 10000 Hz",
            a.record_rate_hz
        ));
    }
    let shard = resolve_shard(a.shard.as_deref(), a.shards, &|k| std::env::var(k).ok());
    if let Err(e) = &shard {
        problems.push(e.message.clone());
    }
    if !problems.is_empty() {
        return Err(UserError::input(problems.join("\n")));
    }
    let shard = shard?;
    let sw = super::def::load(file)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(file.file_stem().unwrap_or_default()));
    if a.dry_run {
        return dry_run(&sw, shard, &out, a.json);
    }
    on_ctrl_c();
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let o = exec::Options {
        out,
        jobs,
        shard,
        resume: a.resume,
        record_first: a.record_first,
        record_rate_hz: a.record_rate_hz,
        progress: !a.quiet,
        interrupt,
        plots: shard.is_none(),
    };
    let r = exec::run(&sw, &o)?;
    let Some(sum) = &r.summary else {
        eprintln!(
            "interrupted: {} of {} runs are in {}; `surgbench sweep {} --out {}{} --resume` continues",
            r.resumed + r.ran,
            r.runs,
            r.dir.join(super::lines::RUNS_FILE).display(),
            file.display(),
            o.out.display(),
            shard.map_or(String::new(), |s| format!(" --shard {}/{}", s.index, s.count)),
        );
        return Err(crate::run::interrupted_error());
    };
    if a.json {
        return print_json(sum);
    }
    crate::outln!(
        "sweep {}: {} runs ({} cells × {} seeds{}) in {:.1} s{}, {} diverged → {}",
        sw.name,
        r.runs,
        sw.cells.len(),
        sw.seeds.len(),
        shard.map_or(String::new(), |s| format!(
            ", shard {}/{}",
            s.index, s.count
        )),
        r.wall_s,
        if r.resumed > 0 {
            format!(" ({} resumed)", r.resumed)
        } else {
            String::new()
        },
        sum.diverged,
        r.dir.display()
    );
    crate::out!("{}", table(sum));
    Ok(())
}

/// The cells with their headline figures.
pub fn table(s: &super::summary::Summary) -> String {
    let fig = |c: &super::summary::CellSummary, k: &str| match c.metrics.get(k) {
        Some(st) => match st.ci95 {
            Some([lo, hi]) => format!("{:.3} [{lo:.3}, {hi:.3}]", st.mean),
            None => format!("{:.3}", st.mean),
        },
        None => "—".into(),
    };
    let label = |c: &super::summary::CellSummary| {
        if c.label.is_empty() {
            "(one cell)".to_string()
        } else {
            c.label.clone()
        }
    };
    let w = s
        .cells
        .iter()
        .map(|c| label(c).chars().count())
        .max()
        .unwrap_or(4)
        .max(4);
    let mut out = format!(
        "{:<w$} {:>5} {:>24} {:>24} {:>9} {:>9}\n",
        "cell", "n", "depth mm [95% CI]", "combined mm [95% CI]", "crossings", "p cross ≤"
    );
    for c in &s.cells {
        out.push_str(&format!(
            "{:<w$} {:>5} {:>24} {:>24} {:>9} {:>9}\n",
            label(c),
            c.ok,
            fig(c, "errors.depth_mm"),
            fig(c, "errors.combined_mm"),
            c.safety.crossings_total,
            c.safety
                .crossing_probability_upper95
                .map_or("—".into(), |p| format!("{p:.3}"))
        ));
    }
    out
}

fn dry_run(
    sw: &super::def::Sweep,
    shard: Option<Shard>,
    out: &Path,
    json: bool,
) -> Result<(), UserError> {
    let m = exec::manifest(sw, shard);
    if json {
        return print_json(&m);
    }
    let r = m.range();
    crate::outln!(
        "sweep {}: {} cells × {} seeds = {} runs{}; would write {}",
        sw.name,
        sw.cells.len(),
        sw.seeds.len(),
        sw.runs(),
        shard.map_or(String::new(), |s| format!(
            "; shard {}/{} takes runs {}–{}",
            s.index,
            s.count,
            r.start,
            r.end.saturating_sub(1)
        )),
        shard.map_or(out.to_path_buf(), |s| s.dir(out)).display()
    );
    for c in &sw.cells {
        crate::outln!("  cell {:>4}: {}", c.index, c.label);
    }
    Ok(())
}

fn run_merge(a: &MergeArgs) -> Result<(), UserError> {
    let r = super::merge::merge(&a.dirs, &a.out, true)?;
    if a.json {
        return print_json(&r.summary);
    }
    crate::outln!(
        "merged {} shards: {} runs{} → {}",
        r.shards,
        r.runs,
        if r.recordings > 0 {
            format!(", {} recordings", r.recordings)
        } else {
            String::new()
        },
        a.out.display()
    );
    crate::out!("{}", table(&r.summary));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shards_come_from_the_flag_slurm_or_kubernetes() {
        let none = env(&[]);
        assert_eq!(resolve_shard(None, None, &none).unwrap(), None);
        assert_eq!(
            resolve_shard(Some("1/3"), None, &none).unwrap(),
            Some(Shard { index: 1, count: 3 })
        );
        for bad in ["3/3", "1", "a/b", "0/0", "-1/2"] {
            assert_eq!(
                resolve_shard(Some(bad), None, &none).unwrap_err().code,
                2,
                "{bad}"
            );
        }
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ]);
        assert_eq!(
            resolve_shard(None, None, &slurm).unwrap(),
            Some(Shard { index: 1, count: 3 })
        );
        let slurm_bad = env(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ]);
        assert!(resolve_shard(None, None, &slurm_bad).is_err());
        let k8s = env(&[("JOB_COMPLETION_INDEX", "2")]);
        assert!(resolve_shard(None, None, &k8s).is_err());
        assert_eq!(
            resolve_shard(None, Some(4), &k8s).unwrap(),
            Some(Shard { index: 2, count: 4 })
        );
        let k8s_env = env(&[("JOB_COMPLETION_INDEX", "0"), ("SURGBENCH_SHARDS", "2")]);
        assert_eq!(
            resolve_shard(None, None, &k8s_env).unwrap(),
            Some(Shard { index: 0, count: 2 })
        );
        assert!(resolve_shard(None, Some(2), &none).is_err());
    }
}
