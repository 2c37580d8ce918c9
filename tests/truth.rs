//! Truth stays out of the laws (issue 31, item 3). Every law is built from a `run::control::Plan`
//! alone (the plan and what the system measured before the trial) and receives only
//! `Measurements` at its ticks. For each law this test
//!
//! 1. runs a shipped scenario's repetition for a while, logging every tick's measurements and
//!    commands;
//! 2. perturbs every quantity of the compiled model that no sensor sees (the path on the bone
//!    and the bone itself, the unit's true kinematics, the cutting and contact models, the
//!    hand, the operator, the respiration, the tracker unit's bias, the physics) and rebuilds
//!    the plan from the perturbed model with the same pre-trial measurements: it must be equal;
//! 3. replays the logged measurements into a law built from that plan: its commands must equal
//!    the logged ones bit for bit (their `Debug` text: shortest round-trip floats);
//! 4. and, so that 3 could fail, replays them into a law whose registered path is 1 µm off:
//!    its commands must differ (the locked law, which follows no path, excepted).
//!
//! The field lists of `Plan` and `Measurements` are spelled out below without `..`: a field
//! added to either (a way for truth to come in) stops this test from compiling until it is
//! listed here, with where it comes from.

mod common;

use nalgebra::Vector3;
use surgbench::compile::LoadedScenario;
use surgbench::run::control::{Control, HandheldPlan, Measurements, Plan, TeleopPlan};
use surgbench::run::{Model, RunOptions, RunState, Unobserved};
use surgbench::scenario::ControllerKind;

/// Steps logged per law: 3 s of the measured phase at 1 kHz (the positioning phase too for a
/// teleoperated run), enough for the laws' estimators, the guard and the haptics to act.
const MEASURED_STEPS: usize = 3000;

/// The plan's and the measurements' fields, each with where it comes from. A new field fails to
/// compile here: add it, and say which sensor or which part of the plan gives it.
#[allow(dead_code)]
fn fields_are_all_known(p: &Plan, m: &Measurements, h: &HandheldPlan, t: &TeleopPlan) {
    let Plan {
        kind: _,     // the scenario's law
        geometry: _, // the nominal mechanism (URDF's surgbench:geometry)
        limits: _,   // the scenario's command limits
        path: _,     // the probe's registration of the planned path
        handheld: _,
        teleop: _,
        file: _, // for error messages
    } = p;
    let HandheldPlan {
        tool: _,             // the pivot calibration (a measurement before the trial)
        estimator: _,        // the estimators' own settings (sensor data sheets)
        tremor_cutoff_hz: _, // the law's setting
        guard: _,            // the guard's settings; its boundary from the plan + registration
    } = h;
    let TeleopPlan {
        params: _,     // the law's settings
        master: _,     // the master's nominal geometry
        mapping: _,    // the design's master-to-slave mapping
        haptic: _,     // the law's setting
        slave_base: _, // the tracker's registration of the fixed slave's base
        gravity: _,    // the URDF's nominal mass model at the declared mount
    } = t;
    let Measurements {
        t: _,       // the controller's clock
        tracker: _, // the optical tracker's frames
        sliders: _, // the slider encoders
        imu: _,     // the handle's IMU
        master: _,  // the master's encoders and the grinder's force sensor
    } = m;
}

/// The model with every quantity no sensor sees changed.
fn perturbed_truth(model: &Model) -> Model {
    let mut m = model.clone();
    // The path drawn on the bone (where it truly is; the law has the registration's picks).
    m.path.q1 += Vector3::new(3e-4, -2e-4, 1e-4);
    m.path.q2 += Vector3::new(-1e-4, 3e-4, -2e-4);
    m.task_in_bone = surgbench::compile::task_frame(&m.path);
    // The bone: a hole where the path starts.
    let at = m.path.q1.coords;
    m.bone.cut(&at, 2e-3);
    // The unit's true kinematics.
    m.truth.limbs[0].l += 2e-4;
    m.truth.limbs[1].c += Vector3::new(1e-4, 0.0, -1e-4);
    // The cutting and contact models.
    m.cutting.specific_energy_j_per_m3 *= 1.7;
    m.cutting.friction_coefficient *= 0.5;
    m.contact_stiffness_n_per_m *= 2.0;
    // The surgeon, the patient, the tracker unit's bias, the physics.
    m.parts.hand.stiffness_n_m *= 1.5;
    m.parts.hand.mass_kg *= 0.8;
    m.parts.operator.drift_rms_m[1] *= 1.3;
    m.parts.operator.tremor_rms_m *= 0.7;
    m.parts.respiration.amplitude_m += 1e-3;
    m.tracker_bias = None;
    m.solver.pgs_iterations += 3;
    m
}

fn debug<T: std::fmt::Debug>(v: &T) -> String {
    format!("{v:?}")
}

/// The commands a law built from `plan` gives to the logged measurements.
fn replay(plan: &Plan, log: &[(Measurements, surgbench::run::control::Commands)]) -> Vec<String> {
    let mut law = Control::new(plan).expect("the plan builds a law");
    log.iter().map(|(m, _)| debug(&law.update(m))).collect()
}

fn check(s: &LoadedScenario, label: &str) {
    let model = Model::compile(s).expect("the model compiles");
    let seed = 3;
    let mut state = RunState::start(&model, seed).expect("the state starts");
    state.log_control();
    let steps = model.rates.pre_steps + MEASURED_STEPS;
    state
        .run_to(&model, steps, &RunOptions::default(), &mut Unobserved)
        .expect("the run steps");
    let plan = state.plan().clone();
    let log = state.control_log();
    assert!(log.len() >= MEASURED_STEPS, "{label}: {} ticks", log.len());

    // 2. The plan from the perturbed truth, with the same measurements before the trial.
    let other = perturbed_truth(&model);
    let rebuilt = match (&plan.handheld, &plan.teleop) {
        (Some(h), None) => Plan::handheld(&other, plan.path.clone(), h.tool),
        (None, Some(t)) => Plan::teleop(&other, plan.path.clone(), t.slave_base, t.gravity.clone()),
        _ => unreachable!(),
    };
    assert_eq!(
        rebuilt, plan,
        "{label}: the plan read a quantity of the truth"
    );

    // 3. The law replays to the same commands, bit for bit.
    let logged: Vec<String> = log.iter().map(|(_, c)| debug(c)).collect();
    let replayed = replay(&rebuilt, log);
    let first = logged.iter().zip(&replayed).position(|(a, b)| a != b);
    assert!(
        first.is_none(),
        "{label}: tick {first:?} differs:\n  logged:   {}\n  replayed: {}",
        logged[first.unwrap()],
        replayed[first.unwrap()]
    );

    // 4. The comparison sees a change of what the law knows.
    if plan.kind != ControllerKind::Locked {
        let mut moved = plan.clone();
        moved.path.q1.z += 1e-6;
        moved.path.q2.z += 1e-6;
        assert_ne!(replay(&moved, log), logged, "{label}: the replay is blind");
    }
}

fn with(name: &str, edit: impl FnOnce(&mut surgbench::scenario::Scenario)) -> LoadedScenario {
    let mut s = common::load(name);
    edit(&mut s.scenario);
    s
}

#[test]
fn the_handheld_laws_get_no_truth() {
    use ControllerKind::*;
    check(&common::load("paper_unassisted.toml"), "locked");
    check(&common::load("paper_assisted.toml"), "virtual_fixture");
    for kind in [VirtualFixtureFeedForward, PredictiveFixture, ImuFusion] {
        let s = with("paper_assisted.toml", |sc| sc.controller.kind = kind);
        check(&s, &format!("{kind:?}"));
    }
    let guarded = with("paper_assisted.toml", |sc| {
        sc.guard.enabled = true;
        sc.guard.imu = true;
    });
    check(&guarded, "guarded, with the IMU");
}

#[test]
fn the_teleoperated_law_gets_no_truth() {
    check(&common::load("teleop_haptic.toml"), "teleop_haptic");
    check(&common::load("teleop_no_haptic.toml"), "teleop_no_haptic");
}
