//! A laminectomy plan (`path.plan`, issue 33): the path is a polyline over the lamina, the
//! operator moves the handle along it, the virtual fixture projects onto its nearest segment,
//! and the errors are measured in the local frame of that segment.

mod common;

use common::load;
use nalgebra::Point3;
use std::process::Command;
use surgbench::run;

/// The distance from `p` to the polyline `pts`, and whether its nearest point lies inside a
/// segment (not at a corner or an end), by brute force over the segments.
fn distance_to(pts: &[Point3<f64>], p: &Point3<f64>) -> (f64, bool) {
    let mut best = (f64::INFINITY, false);
    for w in pts.windows(2) {
        let d = w[1] - w[0];
        let t = (p - w[0]).dot(&d) / d.norm_squared();
        let q = w[0] + d * t.clamp(0.0, 1.0);
        let dist = (p - q).norm();
        if dist < best.0 {
            best = (dist, (1e-6..1.0 - 1e-6).contains(&t));
        }
    }
    best
}

#[test]
fn a_plan_run_follows_the_polyline_and_measures_in_its_local_frame() {
    let s = load("lamina_L4_passes.toml");
    let plan = surgbench::compile::planned_path(&s);
    assert_eq!(plan.via.len(), 4, "the shipped plan's turns");
    let pts: Vec<Point3<f64>> = plan.points().copied().collect();
    let len = plan.length();
    let (mut checked, mut worst, mut last_along) = (0usize, 0.0f64, 0.0);
    let result = run::run_observed(
        &run::Model::compile(&s).unwrap(),
        1,
        &run::RunOptions::default(),
        &mut |f: &run::Frame<'_>| {
            let (d, inside) = distance_to(&pts, &(f.bone.inverse() * f.burr));
            if inside {
                // Across and up in the nearest segment's frame are the distance to it.
                let local = f.burr_task.y.hypot(f.burr_task.z);
                worst = worst.max((local - d).abs());
                checked += 1;
            }
            last_along = f.burr_task.x;
        },
    )
    .unwrap();
    // Measured: 24 357 of the 24 500 frames (the rest near the turns).
    assert!(
        checked > 20_000,
        "{checked} frames with the burr inside a segment"
    );
    assert!(
        worst < 1e-9,
        "the local error differs from the distance by {worst:e} m"
    );
    // The operator went along the whole plan (49.3 mm), and the fixture followed it: measured
    // 48.7 mm on seed 1, bound 45. Broken on purpose: an operator that does not turn ends
    // 16.7 mm along, a fixture that projects onto the first pass only 14.3 mm.
    assert!(
        last_along > 0.045 && len > 0.048,
        "the burr ended {:.2} mm along the {:.2} mm plan",
        last_along * 1e3,
        len * 1e3
    );
    // The fixture holds the burr on the plan: measured 0.435 mm combined on seed 1, bound 0.8
    // (lamina_L4_assisted's single pass: 0.42 ± 0.13 mm over its 5 seeds).
    let e = result.errors.combined_mm;
    assert!(e < 0.8, "combined error {e:.3} mm");
    // The errors per segment (3 passes, 2 ramps) share the run's samples between them.
    let segs = result
        .errors_by_segment
        .as_ref()
        .expect("a plan's errors per segment");
    assert_eq!(segs.len(), 5);
    let n: usize = segs.iter().map(|s| s.samples).sum();
    assert_eq!(n, result.errors.samples);
    let weighted: f64 = segs
        .iter()
        .map(|s| s.combined_mm * s.samples as f64)
        .sum::<f64>();
    assert!(
        (weighted / n as f64 - e).abs() < 1e-9,
        "{} against {e}",
        weighted / n as f64
    );
}

/// `surgbench ARGS` run in `dir`.
fn surgbench_in(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_surgbench"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// A scenario with `plan` next to it, holding `text`: the run's error names the key and field.
fn bad_plan(text: &str) -> String {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "surgbench-plan-{}-{}",
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let src = common::scenario_path("lamina_L4_passes.toml");
    let scenario = std::fs::read_to_string(&src)
        .unwrap()
        .replace(
            "../models/",
            &format!("{}/models/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace(
            &format!(
                "{}/models/plans/L4_left_lamina_passes.toml",
                env!("CARGO_MANIFEST_DIR")
            ),
            "plan.toml",
        );
    std::fs::write(dir.join("s.toml"), scenario).unwrap();
    std::fs::write(dir.join("plan.toml"), text).unwrap();
    let o = surgbench_in(&dir, &["run", "s.toml", "--json"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.stdout.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_bad_plan_is_a_clear_error_naming_the_key_the_file_and_the_field() {
    let e = bad_plan("via_mm = [[6.0, 6.0, nan]]");
    assert!(e.contains("s.toml: path.plan = \"plan.toml\""), "{e}");
    assert!(e.contains("plan.toml: via_mm[0][2] = NaN"), "{e}");
    let e = bad_plan("via_mm = [[-8.0, 6.0, 11.0]]");
    assert!(e.contains("the segment from Q1 to via_mm[0]"), "{e}");
}

#[test]
fn a_plan_with_teleoperation_is_refused() {
    let dir = std::env::temp_dir().join(format!("surgbench-plan-teleop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(common::scenario_path("teleop_haptic.toml"))
        .unwrap()
        .replace(
            "../models/",
            &format!("{}/models/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("[path]\n", "[path]\nplan = \"plan.toml\"\n");
    std::fs::write(dir.join("t.toml"), text).unwrap();
    std::fs::write(dir.join("plan.toml"), "via_mm = [[0.0, 5.0, 0.0]]\n").unwrap();
    let o = surgbench_in(&dir, &["run", "t.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("t.toml: path.plan = \"plan.toml\""), "{e}");
    assert!(e.contains("teleoperation"), "{e}");
}
