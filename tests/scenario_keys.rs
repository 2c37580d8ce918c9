//! The one table of scenario keys (`surgbench::validate::all_keys`) against the code and the
//! documentation: docs/scenario_keys.md holds exactly its rendering, it names every key the
//! scenario structs have (and no other), its defaults are the code's, and the shipped scenarios
//! are valid under it.
//!
//! After changing a range, `SURGBENCH_BLESS=1 cargo test --release --test scenario_keys`
//! rewrites the table in the document.

mod common;

use std::path::Path;
use surgbench::scenario::{all_keys, keys_markdown};
use surgbench::validate::Kind;

const BEGIN: &str = "<!-- BEGIN KEYS (generated from the code: see tests/scenario_keys.rs) -->\n";
const END: &str = "<!-- END KEYS -->";

fn doc_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scenario_keys.md")
}

#[test]
fn the_document_lists_every_key_with_the_code_s_range() {
    let path = doc_path();
    let doc = std::fs::read_to_string(&path).expect("docs/scenario_keys.md");
    let (head, rest) = doc.split_once(BEGIN).expect("the BEGIN KEYS marker");
    let (table, tail) = rest.split_once(END).expect("the END KEYS marker");
    let expected = keys_markdown();
    if table != expected && std::env::var_os("SURGBENCH_BLESS").is_some() {
        std::fs::write(&path, format!("{head}{BEGIN}{expected}{END}{tail}")).unwrap();
        return;
    }
    // Row by row, so that a drift names the key.
    let rows: Vec<&str> = table.lines().collect();
    for (i, want) in expected.lines().enumerate() {
        assert_eq!(
            rows.get(i).copied(),
            Some(want),
            "docs/scenario_keys.md row {} differs from the code (SURGBENCH_BLESS=1 rewrites it)",
            i + 1
        );
    }
    assert_eq!(
        rows.len(),
        expected.lines().count(),
        "extra rows in the document"
    );
    for k in all_keys() {
        assert!(
            table.contains(&format!("`{}`", k.key)),
            "{} not documented",
            k.key
        );
    }
}

/// The dotted keys of every leaf of `t` (arrays count as one key).
fn leaves(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let full = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(inner) => leaves(inner, &full, out),
            _ => out.push(full),
        }
    }
}

/// A teleoperation scenario with every optional key set, serialized back from the struct: the
/// keys serde knows.
fn serde_keys() -> Vec<String> {
    let mut s = common::load("teleop_haptic.toml").scenario;
    s.record = Some("out.rrd".into());
    s.hand_replay = Some("hand.csv".into());
    // Not valid together with `urdf`, but every key serde knows.
    s.robot.r_mm = Some(20.0);
    s.robot.big_r_mm = Some(38.0);
    s.robot.l_mm = Some(53.0);
    s.robot.calibration = Some("unit.json".into());
    s.path.plan = Some("plan.toml".into());
    s.bone.specific_energy_j_per_mm3 = Some(2.5e-4);
    s.bone.friction_coefficient = Some(0.3);
    s.bone.contact_stiffness_n_per_mm = Some(300.0);
    s.physics.substeps = Some(8);
    s.unit.tolerance_mm = Some(0.02);
    s.unit.axis_tolerance_mrad = Some(0.5);
    s.unit.homing_tolerance_mm = Some(0.02);
    s.unit.burr_tolerance_mm = Some(0.1);
    if let Some(m) = s.master.as_mut() {
        m.substeps = Some(8);
    }
    if let Some(t) = s.teleop.as_mut() {
        t.force_feedback_scale = Some(0.3);
    }
    // The anatomy with every optional key.
    s.anatomy = Some(
        toml::from_str(
            "volume = \"v.nii.gz\"\nslices = \"s\"\nslices_size_mm = [1.0, 1.0, 1.0]\n\
             critical_mesh = \"c.stl\"\n",
        )
        .unwrap(),
    );
    // Every fault section (each absent by default).
    s.faults = toml::from_str(
        "[occlusion]\n[latency_spike]\n[dropped_frames]\n[encoder]\n[drive_stall]\n\
         [missed_servo]\n[imu]\n",
    )
    .unwrap();
    let t = toml::Table::try_from(&s).unwrap();
    let mut out = Vec::new();
    leaves(&t, "", &mut out);
    out.sort();
    out
}

#[test]
fn the_table_holds_exactly_the_keys_of_the_scenario_structs() {
    let mut table: Vec<String> = all_keys().iter().map(|k| k.key.to_string()).collect();
    table.sort();
    assert_eq!(table, serde_keys());
}

/// `default` of the table as a list of numbers (`[0.1, 0.2, 1]`, `0.0018`).
fn numbers(s: &str) -> Option<Vec<f64>> {
    let inner = s.trim().trim_start_matches('[').trim_end_matches(']');
    inner
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok())
        .collect()
}

fn as_numbers(v: &toml::Value) -> Vec<f64> {
    match v {
        toml::Value::Array(a) => a.iter().flat_map(as_numbers).collect(),
        toml::Value::Float(f) => vec![*f],
        toml::Value::Integer(i) => vec![*i as f64],
        other => panic!("not a number: {other}"),
    }
}

#[test]
fn the_documented_defaults_are_the_code_s() {
    // A scenario of the required keys only (teleoperation, so that [master] and [teleop]
    // take their defaults too), serialized back from the struct.
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let text = format!(
        "name = \"x\"\n[robot]\nurdf = \"{m}/handheld/handheld.urdf\"\n[controller]\nkind = \"teleoperation\"\n\
         [bone]\nmesh = \"{m}/bone/sawbones_block.stl\"\n[path]\nq1_mm = [-10.0, 0.0, -1.0]\nq2_mm = [10.0, 0.0, -1.0]\n\
         [master]\nurdf = \"{m}/master/master.urdf\"\n[teleop]\n",
        m = models.display()
    );
    let dir = std::env::temp_dir();
    let loaded = surgbench::compile::parse(&dir.join("defaults.toml"), text).expect("valid");
    let t = toml::Table::try_from(&loaded.scenario).unwrap();
    let mut checked = 0;
    for k in all_keys() {
        let Some(v) = surgbench::validate::lookup(&t, k.key) else {
            continue; // optional keys without a value (None) and required ones
        };
        if k.required {
            continue;
        }
        match k.kind {
            Kind::Number { .. } | Kind::Integer { .. } => {
                let want = numbers(k.default)
                    .unwrap_or_else(|| panic!("{}: default {}", k.key, k.default));
                let got = as_numbers(v);
                assert_eq!(want.len(), got.len(), "{}", k.key);
                for (w, g) in want.iter().zip(&got) {
                    assert!(
                        (w - g).abs() <= 5e-4 * g.abs().max(1e-300),
                        "{}: documented default {} but the code's is {g}",
                        k.key,
                        k.default
                    );
                }
            }
            Kind::Bool => assert_eq!(k.default, v.to_string(), "{}", k.key),
            Kind::Text { .. } => assert_eq!(k.default, format!("{v}"), "{}", k.key),
            _ => {}
        }
        checked += 1;
    }
    assert!(checked > 60, "only {checked} defaults compared");
    // The optional cutting figures default to the cutting model's.
    let m = surgbench::bone::CuttingModel::default();
    let doc = |key: &str| {
        let k = all_keys().into_iter().find(|k| k.key == key).unwrap();
        k.default.parse::<f64>().unwrap()
    };
    assert!(
        (doc("bone.specific_energy_j_per_mm3") - m.specific_energy_j_per_m3 * 1e-9).abs() < 1e-12
    );
    assert_eq!(doc("bone.friction_coefficient"), m.friction_coefficient);
    assert_eq!(
        doc("bone.contact_stiffness_n_per_mm") * 1e3,
        surgbench::bone::DEFAULT_CONTACT_STIFFNESS_N_PER_M
    );
}

#[test]
fn every_shipped_scenario_is_valid() {
    for name in [
        "paper_unassisted.toml",
        "paper_assisted.toml",
        "respiration_assisted.toml",
        "teleop_haptic.toml",
        "teleop_no_haptic.toml",
    ] {
        let path = common::scenario_path(name);
        if let Err(e) = surgbench::compile::load(&path) {
            panic!("{name}: {e}");
        }
    }
}
