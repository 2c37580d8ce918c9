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
