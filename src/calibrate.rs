//! Calibration of the operator model on the paper's UNASSISTED figures only (docs/references.md §4):
//! depth 0.77 mm and horizontal 1.08 mm mean error. The assisted figures are a prediction and
//! are never used here.
//!
//! The errors fitted are the paper's measurement: the tracker's record of the burr against the
//! registered path (`as_tracked`), with every error source of the scenario on.
//!
//! The free parameters are the drift RMS across the path (Y_s) and in depth (Z_s): the drift
//! "dominates the unassisted 1.38 mm error" (docs/references.md §6). Every other operator figure keeps its
//! literature value. The mean errors scale nearly linearly with the drift RMS, so a fixed-point
//! iteration σ ← σ · target / measured converges in a few rounds. The fit uses its own seeds,
//! disjoint from the scenarios' (1–5), so that the scenarios test the fit rather than repeat it:
//! the same seeds in every round (common random numbers, so that a round's change is the drift's
//! and not the seeds'), [`DEFAULT_REPEATS`] of them by default.
//!
//! Its precision: each mean error measured over n seeds has the standard error sd/√n; since the
//! mean errors scale nearly linearly with the drift RMS that drives them (horizontal with Y_s,
//! depth with Z_s), a fitted drift's standard error is the drift times its error's relative
//! standard error ([`Calibration::drift_rms_se_m`]).

use crate::compile::LoadedScenario;
use crate::output::UserError;
use crate::run::{Model, RunOptions};
use crate::scenario::ControllerKind;
use serde::Serialize;

/// The paper's unassisted figures (docs/references.md §4).
pub const PAPER_UNASSISTED_DEPTH_MM: f64 = 0.77;
/// Horizontal.
pub const PAPER_UNASSISTED_HORIZONTAL_MM: f64 = 1.08;
/// Combined.
pub const PAPER_UNASSISTED_COMBINED_MM: f64 = 1.380;
/// The paper's assisted figures are not in docs/references.md: the bench predicts them.
/// First seed of the calibration runs (the scenarios use 1…5).
pub const CALIBRATION_SEED: u64 = 1001;
/// Seeds of a calibration by default (`calibrate --repeats`): at 20 seeds two seed sets' fits
/// differed by 2.7 standard errors in the horizontal error; at 100 the mean errors' standard
/// errors are about 0.03 mm (depth) and 0.05 mm (horizontal).
pub const DEFAULT_REPEATS: u32 = 100;

/// One calibration round.
#[derive(Clone, Debug, Serialize)]
pub struct Round {
    /// Drift RMS tried (mm): [Y_s, Z_s].
    pub drift_rms_mm: [f64; 2],
    /// Mean depth error measured (mm).
    pub depth_mm: f64,
    /// Mean horizontal error measured (mm).
    pub horizontal_mm: f64,
    /// Mean combined error measured (mm).
    pub combined_mm: f64,
    /// Standard errors (mm) of the mean depth and horizontal errors: sd / √n over the seeds.
    pub depth_se_mm: f64,
    /// See [`Round::depth_se_mm`].
    pub horizontal_se_mm: f64,
}

/// The fit.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    /// Every round, in order.
    pub rounds: Vec<Round>,
    /// The fitted drift RMS (m), the whole `drift_rms_m` vector (X_s kept as given).
    pub drift_rms_m: [f64; 3],
    /// Standard errors (m) of the fitted drift RMS: each drift times the relative standard
    /// error of the mean error it drives, in the last round (0 for X_s, not fitted).
    pub drift_rms_se_m: [f64; 3],
    /// Repetitions per round and their first seed.
    pub repeats: u32,
    /// First seed.
    pub seed: u64,
}

/// Fits the drift RMS of `s`'s operator so that the scenario run unassisted reproduces the
/// paper's unassisted depth and horizontal errors. `s` may be any handheld scenario: its
/// controller is replaced by the locked robot.
pub fn calibrate(
    s: &LoadedScenario,
    rounds: usize,
    repeats: u32,
    opts: &RunOptions<'_>,
) -> Result<Calibration, UserError> {
    let mut sc = s.clone();
    sc.scenario.controller.kind = ControllerKind::Locked;
    sc.scenario.respiration.amplitude_m = 0.0;
    // Compiled once; each round changes only the compiled operator, which every run reads
    // afresh.
    let mut model = Model::compile(&sc)?;
    let mut out = Vec::new();
    for _ in 0..rounds {
        let r = crate::run::run_scenario(&model, CALIBRATION_SEED, repeats, opts, None)?;
        let d = model.parts.operator.drift_rms_m;
        // The paper measured its errors with the tracker against the registered path: the fit
        // matches that measurement (the true errors where a run has no tracker record).
        let (depth, horizontal, combined) = match &r.as_tracked {
            Some(t) => (t.depth_mm, t.horizontal_mm, t.combined_mm),
            None => (r.depth_mm, r.horizontal_mm, r.combined_mm),
        };
        let n = (r.runs.len() as f64).max(1.0);
        let round = Round {
            drift_rms_mm: [d[1] * 1e3, d[2] * 1e3],
            depth_mm: depth.mean,
            horizontal_mm: horizontal.mean,
            combined_mm: combined.mean,
            depth_se_mm: depth.sd / n.sqrt(),
            horizontal_se_mm: horizontal.sd / n.sqrt(),
        };
        if let Some(bar) = opts.progress {
            bar.println(format!(
                "drift RMS y {:.3} mm, z {:.3} mm → depth {:.3} mm, horizontal {:.3} mm, combined {:.3} mm",
                round.drift_rms_mm[0],
                round.drift_rms_mm[1],
                round.depth_mm,
                round.horizontal_mm,
                round.combined_mm
            ));
        }
        let op = &mut model.parts.operator;
        if round.horizontal_mm > 0.0 {
            op.drift_rms_m[1] *= PAPER_UNASSISTED_HORIZONTAL_MM / round.horizontal_mm;
        }
        if round.depth_mm > 0.0 {
            op.drift_rms_m[2] *= PAPER_UNASSISTED_DEPTH_MM / round.depth_mm;
        }
        out.push(round);
    }
    // The last round's parameters are the ones measured; report those, not the next guess.
    let last = out.last().map(|r| r.drift_rms_mm).unwrap_or([0.0; 2]);
    let x = s.scenario.operator.drift_rms_m[0];
    let relative = |se: f64, mean: f64| if mean > 0.0 { se / mean } else { 0.0 };
    let se = out.last().map_or([0.0; 2], |r| {
        [
            last[0] * 1e-3 * relative(r.horizontal_se_mm, r.horizontal_mm),
            last[1] * 1e-3 * relative(r.depth_se_mm, r.depth_mm),
        ]
    });
    Ok(Calibration {
        rounds: out,
        drift_rms_m: [x, last[0] * 1e-3, last[1] * 1e-3],
        drift_rms_se_m: [0.0, se[0], se[1]],
        repeats,
        seed: CALIBRATION_SEED,
    })
}

/// Marker lines around the calibrated block of a scenario file.
pub const BLOCK_BEGIN: &str = "# --- calibrated by `surgbench calibrate` on the unassisted figures only; do not edit by hand ---";
/// End marker.
pub const BLOCK_END: &str = "# --- end of calibrated block ---";

/// The `[operator]` block to ship in the scenario files.
pub fn operator_block(c: &Calibration) -> String {
    let d = c.drift_rms_m;
    format!(
        "{BLOCK_BEGIN}\n[operator]\ndrift_rms_m = [{:.6}, {:.6}, {:.6}]\n{BLOCK_END}\n",
        d[0], d[1], d[2]
    )
}

/// Replaces (or appends) the calibrated block in a scenario file's text.
pub fn replace_block(text: &str, block: &str) -> String {
    match (text.find(BLOCK_BEGIN), text.find(BLOCK_END)) {
        (Some(a), Some(b)) if b > a => {
            let end = b + BLOCK_END.len();
            let end = if text[end..].starts_with('\n') {
                end + 1
            } else {
                end
            };
            format!("{}{}{}", &text[..a], block, &text[end..])
        }
        _ => format!("{}\n{}", text.trim_end(), "\n".to_string() + block),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_replacement_is_idempotent() {
        let c = Calibration {
            rounds: vec![],
            drift_rms_m: [0.0008, 0.0018, 0.0012],
            drift_rms_se_m: [0.0; 3],
            repeats: 5,
            seed: 1,
        };
        let b = operator_block(&c);
        let t0 = "name = \"x\"\n";
        let t1 = replace_block(t0, &b);
        assert!(t1.contains("drift_rms_m = [0.000800, 0.001800, 0.001200]"));
        let t2 = replace_block(&t1, &b);
        assert_eq!(t1, t2);
        let c2 = Calibration {
            drift_rms_m: [0.0008, 0.002, 0.001],
            ..c
        };
        let t3 = replace_block(&t2, &operator_block(&c2));
        assert!(t3.contains("0.002000") && !t3.contains("0.001800"));
        assert_eq!(t3.matches(BLOCK_BEGIN).count(), 1);
    }
}
