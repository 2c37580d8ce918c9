//! rapier's backends against the reduced default, on every shipped scenario at its shipped
//! settings (issue 31, item 6). The reduced solvers are the fast default; rapier is the engine
//! the bench is specified on and stays first-class: each scenario is run with
//! `physics.solver = "rapier"` (and `master.solver = "rapier"` when teleoperated), each at its
//! shipped sub-steps (8 × 4 PGS for the handheld robot, 2 × 32 for the master), and each seed's
//! depth, horizontal and combined errors, their means and each seed's safety crossings must lie
//! within the bounds below of the same seed's on the reduced solvers. BENCHMARKS.md ("rapier against the
//! reduced default") holds the measured differences these bounds come from and why they are
//! what they are; `-- --nocapture` prints them.

mod common;

use surgbench::run::ScenarioResult;
use surgbench::world::Backend;

/// What may differ between rapier and the reduced solvers, per shipped scenario: each seed's
/// depth, horizontal and combined errors (mm), their means over the seeds (mm), and each seed's
/// safety crossings (count). Each bound is about twice the largest difference measured
/// (BENCHMARKS.md, "rapier against the reduced default", gives the figures and the reasons).
struct Bound {
    name: &'static str,
    per_seed_mm: f64,
    mean_mm: f64,
    crossings: usize,
}

const BOUNDS: [Bound; 9] = [
    // The fixture holds the burr to the registered path: rapier's 8 × 4 PGS lag moves it by
    // up to 0.041 mm (measured); crossings by one.
    Bound {
        name: "paper_assisted",
        per_seed_mm: 0.08,
        mean_mm: 0.04,
        crossings: 2,
    },
    // The locked robot: the operator's own loop amplifies a few micrometres of difference into
    // another trial of the same draws (measured up to 0.33 mm a seed, 0.087 mm in the mean,
    // three crossings; the seeds' spread is 0.38 mm).
    Bound {
        name: "paper_unassisted",
        per_seed_mm: 0.6,
        mean_mm: 0.2,
        crossings: 6,
    },
    Bound {
        name: "respiration_assisted",
        per_seed_mm: 0.08,
        mean_mm: 0.04,
        crossings: 2,
    },
    // The L4 lamina (issue 33), measured 2026-12-24 on the 20 mm pass: assisted up to 0.045 mm
    // a seed, 0.013 mm in the mean, one crossing; unassisted (the operator's loop, as
    // paper_unassisted) 0.40 mm, 0.069 mm, one; with respiration 0.116 mm, 0.035 mm, two.
    // Bounds: about twice. On the 16 mm pass (2026-12-25): assisted 0.045, 0.014 mm, none;
    // unassisted 0.16, 0.030 mm, one; with respiration 0.166, 0.046 mm, one (1.4 times under
    // its bound).
    Bound {
        name: "lamina_L4_assisted",
        per_seed_mm: 0.09,
        mean_mm: 0.03,
        crossings: 2,
    },
    // The three passes of the laminectomy plan (issue 33, item 4), measured 2026-12-25: up to
    // 0.027 mm a seed, 0.006 mm in the mean, no crossing on either. Bounds: about twice.
    Bound {
        name: "lamina_L4_passes",
        per_seed_mm: 0.06,
        mean_mm: 0.015,
        crossings: 0,
    },
    Bound {
        name: "lamina_L4_respiration",
        per_seed_mm: 0.23,
        mean_mm: 0.07,
        crossings: 4,
    },
    Bound {
        name: "lamina_L4_unassisted",
        per_seed_mm: 0.8,
        mean_mm: 0.15,
        crossings: 3,
    },
    // The master on rapier's multibody and the slave on rapier's joints: measured up to
    // 0.012 mm (haptic) and 0.051 mm (no haptics) a seed; no crossing on either.
    Bound {
        name: "teleop_haptic",
        per_seed_mm: 0.03,
        mean_mm: 0.015,
        crossings: 0,
    },
    Bound {
        name: "teleop_no_haptic",
        per_seed_mm: 0.1,
        mean_mm: 0.05,
        crossings: 0,
    },
];

fn on(name: &str, backend: Backend) -> ScenarioResult {
    let mut s = common::load(&format!("{name}.toml"));
    s.scenario.physics.solver = backend;
    s.scenario.physics.substeps = None;
    if let Some(m) = s.scenario.master.as_mut() {
        m.solver = backend;
        m.substeps = None;
    }
    common::run(&s)
}

#[test]
fn rapier_agrees_with_the_reduced_solvers_on_every_shipped_scenario() {
    let mut failures = Vec::new();
    let mut shipped: Vec<String> = std::fs::read_dir(common::scenario_path(""))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    shipped.sort();
    for name in &shipped {
        let bound = BOUNDS
            .iter()
            .find(|b| b.name == name)
            .unwrap_or_else(|| panic!("{name}: a shipped scenario without a bound here"));
        let (reduced, rapier) = (on(name, Backend::Reduced), on(name, Backend::Rapier));
        assert_eq!(reduced.runs.len(), rapier.runs.len());
        let mut worst = [0.0f64; 3];
        let mut worst_crossings = 0usize;
        for (a, b) in reduced.runs.iter().zip(&rapier.runs) {
            assert_eq!(a.seed, b.seed);
            let d = [
                b.errors.depth_mm - a.errors.depth_mm,
                b.errors.horizontal_mm - a.errors.horizontal_mm,
                b.errors.combined_mm - a.errors.combined_mm,
            ];
            println!(
                "{name} seed {}: reduced {:.4}/{:.4}/{:.4} mm, rapier {:.4}/{:.4}/{:.4} mm (depth/horizontal/combined), crossings {} / {}, loops {:.2e} / {:.2e} mm",
                a.seed,
                a.errors.depth_mm,
                a.errors.horizontal_mm,
                a.errors.combined_mm,
                b.errors.depth_mm,
                b.errors.horizontal_mm,
                b.errors.combined_mm,
                a.safety_crossings,
                b.safety_crossings,
                a.max_loop_error_mm,
                b.max_loop_error_mm,
            );
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x.abs());
            }
            worst_crossings = worst_crossings.max(a.safety_crossings.abs_diff(b.safety_crossings));
            // The handheld robot's loops: exact by construction on the reduced chain (its
            // links' length residual, measured 9.4e-10 mm), iterated by rapier's PGS (measured
            // 2.6–7.4 µm at 8 × 4). Bounds: ten and two times the largest.
            check(
                &mut failures,
                name,
                a.seed,
                "reduced loops",
                a.max_loop_error_mm,
                1e-8,
            );
            check(
                &mut failures,
                name,
                b.seed,
                "rapier loops",
                b.max_loop_error_mm,
                0.015,
            );
            // The master: its wrist point against the D-H FK of its measured angles and its
            // parallelograms' closures, on the rapier bodies (in f32) that follow the reduced
            // arm (measured 4.5e-8 and 3.1e-5 mm) and on rapier's multibody at 2 × 32 (0.87
            // and 0.32 µm). Bounds: twenty and three times, and twice.
            if let (Some(ta), Some(tb)) = (&a.teleop, &b.teleop) {
                println!(
                    "  master: FK {:.2e} / {:.2e} mm, loops {:.2e} / {:.2e} mm, coupling {:.2e} / {:.2e} mrad",
                    ta.max_master_fk_error_mm,
                    tb.max_master_fk_error_mm,
                    ta.max_master_loop_error_mm,
                    tb.max_master_loop_error_mm,
                    ta.max_coupling_error_mrad,
                    tb.max_coupling_error_mrad
                );
                check(
                    &mut failures,
                    name,
                    a.seed,
                    "reduced master FK",
                    ta.max_master_fk_error_mm,
                    1e-6,
                );
                check(
                    &mut failures,
                    name,
                    a.seed,
                    "reduced master loops",
                    ta.max_master_loop_error_mm,
                    1e-4,
                );
                check(
                    &mut failures,
                    name,
                    b.seed,
                    "rapier master FK",
                    tb.max_master_fk_error_mm,
                    2e-3,
                );
                check(
                    &mut failures,
                    name,
                    b.seed,
                    "rapier master loops",
                    tb.max_master_loop_error_mm,
                    7e-4,
                );
            }
        }
        let means = [
            rapier.depth_mm.mean - reduced.depth_mm.mean,
            rapier.horizontal_mm.mean - reduced.horizontal_mm.mean,
            rapier.combined_mm.mean - reduced.combined_mm.mean,
        ];
        println!(
            "{name}: worst |rapier − reduced| a seed: depth {:.4}, horizontal {:.4}, combined {:.4} mm (bound {}); means {:+.4} {:+.4} {:+.4} mm (bound {}); crossings {} (bound {})",
            worst[0], worst[1], worst[2], bound.per_seed_mm, means[0], means[1], means[2], bound.mean_mm, worst_crossings, bound.crossings
        );
        for ((what, w), m) in ["depth", "horizontal", "combined"]
            .iter()
            .zip(worst)
            .zip(means)
        {
            if w > bound.per_seed_mm {
                failures.push(format!(
                    "{name}: {what} differs by {w:.4} mm in a seed > {} mm",
                    bound.per_seed_mm
                ));
            }
            if m.abs() > bound.mean_mm {
                failures.push(format!(
                    "{name}: the mean {what} differs by {m:+.4} mm > {} mm",
                    bound.mean_mm
                ));
            }
        }
        if worst_crossings > bound.crossings {
            failures.push(format!(
                "{name}: crossings differ by {worst_crossings} in a seed > {}",
                bound.crossings
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn check(failures: &mut Vec<String>, name: &str, seed: u64, what: &str, value: f64, bound: f64) {
    if value.is_nan() || value > bound {
        failures.push(format!(
            "{name} seed {seed}: {what} {value:.3e} mm > {bound:.1e} mm"
        ));
    }
}
