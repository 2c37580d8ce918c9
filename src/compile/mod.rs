//! The compile stage: a scenario whose keys are checked ([`crate::scenario`]) becomes a
//! [`Model`]. Here the model files are read and checked (URDFs, the bone mesh, a replayed hand,
//! a calibration), the checks that need a model run (the teleoperated start within the
//! master's reach), units are converted to SI, the ideal world is applied, and every part's
//! parameters are compiled once. Nothing reads the scenario once it is compiled: a run reads
//! the [`Model`] only.

pub mod files;
pub mod model;
pub mod plan;
pub mod seeds;

pub use files::{
    apply_world, check_overrides, load, load_with, master_start, parse, parse_override,
    parse_table, planned_path, task_frame, teleop_mapping, teleop_start_problem, LoadedScenario,
    MAX_MODEL_BYTES,
};
pub use model::{Every, Mode, Model, Parts, Rates, TeleopModel, POSITIONING_S};
pub use seeds::Seeds;
