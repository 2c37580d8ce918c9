//! Embeds the git commit of the build (`SURGBENCH_GIT_COMMIT`), which every line of a sweep's
//! `runs.jsonl` carries. Set the variable when building outside a git checkout.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn main() {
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
        println!("cargo:rerun-if-changed={}", dir.join("HEAD").display());
        // In a linked worktree the branches live in the common folder.
        let common = git(&["rev-parse", "--git-common-dir"]).map_or(dir.clone(), Into::into);
        println!(
            "cargo:rerun-if-changed={}",
            common.join("packed-refs").display()
        );
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={}", common.join(r).display());
        }
    }
}
