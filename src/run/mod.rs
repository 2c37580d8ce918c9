//! Grinding runs: a scenario compiled once into a [`Model`], and one loop ([`tick`]) that runs
//! every repetition, handheld or teleoperated, from its own data.
//!
//! One tick (one physics step, 1 kHz by default), in this order:
//!
//! ```text
//!   part                       rate                      reads                      writes
//!   ───────────────────────────────────────────────────────────────────────────────────────────
//!   1 respiration (handheld)   physics                   t                          bone pose
//!   2 operator + hand          physics                   what it sees: the burr     force on the base
//!                                                        vs the line (unassisted,   (handheld) or on
//!                                                        teleop) or the display     the master's handle
//!   3 tracker (handheld)       its own frames (20 Hz),   true base and bone poses   a sample, held for
//!                              latency and dropouts                                 the next tick
//!   4 controller + servo       [servo] rate_hz (1 kHz)   measurements only:         slider commands,
//!                              = every n-th step         tracker sample, slider     display, master
//!                                                        encoders; master encoders, motor torques;
//!                                                        tool force sensor          drive velocities
//!   5 capstans (teleop)        physics (sub-stepped)     motor torques, joints      cable springs
//!   6 cutting                  physics                   burr pose in the bone      bone voxels,
//!                                                                                   force on the tool
//!   7 rapier step              physics                   every force above          the worlds
//!   8 guard                    physics                   every body, the loops      stops a diverged
//!                                                                                   run (exit code 3)
//!   9 observers                physics (measured steps)  the Frame                  metrics, recorder
//! ```
//!
//! Plant ([`plant`]: worlds, actuators, bone), sensors ([`sensing`]), controller ([`control`],
//! the controller crate) and observers ([`observe`]) are separate parts: data flows one way,
//! and the controller sees measurements, never the world's true state. The rates are declared
//! in [`model::Rates`]; the seeds of every random stream come from [`model::Seeds`].

pub mod control;
pub mod hand;
pub mod model;
pub mod observe;
pub mod plant;
pub mod sensing;
pub mod tick;

pub use model::{planned_path, task_frame, Model, Seeds, POSITIONING_S};
pub use observe::{Frame, MasterFrame, Observer, RunResult, ScenarioResult, TeleopMetrics, Tick};
pub use tick::run_observed;

use crate::metrics::MeanSd;
use crate::output::UserError;
use std::sync::atomic::AtomicBool;

/// A master whose wrist point strays this far (m) from the D-H FK of its joint angles, or
/// whose loops open this far, has come apart in the solver: 100 times the accuracy the
/// mechanism keeps in a stable run (tests/teleop.rs). The run stops and reports itself
/// unstable ([`TeleopMetrics::unstable_at_s`]).
pub const UNSTABLE_M: f64 = 1e-4;

/// Exit code of an interrupted run (128 + SIGINT).
pub const INTERRUPTED_CODE: i32 = 130;

/// Exit code of a run that diverged (a non-finite or runaway body, open loops).
pub const DIVERGED_CODE: i32 = 3;

/// The error of a run stopped by its interrupt flag.
pub fn interrupted_error() -> UserError {
    UserError {
        code: INTERRUPTED_CODE,
        message: "interrupted".into(),
    }
}

/// The error of a run of `model` with `seed` that diverged at step `k` (time `t`).
pub fn diverged_error(model: &Model, seed: u64, k: usize, t: f64, what: &str) -> UserError {
    UserError {
        code: DIVERGED_CODE,
        message: format!(
            "{}: the simulation diverged at step {k} (t = {t:.4} s) of the repetition with seed \
             {seed}: {what}. The run is not reported; smaller steps ([physics] rate_hz, \
             substeps) or softer gains may hold it",
            model.file().display()
        ),
    }
}

/// What a run is given by its caller.
pub struct RunOptions<'a> {
    /// Set (by the CLI's Ctrl-C handler) to stop the run at its next step.
    pub interrupt: &'a AtomicBool,
    /// Counts physics steps done, if given.
    pub progress: Option<&'a indicatif::ProgressBar>,
    /// For tests of the divergence guard: a non-finite force on the tool at this step.
    pub inject_nan_at_step: Option<usize>,
}

/// A flag that is never set, for runs that cannot be interrupted.
pub static NEVER: AtomicBool = AtomicBool::new(false);

impl Default for RunOptions<'_> {
    fn default() -> Self {
        RunOptions {
            interrupt: &NEVER,
            progress: None,
            inject_nan_at_step: None,
        }
    }
}

/// Runs one repetition of `model` with `seed` (a scenario run uses seed, seed + 1, …).
pub fn run_once(model: &Model, seed: u64) -> Result<RunResult, UserError> {
    run_observed(model, seed, &RunOptions::default(), &mut |_: &Frame<'_>| {})
}

/// Runs `repeats` repetitions starting at `seed` (in parallel with rayon; the result does not
/// depend on the thread count). `first`, if given, observes the first repetition (seed
/// `seed`), e.g. the recorder.
pub fn run_scenario(
    model: &Model,
    seed: u64,
    repeats: u32,
    opts: &RunOptions<'_>,
    first: Option<&mut (dyn Observer + Send)>,
) -> Result<ScenarioResult, UserError> {
    use rayon::prelude::*;
    let first = std::sync::Mutex::new(first);
    let runs: Vec<Result<RunResult, UserError>> = (0..repeats)
        .into_par_iter()
        .map(|r| {
            let seed = seed.wrapping_add(r as u64);
            let observer = if r == 0 {
                first.lock().ok().and_then(|mut f| f.take())
            } else {
                None
            };
            match observer {
                Some(o) => run_observed(model, seed, opts, o),
                None => run_observed(model, seed, opts, &mut |_: &Frame<'_>| {}),
            }
        })
        .collect();
    // Repetitions in order: the observed one's error (it names a recording) comes first.
    let runs = runs.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(summary(model, runs))
}

/// The summary of a scenario's repetitions.
fn summary(model: &Model, runs: Vec<RunResult>) -> ScenarioResult {
    let pick = |f: fn(&RunResult) -> f64| -> MeanSd {
        MeanSd::of(&runs.iter().map(f).collect::<Vec<_>>())
    };
    let sc = &model.scenario.scenario;
    ScenarioResult {
        scenario: sc.name.clone(),
        controller: format!("{:?}", sc.controller.kind),
        depth_mm: pick(|r| r.errors.depth_mm),
        horizontal_mm: pick(|r| r.errors.horizontal_mm),
        combined_mm: pick(|r| r.errors.combined_mm),
        removed_volume_mm3: pick(|r| r.removed_volume_mm3),
        safety_crossings: runs.iter().map(|r| r.safety_crossings).sum(),
        runs,
    }
}
