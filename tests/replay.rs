//! Replaying a recorded hand trajectory (CSV) instead of the operator model.

use std::path::{Path, PathBuf};
use std::process::Command;
use surgbench::compile;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("surgbench-replay-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A copy of paper_assisted.toml with absolute model paths, `kind` and a replay file.
fn scenario_with_replay(d: &Path, kind: &str, csv: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/paper_assisted.toml"))
        .unwrap()
        .replace("\"../models", &format!("\"{}/models", root.display()))
        .replace("kind = \"virtual_fixture\"", &format!("kind = \"{kind}\""))
        .replace("duration_s = 10.0", "duration_s = 4.0")
        .replace("repeats = 5", "repeats = 1")
        // The ideal world: the fixture's removal of the hand's offset, without the registration
        // errors of a real experiment on top.
        .replace(
            "[robot]",
            "hand_replay = \"hand.csv\"\nworld = \"ideal\"\n\n[robot]",
        );
    std::fs::write(d.join("hand.csv"), csv).unwrap();
    let f = d.join(format!("{kind}.toml"));
    std::fs::write(&f, text).unwrap();
    f
}

/// 2 mm/s along the path, held 0.5 mm to the side of it.
fn offset_line() -> String {
    let mut s = String::from("t_s,x_mm,y_mm,z_mm\n");
    for k in 0..=100 {
        let t = k as f64 * 0.1;
        s += &format!("{t},{},{},{}\n", 2.0 * t, 0.5, 0.0);
    }
    s
}

#[test]
fn a_replayed_offset_shows_unassisted_and_is_removed_assisted() {
    let d = dir();
    let locked = compile::load(&scenario_with_replay(&d, "locked", &offset_line())).unwrap();
    let fixture =
        compile::load(&scenario_with_replay(&d, "virtual_fixture", &offset_line())).unwrap();
    let u = surgbench::run::run_once(&surgbench::run::Model::compile(&locked).unwrap(), 1).unwrap();
    let a =
        surgbench::run::run_once(&surgbench::run::Model::compile(&fixture).unwrap(), 1).unwrap();
    // Unassisted, the burr follows the hand: 0.5 mm off to the side, plus what the walking
    // friction (0.3 × the 1.6 N feed force, across the path) pushes the handle aside against
    // the groove's walls.
    assert!(
        u.errors.horizontal_mm > 0.45 && u.errors.horizontal_mm < 0.8,
        "unassisted horizontal {} mm",
        u.errors.horizontal_mm
    );
    // Assisted, the fixture removes the offset.
    assert!(
        a.errors.combined_mm < 0.2,
        "assisted combined {} mm",
        a.errors.combined_mm
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_malformed_replay_file_is_an_input_error_naming_file_and_line() {
    let d = dir().join("bad");
    std::fs::create_dir_all(&d).unwrap();
    let f = scenario_with_replay(&d, "locked", "t_s,x_mm,y_mm,z_mm\n0,0,0,0\n0.1,abc,0,0\n");
    let o = Command::new(env!("CARGO_BIN_EXE_surgbench"))
        .args(["run", f.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("hand_replay") && err.contains("hand.csv"),
        "{err}"
    );
    assert!(err.contains('3'), "names the line: {err}");
    assert!(o.stdout.is_empty());
    std::fs::remove_dir_all(&d).ok();
}

/// A hand that turns back after 2 mm and holds still 3 mm before the path's start: most of the
/// run's steps lie outside the path's span, and the run says its path errors rest on too few
/// samples.
#[test]
fn a_hand_that_leaves_the_path_span_flags_its_errors() {
    // A folder of its own: the other tests of this file remove theirs.
    let d = std::env::temp_dir().join(format!("surgbench-replay-short-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    // 0.5 s along the path, then back to 3 mm before Q₁ and held there. (The burr trails the
    // hand by the cutting force over the grip: about 1.6 N over 1000 N/m in fresh bone.)
    let mut csv = String::from("t_s,x_mm,y_mm,z_mm\n");
    for k in 0..=40 {
        let t = k as f64 * 0.1;
        let x = if t <= 0.5 {
            2.0 * t
        } else {
            (1.0 - 5.0 * (t - 0.5)).max(-3.0)
        };
        csv += &format!("{t},{x},0,0\n");
    }
    let f = scenario_with_replay(&d, "locked", &csv);
    let s = compile::load(&f).unwrap();
    let r = surgbench::run::run_once(&surgbench::run::Model::compile(&s).unwrap(), 1).unwrap();
    assert_eq!(r.samples.path_expected, r.samples.steps, "{:?}", r.samples);
    assert!(r.samples.short, "{:?}", r.samples);
    assert!(r.samples.path < r.samples.steps / 2, "{:?}", r.samples);
    // The shipped replay of a whole pass is not flagged.
    let d2 = d.join("whole");
    std::fs::create_dir_all(&d2).unwrap();
    let whole = compile::load(&scenario_with_replay(&d2, "locked", &offset_line())).unwrap();
    let w = surgbench::run::run_once(&surgbench::run::Model::compile(&whole).unwrap(), 1).unwrap();
    assert!(!w.samples.short, "{:?}", w.samples);
    // The text report says so.
    let o = Command::new(env!("CARGO_BIN_EXE_surgbench"))
        .args(["run".as_ref(), f.as_os_str(), "--quiet".as_ref()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("FLAGGED: "), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}
