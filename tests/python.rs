//! The Python package (`python/`, issue 34) built and tested in the venv that
//! `.ci/python-venv.sh python` makes at `target/py-venv` (maturin, numpy, gymnasium, pytest;
//! pinned in `python/requirements-test.txt`).
//!
//! The test builds the package's wheel into that venv as a user would (`pip install ./python`,
//! here without build isolation so that the venv's maturin builds it, offline), in this
//! checkout's `target/` with the release profile this test command builds: only the bindings
//! crate compiles. Then pytest runs `python/tests` against this build's command line
//! (`SURGBENCH_BIN`): `run()` against `run --json`, `trace()` against `inspect`, Gymnasium's
//! `check_env`, determinism, and the built-in fixture as the policy against `run`.
//!
//! Without the venv the test skips with a note, unless `SURGBENCH_REQUIRE_TOOLS=1` (`.ci/run`).

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Instant;

#[test]
fn the_python_package_builds_and_its_tests_pass() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bin = root.join("target/py-venv/bin");
    if !bin.join("python").exists() {
        common::missing_tool(
            &bin.join("python").display().to_string(),
            "bash .ci/python-venv.sh python makes it from PyPI with python/requirements-test.txt",
        );
        return;
    }
    // The venv's maturin on PATH (pip's build backend calls it by name).
    let path = std::env::join_paths(std::iter::once(bin.clone()).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))
    .expect("PATH");
    let started = Instant::now();
    let mut pip = Command::new(bin.join("python"));
    // Without the variables Cargo gives a test process (its package's CARGO_MANIFEST_DIR,
    // CARGO_PKG_*, the build script's SURGBENCH_GIT_COMMIT): the build scripts of ring and of
    // this crate watch them, and would build ring, rerun and surgbench again for the wheel, and
    // once more for the next cargo test.
    for (k, _) in std::env::vars_os() {
        let k = k.to_string_lossy();
        let cargo_given = [
            "CARGO_MANIFEST_",
            "CARGO_PKG_",
            "CARGO_CRATE_",
            "CARGO_BIN_",
            "CARGO_PRIMARY_PACKAGE",
            "CARGO_TARGET_TMPDIR",
            "CARGO_RUSTC_CURRENT_DIR",
        ]
        .iter()
        .any(|p| k.starts_with(p));
        if cargo_given || k == "OUT_DIR" || k == "SURGBENCH_GIT_COMMIT" {
            pip.env_remove(&*k);
        }
    }
    let install = pip
        .current_dir(root)
        .env("PATH", &path)
        .args([
            "-m",
            "pip",
            "install",
            "--verbose",
            "--disable-pip-version-check",
            "--no-input",
            "--no-build-isolation",
            "--no-deps",
            "--force-reinstall",
            "./python",
        ])
        .output()
        .expect("pip runs");
    assert!(
        install.status.success(),
        "pip install ./python failed:\n{}\n{}",
        String::from_utf8_lossy(&install.stdout),
        String::from_utf8_lossy(&install.stderr)
    );
    // What the wheel's build compiled: PyO3 and the bindings at most. Anything else means
    // `-p surgbench-py` resolved a shared crate's features otherwise than this test build did
    // (a dev-dependency's features; see python/Cargo.toml), and a fresh clone's CI builds most
    // of the tree twice.
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&install.stdout),
        String::from_utf8_lossy(&install.stderr)
    );
    let compiled: Vec<&str> = log
        .lines()
        .filter_map(|l| l.trim().strip_prefix("Compiling "))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    eprintln!(
        "built and installed the wheel in {:.0} s, compiling: {}",
        started.elapsed().as_secs_f64(),
        if compiled.is_empty() {
            "nothing".to_string()
        } else {
            compiled.join(", ")
        }
    );
    let bindings = [
        "surgbench-py",
        "pyo3",
        "pyo3-ffi",
        "pyo3-build-config",
        "pyo3-macros",
        "pyo3-macros-backend",
        "indoc",
        "unindent",
        "memoffset",
        "target-lexicon",
        "heck",
    ];
    let others: Vec<&&str> = compiled.iter().filter(|c| !bindings.contains(c)).collect();
    assert!(
        others.is_empty(),
        "the wheel's build compiled {others:?} again: python/Cargo.toml must turn on the \
         features the root package's dev-dependencies turn on in shared crates (compare \
         `cargo tree -e features -p surgbench-py` with `cargo tree -e features,dev`)"
    );
    // From the root, so that the installed package (not python/surgbench) is imported.
    let out = Command::new(bin.join("python"))
        .current_dir(root)
        .env("PATH", &path)
        .env("SURGBENCH_BIN", env!("CARGO_BIN_EXE_surgbench"))
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "python/tests",
        ])
        .output()
        .expect("pytest runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "pytest python/tests failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every test file ran (a collection that silently found nothing would pass).
    assert!(stdout.contains(" passed"), "no tests ran:\n{stdout}");
    assert!(!stdout.contains(" skipped"), "a test skipped:\n{stdout}");
}
