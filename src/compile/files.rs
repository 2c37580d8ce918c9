//! The scenario's model files, read and checked (URDFs, the bone mesh, a replayed hand, a
//! calibration), and the checks that need a model (the teleoperated start within the master's
//! reach); the planned path and the frames derived from it.

use super::seeds::Seeds;
use crate::output::{unreadable, UserError};
use crate::scenario::{
    self, hand_space, BoneSection, Scenario, BONE_MESH, HAND_REPLAY, LAMINA, MARGIN,
    MASTER_REFERENCE, MASTER_URDF, REPEATS, ROBOT_CALIBRATION, ROBOT_R, ROBOT_URDF, VOXEL,
};
use crate::validate::{number, Problem, Problems};
use std::path::{Path, PathBuf};

/// A loaded scenario with the paths resolved against its file.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    /// The file it came from.
    pub file: PathBuf,
    /// The scenario text as read (recorded with every run).
    pub text: String,
    /// The parsed, validated scenario.
    pub scenario: Scenario,
    /// The robot URDF, resolved.
    pub urdf_path: PathBuf,
    /// The bone mesh, resolved.
    pub bone_mesh_path: PathBuf,
    /// The master arm's URDF, resolved (teleoperation only).
    pub master_urdf_path: Option<PathBuf>,
    /// The hand trajectory to replay, loaded.
    pub hand_replay: Option<crate::disturbance::Replay>,
    /// The unit's identified kinematics (`robot.calibration`), loaded.
    pub calibration: Option<controller::asbuilt::AsBuilt>,
    /// The anatomy's files (`[anatomy]`), read.
    pub anatomy: Option<LoadedAnatomy>,
    /// The plan's points between Q₁ and Q₂ (`path.plan`; bone frame, m), read.
    pub path_via: Vec<nalgebra::Point3<f64>>,
}

/// The files of `[anatomy]`, read and checked at load.
#[derive(Clone, Debug)]
pub struct LoadedAnatomy {
    /// The label volume (`anatomy.volume` or `anatomy.slices`).
    pub volume: Option<std::sync::Arc<crate::anatomy::LabelVolume>>,
    /// The critical structures' mesh (`anatomy.critical_mesh`).
    pub critical_mesh: Option<crate::mesh::TriMesh>,
}

/// A problem with the model file `written` (as the scenario names it) of `key`.
fn file_problem(key: &str, written: &Path, allowed: String) -> Problem {
    Problem::new(key, format!("{:?}", written.display().to_string()), allowed)
}

/// `read(path)` of a model file that exists, is a file and is not too large; otherwise why
/// not, naming the file.
fn read_model<T>(path: &Path, read: impl FnOnce(&Path) -> Result<T, String>) -> Result<T, String> {
    match unreadable(path, MAX_MODEL_BYTES) {
        Some(why) => Err(format!("{} {why}", path.display())),
        None => read(path),
    }
}

/// Reads `[anatomy]`'s files; a problem names the key and the file.
fn load_anatomy(
    a: &scenario::AnatomySection,
    dir: &Path,
    problems: &mut Problems,
) -> Option<LoadedAnatomy> {
    use crate::scenario::{ANATOMY_CRITICAL_MESH, ANATOMY_SLICES, ANATOMY_VOLUME};
    let mut ok = true;
    let mut volume = None;
    if let Some(v) = &a.volume {
        let read = read_model(&dir.join(v), |p| {
            crate::anatomy::nifti::read_nifti(p).map_err(|e| e.message)
        });
        match read {
            Ok(vol) => volume = Some(std::sync::Arc::new(vol)),
            Err(why) => {
                ok = false;
                problems.push(file_problem(
                    ANATOMY_VOLUME.key,
                    v,
                    format!("a labelled NIfTI volume: {why}"),
                ));
            }
        }
    }
    if let (Some(d), Some(size)) = (&a.slices, a.slices_size_mm) {
        match crate::anatomy::slices::read_slices(
            &dir.join(d),
            size.map(|v| v * 1e-3),
            &Default::default(),
        ) {
            Ok(vol) => volume = Some(std::sync::Arc::new(vol)),
            Err(e) => {
                ok = false;
                problems.push(file_problem(
                    ANATOMY_SLICES.key,
                    d,
                    format!("a folder of PNG label slices: {}", e.message),
                ));
            }
        }
    }
    let mut critical_mesh = None;
    if let Some(m) = &a.critical_mesh {
        let read = read_model(&dir.join(m), |p| {
            crate::mesh::read_mesh(p).map_err(|e| e.message)
        });
        match read {
            Ok(mesh) => critical_mesh = Some(mesh),
            Err(why) => {
                ok = false;
                problems.push(file_problem(
                    ANATOMY_CRITICAL_MESH.key,
                    m,
                    format!("a closed triangle mesh (STL, OBJ): {why}"),
                ));
            }
        }
    }
    ok.then_some(LoadedAnatomy {
        volume,
        critical_mesh,
    })
}

/// Reads, parses and validates a scenario file, its model files included. Every error names
/// the file; validation errors are all reported together, one per line, each with its key.
pub fn load(file: &Path) -> Result<LoadedScenario, UserError> {
    load_with(file, &[])
}

/// [`load`] with `overrides` applied over the file's keys: each a dotted scenario key
/// (`tracker.rate_hz`) and its value, set in the file's table before it is validated (as a
/// sweep's `set`), so that every problem names its key and value as it would in the file.
/// `run --set` and the Python package's `load` take this path.
pub fn load_with(
    file: &Path,
    overrides: &[(String, toml::Value)],
) -> Result<LoadedScenario, UserError> {
    // A bare name of a built-in scenario (`paper_assisted`) when no such file exists.
    let file = &crate::builtin::resolve_scenario(file)?;
    let mut text = scenario::read(file).map_err(|mut e| {
        if !file.exists() {
            e.message += &format!(
                " (a built-in scenario is named without a folder: {})",
                crate::builtin::names()
            );
        }
        e
    })?;
    if !overrides.is_empty() {
        let mut doc = scenario::parse_toml(file, &text)?;
        for (k, v) in overrides {
            crate::validate::insert(&mut doc, k, v.clone());
        }
        text = toml::to_string(&doc)
            .map_err(|e| UserError::input(format!("{}: the overrides: {e}", file.display())))?;
    }
    parse(file, text)
}

/// One `KEY=VALUE` of `run --set`: the value as a TOML value (`250`, `true`, `[1, 2, 3]`,
/// `"text"`), or a bare word as a string (`controller.kind=imu_fusion`).
pub fn parse_override(s: &str) -> Result<(String, toml::Value), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("expected KEY=VALUE (e.g. tracker.rate_hz=250), got {s:?}"))?;
    let (k, v) = (k.trim(), v.trim());
    if k.is_empty() {
        return Err(format!("expected KEY=VALUE with a scenario key, got {s:?}"));
    }
    let value = match toml::from_str::<toml::Table>(&format!("v = {v}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(v.into())),
        Err(_) => toml::Value::String(v.into()),
    };
    Ok((k.to_string(), value))
}

/// Parses and validates scenario `text` as if read from `file`.
pub fn parse(file: &Path, text: String) -> Result<LoadedScenario, UserError> {
    let name = file.display().to_string();
    let doc = scenario::parse_toml(file, &text)?;
    if doc.contains_key("scenario")
        && ["axes", "seeds", "set", "refit"]
            .iter()
            .any(|k| doc.contains_key(*k))
    {
        return Err(UserError::input(format!(
            "{name}: this is a sweep file, not a scenario file: run it with `surgbench sweep \
             {name}` (or give its scenario, `{}`, to `surgbench run`)",
            doc["scenario"].as_str().unwrap_or("?")
        )));
    }
    parse_table(file, text, doc).map_err(|p| UserError::input(p.lines(&name)))
}

/// Validates the scenario `doc` (the TOML of `text`, as if read from `file`: relative paths
/// are resolved against its folder): its keys ([`scenario::check`]), then the model files they
/// name. Every problem of the file, or the loaded scenario.
pub fn parse_table(
    file: &Path,
    text: String,
    doc: toml::Table,
) -> Result<LoadedScenario, Problems> {
    let checked = scenario::check(doc)?;
    let mut problems = checked.problems.clone();
    let scenario = checked.scenario.clone();
    let ok = |key: &str| checked.ok(key);
    let dir = file.parent().unwrap_or(Path::new("."));
    let mut urdf_path = dir.join(scenario.robot.urdf.clone().unwrap_or_default());
    let bone_mesh_path = dir.join(&scenario.bone.mesh);
    // The model files' content too, so that a broken URDF or mesh fails here, before any
    // run or calibration starts (the messages name the model file and where in it).
    // A robot named by geometry: the generated model, from the cache (generated there once).
    let geometry = scenario.robot.geometry().filter(|_| problems.is_empty());
    if let Some(g) = &geometry {
        match crate::models::cached_handheld_model(g) {
            Ok(p) => urdf_path = p,
            Err(e) => problems.push(Problem::new(
                ROBOT_R.key,
                number(g.r_m * 1e3),
                format!("a geometry the model generator can write: {e}"),
            )),
        }
    }
    if let (true, Some(urdf)) = (ok(ROBOT_URDF.key), &scenario.robot.urdf) {
        let why = unreadable(&urdf_path, MAX_MODEL_BYTES)
            .map(|why| format!("{} {why}", urdf_path.display()))
            .or_else(|| check_urdf(&urdf_path).err());
        if let Some(why) = why {
            problems.push(file_problem(
                ROBOT_URDF.key,
                urdf,
                format!("a handheld-robot URDF: {why}"),
            ));
        }
    }
    let mut mesh_bounds = None;
    if ok(BONE_MESH.key) {
        let read = read_model(&bone_mesh_path, |p| {
            crate::mesh::read_stl(p).map_err(|e| e.message)
        });
        match read {
            Ok(mesh) => mesh_bounds = Some(mesh.bounds()),
            Err(why) => problems.push(file_problem(
                BONE_MESH.key,
                &scenario.bone.mesh,
                format!("a triangle mesh (STL): {why}"),
            )),
        }
    }
    if let Some((lo, hi)) = mesh_bounds {
        bone_problems(&scenario.bone, lo, hi, &bone_mesh_path, &mut problems);
    }
    let master_urdf_path = scenario.master.as_ref().map(|m| dir.join(&m.urdf));
    let mut master_geometry = None;
    if let (Some(p), Some(m)) = (&master_urdf_path, &scenario.master) {
        if ok(MASTER_URDF.key) {
            let geometry = read_model(p, |p| {
                crate::models::master_geometry_of(p).map_err(|e| e.to_string())
            });
            match geometry {
                Ok(g) => master_geometry = Some(g),
                Err(why) => problems.push(file_problem(
                    MASTER_URDF.key,
                    &m.urdf,
                    format!("a master-arm URDF: {why}"),
                )),
            }
        }
    }
    let hand_replay = match &scenario.hand_replay {
        Some(p) if ok(HAND_REPLAY.key) => {
            match crate::disturbance::Replay::from_csv_file(dir.join(p)) {
                Ok(r) => Some(r),
                Err(e) => {
                    problems.push(file_problem(
                        HAND_REPLAY.key,
                        p,
                        format!(
                            "a CSV `{}` of the hand: {e}",
                            crate::disturbance::operator::REPLAY_HEADER
                        ),
                    ));
                    None
                }
            }
        }
        _ => None,
    };
    let calibration = match &scenario.robot.calibration {
        Some(c) if ok(ROBOT_CALIBRATION.key) => {
            let path = dir.join(c);
            let nominal = match (&geometry, problems.is_empty()) {
                (Some(g), _) => Some(*g),
                (None, true) => crate::models::handheld_geometry_of(&urdf_path).ok(),
                (None, false) => None,
            };
            match crate::sources::calibration::read_calibration(&path, nominal.as_ref()) {
                Ok(k) => Some(k),
                Err(why) => {
                    problems.push(file_problem(
                        ROBOT_CALIBRATION.key,
                        c,
                        format!("a calibration file of this robot: {why}"),
                    ));
                    None
                }
            }
        }
        _ => None,
    };
    let anatomy = match &scenario.anatomy {
        Some(a) if problems.is_empty() => load_anatomy(a, dir, &mut problems),
        _ => None,
    };
    let mut path_via = Vec::new();
    if let (true, Some(plan)) = (ok(crate::scenario::PATH_PLAN.key), &scenario.path.plan) {
        let p = &scenario.path;
        let plan_file = dir.join(plan);
        let read = match unreadable(&plan_file, super::plan::MAX_PLAN_BYTES) {
            Some(why) => Err(format!("{} {why}", plan_file.display())),
            None => std::fs::read_to_string(&plan_file)
                .map_err(|e| format!("{}: {e}", plan_file.display()))
                .and_then(|t| {
                    super::plan::parse_plan(&t, p.q1_mm, p.q2_mm)
                        .map_err(|why| format!("{}: {why}", plan_file.display()))
                }),
        };
        match read {
            Ok(v) => path_via = v,
            Err(why) => problems.push(file_problem(
                crate::scenario::PATH_PLAN.key,
                plan,
                format!("a laminectomy plan: {why}"),
            )),
        }
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    let loaded = LoadedScenario {
        file: file.to_path_buf(),
        text,
        scenario,
        urdf_path,
        bone_mesh_path,
        master_urdf_path,
        hand_replay,
        calibration,
        anatomy,
        path_via,
    };
    if let Some(g) = &master_geometry {
        let sc = &loaded.scenario;
        if let Some(q) = teleop_start_problem(&loaded, g, sc.seed, sc.repeats) {
            return Err(Problems(vec![q]));
        }
    }
    Ok(loaded)
}

/// Largest model file (URDF, STL) read at load (bytes): the shipped block's STL is well below
/// a megabyte; 256 MiB holds a finely meshed vertebra many times over.
pub const MAX_MODEL_BYTES: u64 = 256 << 20;

/// The `[bone]` keys against the block the mesh gives (its bounding box): the voxel count, the
/// voxel against the block's size, the lamina against its depth.
fn bone_problems(b: &BoneSection, lo: [f64; 3], hi: [f64; 3], mesh: &Path, out: &mut Problems) {
    let config = crate::bone::BoneConfig {
        size_m: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
        voxel_m: b.voxel_mm * 1e-3,
        lamina_thickness_m: b.lamina_thickness_mm * 1e-3,
        safety_margin_m: b.safety_margin_mm * 1e-3,
    };
    if let Err(e) = config.validate() {
        let (key, value) = match e.field() {
            Some("voxel_m") => (VOXEL.key, b.voxel_mm),
            Some("lamina_thickness_m") => (LAMINA.key, b.lamina_thickness_mm),
            Some("safety_margin_m") => (MARGIN.key, b.safety_margin_mm),
            _ => (BONE_MESH.key, f64::NAN),
        };
        if !out.0.iter().any(|p| p.key == key) {
            let value = if key == BONE_MESH.key {
                format!("{:?}", mesh.display().to_string())
            } else {
                number(value)
            };
            out.push(Problem::new(
                key,
                value,
                format!("valid for the block of {} ({e})", mesh.display()),
            ));
        }
    }
}

/// The planned path Q₁Q₂ of a scenario (bone frame, m).
pub fn planned_path(s: &LoadedScenario) -> controller::fixture::PlannedPath {
    let p = &s.scenario.path;
    controller::fixture::PlannedPath {
        q1: nalgebra::Point3::from(nalgebra::Vector3::from(p.q1_mm) * 1e-3),
        q2: nalgebra::Point3::from(nalgebra::Vector3::from(p.q2_mm) * 1e-3),
        via: s.path_via.clone(),
    }
}

/// The task frame S in the bone frame: origin Q₁, X_s along Q₁→Q₂ (a polyline's first
/// segment), Z_s the bone's +z made orthogonal to X_s (out of the bone), Y_s = Z_s × X_s.
pub fn task_frame(path: &controller::fixture::PlannedPath) -> nalgebra::Isometry3<f64> {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let first = path.via.first().unwrap_or(&path.q2);
    let x = (first - path.q1).normalize();
    let up = Vector3::z();
    let z = (up - x * x.dot(&up)).normalize();
    let y = z.cross(&x);
    let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(
        Translation3::from(path.q1.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// The teleoperation mapping: the master configuration of `[master] reference_deg` maps to the
/// middle of the path; master and slave axes are parallel (both z up); motion scaling `scale`.
pub fn teleop_mapping(
    geometry: &controller::master::MasterGeometry,
    reference_deg: &[f64; 3],
    path: &controller::fixture::PlannedPath,
    scale: f64,
) -> controller::teleop::TeleopMapping {
    let r = reference_deg.map(f64::to_radians);
    controller::teleop::TeleopMapping {
        master_ref: controller::master::fk_position(geometry, r[0], r[1], r[2]),
        slave_ref: nalgebra::Point3::from((path.q1.coords + path.q2.coords) * 0.5),
        rotation: nalgebra::UnitQuaternion::identity(),
        scale,
    }
}

/// Where the teleoperated run puts the operator's hand at the start, for each repetition of
/// `repeats` from `seed`: the path's start in master space (through the mapping the run
/// builds, [`teleop_mapping`]), plus the hand-space start offset and the tremor at t = 0.
/// The first start outside the master's reach or outside Table 1's joint ranges is a problem
/// of `master.reference_deg` (the run would stop there with the same complaint). The wrist is
/// held at angles inside its ranges, so θ1…θ3 decide.
pub fn teleop_start_problem(
    s: &LoadedScenario,
    geometry: &controller::master::MasterGeometry,
    seed: u64,
    repeats: u32,
) -> Option<Problem> {
    let sc = &s.scenario;
    let m = sc.master.as_ref()?;
    let t = sc.teleop.clone().unwrap_or_default();
    let path = planned_path(s);
    let mapping = teleop_mapping(geometry, &m.reference_deg, &path, t.scale);
    let task = task_frame(&path);
    let hand_origin = mapping.to_master(&path.q1);
    let hand_rot = mapping.rotation.inverse() * task.rotation;
    let op = hand_space(&sc.operator, t.scale);
    let value = format!("[{}]", m.reference_deg.map(number).join(", "));
    for r in 0..repeats as u64 {
        let rep_seed = seed.wrapping_add(r);
        let start_task =
            crate::disturbance::Operator::start_target(&op, Seeds::of(rep_seed).operator);
        let start = hand_origin + hand_rot * start_task;
        if let Err(why) = master_start(geometry, &nalgebra::Point3::from(start)) {
            return Some(Problem::new(
                MASTER_REFERENCE.key,
                value,
                format!(
                    "a configuration from which the path's start is reachable: with teleop.scale = {} and seed {rep_seed} the hand starts {why}",
                    number(t.scale)
                ),
            ));
        }
    }
    None
}

/// The master's θ1–θ3 with the operator's hand at `start` (master frame), or where the hand is
/// instead: outside the master's reach, or outside Table 1's joint ranges. The wrist is held at
/// angles inside its ranges, so θ1…θ3 decide. The one check of a teleoperated start: at
/// compile for every repetition ([`teleop_start_problem`]), and by the run itself.
pub fn master_start(
    geometry: &controller::master::MasterGeometry,
    start: &nalgebra::Point3<f64>,
) -> Result<[f64; 3], String> {
    use controller::master as mk;
    let th = mk::ik_position(geometry, &start.coords)
        .map_err(|e| format!("where no configuration in Table 1's ranges reaches ({e})"))?;
    match (0..3).find(|&i| !mk::JOINT_RANGES[i].contains(th[i])) {
        None => Ok(th),
        Some(i) => Err(format!(
            "outside Table 1's range of θ{} (θ1..θ3 = {:.1}°, {:.1}°, {:.1}°)",
            i + 1,
            th[0].to_degrees(),
            th[1].to_degrees(),
            th[2].to_degrees()
        )),
    }
}

/// The `--seed` and `--repeats` of `surgbench run`, checked against scenario `s` as its own
/// `seed` and `repeats` are: repeats within its range, seed + repeats − 1 without overflow,
/// and (teleoperation) every repetition's start within the master's reach.
pub fn check_overrides(
    s: &LoadedScenario,
    seed: Option<u64>,
    repeats: Option<u32>,
) -> Result<(), UserError> {
    let mut p = Problems::new();
    if let Some(r) = repeats {
        let mut k = REPEATS;
        k.key = "--repeats";
        p.int(&k, r);
    }
    let seed_v = seed.unwrap_or(s.scenario.seed);
    let repeats_v = repeats.unwrap_or(s.scenario.repeats);
    let last = seed_v.checked_add((repeats_v as u64).saturating_sub(1));
    p.check(
        if seed.is_some() { "--seed" } else { "seed" },
        seed_v,
        last.is_some(),
        format!(
            "≤ 2⁶⁴ − 1 − (repeats − 1) = {} (repetition k runs seed + k)",
            u64::MAX - (repeats_v as u64).saturating_sub(1)
        ),
    );
    if p.is_empty() && (seed.is_some() || repeats.is_some()) {
        if let Some(mpath) = &s.master_urdf_path {
            if let Ok(g) = crate::models::master_geometry_of(mpath) {
                if let Some(q) = teleop_start_problem(s, &g, seed_v, repeats_v) {
                    p.push(q);
                }
            }
        }
    }
    if p.is_empty() {
        Ok(())
    } else {
        Err(UserError::input(p.lines(&s.file.display().to_string())))
    }
}

/// Checks that `urdf` is a handheld-robot URDF the simulation can load: well-formed, its meshes
/// present, its `surgbench:geometry` valid and a `surgbench:actuator` for the sliders.
fn check_urdf(urdf: &Path) -> Result<(), String> {
    let (robot, ext) = crate::models::load_urdf(urdf).map_err(|e| e.to_string())?;
    crate::models::handheld_geometry_of(urdf).map_err(|e| e.to_string())?;
    // The links and joints the simulation drives (`world::handheld`).
    for link in [
        "base", "platform", "burr", "slider_1", "slider_2", "slider_3",
    ] {
        if !robot.links.iter().any(|l| l.name == link) {
            return Err(format!("{}: the URDF has no link '{link}'", urdf.display()));
        }
    }
    for joint in ["slider_1_joint", "slider_2_joint", "slider_3_joint"] {
        if !robot.joints.iter().any(|j| j.name == joint) {
            return Err(format!(
                "{}: the URDF has no joint '{joint}'",
                urdf.display()
            ));
        }
    }
    if ext.actuators.is_empty() {
        return Err(format!(
            "{}: the URDF has no surgbench:actuator for the sliders",
            urdf.display()
        ));
    }
    Ok(())
}

/// Turns every error source of `s` off when it runs in the ideal world (`world = "ideal"`).
pub fn apply_world(s: &mut Scenario) {
    use crate::sources::{RegistrationSection, WorldKind};
    if s.world == WorldKind::Ideal {
        s.unit = s.unit.ideal();
        s.registration = RegistrationSection::ideal();
        s.tracker.bias_rms_m = 0.0;
        s.operator.tremor_trial_log_sd = 0.0;
        s.operator.drift_trial_log_sd = 0.0;
        s.force_sensor = crate::sensors::force::ForceSensorParams::ideal();
    }
}
