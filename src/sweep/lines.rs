//! `runs.jsonl`: one JSON line per run, appended whole by one writer, read back by an index of
//! (run, offset, length) so that sorting and merging never hold the lines in memory.

use crate::output::{temp_path, UserError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The file name of a result folder's runs.
pub const RUNS_FILE: &str = "runs.jsonl";

/// One run's line.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunLine {
    /// Run index in the sweep (cell × seeds + seed position).
    pub run: usize,
    /// The cell.
    pub cell: usize,
    /// The seed.
    pub seed: u64,
    /// The cell's axis values.
    pub params: BTreeMap<String, serde_json::Value>,
    /// `ok`, or `diverged` (the run stopped: see `error`).
    pub status: String,
    /// Why a diverged run stopped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Every metric of the run (`surgbench run --json`'s per-run figures).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<serde_json::Value>,
    /// The cell's refit of the operator's drift (a sweep with `[refit]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refit: Option<CellRefit>,
    /// SHA-256 of the cell's scenario text.
    pub scenario_hash: String,
    /// SHA-256 of the sweep file and its base scenario.
    pub sweep_hash: String,
    /// surgbench version.
    pub version: String,
    /// git commit of the build.
    pub commit: String,
}

/// A cell's refit of the operator's drift ([`crate::calibrate::fit_drift`]), as every run line
/// of the cell carries it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CellRefit {
    /// The refitted drift RMS (m), [X_s, Y_s, Z_s] (X_s kept): the cell's runs use it.
    pub drift_rms_m: [f64; 3],
    /// Its standard errors (m) from the last round's seeds.
    pub drift_rms_se_m: [f64; 3],
    /// The drift the cell's scenario gave, where the refit started (m).
    pub start_drift_rms_m: [f64; 3],
    /// The unassisted mean depth error at the refitted drift, as tracked (mm): where the refit
    /// landed (target 0.77).
    pub depth_mm: f64,
    /// The same, horizontal (target 1.08 mm).
    pub horizontal_mm: f64,
    /// Standard error of `depth_mm` (mm).
    pub depth_se_mm: f64,
    /// Standard error of `horizontal_mm` (mm).
    pub horizontal_se_mm: f64,
    /// Rounds and seeds per round.
    pub rounds: usize,
    /// Seeds per round, from `first_seed`.
    pub seeds: u32,
    /// First seed of every round.
    pub first_seed: u64,
}

/// Where one line sits in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Entry {
    /// Its run.
    pub run: usize,
    /// Which of the indexed files.
    pub file: usize,
    /// Byte offset.
    pub offset: u64,
    /// Length with the newline.
    pub len: u64,
}

#[derive(Debug)]
/// The lines of a file: the complete ones, and where a torn last line starts (a process killed
/// while writing it), if there is one.
pub struct Scan {
    /// Every complete line, in file order.
    pub entries: Vec<Entry>,
    /// The offset of an incomplete or unparsable last line.
    pub torn_at: Option<u64>,
}

/// The head of a line: enough to index it and check that it belongs to the sweep.
#[derive(Deserialize)]
struct Head {
    run: usize,
    sweep_hash: String,
}

/// Indexes `path` (file number `file`): every line must be a run line of sweep `hash`; only
/// the last may be torn.
pub fn scan(path: &Path, file: usize, hash: &str) -> Result<Scan, UserError> {
    let fail = |e: std::io::Error| UserError::failure(format!("{}: {e}", path.display()));
    let f = std::fs::File::open(path).map_err(fail)?;
    let mut r = BufReader::new(f);
    let mut entries = Vec::new();
    let mut offset = 0u64;
    let mut line = Vec::new();
    let mut n = 0usize;
    loop {
        line.clear();
        let len = r.read_until(b'\n', &mut line).map_err(fail)? as u64;
        if len == 0 {
            return Ok(Scan {
                entries,
                torn_at: None,
            });
        }
        n += 1;
        let complete = line.last() == Some(&b'\n');
        let head = serde_json::from_slice::<Head>(&line).ok();
        match head {
            Some(h) if complete => {
                if h.sweep_hash != hash {
                    return Err(UserError::input(format!(
                        "{}: line {n}: run {} comes from another sweep (sweep_hash {}, expected {hash})",
                        path.display(),
                        h.run,
                        h.sweep_hash
                    )));
                }
                entries.push(Entry {
                    run: h.run,
                    file,
                    offset,
                    len,
                })
            }
            _ => {
                // Only the last line may be torn.
                let mut rest = [0u8; 1];
                if r.read(&mut rest).map_err(fail)? == 0 {
                    return Ok(Scan {
                        entries,
                        torn_at: Some(offset),
                    });
                }
                return Err(UserError::input(format!(
                    "{}: line {n} is not a run line of a sweep (a damaged file?)",
                    path.display()
                )));
            }
        }
        offset += len;
    }
}

/// Writes the lines `entries` (in the given order) of `files` to `out`, atomically. Returns
/// where they now sit in `out` (file 0).
pub fn write_lines(
    files: &[PathBuf],
    entries: &[Entry],
    out: &Path,
) -> Result<Vec<Entry>, UserError> {
    let tmp = temp_path(out);
    let result = (|| -> std::io::Result<()> {
        let mut readers = files
            .iter()
            .map(std::fs::File::open)
            .collect::<std::io::Result<Vec<_>>>()?;
        let mut w = BufWriter::new(std::fs::File::create(&tmp)?);
        let mut buf = Vec::new();
        for e in entries {
            let f = &mut readers[e.file];
            f.seek(SeekFrom::Start(e.offset))?;
            buf.resize(e.len as usize, 0);
            f.read_exact(&mut buf)?;
            w.write_all(&buf)?;
        }
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, out)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        UserError::failure(format!("cannot write {}: {e}", out.display()))
    })?;
    let mut offset = 0;
    Ok(entries
        .iter()
        .map(|e| {
            let at = Entry {
                file: 0,
                offset,
                ..*e
            };
            offset += e.len;
            at
        })
        .collect())
}

/// Reads the line `e` of `files`.
pub fn read_line(readers: &mut [std::fs::File], e: &Entry) -> std::io::Result<RunLine> {
    let f = &mut readers[e.file];
    f.seek(SeekFrom::Start(e.offset))?;
    let mut buf = vec![0u8; e.len as usize];
    f.read_exact(&mut buf)?;
    serde_json::from_slice(&buf).map_err(std::io::Error::other)
}

/// `runs` as ranges `a–b, c, …` (at most `max` of them, then "…").
pub fn ranges(runs: &[usize], max: usize) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < runs.len() {
        let mut j = i;
        while j + 1 < runs.len() && runs[j + 1] == runs[j] + 1 {
            j += 1;
        }
        if out.len() == max {
            out.push("…".into());
            break;
        }
        out.push(if i == j {
            runs[i].to_string()
        } else {
            format!("{}–{}", runs[i], runs[j])
        });
        i = j + 1;
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_compress() {
        assert_eq!(ranges(&[0, 1, 2, 5, 7, 8], 10), "0–2, 5, 7–8");
        assert_eq!(ranges(&[0, 2, 4], 2), "0, 2, …");
        assert_eq!(ranges(&[], 3), "");
    }

    #[test]
    fn a_torn_last_line_is_found_and_a_torn_middle_is_an_error() {
        let dir = std::env::temp_dir().join(format!("surgbench-lines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("runs.jsonl");
        let good = "{\"run\":0,\"sweep_hash\":\"h\"}\n{\"run\":1,\"sweep_hash\":\"h\"}\n";
        std::fs::write(&p, format!("{good}{{\"run\":2,\"swe")).unwrap();
        let s = scan(&p, 0, "h").unwrap();
        assert_eq!(s.entries.len(), 2);
        assert_eq!(s.torn_at, Some(good.len() as u64));
        std::fs::write(&p, format!("{{\"run\":2,\"swe\n{good}")).unwrap();
        assert!(scan(&p, 0, "h").is_err());
        std::fs::write(&p, good).unwrap();
        assert_eq!(scan(&p, 0, "other").unwrap_err().code, 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
