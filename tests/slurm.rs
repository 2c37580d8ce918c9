//! A sweep as a real Slurm job array: `.ci/slurm-cluster.sh` starts a single-node cluster
//! (munged, slurmctld, slurmd; all state in a temporary folder), `deploy/slurm/sweep.sbatch`
//! submits `tests/sweeps/small.toml` as 3 shards (at most 2 at a time) and a merge job chained
//! after them, and the merged result must equal an unsharded run of the same sweep byte for
//! byte; the same for `tests/sweeps/refit.toml`, a sweep that refits each cell's operator drift
//! (`predict`'s kind), sharded by whole cells. Skips with a note when Slurm is not installed (`.ci/run` installs slurm-wlm and munge).

mod common;
use common::{output_text, SHARD_VARS};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const SWEEP: &str = "tests/sweeps/small.toml";
/// A sweep with `[refit]` (predict's kind): it shards by whole cells, each fitted in one task.
const REFIT_SWEEP: &str = "tests/sweeps/refit.toml";
const SHARDS: usize = 3;
const THROTTLE: usize = 2;
/// How long the array and the merge may take together.
const TIMEOUT: Duration = Duration::from_secs(300);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `name` is an executable file on PATH or in the sbin folders that hold Slurm's daemons.
fn installed(name: &str) -> bool {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/sbin", "/usr/local/sbin"].map(PathBuf::from))
        .any(|d| d.join(name).is_file())
}

fn cluster_script(action: &str, dir: &Path) -> Output {
    Command::new("bash")
        .arg(repo().join(".ci/slurm-cluster.sh"))
        .arg(action)
        .arg(dir)
        .output()
        .expect("bash runs")
}

/// The running test cluster; dropping it stops the daemons (also when an assertion fails).
struct Cluster {
    dir: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let o = cluster_script("stop", &self.dir);
        if !o.status.success() {
            eprintln!(
                "slurm-cluster.sh stop {} failed:\n{}",
                self.dir.display(),
                output_text(&o)
            );
        }
        if std::thread::panicking() {
            eprintln!(
                "note: the Slurm test's folder is kept: {}",
                self.dir.display()
            );
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// `KEY=VALUE` lines of the file `slurm-cluster.sh start` writes; `#` lines are comments.
fn read_env(path: &Path) -> Vec<(String, String)> {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let l = l.strip_prefix("export ").unwrap_or(l);
            let (k, v) = l
                .split_once('=')
                .unwrap_or_else(|| panic!("{}: {l}", path.display()));
            (k.to_string(), v.to_string())
        })
        .collect()
}

/// A Slurm client command against the test cluster.
fn slurm(env: &[(String, String)], program: &str, args: &[&str]) -> Output {
    Command::new(program)
        .args(args)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"))
}

/// The job logs (OUT/logs/) and the daemons' logs, for a failure message.
fn logs(cluster_dir: &Path, out: &Path) -> String {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("logs"))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    for name in ["slurmctld.log", "slurmd.log", "munged.log"] {
        files.push(cluster_dir.join("log").join(name));
    }
    let mut s = String::new();
    for f in files {
        let body = std::fs::read_to_string(&f).unwrap_or_else(|e| format!("({e})\n"));
        let lines: Vec<&str> = body.lines().collect();
        let tail = &lines[lines.len().saturating_sub(40)..];
        s += &format!(
            "==== {} (last {} lines)\n{}\n",
            f.display(),
            tail.len(),
            tail.join("\n")
        );
    }
    s
}

/// The fields of `scontrol -o show job` lines that tell how each job ended, one line a job.
fn job_states(scontrol: &str) -> String {
    let keep = [
        "JobId=",
        "ArrayTaskId=",
        "JobState=",
        "Reason=",
        "ExitCode=",
        "StdOut=",
    ];
    scontrol
        .lines()
        .map(|l| {
            l.split_whitespace()
                .filter(|w| keep.iter().any(|k| w.starts_with(k)))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The two files hold the same bytes; otherwise the first line that differs is shown.
fn assert_same_file(merged: &Path, unsharded: &Path) {
    let read = |p: &Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let (a, b) = (read(merged), read(unsharded));
    if a == b {
        return;
    }
    let (sa, sb) = (String::from_utf8_lossy(&a), String::from_utf8_lossy(&b));
    let (la, lb): (Vec<&str>, Vec<&str>) = (sa.lines().collect(), sb.lines().collect());
    let i = (0..la.len().max(lb.len()))
        .find(|&i| la.get(i) != lb.get(i))
        .unwrap_or(0);
    panic!(
        "{} ({} bytes, {} lines) differs from {} ({} bytes, {} lines); first at line {}:\n  merged:    {}\n  unsharded: {}",
        merged.display(),
        a.len(),
        la.len(),
        unsharded.display(),
        b.len(),
        lb.len(),
        i + 1,
        la.get(i).unwrap_or(&"(none)"),
        lb.get(i).unwrap_or(&"(none)"),
    );
}

#[test]
fn a_sweep_as_a_slurm_job_array_merges_to_the_unsharded_result() {
    let missing: Vec<&str> = ["slurmctld", "slurmd", "munged", "sbatch"]
        .into_iter()
        .filter(|t| !installed(t))
        .collect();
    if !missing.is_empty() {
        common::missing_tool(
            &format!("Slurm ({})", missing.join(", ")),
            "apt-get install slurm-wlm munge",
        );
        return;
    }

    let dir = std::env::temp_dir().join(format!("surgbench-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // From here on the guard stops whatever `start` got running, whatever happens.
    let cluster = Cluster { dir: dir.clone() };
    let t = Instant::now();
    let o = cluster_script("start", &cluster.dir);
    assert!(
        o.status.success(),
        "slurm-cluster.sh start failed:\n{}",
        output_text(&o)
    );
    eprintln!(
        "slurm cluster started in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    let env = read_env(&dir.join("env"));
    assert!(
        env.iter().any(|(k, _)| k == "SLURM_CONF"),
        "{}/env names no SLURM_CONF",
        dir.display()
    );
    for (tag, file) in [("small", SWEEP), ("refit", REFIT_SWEEP)] {
        let sweep = repo().join(file);
        assert!(sweep.is_file(), "{} is missing", sweep.display());
        array_equals_unsharded(&env, &dir, &sweep, tag);
    }
    drop(cluster);
}

/// Submits `sweep` as the job array and the merge job, waits for them, and checks the merged
/// result against an unsharded run of the same sweep, byte for byte (folders `TAG-sharded` and
/// `TAG-unsharded` in `dir`).
fn array_equals_unsharded(env: &[(String, String)], dir: &Path, sweep: &Path, tag: &str) {
    let bin = env!("CARGO_BIN_EXE_surgbench");
    let cache = dir.join("cache");

    // Submit: the job array and the merge job, the ids on the last line.
    let out = dir.join(format!("{tag}-sharded"));
    let mut submit = Command::new("bash");
    submit
        .arg(repo().join("deploy/slurm/sweep.sbatch"))
        .current_dir(repo())
        .envs(env.iter().map(|(k, v)| (k, v)))
        .env("SWEEP", sweep)
        .env("OUT", &out)
        .env("SHARDS", SHARDS.to_string())
        .env("THROTTLE", THROTTLE.to_string())
        .env("CPUS_PER_TASK", "1")
        .env("SURGBENCH", bin)
        .env("SURGBENCH_CACHE_DIR", &cache);
    for v in SHARD_VARS {
        submit.env_remove(v);
    }
    let t = Instant::now();
    let o = submit.output().expect("bash runs");
    assert!(
        o.status.success(),
        "sweep.sbatch did not submit:\n{}",
        output_text(&o)
    );
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let ids = stdout
        .lines()
        .rev()
        .find(|l| l.starts_with("array="))
        .unwrap_or_else(|| panic!("no `array=… merge=…` line:\n{}", output_text(&o)));
    let id = |key: &str| -> String {
        ids.split_whitespace()
            .find_map(|w| w.strip_prefix(key))
            .filter(|v| !v.is_empty() && v.bytes().all(|b| b.is_ascii_digit()))
            .unwrap_or_else(|| panic!("no job id {key}… in {ids:?}"))
            .to_string()
    };
    let (array, merge) = (id("array="), id("merge="));

    // Wait until neither the array nor the merge is queued or running.
    let jobs = format!("{array},{merge}");
    loop {
        let q = slurm(env, "squeue", &["-h", "-o", "%i %T %r", "-j", &jobs]);
        let (qout, qerr) = (
            String::from_utf8_lossy(&q.stdout).into_owned(),
            String::from_utf8_lossy(&q.stderr).into_owned(),
        );
        // Done: nothing listed (or the jobs already purged: "Invalid job id specified").
        if (q.status.success() && qout.trim().is_empty()) || qerr.contains("Invalid job id") {
            break;
        }
        assert!(
            t.elapsed() < TIMEOUT,
            "the sweep's jobs (array {array}, merge {merge}) are not done after {} s; squeue:\n{qout}{qerr}\n{}",
            TIMEOUT.as_secs(),
            logs(dir, &out)
        );
        std::thread::sleep(Duration::from_secs(1));
    }
    eprintln!("array and merge done in {:.1} s", t.elapsed().as_secs_f64());

    // Every task and the merge completed with exit code 0; the array ran throttled.
    let tasks = slurm(env, "scontrol", &["-o", "show", "job", &array]);
    let tasks_text = String::from_utf8_lossy(&tasks.stdout).into_owned();
    let task_lines: Vec<&str> = tasks_text
        .lines()
        .filter(|l| l.contains("JobId="))
        .collect();
    assert!(
        task_lines.len() == SHARDS
            && task_lines
                .iter()
                .all(|l| l.contains("JobState=COMPLETED") && l.contains(" ExitCode=0:0")),
        "not all {SHARDS} array tasks completed:\n{}{}\n{}",
        job_states(&tasks_text),
        String::from_utf8_lossy(&tasks.stderr),
        logs(dir, &out)
    );
    assert!(
        task_lines
            .iter()
            .all(|l| l.contains(&format!("ArrayTaskThrottle={THROTTLE}"))),
        "the array is not throttled to {THROTTLE}:\n{}",
        job_states(&tasks_text)
    );
    let m = slurm(env, "scontrol", &["-o", "show", "job", &merge]);
    let m_text = String::from_utf8_lossy(&m.stdout).into_owned();
    assert!(
        m_text.contains("JobState=COMPLETED") && m_text.contains(" ExitCode=0:0"),
        "the merge job {merge} did not complete:\n{}{}\n{}",
        job_states(&m_text),
        String::from_utf8_lossy(&m.stderr),
        logs(dir, &out)
    );
    for i in 0..SHARDS {
        let shard = out.join(format!("shard-{i}-of-{SHARDS}"));
        assert!(
            shard.join("runs.jsonl").is_file(),
            "{}/runs.jsonl is missing\n{}",
            shard.display(),
            logs(dir, &out)
        );
    }

    // The same sweep in one process.
    let other = dir.join(format!("{tag}-unsharded"));
    let mut run = Command::new(bin);
    run.arg("sweep")
        .arg(sweep)
        .arg("--out")
        .arg(&other)
        .args(["--jobs", "2"])
        .current_dir(repo())
        .env("SURGBENCH_CACHE_DIR", &cache);
    for v in SHARD_VARS {
        run.env_remove(v);
    }
    let o = run.output().expect("the binary runs");
    assert!(
        o.status.success(),
        "the unsharded sweep failed:\n{}",
        output_text(&o)
    );

    let runs = std::fs::read_to_string(out.join("runs.jsonl")).unwrap_or_default();
    assert!(
        !runs.trim().is_empty(),
        "the merged runs.jsonl is empty\n{}",
        logs(dir, &out)
    );
    assert_same_file(&out.join("runs.jsonl"), &other.join("runs.jsonl"));
    assert_same_file(&out.join("summary.json"), &other.join("summary.json"));
}
