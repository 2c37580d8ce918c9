//! Text reports of grinding runs.

use crate::calibrate::{
    PAPER_UNASSISTED_COMBINED_MM, PAPER_UNASSISTED_DEPTH_MM, PAPER_UNASSISTED_DEPTH_SD_MM,
    PAPER_UNASSISTED_HORIZONTAL_MM, PAPER_UNASSISTED_HORIZONTAL_SD_MM,
};
use crate::run::ScenarioResult;
use std::fmt::Write as _;

/// The metrics table of one or more scenario results, side by side.
pub fn metrics_table(results: &[&ScenarioResult]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<24} {:>7}  {:>15}  {:>15}  {:>15}  {:>12}  {:>9}  {:>9}",
        "scenario",
        "repeats",
        "depth mm",
        "horizontal mm",
        "combined mm",
        "removed mm³",
        "crossings",
        "loop µm"
    );
    for r in results {
        let loop_um = r
            .runs
            .iter()
            .map(|x| x.max_loop_error_mm * 1e3)
            .fold(0.0, f64::max);
        let n = r.runs.len();
        let _ = writeln!(
            out,
            "{:<24} {:>7}  {:>15}  {:>15}  {:>15}  {:>12.1}  {:>9}  {:>9.2}",
            r.scenario,
            n,
            mean_sd(&r.depth_mm, n),
            mean_sd(&r.horizontal_mm, n),
            mean_sd(&r.combined_mm, n),
            r.removed_volume_mm3.mean,
            r.safety_crossings,
            loop_um
        );
        for x in &r.runs {
            if let Some(n) = &x.near_interference {
                let _ = writeln!(
                    out,
                    "  seed {}: {} and {} came within {:.2} mm of each other at t = {:.2} s (interference margin {} mm)",
                    x.seed,
                    n.between[0],
                    n.between[1],
                    n.clearance_mm,
                    n.t_s,
                    crate::run::observe::INTERFERENCE_MARGIN_MM
                );
            }
        }
        if let Some(t) = &r.as_tracked {
            let _ = writeln!(
                out,
                "{:<24} {:>7}  {:>15}  {:>15}  {:>15}",
                format!("  as tracked ({})", t.reading),
                n,
                mean_sd(&t.depth_mm, n),
                mean_sd(&t.horizontal_mm, n),
                mean_sd(&t.combined_mm, n),
            );
        }
        // A plan's combined error per segment (passes and the ramps between them), the mean
        // over the repetitions.
        let by_segment: Vec<&Vec<crate::metrics::PathErrors>> = r
            .runs
            .iter()
            .filter_map(|x| x.errors_by_segment.as_ref())
            .collect();
        if let Some(first) = by_segment.first() {
            let means: Vec<String> = (0..first.len())
                .map(|k| {
                    let v: Vec<f64> = by_segment
                        .iter()
                        .filter_map(|e| e.get(k).map(|e| e.combined_mm))
                        .collect();
                    format!("{:.3}", v.iter().sum::<f64>() / v.len().max(1) as f64)
                })
                .collect();
            let _ = writeln!(
                out,
                "  combined mm per segment of the plan, Q1 to Q2: {}",
                means.join(" / ")
            );
        }
        let anatomy: Vec<&crate::run::observe::AnatomyMetrics> =
            r.runs.iter().filter_map(|x| x.anatomy.as_ref()).collect();
        if !anatomy.is_empty() {
            let closest = anatomy
                .iter()
                .map(|a| a.min_distance_to_dura_mm)
                .fold(f64::INFINITY, f64::min);
            let breaches: usize = anatomy.iter().map(|a| a.dura_breaches).sum();
            let res: Vec<_> = anatomy
                .iter()
                .filter_map(|a| a.residual_thickness_mm)
                .collect();
            let residual = if res.is_empty() {
                "no bone removed along the path".to_string()
            } else {
                format!(
                    "residual bone under the path {:.2} mm mean, {:.2} mm thinnest",
                    res.iter().map(|x| x.mean).sum::<f64>() / res.len() as f64,
                    res.iter().map(|x| x.min).fold(f64::INFINITY, f64::min)
                )
            };
            let reach = if closest >= 0.0 {
                format!("the burr came within {closest:.2} mm of the critical structures")
            } else {
                format!(
                    "the burr went {:.2} mm into the critical structures",
                    -closest
                )
            };
            let _ = writeln!(
                out,
                "  anatomy: {reach}, {breaches} dura breach(es); {residual}"
            );
        }
    }
    // The paper's unassisted row belongs beside runs on the paper's block only: the
    // teleoperated paper reports no grinding figure, and an anatomy is not the block.
    let handheld = results.iter().any(|r| {
        r.runs
            .iter()
            .any(|x| x.teleop.is_none() && x.anatomy.is_none())
    });
    if handheld {
        let _ = writeln!(
            out,
            "{:<24} {:>7}  {:>15}  {:>15}  {:>15}",
            "paper, unassisted",
            5,
            format!("{PAPER_UNASSISTED_DEPTH_MM:.2} ± {PAPER_UNASSISTED_DEPTH_SD_MM:.2}"),
            format!("{PAPER_UNASSISTED_HORIZONTAL_MM:.2} ± {PAPER_UNASSISTED_HORIZONTAL_SD_MM:.2}"),
            format!("{PAPER_UNASSISTED_COMBINED_MM:.3}")
        );
    }
    let one = results.iter().any(|r| r.runs.len() == 1);
    let _ = writeln!(
        out,
        "(mean ± sd over repetitions of each repetition's mean distance to the path: the true \
         burr against the line drawn on the block; \"as tracked\": as the paper measured, the \
         tracker's 20 Hz record of the burr against the path the probe registered.{}{})",
        if one {
            " One repetition gives the mean alone: an sd needs two."
        } else {
            ""
        },
        if handheld {
            " The paper's assisted figures are what the bench predicts, never a calibration target"
        } else {
            ""
        }
    );
    for r in results {
        for x in r.runs.iter().filter(|x| x.samples.short) {
            let _ = writeln!(
                out,
                "FLAGGED: {} seed {}: its path errors rest on {} samples, fewer than half the {} \
                 the path implies (the burr left the path's span, or the run ended early): they \
                 describe part of the pass only",
                r.scenario, x.seed, x.samples.path, x.samples.path_expected
            );
        }
    }
    let teleop: Vec<&&ScenarioResult> = results
        .iter()
        .filter(|r| r.runs.iter().any(|x| x.teleop.is_some()))
        .collect();
    if !teleop.is_empty() {
        let _ = writeln!(
            out,
            "\nteleoperated runs, the master arm (worst over repetitions):"
        );
        let _ = writeln!(
            out,
            "{:<24} {:>10} {:>14} {:>11} {:>13} {:>12} {:>11} {:>11} {:>14}",
            "scenario",
            "FK µm",
            "θ4+θ2+θ3 mrad",
            "loops µm",
            "|τ|/limit",
            "haptic sat %",
            "haptic N",
            "hand N",
            "out-of-range"
        );
        for r in teleop {
            let ms: Vec<&crate::run::TeleopMetrics> =
                r.runs.iter().filter_map(|x| x.teleop.as_ref()).collect();
            let max = |f: fn(&crate::run::TeleopMetrics) -> f64| {
                ms.iter().map(|m| f(m)).fold(0.0, f64::max)
            };
            let mean = |f: fn(&crate::run::TeleopMetrics) -> f64| {
                ms.iter().map(|m| f(m)).sum::<f64>() / ms.len().max(1) as f64
            };
            let _ = writeln!(
                out,
                "{:<24} {:>10.2} {:>14.4} {:>11.2} {:>13.3} {:>12.1} {:>11.2} {:>11.2} {:>14}",
                r.scenario,
                max(|m| m.max_master_fk_error_mm * 1e3),
                max(|m| m.max_coupling_error_mrad),
                max(|m| m.max_master_loop_error_mm * 1e3),
                max(|m| m.max_torque_ratio),
                max(|m| m.haptic_saturated_fraction * 100.0),
                mean(|m| m.mean_haptic_force_n),
                mean(|m| m.mean_hand_force_n),
                ms.iter()
                    .map(|m| m.steps_outside_joint_ranges)
                    .sum::<usize>(),
            );
        }
        for r in results {
            for x in &r.runs {
                if let Some(t) = x.teleop.as_ref().and_then(|m| m.unstable_at_s) {
                    let _ = writeln!(
                        out,
                        "UNSTABLE: {} seed {} stopped at t = {t:.3} s: the haptic loop threw the \
                         master apart (a fixture too stiff for the loop's lags and the hand's \
                         damping); its figures cover the run up to there",
                        r.scenario, x.seed
                    );
                }
            }
        }
        let _ = writeln!(
            out,
            "(FK: the simulated wrist point vs the D-H FK of the measured joint angles; |τ|/limit: \
             largest commanded motor torque over its continuous limit; haptic and hand: mean \
             force at the handle; out-of-range: steps with θ1–θ3 outside Table 1's ranges)"
        );
    }
    out
}

/// `mean ± sd` of `n` repetitions, or the mean alone for one (whose sd is not a figure).
fn mean_sd(m: &crate::metrics::MeanSd, n: usize) -> String {
    if n > 1 {
        m.to_string()
    } else {
        format!("{:.3}", m.mean)
    }
}

/// The controller's name as a scenario file writes it (`controller.kind`): the results carry
/// the Rust name (`VirtualFixture`), kept in the JSON for its readers.
pub fn controller_kind(rust_name: &str) -> String {
    let mut out = String::new();
    for (i, c) in rust_name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// Per-repetition detail of one scenario.
pub fn runs_table(r: &ScenarioResult) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>6} {:>9} {:>9} {:>9} {:>9} {:>11} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "seed",
        "depth",
        "horiz",
        "comb",
        "max",
        "removed",
        "groove",
        "cross",
        "F max N",
        "FK dev µm",
        "sat %"
    );
    for x in &r.runs {
        let _ = writeln!(
            out,
            "{:>6} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>11.1} {:>9.2} {:>9} {:>9.2} {:>9.2} {:>8.1}",
            x.seed,
            x.errors.depth_mm,
            x.errors.horizontal_mm,
            x.errors.combined_mm,
            x.errors.max_combined_mm,
            x.removed_volume_mm3,
            x.max_groove_depth_mm,
            x.safety_crossings,
            x.max_cutting_force_n,
            x.max_fk_error_mm * 1e3,
            x.saturated_fraction * 100.0
        );
    }
    let _ = writeln!(
        out,
        "(mm unless marked; FK dev: largest distance between the burr and the closed-form FK of \
         the slider positions on the nominal geometry, which the unit's build errors make; sat \
         %: controller ticks with the command clamped to the compensation workspace)"
    );
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_controllers_name_is_the_files() {
        for (rust, file) in [
            ("Locked", "locked"),
            ("VirtualFixture", "virtual_fixture"),
            ("VirtualFixtureFeedForward", "virtual_fixture_feed_forward"),
            ("PredictiveFixture", "predictive_fixture"),
            ("ImuFusion", "imu_fusion"),
            ("Teleoperation", "teleoperation"),
        ] {
            assert_eq!(super::controller_kind(rust), file);
        }
    }
}
