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
//!   7 physics step             physics                   every force above          the mechanisms
//!     (reduced or rapier)      (sub-stepped)                                        (src/world)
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
pub mod course;
pub mod hand;
pub mod observe;
pub mod options;
pub mod plant;
pub mod sensing;
pub mod tick;

pub use crate::compile::{planned_path, task_frame};
pub use crate::compile::{Model, Seeds, POSITIONING_S};
pub use observe::{
    Frame, JointErrorReport, MasterFrame, Observer, RunResult, Samples, ScenarioResult,
    TeleopMetrics, Tick, TrackedSummary, Unobserved,
};
pub use options::{
    diverged_error, interrupted_error, DrilledSink, RunOptions, DIVERGED_CODE, INTERRUPTED_CODE,
    NEVER, UNSTABLE_M,
};
pub use tick::{run_observed, RunState};

use crate::metrics::MeanSd;
use crate::output::UserError;

/// Runs one repetition of `model` with `seed` (a scenario run uses seed, seed + 1, …).
pub fn run_once(model: &Model, seed: u64) -> Result<RunResult, UserError> {
    run_observed(model, seed, &RunOptions::default(), &mut Unobserved)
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
                None => run_observed(model, seed, opts, &mut Unobserved),
            }
        })
        .collect();
    // Repetitions in order: the observed one's error (it names a recording) comes first.
    let runs = runs.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(summary(model, runs))
}

/// The tracked errors' summary, when every repetition has them.
fn tracked_summary(model: &Model, runs: &[RunResult]) -> Option<observe::TrackedSummary> {
    let t: Vec<&crate::metrics::PathErrors> = runs
        .iter()
        .map(|r| r.errors_as_tracked.as_ref())
        .collect::<Option<_>>()?;
    let pick = |f: fn(&crate::metrics::PathErrors) -> f64| -> MeanSd {
        MeanSd::of(&t.iter().map(|e| f(e)).collect::<Vec<_>>())
    };
    Some(observe::TrackedSummary {
        reading: model.parts.tracker.record.name(),
        depth_mm: pick(|e| e.depth_mm),
        horizontal_mm: pick(|e| e.horizontal_mm),
        combined_mm: pick(|e| e.combined_mm),
    })
}

/// The summary of a scenario's repetitions.
fn summary(model: &Model, runs: Vec<RunResult>) -> ScenarioResult {
    let pick = |f: fn(&RunResult) -> f64| -> MeanSd {
        MeanSd::of(&runs.iter().map(f).collect::<Vec<_>>())
    };
    ScenarioResult {
        scenario: model.name.clone(),
        controller: format!("{:?}", model.controller_kind()),
        depth_mm: pick(|r| r.errors.depth_mm),
        horizontal_mm: pick(|r| r.errors.horizontal_mm),
        combined_mm: pick(|r| r.errors.combined_mm),
        removed_volume_mm3: pick(|r| r.removed_volume_mm3),
        safety_crossings: runs.iter().map(|r| r.safety_crossings).sum(),
        as_tracked: tracked_summary(model, &runs),
        runs,
    }
}
