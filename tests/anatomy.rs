//! The anatomy (issue 33): the vertebra phantom's files, the NIfTI round trip, the volume and
//! the meshes of the same phantom as the bench's bone, both load paths as scenarios, and the
//! lamina scenarios' assisted against unassisted error.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use surgbench::anatomy::phantom::{label, Morphometry, Phantom};
use surgbench::anatomy::{self, nifti, LabelVolume, Tissues};
use surgbench::bone::BoneConfig;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn surgbench(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_surgbench"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("surgbench-anatomy-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn config() -> BoneConfig {
    BoneConfig {
        lamina_thickness_m: 6e-3,
        ..BoneConfig::default()
    }
}

/// `surgbench model vertebra --level L4` writes the shipped files byte for byte, and replaces
/// nothing without `--force`.
#[test]
fn the_generator_writes_the_shipped_phantom_and_replaces_nothing() {
    let dir = tmp("generate");
    let out = dir.join("L4");
    let generate = [
        "model",
        "vertebra",
        "--level",
        "L4",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = surgbench(&generate, &dir);
    assert!(o.status.success(), "{}", common::output_text(&o));
    let shipped = repo().join("models/vertebra/L4");
    for f in [
        "L4.nii.gz",
        "bone.stl",
        "dura.stl",
        "nerve_roots.stl",
        "critical.stl",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(shipped.join(f)).unwrap(),
            "{f} differs from the shipped file: regenerate with `surgbench model vertebra --level L4 --out models/vertebra/L4 --force`"
        );
    }
    let o = surgbench(&generate, &dir);
    assert_eq!(o.status.code(), Some(2), "{}", common::output_text(&o));
    assert!(common::output_text(&o).contains("--force"));
    let o = surgbench(&["model", "vertebra", "--level", "L6"], &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(common::output_text(&o).contains("L1, L2, L3, L4 or L5"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The shipped volume is the phantom's meshes voxelized (its labels, voxel for voxel), and a
/// volume written and read back keeps its voxels, labels and affine.
#[test]
fn the_nifti_round_trip_keeps_voxels_labels_and_affine() {
    let vol = nifti::read_nifti(&repo().join("models/vertebra/L4/L4.nii.gz")).unwrap();
    let p = Phantom::new(&Morphometry::lumbar(4).unwrap());
    let made = anatomy::label_meshes(
        &p.bone,
        &[(label::DURA, &p.dura), (label::NERVE_ROOT, &p.nerve_roots)],
        0.2e-3,
        2,
    )
    .unwrap();
    assert_eq!(vol.dims, made.dims);
    assert_eq!(vol.labels, made.labels);
    // The header holds f32 millimetres.
    assert!((vol.affine - made.affine).amax() < 4e-9);
    let h = vol.histogram();
    println!(
        "L4 phantom {:?} voxels: cortical {}, cancellous {}, dura {}, nerve roots {}",
        vol.dims, h[1], h[2], h[3], h[4]
    );
    for (l, n) in h.iter().enumerate().take(5).skip(1) {
        assert!(*n > 100_000, "label {l}: {n} voxels");
    }
    let dir = tmp("roundtrip");
    for name in ["again.nii", "again.nii.gz"] {
        nifti::write_nifti(&dir.join(name), &vol, "again").unwrap();
        let back = nifti::read_nifti(&dir.join(name)).unwrap();
        assert_eq!(back, vol, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn bone_count(vol: &LabelVolume) -> (usize, usize) {
    let b = anatomy::bone_of(
        vol,
        &nalgebra::Isometry3::identity(),
        &Tissues::default(),
        1.87,
        &config(),
    )
    .unwrap();
    (b.initial_count(), b.hard_count().unwrap())
}

/// A volume and the meshes of the same phantom give bone voxel counts within 1 % of each
/// other: the shipped 0.2 mm volume, a CT-like 0.3 mm one resampled onto the bench's 0.2 mm
/// lattice, and the bone mesh voxelized with its shell by erosion.
#[test]
fn a_volume_and_the_meshes_of_the_phantom_give_the_same_bone_within_one_percent() {
    let p = Phantom::new(&Morphometry::lumbar(4).unwrap());
    let from_mesh = anatomy::label_meshes(&p.bone, &[], 0.2e-3, 2).unwrap();
    let (mesh_n, mesh_hard) = bone_count(&from_mesh);
    let shipped = nifti::read_nifti(&repo().join("models/vertebra/L4/L4.nii.gz")).unwrap();
    let (vol_n, vol_hard) = bone_count(&shipped);
    let ct = anatomy::label_meshes(&p.bone, &[(label::DURA, &p.dura)], 0.3e-3, 1).unwrap();
    let (ct_n, _) = bone_count(&ct);
    let rel = |a: usize, b: usize| (a as f64 - b as f64).abs() / b as f64;
    println!(
        "bone voxels at 0.2 mm: meshes {mesh_n} (cortical {mesh_hard}), volume {vol_n} (cortical {vol_hard}), 0.3 mm volume {ct_n} ({:.3} %)",
        100.0 * rel(ct_n, mesh_n)
    );
    assert!(rel(vol_n, mesh_n) < 0.01, "{vol_n} vs {mesh_n}");
    assert!(rel(ct_n, mesh_n) < 0.01, "{ct_n} vs {mesh_n}");
    // The cortical shell: two voxels of 0.2 mm, a tenth of the bone or so.
    assert!(
        mesh_hard > mesh_n / 20 && mesh_hard < mesh_n / 4,
        "{mesh_hard} of {mesh_n}"
    );
}

/// `text` with the line that sets the top-level or section key `key` set to `value` instead
/// (the line must be there).
fn with_key(text: &str, key: &str, value: &str) -> String {
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("{key} = ")))
        .unwrap_or_else(|| panic!("no `{key} = ` line"));
    text.replace(line, &format!("{key} = {value}"))
}

/// `scenarios/lamina_L4_assisted.toml` with absolute model paths, `duration_s` and `repeats`
/// as given.
fn lamina_assisted(duration_s: &str, repeats: &str) -> String {
    let text = std::fs::read_to_string(repo().join("scenarios/lamina_L4_assisted.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/models/", repo().display()));
    with_key(
        &with_key(&text, "duration_s", duration_s),
        "repeats",
        repeats,
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The lamina scenario loads through every path: the NIfTI volume, the meshes alone, a PNG
/// slice stack, and the volume's own critical labels; each run is finite and keeps its
/// anatomy figures.
#[test]
fn the_lamina_scenario_loads_through_the_volume_the_meshes_and_the_slices() {
    let dir = tmp("paths");
    let models = repo().join("models/vertebra/L4");
    let shipped = lamina_assisted("1.0", "1");
    let critical = format!("critical_mesh = \"{}/critical.stl\"", models.display());
    let volume = format!("volume = \"{}/L4.nii.gz\"", models.display());
    let vol = nifti::read_nifti(&models.join("L4.nii.gz")).unwrap();
    let size: Vec<f64> = (0..3)
        .map(|a| vol.dims[a] as f64 * vol.spacing_m()[a] * 1e3)
        .collect();
    anatomy::slices::write_slices(&dir.join("slices"), &vol).unwrap();
    // The stack is centred on the origin; the volume is not: the path moves with it.
    let centre: Vec<f64> = (0..3)
        .map(|a| {
            (vol.centre(0, 0, 0)[a] + 0.5 * (vol.dims[a] - 1) as f64 * vol.spacing_m()[a]) * 1e3
        })
        .collect();
    // The shipped path's ends, moved with the stack.
    let table: toml::Table = toml::from_str(&shipped).unwrap();
    let mut shifted = shipped.clone();
    for key in ["q1_mm", "q2_mm"] {
        let q: Vec<f64> = table["path"][key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect();
        let moved = format!(
            "[{}, {}, {}]",
            q[0] - centre[0],
            q[1] - centre[1],
            q[2] - centre[2]
        );
        shifted = with_key(&shifted, key, &moved);
    }
    let shifted = shifted
        .replace(
            &volume,
            &format!(
                "slices = \"slices\"\nslices_size_mm = [{}, {}, {}]",
                size[0], size[1], size[2]
            ),
        )
        .replace(&critical, "");
    let variants = [
        ("volume", shipped.clone()),
        ("meshes", shipped.replace(&volume, "")),
        ("labels", shipped.replace(&critical, "")),
        ("slices", shifted),
    ];
    let mut removed = Vec::new();
    for (name, text) in variants {
        let f = write(&dir, &format!("{name}.toml"), &text);
        let o = surgbench(&["run", f.to_str().unwrap(), "--json"], &dir);
        assert!(o.status.success(), "{name}: {}", common::output_text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let run = &v[0]["runs"][0];
        let a = &run["anatomy"];
        println!(
            "{name}: removed {} mm³, anatomy {a}",
            run["removed_volume_mm3"]
        );
        let d = a["min_distance_to_dura_mm"].as_f64().unwrap();
        assert!(d.is_finite() && d > 0.5 && d < 10.0, "{name}: {d}");
        removed.push(run["removed_volume_mm3"].as_f64().unwrap());
    }
    // The same cut, whichever way the bone came in (the mesh path's shell is its own).
    for r in &removed {
        assert!((r / removed[0] - 1.0).abs() < 0.05, "{removed:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// On the L4 phantom the assisted lamina scenario lowers the path error against the unassisted
/// one on every seed (measured: by 1.9 to 5.9 times; the bound asks for 1.5).
#[test]
fn the_assisted_lamina_pass_beats_the_unassisted_on_every_seed() {
    let a = common::run(&common::load("lamina_L4_assisted.toml"));
    let u = common::run(&common::load("lamina_L4_unassisted.toml"));
    for (x, y) in a.runs.iter().zip(&u.runs) {
        assert_eq!(x.seed, y.seed);
        let ratio = y.errors.combined_mm / x.errors.combined_mm;
        println!(
            "seed {}: assisted {:.3} mm, unassisted {:.3} mm ({ratio:.2}×)",
            x.seed, x.errors.combined_mm, y.errors.combined_mm
        );
        assert!(ratio > 1.5, "seed {}: {ratio}", x.seed);
    }
}

/// `run --drilled` saves the first repetition's bone: its removed voxels are the run's removed
/// volume, voxel for voxel, the bone left keeps the phantom's cortical and cancellous labels,
/// and the volume lies in the bone frame (the path's voxels are removed). `model picture`
/// draws it, and neither replaces a file without `--force`. The recording holds the anatomy's
/// meshes and the distance to the dura at every step.
#[test]
fn a_run_saves_its_drilled_bone_and_records_the_anatomy() {
    let dir = tmp("drilled");
    let scenario = lamina_assisted("3.0", "2");
    let f = write(&dir, "short.toml", &scenario);
    let nii = dir.join("drilled.nii.gz");
    let rrd = dir.join("run.rrd");
    let args = [
        "run",
        f.to_str().unwrap(),
        "--json",
        "--drilled",
        nii.to_str().unwrap(),
        "--record",
        rrd.to_str().unwrap(),
    ];
    let o = surgbench(&args, &dir);
    assert!(o.status.success(), "{}", common::output_text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let removed_mm3 = v[0]["runs"][0]["removed_volume_mm3"].as_f64().unwrap();
    let vol = nifti::read_nifti(&nii).unwrap();
    let h = vol.spacing_m()[0];
    let hist = vol.histogram();
    let removed = hist[10] as f64 * (h * 1e3).powi(3);
    println!(
        "removed {removed_mm3} mm³ in the run, {removed} mm³ ({} voxels) in the volume; \
         cortical {} cancellous {}",
        hist[10], hist[1], hist[2]
    );
    assert!(hist[10] > 0 && (removed - removed_mm3).abs() < 1e-6 * removed_mm3);
    assert!(hist[1] > 0 && hist[2] > 0);
    assert_eq!(hist[1] + hist[2] + hist[10] + hist[0], vol.labels.len());
    // The path's start, 1 mm in (bone frame): the burr was there.
    let inv = vol.inverse_affine().unwrap();
    let at = nalgebra::Point3::new(-9e-3, 6e-3, 7.75e-3);
    assert_eq!(vol.label_at(&inv, &at), 10);
    // Again without --force: refused, the file kept.
    let before = std::fs::read(&nii).unwrap();
    let o = surgbench(&args, &dir);
    assert_eq!(o.status.code(), Some(2), "{}", common::output_text(&o));
    assert!(common::output_text(&o).contains("--force"));
    assert_eq!(std::fs::read(&nii).unwrap(), before);
    // The picture.
    let png = dir.join("drilled.png");
    let pic = [
        "model",
        "picture",
        nii.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ];
    let o = surgbench(&pic, &dir);
    assert!(o.status.success(), "{}", common::output_text(&o));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let o = surgbench(&pic, &dir);
    assert_eq!(o.status.code(), Some(2), "{}", common::output_text(&o));
    // The recording.
    let o = surgbench(&["inspect", rrd.to_str().unwrap(), "--json"], &dir);
    assert!(o.status.success(), "{}", common::output_text(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for e in [
        "world/bone/anatomy/bone",
        "world/bone/anatomy/critical",
        "plots/safety/distance_to_dura_mm",
    ] {
        assert!(text.contains(e), "{e} missing from the recording");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
