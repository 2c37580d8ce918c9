//! `surgbench model …`: writes the model files (URDF + meshes, the bone block mesh).

use super::bone::write_bone_block;
use super::files::ModelError;
use super::handheld::write_handheld_model;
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
    /// Output folder.
    #[arg(long, default_value = "models/handheld")]
    out: PathBuf,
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
    /// Output folder.
    #[arg(long, default_value = "models/master")]
    out: PathBuf,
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
    /// Output file.
    #[arg(long, default_value = "models/bone/sawbones_block.stl")]
    out: PathBuf,
    /// Print the file written as JSON.
    #[arg(long)]
    json: bool,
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

/// Runs `surgbench model …`. Invalid geometry is an input error (exit code 2) and writes no
/// file.
pub fn run(cmd: &ModelCommand) -> Result<(), UserError> {
    match cmd {
        ModelCommand::Handheld(a) => {
            let g = HandheldGeometry::from_mm(a.r, a.big_r, a.l);
            g.validate()
                .map_err(|e| UserError::input(format!("invalid handheld geometry: {e}")))?;
            let files = write_handheld_model(&a.out, &g).map_err(user_error)?;
            report("handheld", &files, a.json)
        }
        ModelCommand::Master(a) => {
            let g = MasterGeometry::from_mm(a.a2, a.a3, a.a4);
            crate::analysis::master::validate(&g)
                .map_err(|e| UserError::input(format!("invalid master geometry: {e}")))?;
            let files = write_master_model(&a.out, &g).map_err(user_error)?;
            report("master", &files, a.json)
        }
        ModelCommand::Bone(a) => {
            let size = [a.size_mm[0], a.size_mm[1], a.size_mm[2]].map(|v| v * 1e-3);
            write_bone_block(&a.out, size).map_err(user_error)?;
            report("bone", std::slice::from_ref(&a.out), a.json)
        }
    }
}
