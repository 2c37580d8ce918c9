//! A repetition's whole state (`run::RunState`, the mjData beside the Model's mjModel) can be
//! snapshotted at any step and resumed: the snapshot stepped on to the end gives the same
//! result, byte for byte, as the state it was taken from and as a run never interrupted. Both
//! shipped scenario kinds (handheld, teleoperated) on the default solvers, and on rapier's.

mod common;

use surgbench::run::{self, Model, RunOptions, RunState, Unobserved};
use surgbench::world::Backend;

/// The JSON of a run's result (what `surgbench run --json` prints of it).
fn json(r: &run::RunResult) -> String {
    serde_json::to_string(r).expect("a result serializes")
}

/// Snapshots repetition `seed` of `model` at three steps (the first, one inside the run, three
/// before the end), steps both the original and the snapshot on to the end, and compares
/// their results with an uninterrupted run's.
fn snapshots_resume_to_the_same_bytes(model: &Model, seed: u64) {
    let opts = RunOptions::default();
    let whole = json(&run::run_once(model, seed).expect("the run completes"));
    let total = model.rates.total_steps();
    for k in [1, total / 3 + 7, total - 3] {
        let mut state = RunState::start(model, seed).expect("the state starts");
        state
            .run_to(model, k, &opts, &mut Unobserved)
            .expect("steps");
        assert_eq!(state.steps_taken(), k);
        let snapshot = state.clone();
        // The original runs on first: a snapshot that shared any state with it would see it
        // moved on.
        state
            .run_to(model, total, &opts, &mut Unobserved)
            .expect("the original runs on");
        let original = json(&state.finish(model, &opts));
        let mut resumed = snapshot;
        assert_eq!(resumed.steps_taken(), k);
        resumed
            .run_to(model, total, &opts, &mut Unobserved)
            .expect("the snapshot runs on");
        let resumed = json(&resumed.finish(model, &opts));
        assert_eq!(original, whole, "{}: the original at step {k}", model.name);
        assert_eq!(resumed, whole, "{}: resumed from step {k}", model.name);
    }
}

#[test]
fn paper_assisted_resumes_from_a_snapshot() {
    let s = common::load("paper_assisted.toml");
    let model = Model::compile(&s).unwrap();
    snapshots_resume_to_the_same_bytes(&model, s.scenario.seed);
}

#[test]
fn teleop_haptic_resumes_from_a_snapshot() {
    let s = common::load("teleop_haptic.toml");
    let model = Model::compile(&s).unwrap();
    assert!(model.is_teleop());
    snapshots_resume_to_the_same_bytes(&model, s.scenario.seed);
}

/// The rapier backends: the worlds' sets, islands, broad and narrow phases are cloned and
/// their pipelines made anew (2 s of each scenario, to keep the test short).
#[test]
fn the_rapier_backends_resume_from_a_snapshot() {
    for name in ["paper_assisted.toml", "teleop_haptic.toml"] {
        let mut s = common::load(name);
        s.scenario.duration_s = 2.0;
        s.scenario.physics.solver = Backend::Rapier;
        if let Some(m) = &mut s.scenario.master {
            m.solver = Backend::Rapier;
        }
        let model = Model::compile(&s).unwrap();
        snapshots_resume_to_the_same_bytes(&model, s.scenario.seed + 1);
    }
}
