//! `surgbench sweep merge DIR… --out DIR`: the shards of one sweep into the folder an unsharded
//! run would have written (the same `runs.jsonl`, sorted by run, the same summary and plots).
//! Shards of different sweeps, missing runs, runs in two shards and unfinished shards are
//! reported together (exit code 2), and then nothing is written.

use super::lines::{ranges, scan, Entry, RUNS_FILE};
use super::summary::{self, Manifest};
use crate::output::UserError;
use std::path::{Path, PathBuf};

/// What a merge wrote.
#[derive(Debug)]
pub struct Merged {
    /// Runs in the merged folder.
    pub runs: usize,
    /// Shard folders read.
    pub shards: usize,
    /// Recordings copied.
    pub recordings: usize,
    /// The summary.
    pub summary: summary::Summary,
}

/// Merges the result folders `dirs` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path, plots: bool) -> Result<Merged, UserError> {
    let mut bad: Vec<String> = Vec::new();
    if dirs.is_empty() {
        return Err(UserError::input("sweep merge: no folder to merge given"));
    }
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    let mut manifests: Vec<Option<Manifest>> = Vec::new();
    for d in dirs {
        if same(d, out) {
            bad.push(format!(
                "{}: is the --out folder; merge shards into another folder",
                d.display()
            ));
        }
        match Manifest::read(d) {
            Ok(m) => manifests.push(Some(m)),
            Err(e) => {
                bad.push(e.message);
                manifests.push(None);
            }
        }
    }
    for (i, d) in dirs.iter().enumerate() {
        for (j, e) in dirs.iter().enumerate().skip(i + 1) {
            if same(d, e) {
                bad.push(format!(
                    "{}: given twice (as {})",
                    d.display(),
                    dirs[j].display()
                ));
            }
        }
    }
    let first = manifests.iter().flatten().next().cloned();
    let Some(m0) = first else {
        return Err(UserError::input(bad.join("\n")));
    };
    // Shards of another sweep are reported, and the rest is checked without them.
    for (d, slot) in dirs.iter().zip(manifests.iter_mut()) {
        if let Some(m) = slot {
            if m.sweep_hash != m0.sweep_hash {
                bad.push(format!(
                    "{}: a shard of another sweep ({} {}) than {} ({} {})",
                    d.display(),
                    m.sweep,
                    m.sweep_hash,
                    dirs[0].display(),
                    m0.sweep,
                    m0.sweep_hash
                ));
                *slot = None;
            }
        }
    }
    let files: Vec<PathBuf> = dirs.iter().map(|d| d.join(RUNS_FILE)).collect();
    let mut entries: Vec<Entry> = Vec::new();
    for (i, (f, m)) in files.iter().zip(&manifests).enumerate() {
        let Some(m) = m else { continue };
        if !f.exists() {
            bad.push(format!("{}: missing (the shard never ran?)", f.display()));
            continue;
        }
        match scan(f, i, &m0.sweep_hash) {
            Ok(s) => {
                if s.torn_at.is_some() {
                    bad.push(format!(
                        "{}: its last line is torn: the shard was stopped; `surgbench sweep … --resume` finishes it",
                        f.display()
                    ));
                }
                let range = m.range();
                let outside: Vec<usize> = s
                    .entries
                    .iter()
                    .map(|e| e.run)
                    .filter(|r| !range.contains(r))
                    .collect();
                if !outside.is_empty() {
                    bad.push(format!(
                        "{}: runs {} lie outside its shard's runs {}–{}",
                        f.display(),
                        ranges(&outside, 10),
                        range.start,
                        range.end.saturating_sub(1)
                    ));
                }
                entries.extend(s.entries);
            }
            Err(e) => bad.push(e.message),
        }
    }
    entries.sort();
    let mut overlapping: Vec<usize> = Vec::new();
    for w in entries.windows(2) {
        if w[0].run == w[1].run && overlapping.last() != Some(&w[0].run) {
            overlapping.push(w[0].run);
        }
    }
    if !overlapping.is_empty() {
        bad.push(format!(
            "runs {} are in more than one shard (merge each shard once)",
            ranges(&overlapping, 10)
        ));
    }
    entries.dedup_by_key(|e| e.run);
    let mut missing: Vec<usize> = Vec::new();
    let mut have = entries.iter().map(|e| e.run).peekable();
    for r in 0..m0.runs {
        if have.peek() == Some(&r) {
            have.next();
        } else {
            missing.push(r);
        }
    }
    if !missing.is_empty() {
        let per = m0.seeds.len().max(1);
        let cells: Vec<usize> = {
            let mut c: Vec<usize> = missing.iter().map(|r| r / per).collect();
            c.dedup();
            c
        };
        bad.push(format!(
            "{} of {} runs are missing: runs {} (cells {}); merge every shard, or finish them with --resume",
            missing.len(),
            m0.runs,
            ranges(&missing, 10),
            ranges(&cells, 10)
        ));
    }
    if let Ok(old) = Manifest::read(out) {
        if old.sweep_hash != m0.sweep_hash && out.join(RUNS_FILE).exists() {
            bad.push(format!(
                "{}: holds the runs of another sweep ({} {}); merge into another folder",
                out.display(),
                old.sweep,
                old.sweep_hash
            ));
        }
    }
    if !bad.is_empty() {
        return Err(UserError::input(bad.join("\n")));
    }
    let mut m = m0.clone();
    m.shard = None;
    std::fs::create_dir_all(out)
        .map_err(|e| UserError::failure(format!("cannot create {}: {e}", out.display())))?;
    m.write(out)?;
    let sum = super::exec::write_results(out, &m, &files, &entries, plots)?;
    let mut recordings = 0;
    for d in dirs {
        let Ok(rd) = std::fs::read_dir(d.join("rrd")) else {
            continue;
        };
        for f in rd.flatten() {
            let p = f.path();
            if p.extension().is_some_and(|e| e == "rrd") {
                let to = out.join("rrd").join(f.file_name());
                crate::output::ensure_parent(&to)?;
                let tmp = crate::output::temp_path(&to);
                std::fs::copy(&p, &tmp)
                    .and_then(|_| std::fs::rename(&tmp, &to))
                    .map_err(|e| {
                        let _ = std::fs::remove_file(&tmp);
                        UserError::failure(format!("cannot copy {}: {e}", p.display()))
                    })?;
                recordings += 1;
            }
        }
    }
    Ok(Merged {
        runs: entries.len(),
        shards: dirs.len(),
        recordings,
        summary: sum,
    })
}
