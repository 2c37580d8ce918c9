//! Acceptance tests of the grinding scenarios (issue 3): the shipped scenario files, run with
//! their own seeds, must show what the paper claims and what the bench's models must hold.
//! The runs are shared between the tests of this file (each scenario is simulated once).

use std::sync::OnceLock;
use surgbench::calibrate::{PAPER_UNASSISTED_DEPTH_MM, PAPER_UNASSISTED_HORIZONTAL_MM};
use surgbench::compile::LoadedScenario;
use surgbench::run::{self, RunResult, ScenarioResult};
use surgbench::scenario::ControllerKind;

mod common;
use common::{load, run};

/// The scenario with the robot locked (unassisted).
fn unassisted_variant(mut s: LoadedScenario) -> LoadedScenario {
    s.scenario.controller.kind = ControllerKind::Locked;
    s.scenario.name += "_unassisted";
    s
}

struct Runs {
    assisted: ScenarioResult,
    unassisted: ScenarioResult,
    resp_assisted: ScenarioResult,
    resp_unassisted: ScenarioResult,
}

fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let resp = load("respiration_assisted.toml");
        Runs {
            assisted: run(&load("paper_assisted.toml")),
            unassisted: run(&load("paper_unassisted.toml")),
            resp_unassisted: run(&unassisted_variant(resp.clone())),
            resp_assisted: run(&resp),
        }
    })
}

fn combined(r: &RunResult) -> f64 {
    r.errors.combined_mm
}

#[test]
fn assisted_beats_unassisted_for_every_seed() {
    let r = runs();
    assert_eq!(r.assisted.runs.len(), 5);
    for (a, u) in r.assisted.runs.iter().zip(&r.unassisted.runs) {
        assert_eq!(a.seed, u.seed);
        assert!(
            combined(a) < combined(u),
            "seed {}: assisted {} mm, unassisted {} mm",
            a.seed,
            combined(a),
            combined(u)
        );
        assert!(
            a.errors.depth_mm < u.errors.depth_mm,
            "depth, seed {}",
            a.seed
        );
        assert!(
            a.errors.horizontal_mm < u.errors.horizontal_mm,
            "horizontal, seed {}",
            a.seed
        );
    }
}

#[test]
fn assisted_combined_error_is_below_one_millimetre() {
    for a in &runs().assisted.runs {
        assert!(combined(a) < 1.0, "seed {}: {} mm", a.seed, combined(a));
    }
}

/// The calibration was fitted on seeds 1001…; the scenario's seeds 1…5 must land within two
/// standard errors of the paper's five-repetition means (sd 0.29 and 0.41 mm, docs/references.md §4).
#[test]
fn unassisted_lies_within_the_calibration_band() {
    let u = &runs().unassisted;
    let band = |sd: f64| 2.0 * sd / 5f64.sqrt();
    assert!(
        (u.depth_mm.mean - PAPER_UNASSISTED_DEPTH_MM).abs() < band(0.29),
        "depth {} vs {}",
        u.depth_mm.mean,
        PAPER_UNASSISTED_DEPTH_MM
    );
    assert!(
        (u.horizontal_mm.mean - PAPER_UNASSISTED_HORIZONTAL_MM).abs() < band(0.41),
        "horizontal {} vs {}",
        u.horizontal_mm.mean,
        PAPER_UNASSISTED_HORIZONTAL_MM
    );
}

#[test]
fn the_same_seed_gives_identical_metrics() {
    let s = load("paper_assisted.toml");
    let a = run::run_once(&run::Model::compile(&s).unwrap(), 3).unwrap();
    let b = run::run_once(&run::Model::compile(&s).unwrap(), 3).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    // The parallel scenario run gives the same bytes for that seed.
    let from_scenario = &runs().assisted.runs[2];
    assert_eq!(from_scenario.seed, 3);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(from_scenario).unwrap()
    );
}

#[test]
fn loops_stay_closed_within_ten_micrometres_over_whole_runs() {
    let r = runs();
    for res in [&r.assisted, &r.unassisted, &r.resp_assisted] {
        for x in &res.runs {
            assert!(
                x.max_loop_error_mm < 0.01,
                "{} seed {}: loop error {} mm",
                res.scenario,
                x.seed,
                x.max_loop_error_mm
            );
        }
    }
}

/// With exact registration (the ideal world) the fixture keeps the burr above the boundary.
/// With the real experiment's errors it need not: a probe pick 0.15 mm (sd) off in depth moves
/// the path the robot follows towards the boundary, and `surgbench predict` reports how often
/// the burr then crosses it (docs/scenarios.md).
#[test]
fn the_burr_never_crosses_the_safety_boundary_when_assisted_in_the_ideal_world() {
    for name in ["paper_assisted.toml", "respiration_assisted.toml"] {
        let mut s = load(name);
        s.scenario.world = surgbench::sources::WorldKind::Ideal;
        let res = run(&s);
        for x in &res.runs {
            assert_eq!(x.safety_crossings, 0, "{} seed {}", res.scenario, x.seed);
            assert!(x.max_penetration_mm <= 0.0);
        }
    }
}

#[test]
fn respiration_hurts_the_unassisted_operator_but_not_the_fixture() {
    let r = runs();
    for a in &r.resp_assisted.runs {
        assert!(combined(a) < 1.0, "seed {}: {} mm", a.seed, combined(a));
    }
    assert!(
        r.resp_unassisted.combined_mm.mean > r.unassisted.combined_mm.mean,
        "with respiration {} mm, without {} mm",
        r.resp_unassisted.combined_mm.mean,
        r.unassisted.combined_mm.mean
    );
}

#[test]
fn removed_volume_matches_the_swept_burr_volume() {
    let s = load("paper_assisted.toml");
    let mut traj = Vec::new();
    let result = run::run_observed(
        &run::Model::compile(&s).unwrap(),
        1,
        &run::RunOptions::default(),
        &mut |f: &run::Frame<'_>| {
            if f.step.is_multiple_of(5) {
                traj.push((f.bone.inverse() * f.burr).coords);
            }
        },
    )
    .unwrap();
    let bone = run::Model::compile(&s).unwrap().bone;
    let radius = 0.5 * s.scenario.robot.burr_diameter_mm * 1e-3;
    // The entry hole at the start is part of both.
    let swept = surgbench::bone::swept_volume_m3(&traj, radius, bone.config(), 5e-5) * 1e9;
    let rel = (result.removed_volume_mm3 - swept) / swept;
    assert!(
        rel.abs() < 0.10,
        "removed {} mm³, swept {} mm³ ({:+.1} %)",
        result.removed_volume_mm3,
        swept,
        rel * 100.0
    );
}
