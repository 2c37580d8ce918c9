//! Helpers shared by the integration tests (`mod common;` in each test file that needs them).
//! Each test binary uses a different subset, hence the `dead_code` allowance.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use surgbench::run::{self, Model, RunOptions, ScenarioResult};
use surgbench::scenario::{self, LoadedScenario};

/// A shipped scenario file, `scenarios/NAME`.
pub fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

/// A shipped scenario, loaded.
pub fn load(name: &str) -> LoadedScenario {
    scenario::load(&scenario_path(name)).expect("shipped scenario loads")
}

/// A scenario's repetitions with its own seed and count.
pub fn run(s: &LoadedScenario) -> ScenarioResult {
    run::run_scenario(
        &Model::compile(s).expect("model compiles"),
        s.scenario.seed,
        s.scenario.repeats,
        &RunOptions::default(),
        None,
    )
    .expect("scenario runs")
}

/// The committed master-arm URDF.
pub fn master_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/master/master.urdf")
}
