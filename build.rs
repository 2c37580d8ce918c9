//! Embeds the git commit of the build (`SURGBENCH_GIT_COMMIT`), which every line of a sweep's
//! `runs.jsonl` carries. Set the variable when building outside a git checkout.
//!
//! Lists the shipped scenarios and models for `src/builtin.rs` (`$OUT_DIR/builtin_files.rs`:
//! one `include_bytes!` a file, so that an installed binary carries them). Written here rather
//! than with the `include_dir` crate because its macro does not make Cargo rebuild when an
//! included file changes on stable Rust; `include_bytes!` and the folders' `rerun-if-changed`
//! do.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// Every file under `dir` (relative to the package), sorted, without hidden ones.
fn files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        {
            continue;
        }
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn builtin_files() {
    let root = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let mut list = Vec::new();
    for d in ["scenarios", "models"] {
        println!("cargo:rerun-if-changed={d}");
        files(&root.join(d), &mut list);
    }
    let mut code = String::from("pub static FILES: &[(&str, &[u8])] = &[\n");
    for p in &list {
        let rel = p
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        code.push_str(&format!(
            "    ({rel:?}, include_bytes!({:?})),\n",
            p.display().to_string()
        ));
    }
    code.push_str("];\n");
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("builtin_files.rs");
    std::fs::write(out, code).unwrap();
}

fn main() {
    builtin_files();
    println!("cargo:rerun-if-env-changed=SURGBENCH_GIT_COMMIT");
    let commit = std::env::var("SURGBENCH_GIT_COMMIT")
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| git(&["rev-parse", "HEAD"]))
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=SURGBENCH_GIT_COMMIT={commit}");
    // Build again when HEAD moves: HEAD itself, the branch it names, the packed refs.
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        let dir = std::path::PathBuf::from(dir);
        // In a linked worktree the branches live in the common folder. Only files that
        // exist: Cargo counts a missing one as changed, and would run this script (and build
        // the crate again) at every build of a checkout without packed refs.
        let common = git(&["rev-parse", "--git-common-dir"]).map_or(dir.clone(), Into::into);
        let branch = git(&["symbolic-ref", "-q", "HEAD"]).map(|r| common.join(r));
        for f in [
            Some(dir.join("HEAD")),
            Some(common.join("packed-refs")),
            branch,
        ]
        .into_iter()
        .flatten()
        .filter(|f| f.exists())
        {
            println!("cargo:rerun-if-changed={}", f.display());
        }
    }
}
