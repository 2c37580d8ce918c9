//! The shipped models checked by the tools researchers cross-check with (issue 14):
//! `tests/interop/check.py` in the virtual environment `.ci/python-venv.sh interop` makes at
//! `target/interop-venv` (Pinocchio 4.1, MuJoCo 4.1, yourdfpy, colcon; pinned in
//! `tests/interop/requirements.txt`). What the script checks is in its docstring.
//!
//! Without that venv the test skips with a note, unless `SURGBENCH_REQUIRE_INTEROP=1` (set by
//! `.ci/run`), where a missing venv fails it: CI must not pass without running the tools.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn the_tools_read_the_models_as_the_bench_does() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let python = root.join("target/interop-venv/bin/python");
    if !python.exists() {
        let msg = format!(
            "{} is missing (bash .ci/python-venv.sh interop makes it)",
            python.display()
        );
        if std::env::var_os("SURGBENCH_REQUIRE_INTEROP").is_some_and(|v| v == "1") {
            panic!("{msg}");
        }
        println!("note: {msg}; skipped");
        return;
    }
    let out = Command::new(&python)
        .current_dir(&root)
        .arg("tests/interop/check.py")
        .args(["--bench", env!("CARGO_BIN_EXE_surgbench")])
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "the interop check failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("all interop checks passed"));
    // Every kind of check ran (a script that silently skipped one would not print these).
    for what in [
        "pinocchio FK models/ros2/surgbench_description/urdf/handheld.urdf",
        "yourdfpy FK models/ros2/surgbench_description/urdf/master.urdf",
        "mujoco FK models/handheld/handheld.xml",
        "mujoco total mass of models/master/master.xml",
        "0 contacts at the home pose",
        "loop residual after 3 s settling",
        "colcon list finds the ROS 2 package",
    ] {
        assert!(stdout.contains(what), "no line '{what}' in:\n{stdout}");
    }
}
