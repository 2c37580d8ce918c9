//! The handheld mechanism in reduced coordinates (`physics.solver = "reduced"`) against rapier's
//! (its FK against the closed form: tests/handheld_world.rs; its statics and energy: the unit
//! tests in src/world/reduced.rs).

mod common;

use controller::fixture::SliderServo;
use nalgebra::{Point3, Vector3};
use std::path::Path;
use surgbench::world::handheld::{DriveParams, HandheldWorld};
use surgbench::world::{Backend, SolverSettings};

fn urdf() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/handheld/handheld.urdf")
}

/// The burr's path (world, per step) while the sliders' servos drive the mechanism through
/// three targets (1 s each), the base held by a stiff spring with the robot's weight carried.
fn servo_trace(backend: Backend, substeps: usize, pgs: usize) -> Vec<Point3<f64>> {
    let path = urdf();
    let g = surgbench::models::handheld_geometry_of(&path).unwrap();
    let (_, ext) = surgbench::models::load_urdf(&path).unwrap();
    let drive = DriveParams::from_actuator(&ext.actuators[0], 5000.0);
    let solver = SolverSettings {
        backend,
        substeps,
        pgs_iterations: pgs,
        ..SolverSettings::default()
    };
    let mut w = HandheldWorld::new(&path, &g, &Point3::origin(), &solver, &drive).unwrap();
    let hold = w.base_pose().translation.vector;
    let weight = Vector3::new(0.0, 0.0, 9.81 * w.total_mass());
    let mut servos = [SliderServo::new(150.0, 0.0, drive.max_speed_m_s); 3];
    let mut trace = Vec::new();
    for target in [
        Vector3::new(0.012, 0.008, 0.016),
        Vector3::new(0.007, 0.017, 0.010),
        Vector3::new(0.015, 0.012, 0.006),
    ] {
        for _ in 0..1000 {
            common::servo_step(&mut w, &hold, &weight, &mut servos, &target);
            trace.push(w.burr_centre());
        }
    }
    trace
}

/// Two formulations of the same dynamics: rapier's impulse joints converge on the reduced
/// chain's motion as their PGS iterations grow (measured, servo moves at up to 90 mm/s:
/// 924 µm apart at 8 × 4, 455 at 16 × 4, 89 at 16 × 16, 18 at 16 × 64: PGS that has not
/// converged makes the sliders' motion lag), and the reduced chain converges on itself with
/// its sub-steps (4.4 µm from 64 sub-steps at its default 2, 1.1 at 8: first order).
#[test]
fn rapier_converges_on_the_reduced_chains_motion() {
    let reference = servo_trace(Backend::Reduced, 64, 1);
    let gap = |n: usize, k: usize| worst_gap(&servo_trace(Backend::Rapier, n, k), &reference);
    let (coarse, fine) = (gap(16, 4), gap(16, 64));
    println!(
        "rapier 16x4 {:.1} µm, 16x64 {:.1} µm",
        coarse * 1e6,
        fine * 1e6
    );
    assert!(fine < 30e-6, "rapier 16 x 64 is {} µm off", fine * 1e6);
    assert!(fine < coarse / 10.0, "{fine} against {coarse}");
    let sub = |n: usize| worst_gap(&servo_trace(Backend::Reduced, n, 1), &reference);
    let (shipped, finer) = (
        sub(surgbench::scenario::PhysicsSection::REDUCED_SUBSTEPS),
        sub(8),
    );
    assert!(
        shipped < 6e-6,
        "the default sub-steps: {} µm",
        shipped * 1e6
    );
    assert!(
        finer < shipped / 2.0,
        "8 sub-steps {finer}, the default {shipped}"
    );
}

/// The burr's path (world, per measured step) and the run's metrics for `scenario` with
/// `backend` at `substeps`.
fn burr_trace(
    name: &str,
    seconds: f64,
    backend: Backend,
    substeps: usize,
    seed: u64,
) -> (Vec<Point3<f64>>, surgbench::run::RunResult) {
    use surgbench::run::{self, Frame, Model, RunOptions};
    let mut s = common::load(name);
    s.scenario.duration_s = seconds;
    s.scenario.physics.solver = backend;
    s.scenario.physics.substeps = Some(substeps);
    let m = Model::compile(&s).expect("compiles");
    let mut t = Vec::new();
    let r = run::run_observed(&m, seed, &RunOptions::default(), &mut |f: &Frame<'_>| {
        t.push(f.burr);
    })
    .expect("runs");
    (t, r)
}

fn worst_gap(a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

#[test]
#[ignore = "a measurement: prints how the burr's path moves with the solver"]
fn diag_substeps() {
    for name in ["paper_assisted.toml", "paper_unassisted.toml"] {
        let (reference, _) = burr_trace(name, 10.0, Backend::Reduced, 64, 1);
        let (rapier, r) = burr_trace(name, 10.0, Backend::Rapier, 8, 1);
        println!(
            "{name}: rapier 8x4 vs reduced 64: {:.2} µm (combined {:.4} mm)",
            worst_gap(&rapier, &reference) * 1e6,
            r.errors.combined_mm
        );
        let (rapier16, _) = burr_trace(name, 10.0, Backend::Rapier, 16, 1);
        println!(
            "{name}: rapier 8x4 vs rapier 16x4: {:.2} µm",
            worst_gap(&rapier, &rapier16) * 1e6
        );
        for n in [1, 2, 4, 8, 16, 63] {
            let (t, r) = burr_trace(name, 10.0, Backend::Reduced, n, 1);
            println!(
                "{name}: reduced {n} vs reduced 64: {:.3} µm (combined {:.4} mm)",
                worst_gap(&t, &reference) * 1e6,
                r.errors.combined_mm
            );
        }
    }
}

/// An observer reads the links' poses through the mechanism's seam (the chain's own poses; the
/// reduced backend holds no rapier bodies): reading them changes no metric, the base link is
/// where the chain has the base, and the links move.
#[test]
fn an_observer_reads_the_chain_s_links_and_changes_nothing() {
    use surgbench::run::{self, Frame, Model, RunOptions};
    let mut s = common::load("paper_assisted.toml");
    s.scenario.duration_s = 1.0;
    s.scenario.physics.solver = Backend::Reduced;
    let m = Model::compile(&s).expect("compiles");
    let plain = run::run_once(&m, 3).expect("runs");
    let (mut moved, mut offset_change): (f64, f64) = (0.0, 0.0);
    let mut start = None;
    let seen = run::run_observed(&m, 3, &RunOptions::default(), &mut |f: &Frame<'_>| {
        // The base link where the chain has the base, and the platform moving on it with the
        // sliders.
        let w = f.world;
        assert!(
            w.rapier().is_none(),
            "the reduced backend has no rapier world"
        );
        let base = w.link_pose("base").unwrap();
        let platform = w.link_pose("platform").unwrap();
        let on_base = (base.inverse() * platform).translation.vector;
        let p0 = *start.get_or_insert(on_base);
        moved = moved.max((on_base - p0).norm());
        offset_change =
            offset_change.max((base.translation.vector - w.base_pose().translation.vector).norm());
    })
    .expect("runs");
    assert_eq!(
        serde_json::to_string(&plain).unwrap(),
        serde_json::to_string(&seen).unwrap()
    );
    assert!(
        moved > 1e-4,
        "the platform's body moved {moved} m on the base's"
    );
    assert!(
        offset_change < 1e-12,
        "the base link left the chain by {offset_change} m"
    );
}
