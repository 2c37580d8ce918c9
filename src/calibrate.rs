//! Calibration of the operator model on the paper's UNASSISTED figures only (docs/references.md §4):
//! depth 0.77 mm and horizontal 1.08 mm mean error. The assisted figures are a prediction and
//! are never used here.
//!
//! The errors fitted are the paper's measurement: the tracker's record of the burr against the
//! registered path (`as_tracked`), with every error source of the scenario on.
//!
//! The free parameters are the drift RMS across the path (Y_s) and in depth (Z_s): the drift
//! "dominates the unassisted 1.38 mm error" (docs/references.md §6). Every other operator figure keeps its
//! literature value. The mean errors rise nearly linearly with the drift RMS, so a proportional
//! step σ ← σ · target / measured and then secant steps ([`drift_step`]) converge in a few
//! rounds. The fit uses its own seeds,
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
/// The paper's ± on the unassisted depth (docs/references.md §4), read as the sd over its
/// repetitions.
pub const PAPER_UNASSISTED_DEPTH_SD_MM: f64 = 0.29;
/// The same, horizontal.
pub const PAPER_UNASSISTED_HORIZONTAL_SD_MM: f64 = 0.41;
/// The paper's repetitions of each condition (docs/references.md §4).
pub const PAPER_REPETITIONS: u32 = 5;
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

/// The model a fit measures: scenario `s` run unassisted (its controller replaced by the locked
/// robot) and without respiration, as the paper's unassisted experiment on a block was.
pub fn unassisted_model(s: &LoadedScenario) -> Result<Model, UserError> {
    let mut sc = s.clone();
    sc.scenario.controller.kind = ControllerKind::Locked;
    sc.scenario.respiration.amplitude_m = 0.0;
    Model::compile(&sc)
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
    // Compiled once; each round changes only the compiled operator, which every run reads
    // afresh.
    let mut model = unassisted_model(s)?;
    fit_drift(&mut model, CALIBRATION_SEED, rounds, repeats, opts)
}

/// The next drift RMS of one axis towards `target`, from this round's (drift, mean error) and
/// the previous round's: a secant step through the two (the mean error rises with the drift,
/// nearly linearly, above a floor of tremor and tracker noise that a proportional step
/// ignores); a proportional step σ · target / error in the first round, or where the two rounds
/// give no rising slope. A step is held within a factor 2 of the drift it starts from, so that
/// one noisy slope cannot throw the fit far.
pub fn drift_step(prev: Option<(f64, f64)>, now: (f64, f64), target: f64) -> f64 {
    let (s1, e1) = now;
    if e1.is_nan() || e1 <= 0.0 {
        return s1;
    }
    let proportional = s1 * target / e1;
    let next = match prev {
        Some((s0, e0)) => {
            let slope = (e1 - e0) / (s1 - s0);
            if slope.is_finite() && slope > 0.0 {
                s1 + (target - e1) / slope
            } else {
                proportional
            }
        }
        None => proportional,
    };
    next.clamp(0.5 * s1, 2.0 * s1)
}

/// Fits the drift RMS across the path (Y_s) and in depth (Z_s) of `model`'s operator, in
/// place: `rounds` evaluations of `repeats` runs from `seed` (the same seeds in every round:
/// common random numbers), each followed by a [`drift_step`] per axis (horizontal error with
/// Y_s, depth with Z_s). The model is left with the last round's drift, the one measured (not
/// the next guess), and the result reports it with the standard errors of that round.
pub fn fit_drift(
    model: &mut Model,
    seed: u64,
    rounds: usize,
    repeats: u32,
    opts: &RunOptions<'_>,
) -> Result<Calibration, UserError> {
    let mut out: Vec<Round> = Vec::new();
    let mut measured = model.parts.operator.drift_rms_m;
    for _ in 0..rounds {
        let r = crate::run::run_scenario(model, seed, repeats, opts, None)?;
        let d = model.parts.operator.drift_rms_m;
        measured = d;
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
        let prev = out.last();
        let op = &mut model.parts.operator;
        op.drift_rms_m[1] = drift_step(
            prev.map(|p| (p.drift_rms_mm[0] * 1e-3, p.horizontal_mm)),
            (d[1], round.horizontal_mm),
            PAPER_UNASSISTED_HORIZONTAL_MM,
        );
        op.drift_rms_m[2] = drift_step(
            prev.map(|p| (p.drift_rms_mm[1] * 1e-3, p.depth_mm)),
            (d[2], round.depth_mm),
            PAPER_UNASSISTED_DEPTH_MM,
        );
        out.push(round);
    }
    // The last round's parameters are the ones measured; report those, not the next guess.
    model.parts.operator.drift_rms_m = measured;
    let relative = |se: f64, mean: f64| if mean > 0.0 { se / mean } else { 0.0 };
    let se = out.last().map_or([0.0; 2], |r| {
        [
            measured[1] * relative(r.horizontal_se_mm, r.horizontal_mm),
            measured[2] * relative(r.depth_se_mm, r.depth_mm),
        ]
    });
    Ok(Calibration {
        rounds: out,
        drift_rms_m: measured,
        drift_rms_se_m: [0.0, se[0], se[1]],
        repeats,
        seed,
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
    fn a_drift_step_is_proportional_first_then_a_secant_held_within_a_factor_two() {
        // e = 0.2 + 0.5 σ (mm per mm): a floor the proportional step overshoots for.
        let e = |s: f64| 0.2 + 0.5 * s;
        let s1 = drift_step(None, (1.0, e(1.0)), 1.0);
        assert!((s1 - 1.0 / 0.7).abs() < 1e-12, "{s1}");
        // One secant step through two points of a line lands on its root.
        let s2 = drift_step(Some((1.0, e(1.0))), (s1, e(s1)), 1.0);
        assert!((e(s2) - 1.0).abs() < 1e-12, "{s2}");
        // A falling slope is no secant: proportional again.
        assert_eq!(drift_step(Some((1.0, 2.0)), (2.0, 1.0), 1.0), 2.0);
        // Held within a factor 2 of where it starts, and left alone at a zero error.
        assert_eq!(drift_step(None, (1.0, 0.1), 1.0), 2.0);
        assert_eq!(drift_step(None, (1.0, 10.0), 1.0), 0.5);
        assert_eq!(drift_step(None, (1.0, 0.0), 1.0), 1.0);
    }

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
