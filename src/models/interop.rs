//! The models for the field's other tools (issue 14): URDF with the mesh URIs of the ROS
//! ecosystem, H's ball joints as three revolute joints, MJCF for MuJoCo, SRDF home poses and
//! disabled collision pairs, a ROS 2 package, and the closed-form configurations the interop
//! check (`tests/interop/`) compares those tools' forward kinematics with.
//!
//! The bench's own files (`models/handheld/handheld.urdf`, `models/master/master.urdf`) are not
//! changed by any of this: the bench loads either form of H (a `<surgbench:ball>` triple is
//! merged back into one ball joint by [`load_urdf`](super::load_urdf)).

use super::extensions::{link_poses, read_extensions, UrdfExtensions};
use super::files::{MeshFile, ModelError};
use super::stl::{read_binary_stl, Triangle};
use super::xml::{
    attr, spherical_joint_of, with_full_precision, JointKind, JointSpec, LinkSpec, RobotSpec,
};
use controller::handheld::{self as hk, HandheldGeometry};
use controller::master::{self as mk, MasterGeometry, JOINT_RANGES};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// How a URDF names its mesh files (`--mesh-uri`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MeshUri {
    /// Relative to the URDF's folder (`meshes/base.stl`): the bench's files.
    Relative,
    /// `package://NAME/meshes/base.stl`: the output folder is the package's root.
    Package(String),
    /// `file:///absolute/path/meshes/base.stl`.
    File,
}

impl std::str::FromStr for MeshUri {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let forms = "relative, package://NAME/ or file://";
        match s {
            "relative" => Ok(MeshUri::Relative),
            "file://" => Ok(MeshUri::File),
            _ => {
                let Some(rest) = s.strip_prefix("package://") else {
                    return Err(format!("'{s}' is not a mesh URI form ({forms})"));
                };
                let name = rest.strip_suffix('/').unwrap_or(rest);
                check_package_name(name)?;
                Ok(MeshUri::Package(name.to_string()))
            }
        }
    }
}

/// A ROS package name as REP 144 has it: lower-case letters, digits and underscores, starting
/// with a letter.
pub fn check_package_name(name: &str) -> Result<(), String> {
    let ok = name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(format!(
            "'{name}' is not a ROS package name (lower-case letters, digits and '_', starting with a letter; REP 144)"
        ))
    }
}

impl MeshUri {
    /// The text written before a mesh's path relative to `dir` (the folder the URDF's
    /// relative mesh paths start from).
    pub fn prefix(&self, dir: &Path) -> Result<String, ModelError> {
        Ok(match self {
            MeshUri::Relative => String::new(),
            MeshUri::Package(name) => format!("package://{name}/"),
            MeshUri::File => {
                let abs = std::path::absolute(dir)
                    .map_err(|e| ModelError::Write(format!("{}: {e}", dir.display())))?;
                let s = abs.display().to_string();
                format!("file://{}/", s.trim_end_matches('/'))
            }
        })
    }
}

/// How H's ball joints are written in a URDF (`--ball-joints`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BallJoints {
    /// `type="floating"` + `<surgbench:spherical>`: the bench's form. Tree tools that know no
    /// ball joint treat the floating joints as fixed (yourdfpy, kdl_parser).
    Floating,
    /// Three revolute joints about x, y, z through the ball's centre, with two massless links
    /// between them (the common URDF idiom), recorded as `<surgbench:ball>`.
    Revolute,
}

/// What `surgbench model` writes (`--format`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// URDF + the `surgbench` extension.
    Urdf,
    /// MuJoCo's MJCF: the loops as `connect` equality constraints.
    Mjcf,
}

/// Rewrites every floating joint that the extension marks spherical as three revolute joints
/// `NAME_rx`, `NAME_ry`, `NAME_rz` (axes x, y, z of the ball's frame, all through its centre)
/// with massless links `NAME_rx_link`, `NAME_ry_link` between them, and its
/// `<surgbench:spherical>` as `<surgbench:ball>`. A rotation R of the ball is then
/// R = Rx(rx)·Ry(ry)·Rz(rz); ry = ±90° is the triple's singular pose, far outside the
/// mechanism's tilts (the links of H tilt by under 40°).
pub(crate) fn balls_as_revolutes(spec: &mut RobotSpec) {
    let balls: Vec<String> = spec
        .extensions
        .iter()
        .filter_map(|e| spherical_joint_of(e).map(str::to_string))
        .collect();
    let mut joints = Vec::new();
    for j in spec.joints.drain(..) {
        if !(j.kind == JointKind::Floating && balls.contains(&j.name)) {
            joints.push(j);
            continue;
        }
        let names = ["rx", "ry", "rz"].map(|a| format!("{}_{a}", j.name));
        let frames = [&names[0], &names[1]].map(|n| format!("{n}_link"));
        for (k, axis) in [Vector3::x(), Vector3::y(), Vector3::z()]
            .into_iter()
            .enumerate()
        {
            let (parent, child) = match k {
                0 => (j.parent.clone(), frames[0].clone()),
                1 => (frames[0].clone(), frames[1].clone()),
                _ => (frames[1].clone(), j.child.clone()),
            };
            let (xyz, rpy) = if k == 0 {
                (j.xyz, j.rpy)
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            joints.push(JointSpec {
                name: names[k].clone(),
                comment: (k == 0).then(|| {
                    format!(
                        "{}: a ball joint written as three revolute joints about x, y, z through its centre (surgbench:ball); passive",
                        j.name
                    )
                }),
                kind: JointKind::Revolute,
                parent,
                child,
                xyz,
                rpy,
                axis,
                limit: Some([-std::f64::consts::PI, std::f64::consts::PI, 0.0, 10.0]),
                mimic: None,
            });
        }
        for f in &frames {
            spec.links.push(LinkSpec {
                name: f.clone(),
                comment: format!("{f}: a frame of the ball joint {} (no body)", j.name),
                mass: 0.0,
                solids: Vec::new(),
                mesh: String::new(),
                material: ("none", [0.0; 4]),
            });
        }
    }
    spec.joints = joints;
    for e in &mut spec.extensions {
        if let Some(name) = spherical_joint_of(e).map(attr) {
            *e = format!(
                "<surgbench:ball name=\"{name}\" joints=\"{name}_rx {name}_ry {name}_rz\"/>"
            );
        } else if e.starts_with("<!-- ball joints of the tree") {
            *e = "<!-- ball joints of the tree (each written as three revolute joints) -->".into();
        }
    }
}

/// A URDF's text as the tools' files carry it: every number at full precision, H's ball joints
/// as `balls` says, meshes named with `prefix`.
pub(crate) fn tool_urdf(
    spec: impl FnOnce() -> RobotSpec,
    balls: BallJoints,
    prefix: &str,
) -> (String, Vec<MeshFile>) {
    with_full_precision(|| {
        let mut s = spec();
        if balls == BallJoints::Revolute {
            balls_as_revolutes(&mut s);
        }
        s.mesh_prefix = prefix.to_string();
        (s.render(), s.meshes())
    })
}

/// A robot parsed from its URDF text, with the triangles of each link's mesh (link frame).
pub(crate) struct Parsed {
    pub robot: urdf_rs::Robot,
    pub ext: UrdfExtensions,
    /// link → (mesh path as written, triangles).
    pub meshes: BTreeMap<String, (String, Vec<Triangle>)>,
    /// The root link (the one no joint has as its child).
    pub root: String,
    /// The home pose ([`home_positions`]).
    pub home: BTreeMap<String, f64>,
    /// The link pairs that touch at home ([`touching_pairs`]), excluded from self-collision.
    pub touching: Vec<(String, String)>,
}

/// Parses a generated URDF (floating form, relative meshes) and its meshes.
pub(crate) fn parse(urdf: &str, meshes: &[MeshFile]) -> Result<Parsed, ModelError> {
    let ext = read_extensions(urdf)?;
    let robot = urdf_rs::read_from_string(urdf).map_err(|e| ModelError::Urdf {
        file: "<generated>".into(),
        message: e.to_string(),
    })?;
    let mut out = BTreeMap::new();
    for l in &robot.links {
        let Some(urdf_rs::Geometry::Mesh { filename, .. }) = l.visual.first().map(|v| &v.geometry)
        else {
            continue;
        };
        let m = meshes
            .iter()
            .find(|m| &m.path == filename)
            .ok_or_else(|| ModelError::Write(format!("no mesh {filename} was generated")))?;
        out.insert(
            l.name.clone(),
            (filename.clone(), read_binary_stl(&m.bytes, &m.path)?),
        );
    }
    let children: BTreeSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let root = robot
        .links
        .iter()
        .find(|l| !children.contains(l.name.as_str()))
        .map(|l| l.name.clone())
        .ok_or_else(|| ModelError::Write("the URDF has no root link".into()))?;
    let home = home_positions(&robot, &ext);
    let touching = touching_pairs(&robot, &out, &home, TOUCH_MARGIN_M);
    Ok(Parsed {
        robot,
        ext,
        meshes: out,
        root,
        home,
        touching,
    })
}

/// The home pose the tools' files state: every joint at 0 where 0 lies within its limits,
/// otherwise at the middle of its range (M's j2 at −75° and j3 at 90°; H's home is all 0);
/// the joints a `surgbench:coupling` determines follow from the others.
pub fn home_positions(robot: &urdf_rs::Robot, ext: &UrdfExtensions) -> BTreeMap<String, f64> {
    use urdf_rs::JointType as T;
    let mut home = BTreeMap::new();
    for j in &robot.joints {
        if !matches!(j.joint_type, T::Revolute | T::Prismatic | T::Continuous) {
            continue;
        }
        let (lo, hi) = (j.limit.lower, j.limit.upper);
        let q = if j.joint_type == T::Continuous || (lo <= 0.0 && 0.0 <= hi) {
            0.0
        } else {
            0.5 * (lo + hi)
        };
        home.insert(j.name.clone(), q);
    }
    for c in &ext.couplings {
        if let Some(v) = c.evaluate(|n| home.get(n).copied()) {
            home.insert(c.joint.clone(), v);
        }
    }
    home
}

/// Pairs of links whose meshes' convex hulls (what MuJoCo collides; ROS's collision checkers
/// too, for meshes) come within `margin_m` of each other at the configuration `positions`:
/// the parts that touch or overlap by design (every joint's envelopes overlap; H's rods pass
/// through the platform's disc). The tools' files exclude exactly these pairs from
/// self-collision; every other pair keeps colliding.
fn touching_pairs(
    robot: &urdf_rs::Robot,
    meshes: &BTreeMap<String, (String, Vec<Triangle>)>,
    positions: &BTreeMap<String, f64>,
    margin_m: f64,
) -> Vec<(String, String)> {
    use parry3d::math::{Pose, Vector};
    use parry3d::shape::ConvexPolyhedron;
    let poses = link_poses(robot, positions, &BTreeMap::new());
    let hulls: Vec<(&String, ConvexPolyhedron)> = meshes
        .iter()
        .filter_map(|(link, (_, tris))| {
            let pose = poses.get(link)?;
            let pts: Vec<Vector> = tris
                .iter()
                .flatten()
                .map(|v| {
                    let w = pose * Point3::new(v[0], v[1], v[2]);
                    Vector::new(w.x as f32, w.y as f32, w.z as f32)
                })
                .collect();
            ConvexPolyhedron::from_convex_hull(&pts).map(|h| (link, h))
        })
        .collect();
    let mut out = Vec::new();
    for (i, (a, ha)) in hulls.iter().enumerate() {
        for (b, hb) in &hulls[i + 1..] {
            let d = parry3d::query::distance(&Pose::IDENTITY, ha, &Pose::IDENTITY, hb)
                .map(|d| d.distance as f64)
                .unwrap_or(0.0);
            if d < margin_m {
                out.push(((*a).clone(), (*b).clone()));
            }
        }
    }
    out
}

/// Clearance below which two links count as touching (m): 1 mm, so that parts that only just
/// clear each other at home do not report contacts from rounding.
pub const TOUCH_MARGIN_M: f64 = 1e-3;

fn f(v: f64) -> String {
    if v == 0.0 || v.abs() < 1e-15 {
        "0".into()
    } else {
        format!("{v}")
    }
}

fn v3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", f(v.x), f(v.y), f(v.z))
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    let q = if q.w < 0.0 {
        -q.into_inner()
    } else {
        q.into_inner()
    };
    format!("{} {} {} {}", f(q.w), f(q.i), f(q.j), f(q.k))
}

/// Options of the MJCF writer.
pub(crate) struct MjcfOptions<'a> {
    /// Model name.
    pub name: &'a str,
    /// Header comment lines.
    pub header: Vec<String>,
    /// Written before each mesh path of the URDF (relative to the MJCF's folder).
    pub mesh_prefix: &'a str,
    /// The root body's orientation in the world (its position is the origin).
    pub root_quat: UnitQuaternion<f64>,
}

/// Integration step of the MJCF files (s): the bench's 1 kHz servo rate (docs/references.md §3) halved, so
/// that MuJoCo's stiffest soft constraint (time constant 2 steps) holds the loops within 1 µm.
pub const MJCF_TIMESTEP_S: f64 = 0.0005;

/// The bench's slider servo as a MuJoCo position actuator: the `[servo]` defaults, position
/// gain 150 /s into a 5000 N/(m/s) velocity loop (`ServoSection::default`), i.e.
/// kp = 750 000 N/m and kv = 5000 N·s/m, the force limited to the drive's continuous force.
const SLIDER_KP_N_M: f64 = 150.0 * 5000.0;
const SLIDER_KV_N_S_M: f64 = 5000.0;

/// MJCF of a parsed robot: its tree as bodies at the home pose (`ref` = home, so MuJoCo's
/// initial pose is the home pose), ball joints as `ball`, the loops as `connect` equalities,
/// the drives as actuators, self-collision excluded for the pairs that touch at home, the
/// masses as in the URDF (the root body is fixed to the world and keeps its mass).
pub(crate) fn mjcf(p: &Parsed, o: &MjcfOptions) -> Result<String, String> {
    use urdf_rs::JointType as T;
    let robot = &p.robot;
    let ext = &p.ext;
    let poses = link_poses(robot, &p.home, &BTreeMap::new());
    let mut s = String::new();
    let _ = writeln!(s, "<!--");
    for h in &o.header {
        let _ = writeln!(s, "  {}", h.replace("--", "- -"));
    }
    let _ = writeln!(s, "-->");
    let _ = writeln!(s, "<mujoco model=\"{}\">", attr(o.name));
    let _ = writeln!(
        s,
        "  <compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\"/>"
    );
    let _ = writeln!(
        s,
        "  <option timestep=\"{}\" integrator=\"implicitfast\"/>",
        f(MJCF_TIMESTEP_S)
    );
    // Meshes.
    let mut mesh_names: BTreeMap<&str, String> = BTreeMap::new();
    let _ = writeln!(s, "  <asset>");
    for (file, _) in p.meshes.values() {
        if mesh_names.contains_key(file.as_str()) {
            continue;
        }
        let stem = Path::new(file)
            .file_stem()
            .map(|x| x.to_string_lossy().into_owned())
            .unwrap_or_else(|| file.clone());
        let _ = writeln!(
            s,
            "    <mesh name=\"{}\" file=\"{}{}\"/>",
            attr(&stem),
            attr(o.mesh_prefix),
            attr(file)
        );
        mesh_names.insert(file, stem);
    }
    let _ = writeln!(s, "  </asset>");
    let _ = writeln!(s, "  <worldbody>");
    #[allow(clippy::too_many_arguments)]
    fn body(
        s: &mut String,
        p: &Parsed,
        link: &str,
        joint: Option<&urdf_rs::Joint>,
        pose: Isometry3<f64>,
        depth: usize,
        poses: &BTreeMap<String, Isometry3<f64>>,
        mesh_names: &BTreeMap<&str, String>,
    ) -> Result<(), String> {
        let pad = "  ".repeat(depth);
        let l = p
            .robot
            .links
            .iter()
            .find(|l| l.name == link)
            .ok_or_else(|| format!("no link '{link}'"))?;
        let _ = writeln!(
            s,
            "{pad}<body name=\"{}\" pos=\"{}\" quat=\"{}\">",
            attr(link),
            v3(&pose.translation.vector),
            quat(&pose.rotation)
        );
        let i = &l.inertial;
        if i.mass.value > 0.0 {
            let r = super::extensions::rpy_rotation(i.origin.rpy.0).to_rotation_matrix();
            let t = nalgebra::Matrix3::new(
                i.inertia.ixx,
                i.inertia.ixy,
                i.inertia.ixz,
                i.inertia.ixy,
                i.inertia.iyy,
                i.inertia.iyz,
                i.inertia.ixz,
                i.inertia.iyz,
                i.inertia.izz,
            );
            let t = r.matrix() * t * r.matrix().transpose();
            let _ = writeln!(
                s,
                "{pad}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
                v3(&Vector3::from(i.origin.xyz.0)),
                f(i.mass.value),
                f(t[(0, 0)]),
                f(t[(1, 1)]),
                f(t[(2, 2)]),
                f(t[(0, 1)]),
                f(t[(0, 2)]),
                f(t[(1, 2)])
            );
        }
        if let Some(j) = joint {
            use urdf_rs::JointType as T;
            let axis = Vector3::from(j.axis.xyz.0);
            let q = p.home.get(&j.name).copied().unwrap_or(0.0);
            match j.joint_type {
                T::Revolute | T::Prismatic | T::Continuous => {
                    let kind = if j.joint_type == T::Prismatic {
                        "slide"
                    } else {
                        "hinge"
                    };
                    let range = if j.joint_type == T::Continuous {
                        String::new()
                    } else {
                        format!(" range=\"{} {}\"", f(j.limit.lower), f(j.limit.upper))
                    };
                    let armature = p
                        .ext
                        .actuator(&j.name)
                        .map(|a| format!(" armature=\"{}\"", f(a.reflected_mass_kg())))
                        .unwrap_or_default();
                    let _ = writeln!(
                        s,
                        "{pad}  <joint name=\"{}\" type=\"{kind}\" axis=\"{}\"{range} ref=\"{}\"{armature}/>",
                        attr(&j.name),
                        v3(&axis),
                        f(q)
                    );
                }
                T::Floating | T::Spherical => {
                    if !p.ext.spherical.contains(&j.name) && j.joint_type == T::Floating {
                        return Err(format!(
                            "joint '{}' is floating below the root: MJCF allows a free joint only on a top-level body",
                            j.name
                        ));
                    }
                    let _ = writeln!(
                        s,
                        "{pad}  <joint name=\"{}\" type=\"ball\"/>",
                        attr(&j.name)
                    );
                }
                T::Fixed => {}
                T::Planar => {
                    return Err(format!("joint '{}': planar joints are not written", j.name))
                }
            }
        }
        if let Some(mesh) = p
            .meshes
            .get(link)
            .and_then(|(file, _)| mesh_names.get(file.as_str()))
        {
            let rgba = l
                .visual
                .first()
                .and_then(|v| v.material.as_ref())
                .and_then(|m| m.color.as_ref())
                .map(|c| c.rgba.0)
                .unwrap_or([0.7, 0.7, 0.7, 1.0]);
            let _ = writeln!(
                s,
                "{pad}  <geom name=\"{}\" type=\"mesh\" mesh=\"{}\" rgba=\"{} {} {} {}\"/>",
                attr(link),
                attr(mesh),
                f(rgba[0]),
                f(rgba[1]),
                f(rgba[2]),
                f(rgba[3])
            );
        }
        for c in p.robot.joints.iter().filter(|j| j.parent.link == link) {
            let rel = poses[link].inverse() * poses[&c.child.link];
            body(
                s,
                p,
                &c.child.link,
                Some(c),
                rel,
                depth + 1,
                poses,
                mesh_names,
            )?;
        }
        let _ = writeln!(s, "{pad}</body>");
        Ok(())
    }
    body(
        &mut s,
        p,
        &p.root,
        None,
        Isometry3::from_parts(Vector3::zeros().into(), o.root_quat),
        2,
        &poses,
        &mesh_names,
    )?;
    let _ = writeln!(s, "  </worldbody>");
    if !p.touching.is_empty() {
        let _ = writeln!(
            s,
            "  <!-- self-collision off for the link pairs whose meshes touch at home (by design: the envelopes overlap at the joints); every other pair collides -->"
        );
        let _ = writeln!(s, "  <contact>");
        for (a, b) in &p.touching {
            let _ = writeln!(
                s,
                "    <exclude body1=\"{}\" body2=\"{}\"/>",
                attr(a),
                attr(b)
            );
        }
        let _ = writeln!(s, "  </contact>");
    }
    if !ext.loop_joints.is_empty() {
        let _ = writeln!(
            s,
            "  <!-- the loop closures (surgbench:loop_joint) as connect constraints, as stiff as MuJoCo allows at this step (time constant 2 steps) -->"
        );
        let _ = writeln!(s, "  <equality>");
        for lj in &ext.loop_joints {
            let _ = writeln!(
                s,
                "    <connect name=\"{}\" body1=\"{}\" body2=\"{}\" anchor=\"{}\" solref=\"{} 1\" solimp=\"0.9999 0.9999 0.001 0.5 2\"/>",
                attr(&lj.name),
                attr(&lj.parent),
                attr(&lj.child),
                v3(&lj.origin_parent.translation.vector),
                f(2.0 * MJCF_TIMESTEP_S)
            );
        }
        let _ = writeln!(s, "  </equality>");
    }
    for a in &ext.angular_supports {
        let _ = writeln!(
            s,
            "  <!-- not written: {} ({} to {}, free about {}), which MJCF has no constraint for; the parallelograms hold the platform's orientation without it -->",
            attr(&a.name),
            attr(&a.parent),
            attr(&a.child),
            v3(&a.free_axis)
        );
    }
    let mut act = Vec::new();
    for j in &robot.joints {
        let name = attr(&j.name);
        if let Some(a) = ext.actuator(&j.name) {
            if j.joint_type == T::Prismatic {
                act.push(format!(
                    "    <position name=\"{name}_servo\" joint=\"{name}\" kp=\"{}\" kv=\"{}\" ctrlrange=\"{} {}\" forcerange=\"{} {}\"/>",
                    f(SLIDER_KP_N_M),
                    f(SLIDER_KV_N_S_M),
                    f(j.limit.lower),
                    f(j.limit.upper),
                    f(-a.continuous_force_n()),
                    f(a.continuous_force_n())
                ));
                continue;
            }
        }
        if matches!(j.joint_type, T::Revolute | T::Continuous) && j.limit.effort > 0.0 {
            act.push(format!(
                "    <motor name=\"{name}_motor\" joint=\"{name}\" ctrlrange=\"{} {}\"/>",
                f(-j.limit.effort),
                f(j.limit.effort)
            ));
        }
    }
    if !act.is_empty() {
        let _ = writeln!(s, "  <actuator>");
        for a in act {
            let _ = writeln!(s, "{a}");
        }
        let _ = writeln!(s, "  </actuator>");
    }
    let _ = writeln!(s, "</mujoco>");
    Ok(s)
}

/// SRDF of a robot: its home pose as `group_state` "home" (MoveIt, and Pinocchio's
/// `loadReferenceConfigurations`, read it) and the link pairs that touch at home as
/// `disable_collisions`.
pub(crate) fn srdf(p: &Parsed, name: &str, tip: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<!-- Generated by surgbench (issue 14). The home pose: every joint at 0 where 0 is within its limits, else at mid-range; coupled joints follow. -->"
    );
    let _ = writeln!(s, "<robot name=\"{}\">", attr(name));
    let _ = writeln!(s, "  <group name=\"all\">");
    let _ = writeln!(
        s,
        "    <chain base_link=\"{}\" tip_link=\"{}\"/>",
        attr(&p.root),
        attr(tip)
    );
    let _ = writeln!(s, "  </group>");
    let _ = writeln!(s, "  <group_state name=\"home\" group=\"all\">");
    for (j, q) in &p.home {
        let _ = writeln!(s, "    <joint name=\"{}\" value=\"{}\"/>", attr(j), f(*q));
    }
    let _ = writeln!(s, "  </group_state>");
    for (a, b) in &p.touching {
        let _ = writeln!(
            s,
            "  <disable_collisions link1=\"{}\" link2=\"{}\" reason=\"Default\"/>",
            attr(a),
            attr(b)
        );
    }
    let _ = writeln!(s, "</robot>");
    s
}

/// Writes `files` (path relative to `dir`, bytes) under `dir`, each atomically.
pub(crate) fn write_all(
    dir: &Path,
    files: &[(String, Vec<u8>)],
) -> Result<Vec<PathBuf>, ModelError> {
    let mut written = Vec::new();
    for (rel, bytes) in files {
        let p = dir.join(rel);
        crate::output::write_atomic(&p, bytes).map_err(|e| ModelError::Write(e.message))?;
        written.push(p);
    }
    Ok(written)
}

/// Everything of one robot for the tools, as files relative to an output folder.
pub struct RobotFiles {
    /// The files' paths and bytes.
    pub files: Vec<(String, Vec<u8>)>,
}

/// The robot's title in the files' headers.
fn robot_title(robot: &str) -> &'static str {
    if robot == "handheld" {
        "Handheld laminae-grinding robot H"
    } else {
        "Master arm M"
    }
}

fn mjcf_header(robot: &str) -> Vec<String> {
    vec![
        format!("{}: MJCF for MuJoCo, generated from the bench's URDF by the command: surgbench model {robot}, with format mjcf (issue 14). Do not edit: regenerate.", robot_title(robot)),
        "The URDF's tree as bodies at the home pose (joint ref = home), ball joints as ball, the surgbench:loop_joint closures as connect equalities, masses and inertias as in the URDF (the base body is fixed to the world and keeps its mass).".into(),
        format!("Step {} s; SI units.", f(MJCF_TIMESTEP_S)),
    ]
}

/// The root body's orientation of `robot` in the MJCF world: H turned 180° about x, so that
/// the tool points down (−z, along gravity) as it does over the bone; M as its D-H frame 0.
pub fn mjcf_root(robot: &str) -> UnitQuaternion<f64> {
    if robot == "handheld" {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    } else {
        UnitQuaternion::identity()
    }
}

/// The floating-form URDF of `spec` at full precision with relative meshes, parsed, and its
/// meshes.
fn parsed(spec: impl FnOnce() -> RobotSpec) -> Result<(Parsed, Vec<MeshFile>), ModelError> {
    let (urdf, meshes) = tool_urdf(spec, BallJoints::Floating, "");
    Ok((parse(&urdf, &meshes)?, meshes))
}

/// The MJCF text of `robot` (parsed as `p`), meshes referenced as `mesh_prefix` + the URDF's
/// relative path.
fn robot_mjcf(p: &Parsed, robot: &str, mesh_prefix: &str) -> Result<String, ModelError> {
    mjcf(
        p,
        &MjcfOptions {
            name: &format!("surgbench_{robot}"),
            header: mjcf_header(robot),
            mesh_prefix,
            root_quat: mjcf_root(robot),
        },
    )
    .map_err(ModelError::Write)
}

/// The MJCF files of H at `g`: `handheld.xml` and `meshes/*.stl`.
pub fn handheld_mjcf(g: &HandheldGeometry) -> Result<RobotFiles, ModelError> {
    let (p, meshes) = parsed(|| super::handheld::handheld_spec(g))?;
    Ok(files_of(
        "handheld.xml",
        robot_mjcf(&p, "handheld", "")?,
        meshes,
    ))
}

/// The MJCF files of M at `g`: `master.xml` and `meshes/*.stl`.
pub fn master_mjcf(g: &MasterGeometry) -> Result<RobotFiles, ModelError> {
    let (p, meshes) = parsed(|| super::master::master_spec(g))?;
    Ok(files_of(
        "master.xml",
        robot_mjcf(&p, "master", "")?,
        meshes,
    ))
}

fn files_of(main: &str, text: String, meshes: Vec<MeshFile>) -> RobotFiles {
    let mut files: Vec<(String, Vec<u8>)> = meshes.into_iter().map(|m| (m.path, m.bytes)).collect();
    files.push((main.to_string(), text.into_bytes()));
    RobotFiles { files }
}

/// A URDF of H or M for the tools: `--mesh-uri` and `--ball-joints` applied, full precision.
pub(crate) fn tool_urdf_files(
    robot: &str,
    spec: impl Fn() -> RobotSpec,
    dir: &Path,
    uri: &MeshUri,
    balls: BallJoints,
) -> Result<RobotFiles, ModelError> {
    let (text, meshes) = tool_urdf(spec, balls, &uri.prefix(dir)?);
    Ok(files_of(&format!("{robot}.urdf"), text, meshes))
}

/// Name of the ROS 2 package the bench ships (`models/ros2/surgbench_description`).
pub const ROS_PACKAGE: &str = "surgbench_description";

/// The ROS 2 package of both robots (ament_cmake, no launch files):
/// `package.xml`, `CMakeLists.txt`, `urdf/{handheld,master}.urdf` (meshes as
/// `package://NAME/meshes/ROBOT/…`, H's ball joints as revolute triples),
/// `meshes/{handheld,master}/*.stl`, `srdf/*.srdf` (home pose, disabled collision pairs) and
/// `mjcf/*.xml` (the MJCF, meshes relative).
pub fn ros2_package(
    name: &str,
    h: &HandheldGeometry,
    m: &MasterGeometry,
) -> Result<RobotFiles, ModelError> {
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    type SpecFn<'a> = Box<dyn Fn() -> RobotSpec + 'a>;
    let robots: [(&str, &str, SpecFn); 2] = [
        (
            "handheld",
            "burr",
            Box::new(|| super::handheld::handheld_spec(h)),
        ),
        (
            "master",
            "link7",
            Box::new(|| super::master::master_spec(m)),
        ),
    ];
    for (robot, tip, spec) in &robots {
        let moved = || {
            let mut s = spec();
            for l in &mut s.links {
                if !l.mesh.is_empty() {
                    l.mesh = l.mesh.replacen("meshes/", &format!("meshes/{robot}/"), 1);
                }
            }
            s
        };
        let (urdf, meshes) = tool_urdf(moved, BallJoints::Revolute, &format!("package://{name}/"));
        files.extend(meshes.into_iter().map(|m| (m.path, m.bytes)));
        files.push((format!("urdf/{robot}.urdf"), urdf.into_bytes()));
        let (p, _) = parsed(moved)?;
        files.push((
            format!("srdf/{robot}.srdf"),
            srdf(&p, &format!("surgbench_{robot}"), tip).into_bytes(),
        ));
        files.push((
            format!("mjcf/{robot}.xml"),
            robot_mjcf(&p, robot, "../")?.into_bytes(),
        ));
    }
    let version = env!("CARGO_PKG_VERSION");
    files.push((
        "package.xml".into(),
        format!(
            r#"<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- Generated by the command: surgbench model ros2 (issue 14). Do not edit: regenerate. -->
<package format="3">
  <name>{name}</name>
  <version>{version}</version>
  <description>Robot descriptions of the surgbench test bench: the handheld laminae-grinding robot H (3-P[2-SS] + 3-RRR+C) and the force-feedback master arm M. URDF (the loop closures in the surgbench: extension), SRDF home poses and MJCF.</description>
  <maintainer email="surgbench@example.org">surgbench developers</maintainer>
  <license>MIT</license>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <exec_depend>urdf</exec_depend>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
"#
        )
        .into_bytes(),
    ));
    files.push((
        "CMakeLists.txt".into(),
        format!(
            "# Generated by `surgbench model ros2` (issue 14). Do not edit: regenerate.\n\
             cmake_minimum_required(VERSION 3.8)\n\
             project({name} NONE)\n\
             find_package(ament_cmake REQUIRED)\n\
             install(DIRECTORY urdf meshes srdf mjcf DESTINATION share/${{PROJECT_NAME}})\n\
             ament_package()\n"
        )
        .into_bytes(),
    ));
    Ok(RobotFiles { files })
}

/// Random configurations of a robot and what the bench's closed forms say of them, for the
/// interop check: JSON text.
///
/// H: the sliders uniform over their stroke (configurations the forward kinematics cannot
/// assemble are skipped); the tree's ball joints from the closed-form link directions (each
/// link's free spin about its own axis set to the shortest rotation from home), as quaternions
/// `[w, x, y, z]` of the floating form and as the angles of the revolute form; expected: the
/// burr centre (`controller::handheld::fk`), the tool's rotation (identity).
///
/// M: the active joints uniform over Table 1's ranges and the gripper over 0…20°, the passive
/// joints from the couplings; expected: every D-H frame (`controller::master::dh_frames`) as
/// the pose of link1 … link7.
///
/// `at` (H only, m): one sample at these slider positions instead.
pub fn fk_samples(
    robot: &str,
    count: usize,
    seed: u64,
    at: Option<[f64; 3]>,
) -> Result<String, String> {
    if at.is_some() && robot != "handheld" {
        return Err("--q-mm is for the handheld robot".into());
    }
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut samples = Vec::new();
    match robot {
        "handheld" => {
            let g = HandheldGeometry::paper_optimum();
            let mut tries = 0;
            let want = if at.is_some() { 1 } else { count };
            while samples.len() < want {
                tries += 1;
                if tries > 100 * want.max(1) {
                    return Err("the forward kinematics failed for nearly every sample".into());
                }
                let q = match at {
                    Some(q) if q.iter().all(|v| v.is_finite()) => Vector3::from(q),
                    Some(_) => return Err("--q-mm takes three finite numbers".into()),
                    None => Vector3::from_fn(|_, _| rng.random::<f64>() * g.stroke_m),
                };
                let fk = hk::fk(&g, &q);
                let configuration = fk
                    .as_ref()
                    .ok()
                    .and_then(|p| handheld_configuration(&g, p).map(|c| (*p, c)));
                let Some((p, (positions, balls))) = configuration else {
                    if at.is_some() {
                        return Err(format!("no assembly at q = {q:?} m"));
                    }
                    continue;
                };
                let mut revolute = BTreeMap::new();
                for (name, r) in &balls {
                    for (axis, angle) in ["rx", "ry", "rz"].iter().zip(revolute_angles(r)) {
                        revolute.insert(format!("{name}_{axis}"), angle);
                    }
                }
                let quats: BTreeMap<String, [f64; 4]> = balls
                    .iter()
                    .map(|(n, r)| (n.clone(), [r.w, r.i, r.j, r.k]))
                    .collect();
                samples.push(serde_json::json!({
                    "positions": positions,
                    "balls": quats,
                    "revolute": revolute,
                    "expected": {"burr": [p.x, p.y, p.z]},
                }));
            }
        }
        "master" => {
            let g = MasterGeometry::paper_optimum();
            for _ in 0..count {
                let q: [f64; 6] =
                    std::array::from_fn(|k| JOINT_RANGES[k].lerp(rng.random::<f64>()));
                let j8 = rng.random::<f64>() * 20f64.to_radians();
                let frames = mk::dh_frames(&g, &q);
                let mut positions = BTreeMap::new();
                for (k, name) in ["j1", "j2", "j3", "j5", "j6", "j7"].iter().enumerate() {
                    positions.insert(name.to_string(), q[k]);
                }
                positions.insert("j4".into(), mk::passive_theta4(&q));
                positions.insert("j8".into(), j8);
                positions.insert("bar_a_joint".into(), q[1]);
                positions.insert("elbow_plate_joint".into(), -q[1]);
                positions.insert("bar_b_joint".into(), q[1] + q[2]);
                let expected: BTreeMap<String, serde_json::Value> = (1..8)
                    .map(|k| {
                        let t = frames[k].translation.vector;
                        let r = frames[k].rotation.to_rotation_matrix();
                        let m = r.matrix();
                        (
                            format!("link{k}"),
                            serde_json::json!({
                                "p": [t.x, t.y, t.z],
                                "R": [[m[(0,0)], m[(0,1)], m[(0,2)]], [m[(1,0)], m[(1,1)], m[(1,2)]], [m[(2,0)], m[(2,1)], m[(2,2)]]],
                            }),
                        )
                    })
                    .collect();
                samples.push(serde_json::json!({
                    "positions": positions,
                    "expected": expected,
                }));
            }
        }
        other => return Err(format!("no robot '{other}' (handheld or master)")),
    }
    serde_json::to_string_pretty(&serde_json::json!({
        "robot": robot,
        "seed": seed,
        "samples": samples,
    }))
    .map_err(|e| e.to_string())
}

/// The angles of a ball joint's revolute form (`NAME_rx`, `NAME_ry`, `NAME_rz`, see
/// [`balls_as_revolutes`]) that give the rotation `r` = Rx(rx)·Ry(ry)·Rz(rz). nalgebra's Euler
/// angles are the other order, R = Rz·Ry·Rx: those of r⁻¹ = Rz(−rz)·Ry(−ry)·Rx(−rx), negated.
pub fn revolute_angles(r: &UnitQuaternion<f64>) -> [f64; 3] {
    let (x, y, z) = r.inverse().euler_angles();
    [-x, -y, -z]
}

/// Joint positions (joint → m or rad) and ball-joint rotations (joint → rotation in its frame).
pub type TreeConfiguration = (BTreeMap<String, f64>, BTreeMap<String, UnitQuaternion<f64>>);

/// The tree configuration of H's URDF (nominal geometry) with the burr at `p`: slider
/// positions and the rotation of every ball joint of the tree (in its joint frame).
pub fn handheld_configuration(g: &HandheldGeometry, p: &Vector3<f64>) -> Option<TreeConfiguration> {
    let q = hk::ik(g, p).ok()?;
    let dirs = hk::link_directions(g, p).ok()?;
    let theta = super::handheld::home_link_tilt(g);
    let mut positions = BTreeMap::new();
    let mut balls = BTreeMap::new();
    let mut q_link1 = UnitQuaternion::identity();
    for i in 0..3 {
        positions.insert(format!("slider_{}_joint", i + 1), q[i]);
        let r_home = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), hk::alpha(i))
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), theta);
        let qrot = UnitQuaternion::rotation_between(&hk::home_link_direction(g, i), &dirs[i])
            .unwrap_or_else(UnitQuaternion::identity);
        if i == 0 {
            q_link1 = qrot;
        }
        for side in ['a', 'b'] {
            balls.insert(
                format!("link_{}{side}_joint", i + 1),
                r_home.inverse() * qrot * r_home,
            );
        }
    }
    // The platform only translates: its ball undoes link_1a's rotation (in the platform
    // joint's frame, which is parallel to the base's at home).
    balls.insert("platform_joint".into(), q_link1.inverse());
    Some((positions, balls))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_uri_forms() {
        assert_eq!("relative".parse::<MeshUri>(), Ok(MeshUri::Relative));
        assert_eq!("file://".parse::<MeshUri>(), Ok(MeshUri::File));
        assert_eq!(
            "package://surgbench_description/".parse::<MeshUri>(),
            Ok(MeshUri::Package("surgbench_description".into()))
        );
        for bad in [
            "",
            "http://x/",
            "package://",
            "package://Bad-Name/",
            "file:///tmp",
        ] {
            assert!(bad.parse::<MeshUri>().is_err(), "{bad}");
        }
    }

    #[test]
    fn revolute_balls_compose_to_the_floating_rotation() {
        let g = HandheldGeometry::paper_optimum();
        let p = Vector3::new(
            0.004,
            -0.003,
            hk::fk(&g, &Vector3::new(0.01, 0.012, 0.009)).unwrap().z,
        );
        let (_, balls) = handheld_configuration(&g, &p).unwrap();
        for r in balls.values() {
            let [x, y, z] = revolute_angles(r);
            let back = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), x)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), y)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), z);
            assert!(back.angle_to(r) < 1e-12);
        }
    }
}
