//! `surgbench model …`: writes the model files (URDF + meshes, the bone block mesh).

use super::bone::write_bone_block;
use super::files::ModelError;
use super::handheld::write_handheld_model;
use super::interop::{self, BallJoints, Format, MeshUri, ROS_PACKAGE};
use super::master::write_master_model;
use crate::output::UserError;
use clap::{Args, Subcommand};
use controller::handheld::HandheldGeometry;
use controller::master::MasterGeometry;
use std::path::PathBuf;

/// The models `surgbench model` writes. Defaults are the committed files' geometries.
#[derive(Subcommand, Debug)]
pub enum ModelCommand {
    /// The handheld robot H: `handheld.urdf` and `meshes/*.stl` (default: the paper's optimum,
    /// the built prototype r = 20, R = 38, L = 53 mm).
    Handheld(HandheldModelArgs),
    /// The master arm M: `master.urdf` and `meshes/*.stl` (default: the paper's optimum
    /// a2 = 266.08, a3 = 151.69, a4 = 92.02 mm).
    Master(MasterModelArgs),
    /// The bone test block mesh (default 40 × 20 × 15 mm, top face at z = 0).
    Bone(BoneModelArgs),
    /// A parametric lumbar vertebra (L1…L5, docs/references.md §8 and §11): a labelled NIfTI
    /// volume (1 cortical, 2 cancellous, 3 dura, 4 nerve roots) and STL meshes of its bone,
    /// dura and nerve roots, in the bone frame (x cranial, y left, z posterior).
    Vertebra(VertebraArgs),
    /// A picture (PNG) of a labelled NIfTI volume: its axial and sagittal sections, each label
    /// in its colour (a phantom's, or `run --drilled`'s drilled bone with the removed voxels).
    Picture(PictureArgs),
    /// A ROS 2 package (ament_cmake, no launch files) of both robots at the shipped geometry:
    /// package.xml, CMakeLists.txt, urdf/ (meshes as package://NAME/…, H's ball joints as
    /// revolute triples), meshes/, srdf/ (home pose, disabled collision pairs), mjcf/.
    Ros2(Ros2Args),
    /// Random configurations of a robot at the shipped geometry with the bench's closed-form
    /// kinematics of each, as JSON on standard output (what `tests/interop` checks the other
    /// tools' forward kinematics against).
    FkSamples(FkSamplesArgs),
}

/// What every robot model command shares: the file format and the URDF's options.
#[derive(Args, Debug)]
pub struct FormatArgs {
    /// File format: urdf (with the surgbench extension) or mjcf (MuJoCo).
    #[arg(long, value_enum, default_value_t = Format::Urdf)]
    format: Format,
    /// How the URDF names its meshes: relative (to the URDF's folder), package://NAME/ (the
    /// output folder is the package's root) or file:// (absolute paths). URDF only.
    #[arg(long, default_value = "relative")]
    mesh_uri: MeshUri,
    /// How the URDF writes H's ball joints: floating (+ surgbench:spherical, the bench's
    /// form) or revolute (three revolute joints each, which tree tools read). URDF only.
    #[arg(long, value_enum, default_value_t = BallJoints::Floating)]
    ball_joints: BallJoints,
}

impl FormatArgs {
    fn check(&self) -> Result<(), UserError> {
        if self.format == Format::Mjcf
            && (self.mesh_uri != MeshUri::Relative || self.ball_joints != BallJoints::Floating)
        {
            return Err(UserError::input(
                "--mesh-uri and --ball-joints apply to --format urdf only (MJCF names its meshes relative to its folder and has ball joints)",
            ));
        }
        Ok(())
    }

    /// The bench's own URDF form (9 decimals, relative meshes, floating balls).
    fn is_bench_urdf(&self) -> bool {
        self.format == Format::Urdf
            && self.mesh_uri == MeshUri::Relative
            && self.ball_joints == BallJoints::Floating
    }

    /// Writes `robot` under `out` in the form these options ask for: the bench's URDF
    /// (`bench`), MJCF (`mjcf`), or a URDF for the tools made from `spec`.
    fn write(
        &self,
        robot: &str,
        out: &std::path::Path,
        bench: impl FnOnce() -> Result<Vec<PathBuf>, ModelError>,
        mjcf: impl FnOnce() -> Result<interop::RobotFiles, ModelError>,
        spec: impl Fn() -> super::xml::RobotSpec,
    ) -> Result<Vec<PathBuf>, UserError> {
        self.check()?;
        if self.is_bench_urdf() {
            return bench().map_err(user_error);
        }
        let files = if self.format == Format::Mjcf {
            mjcf()
        } else {
            interop::tool_urdf_files(robot, spec, out, &self.mesh_uri, self.ball_joints)
        }
        .map_err(user_error)?;
        interop::write_all(out, &files.files).map_err(user_error)
    }
}

/// Arguments of `surgbench model ros2`.
#[derive(Args, Debug)]
pub struct Ros2Args {
    /// Package name (REP 144: lower-case letters, digits, '_').
    #[arg(long, default_value = ROS_PACKAGE)]
    name: String,
    /// Output folder (the package's root); a new folder, never the shipped package.
    #[arg(long, default_value = "generated/ros2/surgbench_description")]
    out: PathBuf,
    /// Write into a folder that already holds files (replacing them).
    #[arg(long)]
    force: bool,
    /// Print the files written as JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `surgbench model fk-samples`.
#[derive(Args, Debug)]
pub struct FkSamplesArgs {
    /// handheld or master.
    robot: String,
    /// Number of configurations.
    #[arg(long, default_value_t = 200)]
    count: usize,
    /// Seed of the configurations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// H only: one sample at these slider positions (mm) instead of random ones.
    #[arg(long, num_args = 3, value_names = ["Q1", "Q2", "Q3"], allow_negative_numbers = true)]
    q_mm: Option<Vec<f64>>,
}

/// Arguments of `surgbench model handheld`.
#[derive(Args, Debug)]
pub struct HandheldModelArgs {
    /// Moving-platform radius r, mm.
    #[arg(long = "r", default_value_t = 20.0, allow_negative_numbers = true)]
    r: f64,
    /// Base radius R, mm.
    #[arg(long = "R", default_value_t = 38.0, allow_negative_numbers = true)]
    big_r: f64,
    /// Link length L, mm.
    #[arg(long = "L", default_value_t = 53.0, allow_negative_numbers = true)]
    l: f64,
    /// Output folder; a new folder, never the shipped model's.
    #[arg(long, default_value = "generated/handheld")]
    out: PathBuf,
    /// Write into a folder that already holds files (replacing them).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    format: FormatArgs,
    /// Print the files written as JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `surgbench model master`.
#[derive(Args, Debug)]
pub struct MasterModelArgs {
    /// Link a2, mm.
    #[arg(long, default_value_t = 266.08, allow_negative_numbers = true)]
    a2: f64,
    /// Link a3, mm.
    #[arg(long, default_value_t = 151.69, allow_negative_numbers = true)]
    a3: f64,
    /// Link a4, mm.
    #[arg(long, default_value_t = 92.02, allow_negative_numbers = true)]
    a4: f64,
    /// Output folder; a new folder, never the shipped model's.
    #[arg(long, default_value = "generated/master")]
    out: PathBuf,
    /// Write into a folder that already holds files (replacing them).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    format: FormatArgs,
    /// Print the files written as JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `surgbench model bone`.
#[derive(Args, Debug)]
pub struct BoneModelArgs {
    /// Block edges x (along the path), y (lateral), z (depth), mm.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], default_values_t = [40.0, 20.0, 15.0], allow_negative_numbers = true)]
    size_mm: Vec<f64>,
    /// Output file; a new file, never the shipped block.
    #[arg(long, default_value = "generated/bone/block.stl")]
    out: PathBuf,
    /// Replace the file if it exists.
    #[arg(long)]
    force: bool,
    /// Print the file written as JSON.
    #[arg(long)]
    json: bool,
}

/// `surgbench model vertebra`.
#[derive(Args, Debug)]
pub struct VertebraArgs {
    /// The lumbar level: L1 … L5.
    #[arg(long, default_value = "L4", value_parser = parse_level)]
    level: u8,
    /// The volume's voxel edge, mm (CT segmentations: 0.1–0.3).
    #[arg(long, default_value_t = 0.2, value_parser = parse_voxel_mm)]
    voxel_mm: f64,
    /// Also write the volume as an 8-bit grey PNG slice stack (AMBF's form) in slices/.
    #[arg(long)]
    slices: bool,
    /// Output folder; a new or empty one.
    #[arg(long, default_value = "generated/vertebra")]
    out: PathBuf,
    /// Replace the files if the folder is not empty.
    #[arg(long)]
    force: bool,
    /// Print the files written as JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `surgbench model picture`.
#[derive(Args, Debug)]
pub struct PictureArgs {
    /// The labelled volume (`.nii`, `.nii.gz`).
    volume: PathBuf,
    /// The picture to write (`.png`).
    #[arg(long)]
    out: PathBuf,
    /// The axial section's x (mm, the volume's frame).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    x_mm: f64,
    /// The sagittal section's y (mm; 6: the lamina scenarios' path over the left L4 lamina).
    #[arg(long, default_value_t = 6.0, allow_negative_numbers = true)]
    y_mm: f64,
    /// A line to draw on the sagittal section, X0 Z0 X1 Z1 … (mm; two points or more), e.g. a
    /// planned path or a plan's passes.
    #[arg(long, num_args = 4.., value_names = ["X0", "Z0", "X1", "Z1"], allow_negative_numbers = true)]
    line_mm: Option<Vec<f64>>,
    /// Replace an existing picture.
    #[arg(long)]
    force: bool,
}

fn parse_level(s: &str) -> Result<u8, String> {
    let n = s.trim_start_matches(['L', 'l']);
    match n.parse::<u8>() {
        Ok(l @ 1..=5) => Ok(l),
        _ => Err(format!("{s:?}: a lumbar level is L1, L2, L3, L4 or L5")),
    }
}

fn parse_voxel_mm(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("{s:?}: a voxel edge in mm, > 0 and ≤ 1")),
    }
}

/// The files of a vertebra phantom written by `surgbench model vertebra` (folder `out`).
pub fn write_vertebra(
    out: &std::path::Path,
    level: u8,
    voxel_m: f64,
    slices: bool,
) -> Result<Vec<PathBuf>, UserError> {
    use crate::anatomy::phantom::{label, Morphometry, Phantom};
    let m = Morphometry::lumbar(level)
        .ok_or_else(|| UserError::input(format!("--level L{level}: L1 … L5")))?;
    let p = Phantom::new(&m);
    let shell = (m.cortical_mm * 1e-3 / voxel_m).round().max(1.0) as usize;
    let vol = crate::anatomy::label_meshes(
        &p.bone,
        &[(label::DURA, &p.dura), (label::NERVE_ROOT, &p.nerve_roots)],
        voxel_m,
        shell,
    )
    .map_err(|e| UserError::failure(format!("the phantom cannot be voxelized: {e}")))?;
    let mut files = Vec::new();
    let critical = p.critical();
    for (name, mesh) in [
        ("bone.stl", &p.bone),
        ("dura.stl", &p.dura),
        ("nerve_roots.stl", &p.nerve_roots),
        ("critical.stl", &critical),
    ] {
        let path = out.join(name);
        crate::output::write_atomic(&path, &super::stl::write_binary_stl(&mesh.triangles()))?;
        files.push(path);
    }
    let nii = out.join(format!("L{level}.nii.gz"));
    crate::anatomy::nifti::write_nifti(
        &nii,
        &vol,
        &format!("surgbench L{level} phantom: 1 cortical 2 cancellous 3 dura 4 nerve roots"),
    )?;
    files.push(nii);
    if slices {
        let dir = out.join("slices");
        crate::anatomy::slices::write_slices(&dir, &vol)?;
        files.push(dir);
    }
    Ok(files)
}

/// `surgbench model picture`.
fn picture(a: &PictureArgs) -> Result<(), UserError> {
    if a.out.extension().is_none_or(|e| e != "png") {
        return Err(UserError::input(format!(
            "--out {}: a picture is a .png file",
            a.out.display()
        )));
    }
    crate::output::refuse_existing(&a.out, "--out", "model picture", a.force)?;
    for (name, v) in [("--x-mm", a.x_mm), ("--y-mm", a.y_mm)]
        .into_iter()
        .chain(a.line_mm.iter().flatten().map(|&v| ("--line-mm", v)))
    {
        if !v.is_finite() {
            return Err(UserError::input(format!(
                "{name}: a finite number (got {v})"
            )));
        }
    }
    if let Some(l) = a.line_mm.as_ref().filter(|l| l.len() % 2 != 0) {
        return Err(UserError::input(format!(
            "--line-mm: pairs of X Z (mm), got {} numbers",
            l.len()
        )));
    }
    let vol = crate::anatomy::nifti::read_nifti(&a.volume)?;
    let line: Option<Vec<[f64; 2]>> = a
        .line_mm
        .as_ref()
        .map(|l| l.chunks(2).map(|p| [p[0] * 1e-3, p[1] * 1e-3]).collect());
    let title = a
        .volume
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    crate::plot::label_slices_png(
        &a.out,
        &title,
        &vol,
        a.x_mm * 1e-3,
        a.y_mm * 1e-3,
        line.as_deref(),
    )
    .map_err(|e| UserError::failure(format!("{e:#}")))?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

fn user_error(e: ModelError) -> UserError {
    match &e {
        ModelError::Geometry(_) => UserError::input(e.to_string()),
        _ => UserError::failure(e.to_string()),
    }
}

fn report(robot: &str, files: &[PathBuf], json: bool) -> Result<(), UserError> {
    if json {
        let v = serde_json::json!({
            "robot": robot,
            "files": files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v)
                .map_err(|e| UserError::failure(format!("cannot encode JSON: {e}")))?
        );
    } else {
        for f in files {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}

/// A generated model never replaces files without `--force`: `out` (a folder, or a file when
/// `is_file`) must not exist, or be an empty folder.
fn refuse_to_replace(out: &std::path::Path, is_file: bool, force: bool) -> Result<(), UserError> {
    if force {
        return Ok(());
    }
    let occupied = if is_file {
        out.exists()
    } else {
        std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_some()) || out.is_file()
    };
    if occupied {
        let what = if is_file {
            "exists"
        } else {
            "exists and is not empty"
        };
        return Err(UserError::input(format!(
            "--out {}: {what}; a generated model replaces no file without --force (or name a new {} with --out)",
            out.display(),
            if is_file { "file" } else { "folder" }
        )));
    }
    Ok(())
}

/// Runs `surgbench model …`. Invalid geometry is an input error (exit code 2) and writes no
/// file.
pub fn run(cmd: &ModelCommand) -> Result<(), UserError> {
    match cmd {
        ModelCommand::Handheld(a) => {
            let g = HandheldGeometry::from_mm(a.r, a.big_r, a.l);
            g.validate()
                .map_err(|e| UserError::input(format!("invalid handheld geometry: {e}")))?;
            refuse_to_replace(&a.out, false, a.force)?;
            let files = a.format.write(
                "handheld",
                &a.out,
                || write_handheld_model(&a.out, &g),
                || interop::handheld_mjcf(&g),
                || super::handheld::handheld_spec(&g),
            )?;
            report("handheld", &files, a.json)
        }
        ModelCommand::Master(a) => {
            let g = MasterGeometry::from_mm(a.a2, a.a3, a.a4);
            crate::analysis::master::validate(&g)
                .map_err(|e| UserError::input(format!("invalid master geometry: {e}")))?;
            refuse_to_replace(&a.out, false, a.force)?;
            let files = a.format.write(
                "master",
                &a.out,
                || write_master_model(&a.out, &g),
                || interop::master_mjcf(&g),
                || super::master::master_spec(&g),
            )?;
            report("master", &files, a.json)
        }
        ModelCommand::Bone(a) => {
            let size = [a.size_mm[0], a.size_mm[1], a.size_mm[2]].map(|v| v * 1e-3);
            refuse_to_replace(&a.out, true, a.force)?;
            write_bone_block(&a.out, size).map_err(user_error)?;
            report("bone", std::slice::from_ref(&a.out), a.json)
        }
        ModelCommand::Vertebra(a) => {
            refuse_to_replace(&a.out, false, a.force)?;
            let files = write_vertebra(&a.out, a.level, a.voxel_mm * 1e-3, a.slices)?;
            report("vertebra", &files, a.json)
        }
        ModelCommand::Picture(a) => picture(a),
        ModelCommand::Ros2(a) => {
            interop::check_package_name(&a.name).map_err(UserError::input)?;
            refuse_to_replace(&a.out, false, a.force)?;
            let f = interop::ros2_package(
                &a.name,
                &HandheldGeometry::paper_optimum(),
                &MasterGeometry::paper_optimum(),
            )
            .map_err(user_error)?;
            let files = interop::write_all(&a.out, &f.files).map_err(user_error)?;
            report("ros2", &files, a.json)
        }
        ModelCommand::FkSamples(a) => {
            let text = interop::fk_samples(
                &a.robot,
                a.count,
                a.seed,
                a.q_mm
                    .as_ref()
                    .map(|q| [q[0] * 1e-3, q[1] * 1e-3, q[2] * 1e-3]),
            )
            .map_err(UserError::input)?;
            println!("{text}");
            Ok(())
        }
    }
}
