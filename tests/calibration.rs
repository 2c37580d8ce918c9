//! The shipped operator calibration stays current: run on the calibration's own seeds
//! (`surgbench calibrate`'s 1001…1100, disjoint from the scenarios'), the shipped unassisted
//! scenario's errors as the tracker records them lie within two standard errors of the paper's
//! unassisted figures, the only figures anything is fitted on (docs/references.md §4). A model
//! change that moves them fails here, and must recalibrate in its own commit:
//!
//! ```sh
//! surgbench calibrate --write scenarios/paper_unassisted.toml scenarios/paper_assisted.toml \
//!     scenarios/respiration_assisted.toml scenarios/teleop_haptic.toml scenarios/teleop_no_haptic.toml
//! ```
//!
//! (then `sweeps/scenarios/safety.toml`'s copy of the block, and the goldens.)

mod common;

use surgbench::calibrate::{
    CALIBRATION_SEED, DEFAULT_REPEATS, PAPER_UNASSISTED_DEPTH_MM, PAPER_UNASSISTED_HORIZONTAL_MM,
};
use surgbench::run::{self, Model, RunOptions};

/// Mean and standard error (sd / √n) of `values`.
fn mean_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn the_shipped_unassisted_scenario_reproduces_the_paper_s_figures_on_the_calibration_seeds() {
    let s = common::load("paper_unassisted.toml");
    let model = Model::compile(&s).expect("the shipped scenario compiles");
    let r = run::run_scenario(
        &model,
        CALIBRATION_SEED,
        DEFAULT_REPEATS,
        &RunOptions::default(),
        None,
    )
    .expect("the calibration seeds run");
    assert_eq!(r.runs.len(), DEFAULT_REPEATS as usize);
    let tracked: Vec<_> = r
        .runs
        .iter()
        .map(|x| {
            x.errors_as_tracked
                .as_ref()
                .expect("a handheld run has the tracker's record")
        })
        .collect();
    let depth: Vec<f64> = tracked.iter().map(|t| t.depth_mm).collect();
    let horizontal: Vec<f64> = tracked.iter().map(|t| t.horizontal_mm).collect();
    for (what, values, target) in [
        ("depth", &depth, PAPER_UNASSISTED_DEPTH_MM),
        ("horizontal", &horizontal, PAPER_UNASSISTED_HORIZONTAL_MM),
    ] {
        let (mean, se) = mean_se(values);
        // The standard error of 100 seeds' mean is a few hundredths of a millimetre (0.028 mm
        // depth, 0.048 mm horizontal when fitted): a test that cannot pass on a zero spread.
        assert!(se > 0.005, "{what}: standard error {se} mm");
        eprintln!(
            "{what} as tracked on seeds {CALIBRATION_SEED}…: {mean:.4} ± {se:.4} mm (target {target} mm, {:+.2} standard errors)",
            (mean - target) / se
        );
        assert!(
            (mean - target).abs() <= 2.0 * se,
            "{what} as tracked on the calibration seeds: {mean:.4} mm, {:.2} standard errors ({se:.4} mm) from the paper's {target} mm: the model changed; recalibrate (`surgbench calibrate --write …`, this file's header)",
            (mean - target) / se
        );
    }
}

/// `predict`'s refit (a sweep's `[refit]`): in each cell's own world the operator's drift is
/// refitted on the unassisted figures; each fit lands on them, a world whose operator sees
/// later needs less drift to make the same unassisted error, and the cell's runs use the fit.
#[test]
fn a_refitting_sweep_lands_each_cell_on_the_unassisted_figures_and_runs_with_its_fit() {
    let dir = std::env::temp_dir().join(format!("surgbench-refit-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sweep = dir.join("refit.toml");
    std::fs::write(
        &sweep,
        format!(
            "scenario = {:?}\nseeds = [1]\n[axes]\n\"operator.visual_delay_s\" = [0.1, 0.3]\n[refit]\nseeds = 20\nrounds = 3\n",
            common::scenario_path("paper_assisted.toml").display().to_string()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_surgbench"))
        .args(["sweep", sweep.to_str().unwrap(), "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::output_text(&o));
    let text = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    let fit = |l: &serde_json::Value, k: &str| l["refit"][k].as_f64().unwrap();
    for l in &lines {
        // Where the fit landed, in its standard errors: 0.13–0.25 measured at 20 seeds after
        // the proportional and the secant step; 1 allows four times that.
        for (k, se, target) in [
            ("depth_mm", "depth_se_mm", PAPER_UNASSISTED_DEPTH_MM),
            (
                "horizontal_mm",
                "horizontal_se_mm",
                PAPER_UNASSISTED_HORIZONTAL_MM,
            ),
        ] {
            let miss = (fit(l, k) - target).abs() / fit(l, se);
            assert!(
                miss < 1.0,
                "cell {}: {k} {} is {miss:.2} se off {target}",
                l["cell"],
                fit(l, k)
            );
        }
    }
    // Measured: y 1.707 against 2.270 mm (0.75×), z 0.675 against 1.062 mm (0.64×).
    for axis in [1, 2] {
        let d = |l: &serde_json::Value| l["refit"]["drift_rms_m"][axis].as_f64().unwrap();
        assert!(
            d(&lines[1]) < 0.9 * d(&lines[0]),
            "drift axis {axis}: {} at 0.3 s against {} at 0.1 s",
            d(&lines[1]),
            d(&lines[0])
        );
    }
    // The cell's run is the cell's scenario with the fitted drift.
    let sw = surgbench::sweep::def::load(&sweep).unwrap();
    for l in &lines {
        let c = l["cell"].as_u64().unwrap() as usize;
        let mut model = Model::compile(&sw.cells[c].scenario).unwrap();
        for (i, d) in model.parts.operator.drift_rms_m.iter_mut().enumerate() {
            *d = l["refit"]["drift_rms_m"][i].as_f64().unwrap();
        }
        let r = run::run_once(&model, 1).unwrap();
        assert_eq!(serde_json::to_value(&r).unwrap(), l["metrics"], "cell {c}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
