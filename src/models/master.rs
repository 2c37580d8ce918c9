//! The URDF of the master arm M (docs/references.md §5) at any geometry.
//!
//! Link `linkN` carries the modified D-H frame N of `controller::master::dh_frames`; joint `jN`
//! (N = 1…7) has origin RotX(α_{N−1})·TransX(a_{N−1})·TransZ(d_N), i.e. xyz = (a, −d sin α,
//! d cos α), rpy = (α, 0, 0), and turns about its z axis by θ_N, so that the URDF joint value
//! is θ_N itself (TransZ(d) commutes with RotZ(θ)). `j8` opens the gripper.
//!
//! The double parallelogram that makes θ4 = −θ2 − θ3 is written as tree branches plus two
//! revolute loop closures:
//!
//! * `bar_a` hinged on `link1` at J2 + o_a (o_a fixed in link1), parallel to `link2`
//!   (`bar_a_joint` = θ2);
//! * `elbow_plate` hinged on `link2` at the elbow J3, kept at link1's orientation
//!   (`elbow_plate_joint` = −θ2); `bar_a`'s far end closes on it at J3 + o_a (`bar_a_closure`);
//! * `bar_b` hinged on the elbow plate at J3 + o_b, parallel to `link3`
//!   (`bar_b_joint` = θ2 + θ3); its far end closes on `link4` at J4 + o_b (`bar_b_closure`),
//!   which holds the wrist base at link1's orientation: θ4 = −θ2 − θ3.

use super::files::{MeshFile, ModelError};
use super::handheld::write_files;
use super::solids::Solid;
use super::xml::{exact, loop_joint_elem, num, JointKind, JointSpec, LinkSpec, RobotSpec};
use controller::master::{MasterGeometry, JOINT_RANGES};
use nalgebra::Vector3;
use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

/// Length of the parallelogram offsets |o_a| = |o_b| (m): the crank of each parallelogram.
pub const MASTER_PARALLELOGRAM_OFFSET_M: f64 = 0.040;

/// Direction of o_a in the J2 frame at θ2 = 0 (x along link2 at θ2 = 0, y up): 15°, so that
/// o_a is perpendicular to link2 at mid-range θ2 = −75° and at least 45° from it over
/// θ2 ∈ [−120°, −30°].
const BAR_A_ANGLE_DEG: f64 = 15.0;
/// Direction of o_b: 105°, perpendicular to the forearm at mid-range θ2 + θ3 = 15°. The range
/// of θ2 + θ3 is 180° wide (−75°…105°), so the second parallelogram folds flat at the two
/// corners θ2 + θ3 = −75° and 105° of Table 1's joint box and nowhere else.
const BAR_B_ANGLE_DEG: f64 = 105.0;
/// Offset of the bars' plane from the arm plane along the hinge axes (bar_a on +z, bar_b on −z).
const BAR_PLANE_OFFSET_M: f64 = 0.030;

/// Continuous joint torque of J1–J3 (N·m) written as their URDF effort: the default capstan
/// drive's (`actuators::capstan::CapstanParams`: maxon RE 40, 0.177 N·m, through 10:1). The
/// simulation takes the limit from the scenario's `[master.capstan]`.
const CAPSTAN_JOINT_TORQUE_NM: f64 = 1.77;

/// Masses of M's links (kg): estimates, documented in `models/README.md`.
const MASSES: [(&str, f64); 12] = [
    ("base", 1.500),
    ("link1", 1.000),
    ("link2", 0.150),
    ("link3", 0.100),
    ("link4", 0.120),
    ("link5", 0.090),
    ("link6", 0.070),
    ("link7", 0.040),
    ("gripper", 0.010),
    ("bar_a", 0.040),
    ("elbow_plate", 0.030),
    ("bar_b", 0.025),
];

fn mass(name: &str) -> f64 {
    MASSES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, m)| *m)
        .expect("every link has a mass")
}

fn mm(v: f64) -> String {
    num(v * 1e3)
}

/// (lower, upper) of the passive joint j4 = −j2 − j3 over Table 1's box.
fn j4_range() -> (f64, f64) {
    let (r2, r3) = (JOINT_RANGES[1], JOINT_RANGES[2]);
    (-(r2.max + r3.max), -(r2.min + r3.min))
}

fn offset(angle_deg: f64, z: f64) -> Vector3<f64> {
    let a = angle_deg.to_radians();
    Vector3::new(
        MASTER_PARALLELOGRAM_OFFSET_M * a.cos(),
        MASTER_PARALLELOGRAM_OFFSET_M * a.sin(),
        z,
    )
}

fn aabb(lo: [f64; 3], hi: [f64; 3]) -> Solid {
    Solid::aabb(Vector3::from(lo), Vector3::from(hi))
}

fn cyl(a: [f64; 3], b: [f64; 3], r: f64) -> Solid {
    Solid::cylinder(Vector3::from(a), Vector3::from(b), r)
}

/// link4's solids: a bar along x to the wrist, a block at its end reaching the wrist point's
/// height, the J5 motor on top. With d5 = 0 the block has the bar's cross-section, so the two
/// are one box: two boxes sharing a face would leave the mesh's edges there with four faces
/// each (not watertight, issue 14). With d5 ≠ 0 the bar ends at the wrist axis, inside the
/// block, so no face is shared either.
fn link4_solids(a4: f64, y5: f64, wrist_top: f64) -> Vec<Solid> {
    let motor = cyl([a4, wrist_top, 0.0], [a4, wrist_top + 0.030, 0.0], 0.012);
    if y5 == 0.0 {
        return vec![
            aabb([0.0, -0.008, -0.008], [a4 + 0.008, 0.008, 0.008]),
            motor,
        ];
    }
    vec![
        aabb([0.0, -0.008, -0.008], [a4, 0.008, 0.008]),
        aabb(
            [a4 - 0.008, y5.min(0.0) - 0.008, -0.008],
            [a4 + 0.008, wrist_top, 0.008],
        ),
        motor,
    ]
}

fn spec(g: &MasterGeometry) -> RobotSpec {
    let (a2, a3, a4, d5) = (g.a2_m, g.a3_m, g.a4_m, g.d5_m);
    let oa = offset(BAR_A_ANGLE_DEG, BAR_PLANE_OFFSET_M);
    let ob = offset(BAR_B_ANGLE_DEG, -BAR_PLANE_OFFSET_M);
    let grey = ("frame_grey", [0.55, 0.55, 0.58, 1.0]);
    let blue = ("arm_blue", [0.25, 0.40, 0.75, 1.0]);
    let dark = ("motor_black", [0.12, 0.12, 0.12, 1.0]);
    let link = |name: &str, comment: &str, solids: Vec<Solid>, material| LinkSpec {
        name: name.into(),
        comment: format!("{name}: {comment}"),
        mass: mass(name),
        solids,
        mesh: format!("meshes/{name}.stl"),
        material,
    };
    // Frame 5 origin in link4's frame: (a4, −d5 sin 90°, d5 cos 90°).
    let y5 = -d5;
    let wrist_top = y5.max(0.0) + 0.008;
    let plate_pts = [Vector3::zeros(), oa, ob];
    let lo = |k: usize| plate_pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| {
        plate_pts
            .iter()
            .map(|p| p[k])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let links = vec![
        link(
            "base",
            "mounting plate and the J1 motor; frame 0 of the D-H table",
            vec![
                aabb([-0.08, -0.08, 0.05], [0.08, 0.08, 0.065]),
                Solid::z_cylinder(0.0, 0.0, 0.065, 0.135, 0.0175),
            ],
            grey,
        ),
        link(
            "link1",
            "turret turning about J1 with the J2 and J3 motors and capstans (D-H frame 1)",
            vec![
                Solid::z_cylinder(0.0, 0.0, -0.035, 0.045, 0.030),
                cyl([0.0, 0.032, 0.0], [0.0, 0.102, 0.0], 0.0175),
                cyl([0.0, -0.032, 0.0], [0.0, -0.102, 0.0], 0.0175),
            ],
            dark,
        ),
        link(
            "link2",
            &format!("upper arm, a2 = {} mm along x (D-H frame 2)", mm(a2)),
            vec![aabb([0.0, -0.010, -0.010], [a2, 0.010, 0.010])],
            blue,
        ),
        link(
            "link3",
            &format!("forearm, a3 = {} mm along x (D-H frame 3)", mm(a3)),
            vec![aabb([0.0, -0.008, -0.008], [a3, 0.008, 0.008])],
            blue,
        ),
        link(
            "link4",
            &format!(
                "wrist base kept level by the double parallelogram, a4 = {} mm, with the J5 motor (D-H frame 4)",
                mm(a4)
            ),
            link4_solids(a4, y5, wrist_top),
            grey,
        ),
        link(
            "link5",
            "first gimbal member with the J6 motor (D-H frame 5, origin at the wrist point P)",
            vec![cyl([0.0, -0.020, 0.0], [0.0, -0.050, 0.0], 0.010)],
            dark,
        ),
        link(
            "link6",
            "second gimbal member with the J7 motor (D-H frame 6, origin at P)",
            vec![cyl([0.0, 0.055, 0.0], [0.0, 0.085, 0.0], 0.010)],
            dark,
        ),
        link(
            "link7",
            "stylus handle about the J7 axis, centred on P (D-H frame 7)",
            vec![Solid::z_cylinder(0.0, 0.0, -0.050, 0.050, 0.007)],
            grey,
        ),
        link(
            "gripper",
            "gripper lever hinged beside the handle (J8)",
            vec![aabb([0.0, -0.004, 0.0], [0.004, 0.004, 0.050])],
            blue,
        ),
        link(
            "bar_a",
            &format!(
                "first parallelogram bar, parallel to link2, hinge to hinge {} mm",
                mm(a2)
            ),
            vec![aabb([0.0, -0.005, -0.005], [a2, 0.005, 0.005])],
            grey,
        ),
        link(
            "elbow_plate",
            "elbow plate hinged at J3, kept at link1's orientation by bar_a",
            vec![aabb(
                [lo(0) - 0.006, lo(1) - 0.006, -BAR_PLANE_OFFSET_M - 0.005],
                [hi(0) + 0.006, hi(1) + 0.006, BAR_PLANE_OFFSET_M + 0.005],
            )],
            grey,
        ),
        link(
            "bar_b",
            &format!(
                "second parallelogram bar, parallel to link3, hinge to hinge {} mm",
                mm(a3)
            ),
            vec![aabb([0.0, -0.005, -0.005], [a3, 0.005, 0.005])],
            grey,
        ),
    ];

    // D-H joints: (name, parent, child, α_{i−1}, a_{i−1}, d_i, range, effort, velocity).
    let r = JOINT_RANGES;
    let (j4_lo, j4_hi) = j4_range();
    let dh = [
        (
            "j1",
            "base",
            "link1",
            0.0,
            0.0,
            0.0,
            (r[0].min, r[0].max),
            CAPSTAN_JOINT_TORQUE_NM,
            6.0,
        ),
        (
            "j2",
            "link1",
            "link2",
            FRAC_PI_2,
            0.0,
            0.0,
            (r[1].min, r[1].max),
            CAPSTAN_JOINT_TORQUE_NM,
            6.0,
        ),
        (
            "j3",
            "link2",
            "link3",
            0.0,
            a2,
            0.0,
            (r[2].min, r[2].max),
            CAPSTAN_JOINT_TORQUE_NM,
            6.0,
        ),
        (
            "j4",
            "link3",
            "link4",
            0.0,
            a3,
            0.0,
            (j4_lo, j4_hi),
            0.0,
            10.0,
        ),
        (
            "j5",
            "link4",
            "link5",
            FRAC_PI_2,
            a4,
            d5,
            (r[3].min, r[3].max),
            0.05,
            10.0,
        ),
        (
            "j6",
            "link5",
            "link6",
            -FRAC_PI_2,
            0.0,
            0.0,
            (r[4].min, r[4].max),
            0.05,
            10.0,
        ),
        (
            "j7",
            "link6",
            "link7",
            FRAC_PI_2,
            0.0,
            0.0,
            (r[5].min, r[5].max),
            0.05,
            10.0,
        ),
    ];
    let comments = [
        "J1 (active): about the vertical axis z0",
        "J2 (active): shoulder, alpha1 = 90°",
        "J3 (active): elbow, a2",
        "J4 (passive): theta4 = -theta2 - theta3 by the double parallelogram (surgbench:coupling); range implied by Table 1's box",
        "J5 (active, wrist): alpha4 = 90°, a4, d5",
        "J6 (active, wrist): alpha5 = -90°",
        "J7 (active, wrist): alpha6 = 90°; frames 5, 6 and 7 share the wrist point P",
    ];
    let mut joints: Vec<JointSpec> = dh
        .iter()
        .zip(comments)
        .map(
            |(&(name, parent, child, al, a, d, (lo, hi), effort, vel), c)| JointSpec {
                name: name.into(),
                comment: Some(c.into()),
                kind: JointKind::Revolute,
                parent: parent.into(),
                child: child.into(),
                xyz: Vector3::new(a, -d * al.sin(), d * al.cos()),
                rpy: Vector3::new(al, 0.0, 0.0),
                axis: Vector3::z(),
                limit: Some([lo, hi, effort, vel]),
                mimic: None,
            },
        )
        .collect();
    joints.push(JointSpec {
        name: "j8".into(),
        comment: Some("J8: gripper, 0 (closed) to 20° (open), about y7".into()),
        kind: JointKind::Revolute,
        parent: "link7".into(),
        child: "gripper".into(),
        xyz: Vector3::new(0.009, 0.0, -0.030),
        rpy: Vector3::zeros(),
        axis: Vector3::y(),
        limit: Some([0.0, 20f64.to_radians(), 0.05, 5.0]),
        mimic: None,
    });
    let passive =
        |name: &str, c: &str, parent: &str, child: &str, xyz, rpy, lo: f64, hi: f64| JointSpec {
            name: name.into(),
            comment: Some(c.into()),
            kind: JointKind::Revolute,
            parent: parent.into(),
            child: child.into(),
            xyz,
            rpy,
            axis: Vector3::z(),
            limit: Some([lo, hi, 0.0, 10.0]),
            mimic: None,
        };
    // o_a is given in the J2 frame at θ2 = 0, which is RotX(90°) from link1.
    let oa_in_link1 = Vector3::new(oa.x, -oa.z, oa.y);
    joints.push(passive(
        "bar_a_joint",
        "passive: bar_a stays parallel to link2 (= j2)",
        "link1",
        "bar_a",
        oa_in_link1,
        Vector3::new(FRAC_PI_2, 0.0, 0.0),
        r[1].min,
        r[1].max,
    ));
    joints.push(passive(
        "elbow_plate_joint",
        "passive: the elbow plate keeps link1's orientation (= -j2)",
        "link2",
        "elbow_plate",
        Vector3::new(a2, 0.0, 0.0),
        Vector3::zeros(),
        -r[1].max,
        -r[1].min,
    ));
    // The two passive joints that one other joint determines, as URDF mimics (a
    // joint-state publisher then offers 9 joints, not 11). j4 = -j2 - j3 and
    // bar_b_joint = j2 + j3 depend on two joints each, which `<mimic>` cannot express: they
    // stay in `surgbench:coupling` (as do all four, for the bench).
    for (joint, multiplier) in [("bar_a_joint", 1.0), ("elbow_plate_joint", -1.0)] {
        if let Some(j) = joints.iter_mut().find(|j| j.name == joint) {
            j.mimic = Some(("j2".into(), multiplier));
        }
    }
    joints.push(passive(
        "bar_b_joint",
        "passive: bar_b stays parallel to link3 (= j2 + j3)",
        "elbow_plate",
        "bar_b",
        ob,
        Vector3::zeros(),
        -j4_hi,
        -j4_lo,
    ));

    let z = Vector3::zeros();
    let ext = vec![
        format!(
            "<surgbench:geometry robot=\"master\" a2_m=\"{}\" a3_m=\"{}\" a4_m=\"{}\" d5_m=\"{}\" parallelogram_offset_m=\"{}\" bar_a_angle_rad=\"{}\" bar_b_angle_rad=\"{}\" bar_plane_offset_m=\"{}\"/>",
            exact(a2),
            exact(a3),
            exact(a4),
            exact(d5),
            exact(MASTER_PARALLELOGRAM_OFFSET_M),
            exact(BAR_A_ANGLE_DEG.to_radians()),
            exact(BAR_B_ANGLE_DEG.to_radians()),
            exact(BAR_PLANE_OFFSET_M)
        ),
        "<!-- passive joints of the double parallelogram: positions as functions of the active joints -->".into(),
        "<surgbench:coupling joint=\"j4\" expression=\"-j2 - j3\"/>".into(),
        "<surgbench:coupling joint=\"bar_a_joint\" expression=\"j2\"/>".into(),
        "<surgbench:coupling joint=\"elbow_plate_joint\" expression=\"-j2\"/>".into(),
        "<surgbench:coupling joint=\"bar_b_joint\" expression=\"j2 + j3\"/>".into(),
        "<!-- the two parallelogram closures -->".into(),
        loop_joint_elem(
            "bar_a_closure",
            "revolute",
            "bar_a",
            "elbow_plate",
            &Vector3::new(a2, 0.0, 0.0),
            &z,
            &oa,
            &z,
            &Vector3::z(),
        ),
        loop_joint_elem(
            "bar_b_closure",
            "revolute",
            "bar_b",
            "link4",
            &Vector3::new(a3, 0.0, 0.0),
            &z,
            &ob,
            &z,
            &Vector3::z(),
        ),
    ];

    RobotSpec {
        name: "surgbench_master".into(),
        header: vec![
            "Master manipulator M: 8 joints, 6 DOF + gripper, double parallelogram theta4 = -theta2 - theta3 (docs/references.md §5)".into(),
            format!(
                "Generated by the command: surgbench model master, with a2 = {}, a3 = {}, a4 = {} (mm). Do not edit: regenerate (models/README.md).",
                mm(a2),
                mm(a3),
                mm(a4)
            ),
            format!(
                "a2 = {} mm, a3 = {} mm, a4 = {} mm, d5 = {} mm; SI units (m, rad, kg).",
                mm(a2),
                mm(a3),
                mm(a4),
                mm(d5)
            ),
            "Frame of link base = frame 0 of the modified D-H table; joint value of jN = theta_N; link N carries D-H frame N.".into(),
            "Home configuration of the file: every joint at 0 (outside Table 1's ranges of j2, j3, but the loops close there).".into(),
        ],
        links,
        joints,
        extensions: ext,
        mesh_prefix: String::new(),
    }
}

/// M's spec at geometry `g`, for the tools' files.
pub(crate) fn master_spec(g: &MasterGeometry) -> RobotSpec {
    spec(g)
}

/// The URDF text of M at geometry `g` (deterministic). Joint values equal the D-H angles θ_N.
///
/// # Panics
/// If a length of `g` is not finite; [`write_master_model`] validates first.
pub fn master_urdf(g: &MasterGeometry) -> String {
    spec(g).render()
}

/// The mesh files [`master_urdf`] references (binary STL, metres, link-frame coordinates).
pub fn master_meshes(g: &MasterGeometry) -> Vec<MeshFile> {
    spec(g).meshes()
}

/// Validates `g` and writes `dir/master.urdf` and `dir/meshes/*.stl`, each file atomically.
/// Returns the paths written.
pub fn write_master_model(dir: &Path, g: &MasterGeometry) -> Result<Vec<PathBuf>, ModelError> {
    crate::analysis::master::validate(g)
        .map_err(|e| ModelError::Geometry(format!("master: {e}")))?;
    let s = spec(g);
    write_files(dir, "master.urdf", &s.render(), &s.meshes())
}

#[cfg(test)]
mod tests {
    use super::super::xml::compose;
    use super::*;

    #[test]
    fn position_joint_efforts_are_the_default_capstan_limit() {
        let limit = crate::actuators::capstan::CapstanParams::default().joint_torque_limit_nm();
        assert!((CAPSTAN_JOINT_TORQUE_NM - limit).abs() < 1e-12);
    }

    #[test]
    fn zero_configuration_matches_the_dh_chain() {
        let g = MasterGeometry::paper_initial();
        let s = spec(&g);
        let j = |n: &str| s.joints.iter().find(|j| j.name == n).unwrap();
        let chain: Vec<&JointSpec> = ["j1", "j2", "j3", "j4", "j5", "j6", "j7"]
            .iter()
            .map(|n| j(n))
            .collect();
        let f = controller::master::dh_frames(&g, &[0.0; 6]);
        for k in 1..=7 {
            let p = compose(&chain[..k]);
            assert!((p.translation.vector - f[k].translation.vector).norm() < 1e-12);
            assert!(p.rotation.angle_to(&f[k].rotation) < 1e-12);
        }
        let (lo, hi) = j4_range();
        assert!((lo.to_degrees() + 105.0).abs() < 1e-9 && (hi.to_degrees() - 75.0).abs() < 1e-9);
    }
}
