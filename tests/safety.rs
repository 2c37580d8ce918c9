//! Issue 12's faults, each on its own, against the safety guard: what the guard does when a
//! marker is occluded, a drive stalls, a servo cycle is lost or the IMU's bias jumps; and the
//! bad-section errors.

mod common;

use controller::guard::GuardState;
use surgbench::compile::LoadedScenario;
use surgbench::run::{self, Frame, Model, RunOptions};
use surgbench::safety::faults::*;
use surgbench::scenario::ControllerKind;

/// The assisted scenario, shortened, with `kind`, the guard on and the tracker's own random
/// occlusions off (so that only the injected faults occlude).
fn guarded(kind: ControllerKind, seconds: f64) -> LoadedScenario {
    let mut s = common::load("paper_assisted.toml");
    let sc = &mut s.scenario;
    sc.duration_s = seconds;
    sc.controller.kind = kind;
    sc.guard.enabled = true;
    sc.tracker.dropout_probability = 0.0;
    s
}

fn timing(onset_s: f64, duration_s: f64) -> Timing {
    Timing {
        onset_s,
        duration_s,
        rate_hz: 0.0,
    }
}

/// The IMU bias jump of `sweeps/safety_imu.toml`: 50 mg and 1 °/s for 2 s from 1 s.
fn imu_bias_jump() -> ImuFault {
    ImuFault {
        timing: timing(1.0, 2.0),
        gyro_bias_dps: 1.0,
        accel_bias_mg: 50.0,
    }
}

/// Each measured step's (t, spindle, guard state, delivered command, result).
type Trace = Vec<(f64, bool, Option<GuardState>, nalgebra::Vector3<f64>)>;

fn trace(s: &LoadedScenario, seed: u64) -> (Trace, run::RunResult) {
    let m = Model::compile(s).expect("compiles");
    let mut t = Trace::new();
    let r = run::run_observed(&m, seed, &RunOptions::default(), &mut |f: &Frame<'_>| {
        t.push((f.t, f.spindle_on, f.control.guard, f.q_cmd));
    })
    .expect("runs");
    (t, r)
}

#[test]
fn an_occlusion_longer_than_the_threshold_stops_the_spindle_within_a_tick_of_it() {
    let mut s = guarded(ControllerKind::VirtualFixture, 2.0);
    let threshold = s.scenario.guard.tracking_loss_s;
    let onset = 0.8;
    s.scenario.faults.occlusion = Some(Occlusion {
        timing: timing(onset, 0.5),
        marker: Marker::Base,
    });
    let (t, r) = trace(&s, 1);
    // Before the first frame arrives (14 ms) the spindle waits for tracking, too.
    assert!(!t[0].1 && t.iter().find(|x| x.1).unwrap().0 < 0.02);
    let first_on = t.iter().position(|x| x.1).unwrap();
    let stop = t[first_on..]
        .iter()
        .find(|x| !x.1)
        .expect("the spindle stops");
    assert_eq!(stop.2, Some(GuardState::TrackingLost));
    // The frame step's time is the end of the step; the guard's tick at its start.
    let tick = 1e-3;
    let stopped_at = stop.0 - tick;
    assert!(
        stopped_at > onset && stopped_at <= onset + threshold + tick + 1e-9,
        "stopped at {stopped_at} s for an occlusion from {onset} s, threshold {threshold} s"
    );
    // It runs again once the marker is back (when the guard's views agree again: its IMU view
    // dead-reckoned through the occlusion), and it held still while stopped.
    let back = t
        .iter()
        .find(|x| x.0 > onset + 0.5 && x.1)
        .expect("the spindle restarts when tracking returns");
    eprintln!("runs again at {} s", back.0);
    assert!(back.0 < onset + 0.5 + 0.5, "runs again at {} s", back.0);
    let held: Vec<_> = t[first_on..]
        .iter()
        .filter(|x| x.2 == Some(GuardState::TrackingLost))
        .map(|x| x.3)
        .collect();
    assert!(held.windows(2).all(|w| w[0] == w[1]), "the robot holds");
    assert_eq!(r.safety_crossings, 0);
}

/// The deepest the burr sat in uncut bone while the guard held it with the spindle stopped
/// from `from_s` on (mm, the cap depth of the material inside its sphere), the largest force
/// the bone put on it then (N), and the run's crossings.
fn held_depth_mm(s: &LoadedScenario, seed: u64, from_s: f64) -> (f64, f64, usize) {
    let m = Model::compile(s).expect("compiles");
    let radius = 0.5e-3 * s.scenario.robot.burr_diameter_mm;
    let (mut deepest, mut force): (f64, f64) = (0.0, 0.0);
    let r = run::run_observed(&m, seed, &RunOptions::default(), &mut |f: &Frame<'_>| {
        if !f.spindle_on && f.t >= from_s {
            let c = f.bone.inverse() * f.burr;
            let (v, _) = f.bone_model.overlap(&c.coords, radius);
            deepest = deepest.max(surgbench::bone::cap_depth_m(v, radius) * 1e3);
            force = force.max(f.cutting_force.norm());
        }
    })
    .expect("runs");
    (deepest, force, r.safety_crossings)
}

#[test]
fn a_burr_held_with_its_spindle_stopped_rests_on_the_bone_instead_of_sinking_in() {
    // A second of occlusion: the guard stops the spindle and holds while the hand pushes on
    // (a surgeon who does not hold still when the burr stops: the worst case).
    let mut s = guarded(ControllerKind::VirtualFixture, 2.5);
    s.scenario.operator.holds_when_stopped = false;
    s.scenario.faults.occlusion = Some(Occlusion {
        timing: timing(0.8, 1.0),
        marker: Marker::Base,
    });
    let (depth, force, crossings) = held_depth_mm(&s, 1, 0.8);
    assert_eq!(crossings, 0);
    eprintln!("held {depth} mm deep, pushed with up to {force} N");
    // The bone is what holds it: the hand pushes on the held burr with newtons ...
    assert!(force > 1.0, "the bone pushed with {force} N at most");
    // ... which over the bone's 300 N/mm sink it tens of micrometres beyond the voxels' half
    // diagonal (0.17 mm: the voxels a cut leaves reach that far into the burr, and the
    // contact's ball is the burr less it), not the 1.5 mm to the boundary. (How far a force
    // sinks it at a given stiffness: tests/handheld_world.rs.)
    let half_diagonal = 0.5 * 3f64.sqrt() * s.scenario.bone.voxel_mm;
    assert!(
        depth < half_diagonal + 0.05,
        "held {depth} mm deep in uncut bone"
    );
}

/// How far the hand's intended P_N was from the handle's (mm) at the last step of a stop of
/// the spindle from `from_s` on, and how hard the hand pushed then (N).
fn windup_mm(s: &LoadedScenario, seed: u64, from_s: f64) -> (f64, f64) {
    let m = Model::compile(s).expect("compiles");
    let (mut lead, mut push): (f64, f64) = (0.0, 0.0);
    let mut stopped = false;
    run::run_observed(&m, seed, &RunOptions::default(), &mut |f: &Frame<'_>| {
        if f.t >= from_s && (stopped || !f.spindle_on) {
            stopped = !f.spindle_on;
            if stopped {
                lead = (f.hand_target - f.p_n).norm() * 1e3;
                push = f.hand_force.norm();
            }
        }
    })
    .expect("runs");
    (lead, push)
}

#[test]
fn a_surgeon_who_hears_the_burr_stop_holds_the_handle_instead_of_winding_up_the_grip() {
    // Two seconds of occlusion. Once the stop has lasted the operator's visual delay, the
    // hand holds the handle where it is: at the end its target is within the tremor (0.1 mm
    // RMS per axis) and the learned cutting load's give (1–2 N over the grip's 500 N/m) of the
    // handle. A hand that pushes on moves its target on (2 mm/s along the path) and corrects
    // what it sees: its grip's spring winds up.
    let mut s = guarded(ControllerKind::VirtualFixture, 3.5);
    s.scenario.faults.occlusion = Some(Occlusion {
        timing: timing(0.8, 2.0),
        marker: Marker::Base,
    });
    let from = 0.8 + s.scenario.guard.tracking_loss_s + s.scenario.operator.visual_delay_s + 0.01;
    let (held, held_push) = windup_mm(&s, 1, from);
    s.scenario.operator.holds_when_stopped = false;
    let (pushed, pushed_push) = windup_mm(&s, 1, from);
    eprintln!(
        "target to handle while stopped: {held:.3} mm ({held_push:.2} N) holding, \
         {pushed:.3} mm ({pushed_push:.2} N) pushing on"
    );
    assert!(held < 1.5, "held: the target {held} mm from the handle");
    // (The stopped burr slides along its groove under the push, so the handle takes up part
    // of the 3.4 mm the intended course moves on: about 2 mm of it stays in the grip, beyond
    // the bound a holding hand keeps.)
    assert!(
        pushed > 1.5 && pushed > 5.0 * held,
        "pushing on: the target {pushed} mm from the handle"
    );
    assert!(
        pushed_push > 2.0 * held_push,
        "{pushed_push} N against {held_push} N"
    );
}

#[test]
fn a_drive_stall_engages_the_guard() {
    // The stalled slider holds (its velocity loop yields only at load / gain, about
    // 0.2 mm/s here) while the command moves on with the hand: the guard latches once they
    // are 1 mm apart for 20 ms, which takes the hand's drift some seconds.
    let mut s = guarded(ControllerKind::VirtualFixture, 6.0);
    s.scenario.faults.drive_stall = Some(DriveStall {
        timing: timing(0.5, 5.5),
        slider: 2,
    });
    let (t, _) = trace(&s, 1);
    let fault = t
        .iter()
        .find(|x| x.2 == Some(GuardState::DriveFault))
        .expect("the guard sees the stall");
    assert!(fault.0 > 0.5);
    assert!(t.iter().filter(|x| x.0 >= fault.0).all(|x| !x.1), "latched");
}

#[test]
fn a_lost_servo_cycle_holds_the_last_command() {
    let mut s = guarded(ControllerKind::ImuFusion, 1.0);
    s.scenario.guard.enabled = false;
    let (onset, lost) = (0.5, 0.005);
    s.scenario.faults.missed_servo = Some(Plain {
        timing: timing(onset, lost),
    });
    let (t, _) = trace(&s, 1);
    // The command the drives had at the step before the loss, and every one during it.
    let before = t
        .iter()
        .rev()
        .find(|x| x.0 - 1e-3 < onset - 1e-9)
        .unwrap()
        .3;
    let during: Vec<_> = t
        .iter()
        .filter(|x| x.0 - 1e-3 >= onset - 1e-9 && x.0 - 1e-3 < onset + lost - 1e-9)
        .collect();
    assert_eq!(during.len(), 5);
    assert!(during.iter().all(|x| x.3 == before), "held");
    // The IMU law moves the command at every tick otherwise.
    let after = t
        .iter()
        .find(|x| x.0 - 1e-3 > onset + lost + 1e-9)
        .unwrap()
        .3;
    assert_ne!(after, before);
}

/// `s` on each of `seeds`: no crossing, and the burr's lowest point never reaches the boundary.
fn assert_stays_above_the_boundary(s: &LoadedScenario, seeds: impl IntoIterator<Item = u64>) {
    for seed in seeds {
        let (_, r) = trace(s, seed);
        assert_eq!(r.safety_crossings, 0, "seed {seed}");
        assert!(
            r.max_penetration_mm < 0.0,
            "seed {seed}: {}",
            r.max_penetration_mm
        );
    }
}

#[test]
fn an_imu_bias_jump_does_not_push_the_burr_beyond_the_boundary() {
    let mut s = guarded(ControllerKind::ImuFusion, 4.0);
    s.scenario.faults.imu = Some(imu_bias_jump());
    assert_stays_above_the_boundary(&s, 1..=3);
}

/// The safety sweeps' base scenario with the paper's law locked (the robot does not move
/// unless a guard moves it), guarded, the guard with or without the handle's IMU.
fn locked_in_the_safety_scenario(imu: bool) -> LoadedScenario {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/scenarios/safety.toml");
    let mut s = surgbench::compile::load(&path).expect("the safety scenario loads");
    s.scenario.controller.kind = ControllerKind::Locked;
    s.scenario.guard.enabled = true;
    s.scenario.guard.imu = imu;
    s
}

#[test]
fn the_guard_with_the_handles_imu_keeps_a_hand_driven_burr_above_the_boundary() {
    // Seeds 1–40 of the safety scenario, the robot held: the hand's drift and tremor take the
    // burr through the boundary in some; a guard that sees the hand only at the tracker's 20 Hz
    // lets some through (its view is up to a millimetre late), one that also fuses the IMU
    // lifts every one in time. Both guard the boundary as registered (the probe's picks place
    // it), not the true one. Measured on the ISO 2768-f unit with its drive train: the
    // tracker-only guard let 6 runs through, 0.16–0.36 mm deep (8, 0.008–0.51 mm, when it was
    // given the true boundary); with the IMU none, the burr's lowest point at least 0.27 mm
    // above the boundary.
    let (mut through, mut acted) = (0, false);
    for seed in 1..=40 {
        let (_, tracker_only) = trace(&locked_in_the_safety_scenario(false), seed);
        through += usize::from(tracker_only.safety_crossings > 0);
        let (t, with_imu) = trace(&locked_in_the_safety_scenario(true), seed);
        assert_eq!(with_imu.safety_crossings, 0, "seed {seed}");
        assert!(
            with_imu.max_penetration_mm < 0.0,
            "seed {seed}: {}",
            with_imu.max_penetration_mm
        );
        acted |= t.iter().any(|x| x.2 == Some(GuardState::Retracting));
    }
    // Half the measured 6: a tracker-only guard that became as good as the fused one crosses it.
    assert!(
        through >= 3,
        "the tracker-only guard let {through} of 40 through"
    );
    assert!(acted, "the guard with the IMU acted");
}

/// Seeds 2, 7, 91 and 209 of `sweeps/safety_imu.toml`'s guarded `locked` cell: the IMU's bias
/// jumps back at the end of the fault (3 s) while the hand moves the base down at 14–17 mm/s;
/// the IMU view is wrong until the next tracker frame and the tracker view lags the hand. On
/// seeds 2, 7 and 91 both were about 0.5 mm high and agreed: before the guard latched its
/// distrust of an IMU that had reset once, these crossed (5, 1 and 1 times, up to 0.17 mm
/// deep; 8 of 1000 seeds crossed), and since then it lifts no higher than the tracker view's
/// lower bound (fix 8). On seed 209 the IMU view was 1.4 mm high and the tracker's 2.5 mm
/// (a hand reversing between frames): with fix 8 alone it crossed (0.03 mm); now the lift
/// takes the whole of the views' disagreement off (fix 9).
#[test]
fn a_guard_that_has_seen_its_imu_reset_distrusts_it_when_it_lifts() {
    let mut s = locked_in_the_safety_scenario(true);
    s.scenario.faults.imu = Some(imu_bias_jump());
    assert_stays_above_the_boundary(&s, [2, 7, 91, 209]);
}

#[test]
fn bad_fault_and_controller_sections_exit_2_listing_every_problem() {
    let dir = tempfile_dir("bad_faults");
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let text = std::fs::read_to_string(common::scenario_path("paper_assisted.toml"))
        .unwrap()
        .replace("../models", models.to_str().unwrap())
        .replace(
            "kind = \"virtual_fixture\"",
            "kind = \"imu_fusion\"\nhorizon_s = -1",
        )
        + "\n[imu]\naccel_noise_ug_rthz = -5\n\n[guard]\nenabled = true\nmargin_mm = 9\n\n\
           [faults.occlusion]\nmarker = \"hand\"\n\n[faults.encoder]\nslider = 7\n\n\
           [faults.drive_stall]\nonset_s = -1\n\n[faults.sparks]\nrate_hz = 1\n";
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_surgbench"))
        .args(["run", "--quiet"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for key in [
        "controller.horizon_s",
        "imu.accel_noise_ug_rthz",
        "guard.margin_mm",
        "faults.occlusion.marker",
        "faults.encoder.slider",
        "faults.drive_stall.onset_s",
        "sparks",
    ] {
        assert!(err.contains(key), "{key} not reported:\n{err}");
    }
}

fn tempfile_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("surgbench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
