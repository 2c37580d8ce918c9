//! The error sources of issue 11, each on its own: what it alone does to the robot, the tracker's
//! record or the metrics, measured in the bench's own worlds.

mod common;

use controller::asbuilt::AsBuilt;
use controller::fixture::{home_q, Kinematics};
use controller::handheld::HandheldGeometry;
use nalgebra::Vector3;
use surgbench::compile::LoadedScenario;
use surgbench::experiment::{bench::Bench, calibration, positioning};
use surgbench::run::{self, Model, RunOptions};
use surgbench::sources::unit::{BuiltGeometry, Deviations};
use surgbench::sources::{BuildClass, RegistrationSection, UnitSection, WorldKind};

/// The assisted scenario in the ideal world, shortened: every source off, to switch one on.
fn ideal(seconds: f64) -> LoadedScenario {
    let mut s = common::load("paper_assisted.toml");
    let sc = &mut s.scenario;
    sc.duration_s = seconds;
    sc.world = WorldKind::AsBuilt;
    sc.unit = sc.unit.ideal();
    sc.unit.tool_stiffness_n_per_mm = 0.0;
    sc.registration = RegistrationSection::ideal();
    sc.tracker.bias_rms_m = 0.0;
    sc.operator.tremor_trial_log_sd = 0.0;
    sc.operator.drift_trial_log_sd = 0.0;
    s
}

fn run1(s: &LoadedScenario, seed: u64) -> run::RunResult {
    let m = Model::compile(s).expect("compiles");
    run::run_scenario(&m, seed, 1, &RunOptions::default(), None)
        .expect("runs")
        .runs
        .remove(0)
}

#[test]
fn a_pure_homing_offset_moves_the_burr_by_that_offset_along_z() {
    let g = HandheldGeometry::paper_optimum();
    let delta = 0.05e-3;
    let mut dev = Deviations::zero();
    dev.dq = [delta; 3];
    let b = BuiltGeometry { nominal: g, dev };
    // The unit's kinematics …
    let q = home_q(&g);
    let p = b.kinematics().fk(&q).unwrap() - AsBuilt::nominal(&g).fk(&q).unwrap();
    assert!((p - Vector3::new(0.0, 0.0, delta)).norm() < 1e-12, "{p}");
    // … and its rapier world, settled at the same encoder readings.
    let nominal = Model::compile(&ideal(1.0)).unwrap();
    let mut model = nominal.clone();
    let urdf = surgbench::models::cache::cached_unit_model(&b, "test-homing").unwrap();
    model.robot = surgbench::world::Urdf::load(&urdf).unwrap();
    let at = |m: &Model| {
        let mut bench = Bench::new(m, 1).unwrap();
        bench.move_to(&q);
        bench.burr()
    };
    let d = at(&model) - at(&nominal);
    assert!(
        (d - Vector3::new(0.0, 0.0, delta)).norm() < 1e-6,
        "the world's burr moved by {d} for a {delta} m homing offset"
    );
}

#[test]
fn a_unit_s_world_follows_its_own_kinematics_not_the_nominal_ones() {
    // Tolerances ten times the defaults, so that the unit is far from nominal.
    let mut s = ideal(1.0);
    s.scenario.unit = UnitSection {
        seed: 3,
        class: BuildClass::Iso2768M,
        burr_tolerance_mm: Some(0.5),
        ..UnitSection::default().ideal()
    };
    let model = Model::compile(&s).unwrap();
    let exact = Model::compile(&ideal(1.0)).unwrap();
    let mut far = 0.0f64;
    let mut worst = 0.0f64;
    for (x, y, z) in [(0.0, 0.0, 0.0), (6.0, -4.0, 5.0), (-7.0, 3.0, -6.0)] {
        let p = Vector3::from(controller::handheld::PAPER_TARGET_CENTRE_M)
            + Vector3::new(x, y, z) * 1e-3;
        let q = controller::handheld::ik(&model.geometry, &p).unwrap();
        let (mut b, mut e) = (
            Bench::new(&model, 1).unwrap(),
            Bench::new(&exact, 1).unwrap(),
        );
        let w = b.move_to(&q);
        let w_exact = e.move_to(&q);
        // The solver's own sag is the same in both worlds; what is left is the unit's geometry.
        let sag = w_exact - controller::handheld::fk(&exact.geometry, &e.encoders()).unwrap();
        let fk = model.truth.fk(&b.encoders()).unwrap();
        worst = worst.max((w - sag - fk).norm());
        far = far.max((fk - p).norm());
    }
    assert!(far > 0.1e-3, "the unit should be far from nominal: {far}");
    assert!(
        worst < 2e-6,
        "the world differs from the unit's kinematics by {worst} m"
    );
}

#[test]
fn an_ideal_unit_positions_within_a_hundredth_of_a_millimetre() {
    let mut s = common::load("paper_assisted.toml");
    s.scenario.world = WorldKind::Ideal;
    let m = Model::compile(&s).unwrap();
    let r = positioning::run_unit(&m, &m.kinematics, positioning::CMM_SD_MM, 1).unwrap();
    assert!(r.summary.max_ap_mm < 0.01, "{:?}", r.summary);
    // The default unit does not: its burr offset alone is of the order of 0.05 mm.
    let m = Model::compile(&common::load("paper_assisted.toml")).unwrap();
    let built = positioning::run_unit(&m, &m.kinematics, positioning::CMM_SD_MM, 1).unwrap();
    assert!(built.summary.mean_ap_mm > 2.0 * r.summary.mean_ap_mm);
}

#[test]
fn calibration_recovers_injected_parameters() {
    let g = HandheldGeometry::paper_optimum();
    let u = UnitSection::default();
    let truth = BuiltGeometry {
        nominal: g,
        dev: Deviations::draw(&u),
    }
    .kinematics();
    let links = [truth.limbs[0].l, truth.limbs[1].l, truth.limbs[2].l];
    let poses = calibration::poses(&g);
    let data = |sd: f64, seed: u64| calibration::synthetic(&truth, &poses, sd, seed);
    // Without noise, exactly.
    let (_, id) = calibration::identify(&g, &data(0.0, 1), 1e-6, links, &truth).unwrap();
    assert!(id.converged);
    for i in 0..id.names.len() {
        assert!(
            (id.identified[i] - id.truth[i]).abs() < 1e-9,
            "{}: {} vs {}",
            id.names[i],
            id.identified[i],
            id.truth[i]
        );
    }
    // With the CMM's 1 µm noise: the c parameters within a tenth of the 0.02 mm tolerance,
    // every identified one within 4 predicted sd.
    let sd = positioning::CMM_SD_MM * 1e-3;
    let (_, id) = calibration::identify(&g, &data(sd, 2), sd, links, &truth).unwrap();
    for i in 0..id.names.len() {
        let err = (id.identified[i] - id.truth[i]).abs();
        if id.names[i].starts_with('c') {
            assert!(err < 0.1 * 0.02e-3, "{}: error {err}", id.names[i]);
        }
        if calibration::is_identified(i) {
            assert!(
                err < 4.0 * id.predicted_sd[i],
                "{}: error {err}",
                id.names[i]
            );
        }
    }
    // The pose set identifies every parameter it fits: the Jacobian has full rank.
    let sv = &id.singular_values;
    assert!(sv[sv.len() - 1] > 1e-6 * sv[0], "{sv:?}");
}

#[test]
fn calibrated_kinematics_position_better_than_nominal_ones() {
    let s = common::load("paper_assisted.toml");
    let model = Model::compile(&s).unwrap();
    let sd = positioning::CMM_SD_MM * 1e-3;
    let data = calibration::measure(&model, sd, 1).unwrap();
    let links = calibration::measure_links(&model, sd, 1);
    let (k, _) = calibration::identify(&model.geometry, &data, sd, links, &model.truth).unwrap();
    let before = positioning::run_unit(&model, &model.kinematics, 0.001, 1).unwrap();
    let after = positioning::run_unit(&model, &Kinematics::Identified(k), 0.001, 1).unwrap();
    assert!(
        after.summary.mean_ap_mm < 0.5 * before.summary.mean_ap_mm,
        "before {:?}, after {:?}",
        before.summary,
        after.summary
    );
}

#[test]
fn a_pivot_error_moves_the_true_path_but_not_the_tracked_one() {
    use surgbench::sensors::tracker::RecordReading;
    // The record from the base's marker and the believed FK (with the tool-side marker, the
    // record sees the true burr: the last assertion).
    let mut i = ideal(4.0);
    i.scenario.tracker.record = RecordReading::BaseAndFk;
    let base = run1(&i, 1);
    let mut s = i.clone();
    s.scenario.registration.pivot_sd_mm = 0.5;
    let r = run1(&s, 1);
    let t = r.errors_as_tracked.unwrap();
    // The controller steers its believed burr onto the path: the truth moves off by the error,
    // the tracker's record (the same belief) does not.
    assert!(
        r.errors.combined_mm > base.errors.combined_mm + 0.2,
        "{} vs {}",
        r.errors.combined_mm,
        base.errors.combined_mm
    );
    let tb = base.errors_as_tracked.unwrap();
    assert!(
        (t.combined_mm - tb.combined_mm).abs() < 0.05,
        "{t:?} vs {tb:?}"
    );
    // The tool-side marker's record moves off with the truth.
    s.scenario.tracker.record = RecordReading::ToolMarker;
    let tool = run1(&s, 1).errors_as_tracked.unwrap();
    assert!(
        tool.combined_mm > tb.combined_mm + 0.2,
        "{} vs {}",
        tool.combined_mm,
        tb.combined_mm
    );
}

#[test]
fn a_probe_registration_error_moves_the_assisted_path_off_the_drawn_line() {
    let base = run1(&ideal(4.0), 1);
    let mut s = ideal(4.0);
    // Large enough (the key's bound) that the picks' offset dominates the operator's error.
    s.scenario.registration.probe_sd_mm = 3.0;
    // The picks of this trial, and the registered line's mean distance (across the path, in y
    // and z) from the drawn one over the part the burr covers.
    let reg = surgbench::sources::Registration::draw(
        &s.scenario.registration,
        surgbench::run::Seeds::of(1).registration,
    );
    // Q1Q2 runs along x on the block (scenario: (−10, 0, −1) → (10, 0, −1) mm); at the drawn
    // line's x, the registered line lies off it by (y, z).
    let (q1, q2) = (
        Vector3::new(-10e-3, 0.0, -1e-3) + reg.q1,
        Vector3::new(10e-3, 0.0, -1e-3) + reg.q2,
    );
    let offset = |t: f64| {
        let x = -10e-3 + 20e-3 * t;
        let p = q1 + (q2 - q1) * ((x - q1.x) / (q2.x - q1.x));
        p.y.hypot(p.z + 1e-3) * 1e3
    };
    let covered = 4.0 * 2.0 / 20.0; // 4 s at 2 mm/s of the 20 mm path
    let mean_offset = (0..100)
        .map(|k| offset(covered * (k as f64 + 0.5) / 100.0))
        .sum::<f64>()
        / 100.0;
    assert!(mean_offset > 0.1, "this seed's picks: {reg:?}");
    let r = run1(&s, 1);
    // The robot follows the registered path: the truth is off by about the picks' offset (less
    // a little: the offset adds to the operator's error as a vector) …
    let extra = r.errors.combined_mm - base.errors.combined_mm;
    assert!(
        extra > 0.7 * mean_offset && extra < mean_offset + 0.1,
        "true error {} vs {} with the picks {mean_offset} mm off",
        r.errors.combined_mm,
        base.errors.combined_mm
    );
    // … while against the registered path it stays close to before (a steeper path costs the
    // robot a little): the paper's measurement hardly sees the registration.
    let (t, tb) = (
        r.errors_as_tracked.unwrap(),
        base.errors_as_tracked.unwrap(),
    );
    assert!(
        (t.combined_mm - tb.combined_mm).abs() < 0.1 * extra,
        "{t:?} vs {tb:?}"
    );
}

/// Runs seed 1 of the ideal world with `change` applied and asserts that the true combined
/// error rises by more than `by_mm`.
fn raises_the_true_error(change: impl FnOnce(&mut surgbench::scenario::Scenario), by_mm: f64) {
    let base = run1(&ideal(4.0), 1);
    let mut s = ideal(4.0);
    change(&mut s.scenario);
    let r = run1(&s, 1);
    assert!(
        r.errors.combined_mm > base.errors.combined_mm + by_mm,
        "{} vs {}",
        r.errors.combined_mm,
        base.errors.combined_mm
    );
}

#[test]
fn the_tracker_s_bias_moves_the_record_by_its_gradient_between_markers() {
    // A strong short field: the base and bone markers, 0.2 m apart, see different biases.
    raises_the_true_error(
        |s| {
            s.tracker.bias_rms_m = 1e-3;
            s.tracker.bias_length_m = 0.1;
        },
        0.1,
    );
}

#[test]
fn compliance_deflects_the_burr_under_the_cutting_force() {
    // 1.6 N of feed force against 2 N/mm: 0.8 mm of deflection along the path (which the
    // metric does not see, but where the path climbs or the burr is fed down some of it is
    // depth) and, from the walking friction's 0.5 N across it, 0.2 mm to the side: the groove
    // moves by a tenth of a millimetre or so, towards the hand's own error or away from it.
    let base = run1(&ideal(4.0), 1);
    let mut s = ideal(4.0);
    s.scenario.unit.tool_stiffness_n_per_mm = 2.0;
    let r = run1(&s, 1);
    let moved = (r.errors.combined_mm - base.errors.combined_mm).abs();
    assert!(
        moved > 0.05,
        "combined {} vs {} mm",
        r.errors.combined_mm,
        base.errors.combined_mm
    );
}

#[test]
fn the_operator_varies_between_trials_as_its_log_sd_says() {
    let op = common::load("paper_assisted.toml").scenario.operator;
    let logs: Vec<f64> = (0..4000u64)
        .map(|k| (op.for_trial(k).tremor_rms_m / op.tremor_rms_m).ln())
        .collect();
    let mean = logs.iter().sum::<f64>() / logs.len() as f64;
    let sd = (logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / logs.len() as f64).sqrt();
    assert!((sd - op.tremor_trial_log_sd).abs() < 0.03, "{sd}");
    assert!(mean.abs() < 0.03, "{mean}");
    let mut fixed = op.clone();
    fixed.tremor_trial_log_sd = 0.0;
    fixed.drift_trial_log_sd = 0.0;
    assert_eq!(fixed.for_trial(7), fixed);
}

/// Every prior `surgbench predict` samples is a scenario key whose default lies in it.
#[test]
fn every_prior_names_a_scenario_key_and_its_default_lies_in_range() {
    let keys = surgbench::scenario::all_keys();
    for p in surgbench::sources::PRIORS {
        let k = keys
            .iter()
            .find(|k| k.key == p.key)
            .unwrap_or_else(|| panic!("{} is not a scenario key", p.key));
        assert!(p.lo < p.hi, "{}", p.key);
        if let Ok(d) = k.default.parse::<f64>() {
            assert!(
                (p.lo..=p.hi).contains(&d) || p.is_seed(),
                "{}: default {d} outside the prior {}–{}",
                p.key,
                p.lo,
                p.hi
            );
        }
        assert!(p.at(0.0) >= p.lo * (1.0 - 1e-12) && p.at(0.999_999) <= p.hi * (1.0 + 1e-12));
        if !p.choices.is_empty() {
            // A choice prior: weights summing to 1, every choice one of the key's, the
            // default among them, and each choice's quantile mapping back to it.
            let surgbench::validate::Kind::Choice(allowed) = k.kind else {
                panic!("{} has choices but is not a choice key", p.key)
            };
            let total: f64 = p.choices.iter().map(|(_, w)| w).sum();
            assert!(
                (total - 1.0).abs() < 1e-12,
                "{}: weights sum to {total}",
                p.key
            );
            for (c, _) in p.choices {
                assert!(allowed.contains(c), "{}: {c}", p.key);
                let u = p.quantile_of(&serde_json::Value::from(*c)).unwrap();
                assert_eq!(p.choice_at(u), Some(*c));
            }
            assert!(
                p.choices
                    .iter()
                    .any(|(c, _)| k.default == format!("\"{c}\"")),
                "{}: default {} is not among the prior's choices",
                p.key,
                k.default
            );
        }
    }
}

/// Where the burr of `model`'s unit settles (base frame, m) for the slider commands `path`,
/// the last one measured, after homing stream `homing`.
fn settle(model: &Model, homing: u64, path: &[Vector3<f64>]) -> Vector3<f64> {
    let mut bench = Bench::new(model, homing).unwrap();
    let mut p = Vector3::zeros();
    for q in path {
        p = bench.move_to(q);
    }
    p
}

/// The ideal model with `unit` changed as `f` says (the drive train is the unit's).
fn ideal_with(f: impl FnOnce(&mut UnitSection)) -> Model {
    let mut m = Model::compile(&ideal(1.0)).unwrap();
    f(&mut m.parts.unit);
    m
}

#[test]
fn a_tilted_tool_moves_the_burr_by_e_times_the_tilt() {
    let g = HandheldGeometry::paper_optimum();
    let mut dev = Deviations::zero();
    // 2 mrad about y: the burr, e ≈ 117 mm below the clamp, moves by +e·2 mrad in x.
    dev.mount_tilt = [0.0, 2e-3];
    let b = BuiltGeometry { nominal: g, dev };
    let nominal = Model::compile(&ideal(1.0)).unwrap();
    let mut model = nominal.clone();
    let urdf = surgbench::models::cache::cached_unit_model(&b, "test-mount-tilt").unwrap();
    model.robot = surgbench::world::Urdf::load(&urdf).unwrap();
    let q = home_q(&g);
    let d = settle(&model, 1, &[q]) - settle(&nominal, 1, &[q]);
    let expected = Vector3::new(g.e_m * 2e-3, 0.0, 0.0);
    assert!(expected.x > 0.2e-3, "{expected}");
    assert!(
        (d - expected).norm() < 1e-6,
        "the burr moved by {d} for a 2 mrad tilt (expected {expected})"
    );
}

#[test]
fn the_tolerance_class_scales_the_positioning_error() {
    // Twelve units of each class, measured as the paper did (nominal IK, CMM).
    let median_mean_ap = |class: BuildClass| {
        let mut v: Vec<f64> = (1..=12)
            .map(|seed| {
                let mut s = common::load("paper_assisted.toml");
                s.scenario.unit.class = class;
                s.scenario.unit.seed = seed;
                let m = Model::compile(&s).unwrap();
                positioning::run_unit(&m, &m.kinematics, positioning::CMM_SD_MM, 1)
                    .unwrap()
                    .summary
                    .mean_ap_mm
            })
            .collect();
        v.sort_by(f64::total_cmp);
        0.5 * (v[5] + v[6])
    };
    let (p, f, m) = (
        median_mean_ap(BuildClass::Precision),
        median_mean_ap(BuildClass::Iso2768F),
        median_mean_ap(BuildClass::Iso2768M),
    );
    // Medium's bands are twice fine's but for the burr's seating (the same ±0.1 mm in every
    // class): the ratio lies a little below 2. Fine's are 5–8 times precision's. Measured at
    // the commit that added the classes: 0.067, 0.383, 0.783 mm over 20 units.
    assert!((1.5..2.2).contains(&(m / f)), "medium/fine = {m}/{f}");
    assert!(f / p > 3.0, "fine/precision = {f}/{p}");
    assert!(m < 2.0 && p > 0.01, "{p} {f} {m}");
}

#[test]
fn a_lead_error_scales_the_slider_travel() {
    let g = HandheldGeometry::paper_optimum();
    let exact = ideal_with(|_| {});
    let c7 = ideal_with(|u| u.screw_class = surgbench::sources::ScrewClass::C7);
    let eps = surgbench::sources::unit::lead_errors(&c7.parts.unit);
    assert!(eps.iter().all(|e| e.abs() <= 50e-6 / 0.3));
    assert!(eps.iter().any(|e| e.abs() > 10e-6 / 0.3), "{eps:?}");
    // Every slider from 2 mm to 22 mm: the burr rises by the mean of the (1 + ε_i) · 20 mm
    // (the lateral part of unequal slider moves is second order here).
    let (lo, hi) = (Vector3::repeat(2e-3), Vector3::repeat(22e-3));
    let rise = |m: &Model| settle(m, 1, &[hi]).z - settle(m, 1, &[lo]).z;
    let extra = rise(&c7) - rise(&exact);
    let expected = eps.iter().sum::<f64>() / 3.0 * 20e-3;
    assert!(
        (extra - expected).abs() < 0.3e-6,
        "the lead errors {eps:?} added {extra} m to a 20 mm rise (expected {expected})"
    );
    let _ = g;
}

#[test]
fn lost_motion_puts_the_burr_h_apart_between_moving_up_and_moving_down() {
    let h = 0.02e-3;
    let g = HandheldGeometry::paper_optimum();
    let q = home_q(&g);
    // The burr's z less the z the encoders' FK gives, mid-way through a move up and a move
    // down past home (each 4 mm, caught 0.1 s in, at the drives' full speed).
    let lag = |m: &Model, from: f64| {
        let mut b = Bench::new(m, 1).unwrap();
        b.move_to(&(q + Vector3::repeat(from)));
        b.hold(&(q - Vector3::repeat(from)), 0.1);
        b.burr().z - controller::handheld::fk(&g, &b.encoders()).unwrap().z
    };
    let exact = ideal_with(|_| {});
    let play = ideal_with(|u| u.screw_play_mm = h * 1e3);
    let down = lag(&play, 2e-3) - lag(&exact, 2e-3);
    let up = lag(&play, -2e-3) - lag(&exact, -2e-3);
    // Moving up the motors push from below, the sliders h/2 behind them; moving down from
    // above, h/2 ahead.
    assert!(
        (down - up - h).abs() < 1e-6,
        "down {down}, up {up}: {} apart for {h} m of lost motion",
        down - up
    );
    // At rest the position loop's steady effort against the weight closes every gap on the
    // weight's side, whichever way the slider came: no lost motion in a settled, one-sided
    // load (the tool-down positioning experiment's).
    let rest = |m: &Model, from: f64| settle(m, 1, &[q + Vector3::repeat(from), q]).z;
    let d = rest(&play, 2e-3) - rest(&play, -2e-3);
    assert!(d.abs() < 0.5e-6, "settled from above − from below = {d}");
}

#[test]
fn a_homing_moves_the_burr_by_the_zeros_it_leaves() {
    let g = HandheldGeometry::paper_optimum();
    let m = ideal_with(|u| u.homing_repeatability_mm = 0.05);
    let exact = ideal_with(|_| {});
    let q = home_q(&g);
    for homing in [1, 2] {
        let z = surgbench::sources::unit::homing_offsets(&m.parts.unit, homing);
        assert!(z.iter().all(|x| x.abs() <= 0.05e-3));
        let d = settle(&m, homing, &[q]) - settle(&exact, homing, &[q]);
        let expected = controller::handheld::fk(&g, &(q + Vector3::from(z))).unwrap()
            - controller::handheld::fk(&g, &q).unwrap();
        assert!(expected.norm() > 5e-6, "{expected}");
        assert!(
            (d - expected).norm() < 0.5e-6,
            "homing {homing}: the burr moved by {d} (expected {expected} from zeros {z:?})"
        );
    }
}

#[test]
fn a_ball_joint_driven_past_its_range_stops_at_it_in_both_solvers() {
    let g = HandheldGeometry::paper_optimum();
    // 20 mm sideways: limb 1's links would turn by about 25° (within the stroke).
    let p =
        Vector3::from(controller::handheld::PAPER_TARGET_CENTRE_M) + Vector3::new(20e-3, 0.0, 0.0);
    let q = controller::handheld::ik(&g, &p).unwrap();
    assert!(q.iter().all(|x| (0.0..=g.stroke_m).contains(x)), "{q}");
    let worst = |range_deg: f64, backend: surgbench::world::Backend| {
        let mut m = ideal_with(|u| u.swivel_range_deg = range_deg);
        m.solver.backend = backend;
        let mut b = Bench::new(&m, 1).unwrap();
        b.move_to(&q);
        b.robot()
            .swivel_angles()
            .unwrap()
            .into_iter()
            .fold(0.0, f64::max)
            .to_degrees()
    };
    for backend in [
        surgbench::world::Backend::Reduced,
        surgbench::world::Backend::Rapier,
    ] {
        let free = worst(45.0, backend);
        assert!(
            free > 20.0,
            "{backend:?}: without a stop the links turn {free}°"
        );
        let stopped = worst(15.0, backend);
        assert!(
            (stopped - 15.0).abs() < 0.05,
            "{backend:?}: driven past 15° the links stop at {stopped}°"
        );
    }
}

#[test]
fn the_workspace_experiment_reports_the_binding_limit_per_end() {
    use surgbench::experiment::workspace::{self, Binding};
    let m = Model::compile(&common::load("paper_assisted.toml")).unwrap();
    let r = workspace::run(&m, 1).unwrap();
    let binding = |axis: usize| r.axes[axis].ends.clone().map(|e| e.binding);
    // The sideways ends are the ball joints' 15° stops, the axial ones the sliders' stroke.
    assert_eq!(binding(0), [Binding::Swivel; 2], "{:?}", r.axes[0]);
    assert_eq!(binding(1), [Binding::Swivel; 2], "{:?}", r.axes[1]);
    assert_eq!(binding(2), [Binding::Stroke; 2], "{:?}", r.axes[2]);
    // Measured at the commit that added the stops: x 25.4, y 25.1 mm (44.7 and 41.8 without).
    assert!(
        (20.0..30.0).contains(&r.axes[0].true_range_mm),
        "{}",
        r.axes[0].true_range_mm
    );
    // Without the stops (a 45° range) the sideways ends are the strokes again, farther out.
    let mut wide = m.clone();
    wide.parts.unit.swivel_range_deg = 45.0;
    let r = workspace::run(&wide, 1).unwrap();
    assert_eq!(
        r.axes[0].ends.clone().map(|e| e.binding),
        [Binding::Stroke; 2]
    );
    assert!(
        r.axes[0].true_range_mm > 40.0,
        "{}",
        r.axes[0].true_range_mm
    );
}

#[test]
fn the_links_clear_the_platform_at_home_and_touch_it_when_pushed_into_it() {
    let m = Model::compile(&common::load("paper_assisted.toml")).unwrap();
    let check = m.interference.clone();
    let b = Bench::new(&m, 1).unwrap();
    let pose = |n: &str| b.robot().link_pose(n);
    // At home the nearest pair is a link under the platform's overhang, 2.9 mm below it (the
    // link's last 6 mm are its joint's; the disc reaches 5 mm past the ball circle).
    let c = check.clearance(&pose).unwrap();
    assert!(
        c.between[1] == "platform" && c.between[0].starts_with("link_"),
        "{c:?}"
    );
    assert!((2.5e-3..3.3e-3).contains(&c.distance_m), "{c:?}");
    // Within a 1 mm margin: nothing.
    assert_eq!(check.nearest(&pose, 1e-3).unwrap(), None);
    // The platform lowered 3 mm towards the sliders along the base's z: the disc reaches the
    // links.
    let lowered = |n: &str| {
        let p = b.robot().link_pose(n)?;
        if n == "platform" {
            let base = b.robot().base_pose();
            Some(nalgebra::Translation3::from(base.rotation * Vector3::new(0.0, 0.0, -3e-3)) * p)
        } else {
            Some(p)
        }
    };
    let c = check.clearance(&lowered).unwrap();
    assert_eq!(c.distance_m, 0.0, "{c:?}");
}

#[test]
fn the_base_s_datum_features_move_every_measured_point_by_their_frame() {
    let m = Model::compile(&ideal(1.0)).unwrap();
    let k = m.kinematics;
    let run = |datum: nalgebra::Isometry3<f64>| {
        positioning::run_unit_with(&m, &k, 0.0, &datum, 1)
            .unwrap()
            .summary
    };
    let exact = run(nalgebra::Isometry3::identity());
    // The features 0.1 mm off along x: every point measured 0.1 mm off.
    let shifted = run(nalgebra::Isometry3::translation(1e-4, 0.0, 0.0));
    assert!(
        (shifted.mean_ap_mm - 0.1).abs() < exact.max_ap_mm + 1e-3,
        "{shifted:?}"
    );
    assert!(shifted.max_ap_mm - shifted.min_ap_mm < 2.0 * exact.max_ap_mm + 1e-3);
    // The face tilted 1 mrad about x: the targets, 171–185 mm above it, move by z · 1 mrad.
    let tilted = run(nalgebra::Isometry3::rotation(Vector3::new(1e-3, 0.0, 0.0)));
    assert!(
        (tilted.mean_ap_mm - 0.178).abs() < 0.01,
        "a 1 mrad tilt gave mean A_p {} mm",
        tilted.mean_ap_mm
    );
}

#[test]
fn the_tool_side_marker_records_the_sliders_lost_motion_and_the_base_s_does_not() {
    use surgbench::sensors::tracker::RecordReading;
    // The ideal assisted world but for the ball screws' play: the encoders (on the motors) do
    // not see the lost motion, the burr does. A noise-free tracker, so that the record is the
    // burr its marker sees; each figure against the same run without the play, so that what
    // the 20 Hz record and the 1 kHz truth differ by in any case cancels.
    let run = |reading: RecordReading, play_mm: f64| {
        let mut s = ideal(4.0);
        s.scenario.unit.screw_play_mm = play_mm;
        let t = &mut s.scenario.tracker;
        t.noise_sd_m = 0.0;
        t.dynamic_noise_sd_m = 0.0;
        t.rotation_noise_sd_rad = 0.0;
        t.dropout_probability = 0.0;
        t.record = reading;
        let r = run1(&s, 1);
        (
            r.errors.combined_mm,
            r.errors_as_tracked.unwrap().combined_mm,
        )
    };
    let (truth0, fk0) = run(RecordReading::BaseAndFk, 0.0);
    let (truth, fk) = run(RecordReading::BaseAndFk, 0.2);
    let (_, tool0) = run(RecordReading::ToolMarker, 0.0);
    let (truth_t, tool) = run(RecordReading::ToolMarker, 0.2);
    // The record reads nothing into the run: the truth is the same.
    assert_eq!(truth, truth_t);
    let (d_truth, d_fk, d_tool) = (truth - truth0, fk - fk0, tool - tool0);
    eprintln!(
        "0.2 mm of play: truth {d_truth:+.4}, base and FK {d_fk:+.4}, tool marker {d_tool:+.4} mm"
    );
    assert!(d_truth > 0.02, "{d_truth}");
    assert!(
        (d_tool - d_truth).abs() < 0.3 * (d_fk - d_truth).abs(),
        "the play moved the truth by {d_truth}, the tool marker's record by {d_tool}, the base's by {d_fk}"
    );
}
