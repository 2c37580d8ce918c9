//! Issue 12's tremor acceptance, paired by seed: `imu_fusion` against the paper's law on the
//! paper's assisted pass (`scenarios/paper_assisted.toml`, every error source on). The full
//! measurement is `sweeps/tremor_drives.toml` (20 seeds per cell, docs/scenarios.md); this keeps its
//! headline cell honest on the first 8 of those seeds.

mod common;

use rayon::prelude::*;
use surgbench::run::{self, Model, RunResult};
use surgbench::sweep::summary::Stat;
use surgbench::validate::insert;

/// `paper_assisted.toml` with `controller.kind = kind` and the dotted keys of `overrides` set.
fn variant(kind: &str, overrides: &[(&str, toml::Value)]) -> surgbench::compile::LoadedScenario {
    let file = common::scenario_path("paper_assisted.toml");
    let text = std::fs::read_to_string(&file).expect("shipped scenario reads");
    let mut doc: toml::Table = toml::from_str(&text).expect("shipped scenario parses");
    insert(
        &mut doc,
        "controller.kind",
        toml::Value::String(kind.into()),
    );
    for (key, v) in overrides {
        insert(&mut doc, key, v.clone());
    }
    surgbench::compile::parse_table(&file, text, doc).expect("the variant is valid")
}

fn runs(s: &surgbench::compile::LoadedScenario, seeds: &[u64]) -> Vec<RunResult> {
    let m = Model::compile(s).expect("compiles");
    seeds
        .par_iter()
        .map(|&seed| run::run_once(&m, seed).expect("runs"))
        .collect()
}

/// On the same motors geared 6.33:1 (71 mm/s at the slider, `handheld_geared_6.urdf`), with
/// the law's command rate limit above that speed (100 mm/s) and its 2 Hz along-path tremor
/// filter, `imu_fusion` attenuates the 6–12 Hz band by at least 10 dB more than the paper's
/// law (mean of the paired differences), and lowers the combined error with a 95 % CI of the
/// paired difference that excludes zero. (On the shipped 23.7 mm/s drives it does not reach
/// 10 dB: docs/scenarios.md, "Tremor attenuation, paired by seed".)
#[test]
fn imu_fusion_on_drives_fast_enough_for_tremor_attenuates_it_10_db_more_than_the_papers_law() {
    let urdf = common::scenario_path("../models/handheld/handheld_geared_6.urdf");
    let fast = [
        (
            "robot.urdf",
            toml::Value::String(urdf.display().to_string()),
        ),
        ("controller.max_rate_mm_s", toml::Value::Float(100.0)),
        ("controller.tremor_cutoff_hz", toml::Value::Float(2.0)),
    ];
    let seeds: Vec<u64> = (1..=8).collect();
    let paper = runs(&variant("virtual_fixture", &fast), &seeds);
    let fusion = runs(&variant("imu_fusion", &fast), &seeds);
    let att = |r: &RunResult| {
        r.tremor_attenuation_db
            .expect("a 10 s handheld run has one")
    };
    let d_db: Vec<f64> = paper
        .iter()
        .zip(&fusion)
        .map(|(p, f)| att(f) - att(p))
        .collect();
    let d_mm: Vec<f64> = paper
        .iter()
        .zip(&fusion)
        .map(|(p, f)| f.errors.combined_mm - p.errors.combined_mm)
        .collect();
    let (db, mm) = (Stat::of(&d_db), Stat::of(&d_mm));
    let [_, mm_hi] = mm.ci95.expect("8 seeds");
    eprintln!(
        "attenuation more: {:.2} dB {:.2?} {d_db:.1?}; combined error {:.3} mm {:.3?}",
        db.mean, db.ci95, mm.mean, mm.ci95
    );
    assert!(
        db.mean >= 10.0,
        "imu_fusion attenuates only {:.2} dB more ({d_db:.1?})",
        db.mean
    );
    assert!(
        mm_hi < 0.0,
        "combined error difference {:.3} mm {:.3?} does not exclude zero",
        mm.mean,
        mm.ci95
    );
}
