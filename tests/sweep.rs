//! `surgbench sweep`: shards merged equal the unsharded run byte for byte, a sweep killed with
//! `kill -9` resumes without a duplicate or a lost run, and bad sweep files and bad merges exit
//! with code 2, list every problem and write nothing.

mod common;
use common::{output_text, SHARD_VARS};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_surgbench");
const SMALL: &str = "tests/sweeps/small.toml";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("surgbench-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args).current_dir(repo());
    for v in SHARD_VARS {
        c.env_remove(v);
    }
    c
}

fn run(args: &[&str]) -> Output {
    cmd(args).output().expect("surgbench runs")
}

fn ok(args: &[&str]) -> Output {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", output_text(&o));
    o
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `d/NAME.toml`: a sweep of the paper's assisted scenario (by absolute path) with `rest`.
fn sweep_file(d: &Path, name: &str, rest: &str) -> PathBuf {
    let f = d.join(format!("{name}.toml"));
    let scenario = repo().join("scenarios/paper_assisted.toml");
    std::fs::write(&f, format!("scenario = {:?}\n{rest}", s(&scenario))).unwrap();
    f
}

/// The run indices of a runs.jsonl, in file order.
fn runs_of(p: &Path) -> Vec<usize> {
    String::from_utf8(read(p))
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["run"].as_u64().unwrap() as usize
        })
        .collect()
}

#[test]
fn sharded_and_merged_equals_unsharded_byte_for_byte() {
    let d = tmp("shards");
    let whole = d.join("whole");
    ok(&["sweep", SMALL, "--out", s(&whole), "--jobs", "2", "--quiet"]);
    let lines = runs_of(&whole.join("runs.jsonl"));
    assert_eq!(lines, (0..6).collect::<Vec<_>>(), "sorted, every run once");
    let summary: serde_json::Value =
        serde_json::from_slice(&read(&whole.join("summary.json"))).unwrap();
    assert_eq!(summary["cells"].as_array().unwrap().len(), 2);
    assert_eq!(summary["cells"][0]["metrics"]["errors.depth_mm"]["n"], 3);
    assert!(whole.join("plots").read_dir().unwrap().count() > 0);
    for n in [2usize, 3] {
        let out = d.join(format!("split{n}"));
        let mut shards = Vec::new();
        for i in 0..n {
            // Jobs differ between shards: the result must not depend on them.
            let jobs = if i % 2 == 0 { "1" } else { "2" };
            ok(&[
                "sweep",
                SMALL,
                "--out",
                s(&out),
                "--shard",
                &format!("{i}/{n}"),
                "--jobs",
                jobs,
                "--quiet",
            ]);
            shards.push(out.join(format!("shard-{i}-of-{n}")));
        }
        let merged = d.join(format!("merged{n}"));
        let mut args = vec!["sweep", "merge"];
        args.extend(shards.iter().map(|p| s(p)));
        args.extend(["--out", s(&merged)]);
        ok(&args);
        for f in ["runs.jsonl", "summary.json", "summary.csv", "sweep.json"] {
            assert!(
                read(&merged.join(f)) == read(&whole.join(f)),
                "{n} shards: merged {f} differs from the unsharded one"
            );
        }
    }
    // A shard taken from Slurm's or Kubernetes' variables is the same shard.
    let env_out = d.join("env");
    let o = cmd(&["sweep", SMALL, "--out", s(&env_out), "--quiet"])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", output_text(&o));
    assert_eq!(
        read(&env_out.join("shard-1-of-3/runs.jsonl")),
        read(&d.join("split3/shard-1-of-3/runs.jsonl"))
    );
    let o = cmd(&[
        "sweep",
        SMALL,
        "--out",
        s(&env_out),
        "--shards",
        "3",
        "--quiet",
    ])
    .env("JOB_COMPLETION_INDEX", "2")
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", output_text(&o));
    assert_eq!(
        read(&env_out.join("shard-2-of-3/runs.jsonl")),
        read(&d.join("split3/shard-2-of-3/runs.jsonl"))
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The refits of a result folder: (cell, the refit's JSON) per line of refits.jsonl.
fn refits_of(dir: &Path) -> Vec<(u64, String)> {
    String::from_utf8(read(&dir.join("refits.jsonl")))
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["cell"].as_u64().unwrap(), v["refit"].to_string())
        })
        .collect()
}

/// A sweep with `[refit]` (predict's): sharded by whole cells, so each cell is fitted in one
/// shard only; merged, the same files as unsharded; every run line carries its cell's fit; a
/// resumed sweep takes the fits already made instead of fitting again.
#[test]
fn a_refitting_sweep_fits_each_cell_once_and_shards_by_cells() {
    let d = tmp("refit");
    let f = sweep_file(
        &d,
        "refit",
        "seeds = 2\n[axes]\n\"operator.visual_delay_s\" = [0.1, 0.2, 0.3]\n[set]\nduration_s = 1.0\n[refit]\nseeds = 3\nrounds = 2\n",
    );
    let whole = d.join("whole");
    ok(&["sweep", s(&f), "--out", s(&whole), "--jobs", "2", "--quiet"]);
    let fits = refits_of(&whole);
    let mut cells: Vec<u64> = fits.iter().map(|(c, _)| *c).collect();
    cells.sort();
    assert_eq!(cells, vec![0, 1, 2], "one fit per cell");
    // Every line carries its cell's fit, and the cells' fits differ (their worlds do).
    let text = String::from_utf8(read(&whole.join("runs.jsonl"))).unwrap();
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let cell = v["cell"].as_u64().unwrap();
        let fit = &fits.iter().find(|(c, _)| *c == cell).unwrap().1;
        assert_eq!(&v["refit"].to_string(), fit, "run {}", v["run"]);
    }
    assert_ne!(fits[0].1, fits[1].1);
    // Three shards: a whole cell each (runs 0–1, 2–3, 4–5), each fitting its own cell only.
    let out = d.join("split");
    let mut shards = Vec::new();
    for i in 0..3 {
        ok(&[
            "sweep",
            s(&f),
            "--out",
            s(&out),
            "--shard",
            &format!("{i}/3"),
            "--quiet",
        ]);
        let dir = out.join(format!("shard-{i}-of-3"));
        assert_eq!(runs_of(&dir.join("runs.jsonl")), vec![2 * i, 2 * i + 1]);
        assert_eq!(
            refits_of(&dir).iter().map(|(c, _)| *c).collect::<Vec<_>>(),
            vec![i as u64]
        );
        shards.push(dir);
    }
    let merged = d.join("merged");
    let mut args = vec!["sweep", "merge"];
    args.extend(shards.iter().map(|p| s(p)));
    args.extend(["--out", s(&merged)]);
    ok(&args);
    for name in ["runs.jsonl", "summary.json"] {
        assert!(
            read(&merged.join(name)) == read(&whole.join(name)),
            "merged {name} differs from the unsharded one"
        );
    }
    // Resume after losing the last run: the fit of its cell is read back, not made again.
    let runs = whole.join("runs.jsonl");
    let kept: Vec<&str> = text.lines().take(5).collect();
    std::fs::write(&runs, kept.join("\n") + "\n").unwrap();
    ok(&["sweep", s(&f), "--out", s(&whole), "--resume", "--quiet"]);
    assert_eq!(refits_of(&whole).len(), 3, "the resumed sweep fitted again");
    assert_eq!(read(&runs), text.as_bytes(), "the resumed run differs");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_killed_mid_run_resumes_without_duplicates_or_losses() {
    let d = tmp("resume");
    let sweep = sweep_file(
        &d,
        "resume",
        "seeds = 6\n[axes]\n\"tracker.rate_hz\" = [20, 250]\n[set]\nduration_s = 1.0\n",
    );
    let whole = d.join("whole");
    ok(&[
        "sweep",
        s(&sweep),
        "--out",
        s(&whole),
        "--jobs",
        "2",
        "--quiet",
    ]);
    let out = d.join("killed");
    let runs = out.join("runs.jsonl");
    // Kill it with SIGKILL as soon as some runs are written, twice.
    for round in 0..2 {
        let mut args = vec![
            "sweep",
            s(&sweep),
            "--out",
            s(&out),
            "--jobs",
            "1",
            "--quiet",
        ];
        if round > 0 {
            args.push("--resume");
        }
        let mut child = cmd(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let before = std::fs::read(&runs).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count());
        let t0 = Instant::now();
        loop {
            let now = std::fs::read(&runs).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count());
            if now >= before + 2 || t0.elapsed() > Duration::from_secs(120) {
                break;
            }
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
    }
    let done = runs_of(&runs);
    assert!(done.len() < 12, "killed before the end: {done:?}");
    // A torn last line, as a kill in the middle of a write (or a power cut) would leave.
    let mut bytes = read(&runs);
    bytes.extend_from_slice(b"{\"run\":11,\"cell\":1,\"seed\":6,\"par");
    std::fs::write(&runs, bytes).unwrap();
    // Without --resume the folder is not overwritten.
    let o = run(&["sweep", s(&sweep), "--out", s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", output_text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = ok(&[
        "sweep",
        s(&sweep),
        "--out",
        s(&out),
        "--resume",
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("resumed"),
        "{}",
        output_text(&o)
    );
    assert_eq!(runs_of(&runs), (0..12).collect::<Vec<_>>());
    for f in ["runs.jsonl", "summary.json", "summary.csv"] {
        assert!(
            read(&out.join(f)) == read(&whole.join(f)),
            "resumed {f} differs"
        );
    }
    // Resuming a finished sweep runs nothing and changes nothing.
    ok(&["sweep", s(&sweep), "--out", s(&out), "--resume", "--quiet"]);
    assert!(read(&runs) == read(&whole.join("runs.jsonl")));
    // --resume into the folder of another sweep is refused.
    let other = d.join("other.toml");
    std::fs::write(
        &other,
        read(&sweep)
            .iter()
            .map(|&b| b as char)
            .collect::<String>()
            .replace("seeds = 6", "seeds = 5"),
    )
    .unwrap();
    let o = run(&["sweep", s(&other), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", output_text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("another sweep"),
        "{}",
        output_text(&o)
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// A sweep file that must be rejected: exit code 2, every expected fragment in the message,
/// and no output folder.
fn rejects(name: &str, body: &str, expect: &[&str]) {
    let d = tmp(&format!("bad-{name}"));
    let f = d.join(format!("{name}.toml"));
    let scenario = repo().join("scenarios/paper_assisted.toml");
    let teleop = repo().join("scenarios/teleop_haptic.toml");
    let body = body
        .replace(
            "@SCENARIO@",
            &format!("{:?}", scenario.display().to_string()),
        )
        .replace("@TELEOP@", &format!("{:?}", teleop.display().to_string()));
    std::fs::write(&f, &body).unwrap();
    let out = d.join("out");
    let o = run(&["sweep", s(&f), "--out", s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{name}: {}", output_text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    for e in expect {
        assert!(err.contains(e), "{name}: {e:?} not in:\n{err}");
    }
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert!(!out.exists(), "{name}: wrote {}", out.display());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_sweep_files_exit_2_listing_every_problem_and_write_nothing() {
    rejects("syntax", "scenario = @SCENARIO@\n[axes\n", &["syntax.toml"]);
    rejects("no-scenario", "seeds = 3\n", &["scenario = (missing)"]);
    rejects(
        "missing-scenario",
        "scenario = \"no_such.toml\"\n",
        &["scenario = \"no_such.toml\"", "does not exist"],
    );
    rejects(
        "unknown-top-level",
        "scenario = @SCENARIO@\nseed = 4\n",
        &["seed = 4: must be a known key"],
    );
    rejects(
        "bad-refit",
        "scenario = @SCENARIO@\n[refit]\nseeds = 1\nround = 3\n",
        &[
            "refit.seeds = 1: must be an integer 2 ≤ n ≤ 1000",
            "refit.round = 3: must be a known key (known: seeds, rounds)",
            "refit.rounds = (missing)",
        ],
    );
    rejects(
        "refit-and-drift",
        "scenario = @SCENARIO@\n[axes]\n\"operator.drift_rms_m\" = [[0.001, 0.001, 0.001]]\n[refit]\nseeds = 4\nrounds = 2\n",
        &["operator.drift_rms_m: not set by a sweep with [refit]"],
    );
    rejects(
        "refit-teleop",
        "scenario = @TELEOP@\n[refit]\nseeds = 4\nrounds = 2\n",
        &["refit: the scenario", "teleoperated"],
    );
    rejects(
        "unknown-axis-key",
        "scenario = @SCENARIO@\n[axes]\n\"tracker.rate\" = [20]\n",
        &["\"tracker.rate\"", "known in [tracker]", "tracker.rate_hz"],
    );
    rejects(
        "empty-axis",
        "scenario = @SCENARIO@\n[axes]\n\"tracker.rate_hz\" = []\n",
        &["axes.\"tracker.rate_hz\" = []: must be a non-empty array"],
    );
    rejects(
        "not-an-array",
        "scenario = @SCENARIO@\n[axes]\n\"tracker.rate_hz\" = 20\n",
        &["must be an array of values"],
    );
    rejects(
        "wrong-type",
        "scenario = @SCENARIO@\n[axes]\n\"tracker.rate_hz\" = [20, \"fast\"]\n",
        &["axes.\"tracker.rate_hz\"[1] = \"fast\": must be"],
    );
    rejects(
        "out-of-range",
        "scenario = @SCENARIO@\n[axes]\n\"tracker.rate_hz\" = [20, -5, 1e9]\n",
        &[
            "axes.\"tracker.rate_hz\"[1] = -5: must be 1 ≤ x ≤ 10000 Hz",
            "axes.\"tracker.rate_hz\"[2] = 1e9",
        ],
    );
    rejects(
        "seed-axis",
        "scenario = @SCENARIO@\n[axes]\nseed = [1, 2]\n",
        &["\"seed\" cannot be swept"],
    );
    rejects(
        "bad-seeds",
        "scenario = @SCENARIO@\nseeds = 0\n",
        &["seeds = 0: must be a count 1 ≤ n ≤ 10000"],
    );
    rejects(
        "repeated-seed",
        "scenario = @SCENARIO@\nseeds = [3, 4, 3]\n",
        &["seeds[2] = 3"],
    );
    rejects(
        "twice",
        "scenario = @SCENARIO@\n[axes]\n\"tracker.rate_hz\" = [20]\n[set]\n\"tracker.rate_hz\" = 30\n",
        &["\"tracker.rate_hz\" is set by another axis or setting"],
    );
    rejects(
        "linked-arity",
        "scenario = @SCENARIO@\n[axes]\n\"robot.r_mm, robot.R_mm, robot.L_mm\" = [[20, 38]]\n",
        &["must be an array of 3 values, one per linked key"],
    );
    rejects(
        "linked-setting-arity",
        "scenario = @SCENARIO@\n[set]\n\"robot.r_mm, robot.R_mm, robot.L_mm\" = [20, 38]\n",
        &["set.\"robot.r_mm, robot.R_mm, robot.L_mm\" = [20, 38]: must be an array of 3 values"],
    );
    rejects(
        "rule-of-another-key",
        "scenario = @SCENARIO@\n[axes]\n\"servo.rate_hz\" = [1000, 2000]\n",
        &["axes.\"servo.rate_hz\"[1] = 2000: must be ≤ physics.rate_hz = 1000"],
    );
    rejects(
        "geometry-that-cannot-close",
        "scenario = @SCENARIO@\n[axes]\n\"robot.r_mm, robot.R_mm, robot.L_mm\" = [[20, 38, 53], [20, 90, 53]]\n",
        &["axes.\"robot.r_mm, robot.R_mm, robot.L_mm\"[1] = [20, 90, 53]", "R − r < L"],
    );
    rejects(
        "cells-together",
        // (8 substeps: at the reduced chain's 2 the cell's 4.8e8 solver iterations are within
        // the bound.)
        "scenario = @SCENARIO@\n[set]\n\"physics.substeps\" = 8\n[axes]\n\"physics.rate_hz\" = [1000, 100000]\nduration_s = [10, 600]\n",
        &["cell 3 (physics.rate_hz = 100000, duration_s = 600)", "solver iterations"],
    );
    rejects(
        "teleop-out-of-reach",
        "scenario = @TELEOP@\n[axes]\n\"operator.start_offset_m\" = [[0.0, 0.0, 0.0], [0.02, 0.02, 0.02]]\n",
        &["axes.\"operator.start_offset_m\"[1]"],
    );
    // Several problems at once: every one listed.
    rejects(
        "many",
        "scenario = @SCENARIO@\nseeds = -1\nbogus = 1\n[axes]\n\"tracker.rate_hz\" = []\n\"no.such\" = [1]\n\"tracker.latency_s\" = [0.0, -1.0]\n",
        &[
            "seeds = -1",
            "bogus = 1",
            "axes.\"tracker.rate_hz\" = []",
            "axes.\"no.such\": \"no.such\" is not a scenario key",
            "axes.\"tracker.latency_s\"[1] = -1: must be 0 ≤ x ≤ 1 s",
        ],
    );
}

#[test]
fn bad_merges_exit_2_listing_every_problem_and_write_nothing() {
    let d = tmp("merges");
    let out = d.join("split");
    for i in 0..3 {
        ok(&[
            "sweep",
            SMALL,
            "--out",
            s(&out),
            "--shard",
            &format!("{i}/3"),
            "--quiet",
        ]);
    }
    let shard = |i: usize| out.join(format!("shard-{i}-of-3"));
    let rejects = |name: &str, dirs: &[PathBuf], expect: &[&str]| {
        let to = d.join(format!("merged-{name}"));
        let mut args = vec!["sweep".to_string(), "merge".to_string()];
        args.extend(dirs.iter().map(|p| s(p).to_string()));
        args.extend(["--out".to_string(), s(&to).to_string()]);
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", output_text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        for e in expect {
            assert!(err.contains(e), "{name}: {e:?} not in:\n{err}");
        }
        assert!(!to.exists(), "{name}: wrote {}", to.display());
    };
    rejects(
        "missing-shard",
        &[shard(0), shard(2)],
        &["2 of 6 runs are missing: runs 2–3 (cells 0–1)"],
    );
    rejects(
        "same-shard-twice",
        &[shard(0), shard(0), shard(1), shard(2)],
        &["given twice"],
    );
    // A copy of a shard: its runs are in two folders.
    let copy = d.join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    for f in ["runs.jsonl", "sweep.json"] {
        std::fs::copy(shard(1).join(f), copy.join(f)).unwrap();
    }
    rejects(
        "overlap",
        &[shard(0), shard(1), shard(2), copy.clone()],
        &["runs 2–3 are in more than one shard"],
    );
    // A shard of another sweep.
    let other_sweep = d.join("other.toml");
    std::fs::write(
        &other_sweep,
        std::fs::read_to_string(repo().join(SMALL))
            .unwrap()
            .replace("../../scenarios", s(&repo().join("scenarios")))
            .replace("[20, 250]", "[20, 120]"),
    )
    .unwrap();
    let other = d.join("other");
    ok(&[
        "sweep",
        s(&other_sweep),
        "--out",
        s(&other),
        "--shard",
        "2/3",
        "--quiet",
    ]);
    rejects(
        "other-sweep",
        &[shard(0), shard(1), other.join("shard-2-of-3")],
        &["a shard of another sweep", "runs are missing"],
    );
    // A shard cut short (a torn last line) and a folder that holds no shard.
    let torn = d.join("torn");
    std::fs::create_dir_all(&torn).unwrap();
    std::fs::copy(shard(2).join("sweep.json"), torn.join("sweep.json")).unwrap();
    let mut b = read(&shard(2).join("runs.jsonl"));
    b.truncate(b.len() - 10);
    std::fs::write(torn.join("runs.jsonl"), b).unwrap();
    rejects(
        "torn",
        &[shard(0), shard(1), torn],
        &["last line is torn", "--resume", "runs are missing"],
    );
    rejects(
        "not-a-shard",
        &[shard(0), d.join("nowhere")],
        &["nowhere", "cannot read the sweep manifest"],
    );
    // And the good merge still works.
    ok(&[
        "sweep",
        "merge",
        s(&shard(0)),
        s(&shard(1)),
        s(&shard(2)),
        "--out",
        s(&d.join("good")),
    ]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_crosses_designs_and_records_the_first_seed_of_each_cell() {
    let d = tmp("design");
    let sweep = sweep_file(
        &d,
        "design",
        "seeds = [7]\n[axes]\n\"robot.r_mm, robot.R_mm, robot.L_mm\" = [[20, 38, 53], [23, 40, 50]]\n[set]\nduration_s = 0.5\n",
    );
    let out = d.join("out");
    let cache = d.join("cache");
    let o = cmd(&[
        "sweep",
        s(&sweep),
        "--out",
        s(&out),
        "--record-first",
        "--quiet",
    ])
    .env("SURGBENCH_CACHE_DIR", &cache)
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", output_text(&o));
    for c in 0..2 {
        let rrd = out.join(format!("rrd/cell-{c:04}.rrd"));
        assert!(read(&rrd).len() > 1000, "{}", rrd.display());
    }
    // One cached model per geometry, the prototype's equal to the committed one, and one per
    // unit as built of each geometry (unit 1 of the default tolerance class).
    let (units, models): (Vec<PathBuf>, Vec<PathBuf>) = cache
        .join("models")
        .read_dir()
        .unwrap()
        .map(|e| e.unwrap().path())
        .partition(|p| p.to_string_lossy().contains("-unit1-"));
    assert_eq!(models.len(), 2, "{models:?}");
    assert_eq!(units.len(), 2, "{units:?}");
    let proto = models
        .iter()
        .find(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("handheld-r20-R38-L53-")
        })
        .expect("the prototype's folder");
    assert_eq!(
        read(&proto.join("handheld.urdf")),
        read(&repo().join("models/handheld/handheld.urdf"))
    );
    // The geometry changes the run: the two cells' metrics differ.
    let lines = String::from_utf8(read(&out.join("runs.jsonl"))).unwrap();
    let m: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["metrics"].clone())
        .collect();
    assert_ne!(m[0]["max_fk_error_mm"], m[1]["max_fk_error_mm"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn ctrl_c_lets_the_running_runs_finish_and_exits_130() {
    let d = tmp("ctrl-c");
    let sweep = sweep_file(
        &d,
        "ctrl-c",
        "seeds = 8\n[axes]\n\"tracker.rate_hz\" = [20, 250]\n[set]\nduration_s = 1.0\n",
    );
    let out = d.join("out");
    let runs = out.join("runs.jsonl");
    let child = cmd(&[
        "sweep",
        s(&sweep),
        "--out",
        s(&out),
        "--jobs",
        "2",
        "--quiet",
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let t0 = Instant::now();
    while std::fs::read(&runs).map_or(0, |b| b.len()) == 0
        && t0.elapsed() < Duration::from_secs(120)
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    let int = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(int.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    // Whole lines only, each run once, and fewer than all 16.
    let done = runs_of(&runs);
    let mut sorted = done.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), done.len(), "{done:?}");
    assert!(!done.is_empty() && done.len() < 16, "{done:?}");
    assert!(read(&runs).ends_with(b"\n"));
    assert!(
        !out.join("summary.json").exists(),
        "no summary of an unfinished sweep"
    );
    ok(&["sweep", s(&sweep), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(runs_of(&runs), (0..16).collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_fixed_geometry_in_set_names_the_robot_like_an_axis() {
    let d = tmp("set-geometry");
    let sweep = sweep_file(
        &d,
        "set-geometry",
        "seeds = 2\n[axes]\n\"tracker.rate_hz\" = [20, 60]\n[set]\n\"robot.r_mm, robot.R_mm, robot.L_mm\" = [23, 40, 50]\n",
    );
    let o = cmd(&["sweep", s(&sweep), "--dry-run", "--json"])
        .env("SURGBENCH_CACHE_DIR", d.join("cache"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", output_text(&o));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m["set"]["robot.R_mm"], 40);
    assert_eq!(m["cells"].as_array().unwrap().len(), 2);
    let _ = std::fs::remove_dir_all(&d);
}
