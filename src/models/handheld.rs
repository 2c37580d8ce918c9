//! The URDF of the handheld robot H (3-P[2-SS] + 3-RRR+C, docs/references.md §2) at any valid geometry.
//!
//! Link frames (all at the file's home configuration: q = 0 on every slider, platform centred):
//!
//! * `base`: the paper's O-xyz. The body (static platform + motor housing Ø100 mm × 100 mm and
//!   a handle Ø40 mm × 260 mm: 360 mm in all) lies at z ∈ [−370, −10] mm, away from the tool;
//!   three slider rails stand on it.
//! * `slider_i`: origin at B_i (the midpoint of the slider's two ball centres), rotated by α_i
//!   about z so that its x axis points radially outwards; n_a,i is its −y axis.
//! * `link_ia`, `link_ib`: origin at the base-side ball centre B_i ± (d/2)·n_a,i, z axis along the
//!   home link direction n_b,i, the far ball centre at (0, 0, L).
//! * `platform`: origin at the far ball centre of `link_1a` (A_1 + (d/2)·n_a,1), axes parallel
//!   to the base's.
//! * `tool`: origin at the platform centre C = A_i − r(cos α_i, sin α_i, 0), axes parallel to the
//!   base's; the grinder clamped to the platform.
//! * `burr`: origin at the burr centre C + e·ẑ.

use super::extensions::Actuator;
use super::files::{MeshFile, ModelError};
use super::solids::Solid;
use super::xml::{
    exact, loop_joint_elem, num, spherical_elem, JointKind, JointSpec, LinkSpec, RobotSpec,
};
use crate::sources::unit::BuiltGeometry;
use controller::handheld::{alpha, n_a, HandheldGeometry};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// Radius of the spherical burr (m): a 3 mm burr, common for laminectomy grinding.
pub const BURR_RADIUS_M: f64 = 0.0015;

/// Total mass of the prototype (docs/references.md §2), kg.
pub const HANDHELD_TOTAL_MASS_KG: f64 = 1.07;

/// Masses of H's links (kg). The paper gives only the total (1.07 kg); the split is an
/// estimate, documented in `models/README.md`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandheldMasses {
    /// Handle, housing, static platform, rails, the three drive units and the cables.
    pub base: f64,
    /// One slider (ball-screw nut, carriage, two ball sockets).
    pub slider: f64,
    /// One parallelogram link with its two ball studs.
    pub link: f64,
    /// The moving platform with its six sockets.
    pub platform: f64,
    /// The grinder handpiece and the parts of the 3-RRR+C clamped to it.
    pub tool: f64,
    /// The burr head with the exposed shank.
    pub burr: f64,
}

impl HandheldMasses {
    /// The sum over every link (three sliders, six links).
    pub fn total(&self) -> f64 {
        self.base + 3.0 * self.slider + 6.0 * self.link + self.platform + self.tool + self.burr
    }
}

/// The mass split written into the handheld URDF; sums to [`HANDHELD_TOTAL_MASS_KG`].
pub const HANDHELD_MASSES: HandheldMasses = HandheldMasses {
    base: 0.629,
    slider: 0.020,
    link: 0.005,
    platform: 0.050,
    tool: 0.300,
    burr: 0.001,
};

/// The drive of one slider: brushless servo motor, planetary gearbox, ball screw. The paper
/// names the kind of parts only (docs/references.md §2); these figures are the bench's choice, with sources
/// in `models/README.md`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliderDrive {
    /// The motor.
    pub motor: &'static str,
    /// Nominal (max. continuous) torque, N·m.
    pub nominal_torque_nm: f64,
    /// Stall torque, N·m.
    pub stall_torque_nm: f64,
    /// Nominal speed, rpm.
    pub nominal_speed_rpm: f64,
    /// No-load speed at nominal voltage, rpm.
    pub no_load_speed_rpm: f64,
    /// Rotor inertia, kg·m².
    pub rotor_inertia_kg_m2: f64,
    /// Planetary gearbox reduction.
    pub gear_ratio: f64,
    /// Gearbox efficiency.
    pub gear_efficiency: f64,
    /// Ball-screw lead, m per turn.
    pub lead_m: f64,
    /// Ball-screw efficiency.
    pub screw_efficiency: f64,
}

impl SliderDrive {
    /// The drive as the URDF extension records it for `joint`.
    pub fn actuator(&self, joint: &str) -> Actuator {
        let rpm = std::f64::consts::PI / 30.0;
        Actuator {
            joint: joint.to_string(),
            motor: self.motor.to_string(),
            nominal_torque_nm: self.nominal_torque_nm,
            stall_torque_nm: self.stall_torque_nm,
            nominal_speed_rad_s: self.nominal_speed_rpm * rpm,
            no_load_speed_rad_s: self.no_load_speed_rpm * rpm,
            rotor_inertia_kg_m2: self.rotor_inertia_kg_m2,
            gear_ratio: self.gear_ratio,
            gear_efficiency: self.gear_efficiency,
            lead_m: self.lead_m,
            screw_efficiency: self.screw_efficiency,
        }
    }
}

/// The slider drive of the model: maxon EC 13 (Ø13 mm, brushless, 6 W, 12 V winding), a
/// two-stage 19:1 planetary gearhead and a 1 mm-lead miniature ball screw. Continuous force
/// ≈ 200 N, no-load speed ≈ 23.7 mm/s.
pub const SLIDER_DRIVE: SliderDrive = SliderDrive {
    motor: "maxon EC 13, 6 W, 12 V (305192)",
    nominal_torque_nm: 2.30e-3,
    stall_torque_nm: 8.47e-3,
    nominal_speed_rpm: 19_400.0,
    no_load_speed_rpm: 27_000.0,
    rotor_inertia_kg_m2: 0.165e-7,
    gear_ratio: 19.0,
    gear_efficiency: 0.81,
    lead_m: 1.0e-3,
    screw_efficiency: 0.90,
};

/// Length of the main body (handle + housing + static platform), docs/references.md §2.
const BODY_LENGTH_M: f64 = 0.360;
/// Base diameter, docs/references.md §2.
const BASE_DIAMETER_M: f64 = 0.100;
/// The body's front face (towards the tool), base frame z.
const BODY_FRONT_Z_M: f64 = -0.010;
/// Length of the housing (static platform + motors) at the front of the body.
const HOUSING_LENGTH_M: f64 = 0.100;
/// Handle diameter.
const HANDLE_DIAMETER_M: f64 = 0.040;
/// Radius of a parallelogram link (solid rod).
const LINK_RADIUS_M: f64 = 0.002;
/// Margin of the platform disc beyond the ball-socket circle r.
const PLATFORM_MARGIN_M: f64 = 0.005;
/// Platform disc thickness.
const PLATFORM_THICKNESS_M: f64 = 0.004;
/// Grinder body diameter and how far it reaches behind the platform.
const GRINDER_DIAMETER_M: f64 = 0.020;
const GRINDER_BACK_M: f64 = 0.020;
/// Grinder nose (collet) diameter and the length of the nose and of the exposed shank.
const NOSE_DIAMETER_M: f64 = 0.008;
const NOSE_LENGTH_M: f64 = 0.018;
const SHANK_LENGTH_M: f64 = 0.012;
/// Standard handpiece shank (HP) diameter 2.35 mm.
const SHANK_DIAMETER_M: f64 = 0.00235;

/// The quantities of the home configuration the file is built from.
struct Home {
    /// s₀ = sqrt(L² − (R−r)²).
    s0: f64,
    /// Tilt of the links about their slider's y axis (negative: towards the tool axis).
    theta: f64,
    /// Platform frame origin (far ball centre of link_1a) in the base frame.
    p0: Vector3<f64>,
}

impl Home {
    fn new(g: &HandheldGeometry) -> Self {
        let s0 = g.home_link_height();
        let p0 = a_point(g, 0, s0) + n_a(0) * (0.5 * g.link_spacing_m);
        Home {
            s0,
            theta: home_link_tilt(g),
            p0,
        }
    }
}

/// Where the URDF puts every joint: the nominal layout (the exact expressions the shipped
/// model was written with) or a unit as built ([`crate::sources::unit::BuiltGeometry`]), both at
/// q_enc = 0 with every loop closed.
struct Layout {
    /// Per limb: the slider joint's origin and rpy in the base frame.
    slider: [(Vector3<f64>, Vector3<f64>); 3],
    /// Per limb and side (a, b): the link's base-side ball centre in the slider frame.
    ball: [[Vector3<f64>; 2]; 3],
    /// Per limb: the links' rpy in the slider frame (z along the link).
    link_rpy: [Vector3<f64>; 3],
    /// Per limb: the links' length, ball centre to ball centre.
    link_len: [f64; 3],
    /// The platform joint's rpy in link_1a's frame.
    platform_rpy: Vector3<f64>,
    /// Per limb and side: the platform-side ball centre in the platform frame and the link's
    /// rpy there (the loop joints' child frames).
    platform_ball: [[(Vector3<f64>, Vector3<f64>); 2]; 3],
    /// The tool frame (platform centre) in the platform frame.
    tool_xyz: Vector3<f64>,
    /// The burr centre in the tool frame.
    burr_xyz: Vector3<f64>,
}

impl Layout {
    fn nominal(g: &HandheldGeometry) -> Layout {
        let h = Home::new(g);
        let half = 0.5 * g.link_spacing_m;
        let c = Vector3::new(0.0, 0.0, h.s0);
        Layout {
            slider: std::array::from_fn(|i| {
                let a = alpha(i);
                (
                    Vector3::new(g.big_r_m * a.cos(), g.big_r_m * a.sin(), 0.0),
                    Vector3::new(0.0, 0.0, a),
                )
            }),
            // n_a,i is the slider frame's −y axis.
            ball: [0, 1, 2].map(|_| SIDES.map(|(_, sign)| Vector3::new(0.0, -sign * half, 0.0))),
            link_rpy: [Vector3::new(0.0, h.theta, 0.0); 3],
            link_len: [g.l_m; 3],
            platform_rpy: Vector3::new(0.0, -h.theta, 0.0),
            platform_ball: std::array::from_fn(|i| {
                SIDES.map(|(_, sign)| {
                    let ball = a_point(g, i, h.s0) + n_a(i) * (sign * half) - h.p0;
                    (
                        Vector3::new(ball.x, ball.y, 0.0),
                        Vector3::new(0.0, h.theta, alpha(i)),
                    )
                })
            }),
            tool_xyz: c - h.p0,
            burr_xyz: Vector3::new(0.0, 0.0, g.e_m),
        }
    }

    /// The layout of a unit as built: the assembly solved with its true kinematics at q_enc = 0.
    fn built(b: &BuiltGeometry) -> Result<Layout, String> {
        let g = &b.nominal;
        let half = 0.5 * g.link_spacing_m;
        let kin = b.kinematics();
        let p0 = kin
            .fk(&Vector3::zeros())
            .map_err(|e| format!("the unit as built does not assemble at q = 0: {e}"))?;
        let centre = p0 - b.burr_offset();
        let rpy = |q: UnitQuaternion<f64>| {
            let (r, p, y) = q.euler_angles();
            Vector3::new(r, p, y)
        };
        let rs: [UnitQuaternion<f64>; 3] = std::array::from_fn(|i| b.slider_rotation(i));
        let a_pt: [Vector3<f64>; 3] = std::array::from_fn(|i| centre + b.platform_point(i));
        let rl: [UnitQuaternion<f64>; 3] = std::array::from_fn(|i| {
            let dir = (a_pt[i] - b.slider_point(i)).normalize();
            BuiltGeometry::rotation_to(&(rs[i].inverse() * dir))
        });
        let frame0 = a_pt[0] + n_a(0) * half;
        Ok(Layout {
            slider: std::array::from_fn(|i| (b.slider_point(i), rpy(rs[i]))),
            ball: std::array::from_fn(|i| {
                SIDES.map(|(_, sign)| rs[i].inverse() * (n_a(i) * (sign * half)))
            }),
            link_rpy: std::array::from_fn(|i| rpy(rl[i])),
            link_len: std::array::from_fn(|i| b.link_length(i)),
            platform_rpy: rpy((rs[0] * rl[0]).inverse()),
            platform_ball: std::array::from_fn(|i| {
                SIDES.map(|(_, sign)| {
                    (
                        a_pt[i] + n_a(i) * (sign * half) - frame0,
                        rpy(rs[i] * rl[i]),
                    )
                })
            }),
            tool_xyz: centre - frame0,
            burr_xyz: b.burr_offset(),
        })
    }
}

/// The links' tilt at home about their slider's y axis (rad; negative: towards the tool axis):
/// atan2(r − R, s₀).
pub(crate) fn home_link_tilt(g: &HandheldGeometry) -> f64 {
    (g.r_m - g.big_r_m).atan2(g.home_link_height())
}

/// A_i at home: [r cos α_i, r sin α_i, s₀].
fn a_point(g: &HandheldGeometry, i: usize, s0: f64) -> Vector3<f64> {
    let a = alpha(i);
    Vector3::new(g.r_m * a.cos(), g.r_m * a.sin(), s0)
}

/// Side sign: `a` is the +n_a ball, `b` the −n_a ball.
const SIDES: [(char, f64); 2] = [('a', 1.0), ('b', -1.0)];

fn mm(v: f64) -> String {
    num(v * 1e3)
}

fn spec(g: &HandheldGeometry, layout: &Layout, unit_header: Option<String>) -> RobotSpec {
    let m = HANDHELD_MASSES;
    let half = 0.5 * g.link_spacing_m;
    let z = Vector3::zeros;
    let mut links = Vec::new();
    let mut joints = Vec::new();

    // Base: housing (static platform + motors), handle, three slider rails.
    let housing_radius = (0.5 * BASE_DIAMETER_M).max(g.big_r_m + 0.012);
    let mut base = vec![
        Solid::z_cylinder(
            0.0,
            0.0,
            BODY_FRONT_Z_M - HOUSING_LENGTH_M,
            BODY_FRONT_Z_M,
            housing_radius,
        ),
        Solid::z_cylinder(
            0.0,
            0.0,
            BODY_FRONT_Z_M - BODY_LENGTH_M,
            BODY_FRONT_Z_M - HOUSING_LENGTH_M,
            0.5 * HANDLE_DIAMETER_M,
        ),
    ];
    let rail_top = g.stroke_m + 0.010;
    for i in 0..3 {
        let a = alpha(i);
        let rc = g.big_r_m + 0.007;
        base.push(Solid::cuboid(
            Isometry3::from_parts(
                Translation3::new(
                    rc * a.cos(),
                    rc * a.sin(),
                    0.5 * (BODY_FRONT_Z_M + rail_top),
                ),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a),
            ),
            Vector3::new(0.006, 0.008, rail_top - BODY_FRONT_Z_M),
        ));
    }
    links.push(LinkSpec {
        name: "base".into(),
        comment: format!(
            "base: handle Ø{} × {} mm, housing with static platform and the three drives Ø{} × {} mm (body {} mm long, towards -z), slider rails",
            mm(HANDLE_DIAMETER_M),
            mm(BODY_LENGTH_M - HOUSING_LENGTH_M),
            mm(2.0 * housing_radius),
            mm(HOUSING_LENGTH_M),
            mm(BODY_LENGTH_M)
        ),
        mass: m.base,
        solids: base,
        mesh: "meshes/base.stl".into(),
        material: ("body_grey", [0.35, 0.35, 0.38, 1.0]),
    });

    let drive = SLIDER_DRIVE.actuator("");
    for i in 0..3 {
        let a = alpha(i);
        let slider = format!("slider_{}", i + 1);
        links.push(LinkSpec {
            name: slider.clone(),
            comment: format!(
                "{slider}: carriage on the ball-screw nut, origin at B_{} (midpoint of its two ball centres)",
                i + 1
            ),
            mass: m.slider,
            solids: vec![Solid::aabb(
                Vector3::new(-0.004, -half - 0.002, -0.004),
                Vector3::new(0.004, half + 0.002, 0.004),
            )],
            mesh: "meshes/slider.stl".into(),
            material: ("slider_blue", [0.20, 0.35, 0.70, 1.0]),
        });
        joints.push(JointSpec {
            name: format!("{slider}_joint"),
            comment: Some(format!(
                "limb {} at alpha = {}°: actuated slider along +z, q in [0, {} mm]; {} + {}:1 planetary + {} mm-lead ball screw (effort = continuous force, velocity = no-load speed)",
                i + 1,
                num(a.to_degrees()),
                mm(g.stroke_m),
                SLIDER_DRIVE.motor,
                num(SLIDER_DRIVE.gear_ratio),
                mm(SLIDER_DRIVE.lead_m)
            )),
            kind: JointKind::Prismatic,
            parent: "base".into(),
            child: slider.clone(),
            xyz: layout.slider[i].0,
            rpy: layout.slider[i].1,
            axis: Vector3::z(),
            limit: Some([
                0.0,
                g.stroke_m,
                drive.continuous_force_n(),
                drive.max_speed_m_s(),
            ]),
            mimic: None,
        });
        for (k, (side, sign)) in SIDES.into_iter().enumerate() {
            let link = format!("link_{}{side}", i + 1);
            links.push(LinkSpec {
                name: link.clone(),
                comment: format!(
                    "{link}: parallelogram link, ball centre to ball centre {} mm along its z axis",
                    mm(g.l_m)
                ),
                mass: m.link,
                solids: vec![Solid::cylinder(
                    Vector3::zeros(),
                    Vector3::new(0.0, 0.0, g.l_m),
                    LINK_RADIUS_M,
                )],
                mesh: "meshes/link.stl".into(),
                material: ("link_steel", [0.75, 0.75, 0.78, 1.0]),
            });
            joints.push(JointSpec {
                comment: Some(format!(
                    "ball joint (see surgbench:spherical) at B_{} {} (d/2) n_a; z of {link} along the home link direction",
                    i + 1,
                    if sign > 0.0 { "+" } else { "-" }
                )),
                ..JointSpec::simple(
                    &format!("{link}_joint"),
                    JointKind::Floating,
                    &slider,
                    &link,
                    layout.ball[i][k],
                    layout.link_rpy[i],
                )
            });
        }
    }

    // Platform, hanging off link_1a's far ball joint, axes parallel to the base's.
    let tool_xyz = layout.tool_xyz;
    links.push(LinkSpec {
        name: "platform".into(),
        comment: format!(
            "platform: moving platform, ball centres on a circle of r = {} mm; frame origin at the far ball centre of link_1a",
            mm(g.r_m)
        ),
        mass: m.platform,
        solids: vec![Solid::z_cylinder(
            tool_xyz.x,
            tool_xyz.y,
            -0.5 * PLATFORM_THICKNESS_M,
            0.5 * PLATFORM_THICKNESS_M,
            g.r_m + PLATFORM_MARGIN_M,
        )],
        mesh: "meshes/platform.stl".into(),
        material: ("platform_orange", [0.90, 0.55, 0.15, 1.0]),
    });
    joints.push(JointSpec {
        comment: Some(
            "ball joint (see surgbench:spherical) at A_1 + (d/2) n_a,1; undoes the link's tilt so the platform is parallel to the base"
                .into(),
        ),
        ..JointSpec::simple(
            "platform_joint",
            JointKind::Floating,
            "link_1a",
            "platform",
            Vector3::new(0.0, 0.0, layout.link_len[0]),
            layout.platform_rpy,
        )
    });

    // Tool (grinder) at the platform centre, burr at e along +z.
    let e = g.e_m;
    links.push(LinkSpec {
        name: "tool".into(),
        comment: format!(
            "tool: the grinder clamped to the platform (and to the 3-RRR+C's second platform), frame at the platform centre; burr centre at e = {} mm along +z",
            mm(e)
        ),
        mass: m.tool,
        solids: vec![
            Solid::z_cylinder(
                0.0,
                0.0,
                -GRINDER_BACK_M,
                e - NOSE_LENGTH_M - SHANK_LENGTH_M,
                0.5 * GRINDER_DIAMETER_M,
            ),
            Solid::z_cylinder(
                0.0,
                0.0,
                e - NOSE_LENGTH_M - SHANK_LENGTH_M,
                e - SHANK_LENGTH_M,
                0.5 * NOSE_DIAMETER_M,
            ),
            Solid::z_cylinder(
                0.0,
                0.0,
                e - SHANK_LENGTH_M,
                e - BURR_RADIUS_M,
                0.5 * SHANK_DIAMETER_M,
            ),
        ],
        mesh: "meshes/tool.stl".into(),
        material: ("tool_white", [0.85, 0.85, 0.85, 1.0]),
    });
    joints.push(JointSpec::simple(
        "tool_joint",
        JointKind::Fixed,
        "platform",
        "tool",
        tool_xyz,
        z(),
    ));
    links.push(LinkSpec {
        name: "burr".into(),
        comment: format!(
            "burr: spherical burr of radius {} mm, frame origin at its centre (the point the controller steers)",
            mm(BURR_RADIUS_M)
        ),
        mass: m.burr,
        solids: vec![Solid::sphere(Vector3::zeros(), BURR_RADIUS_M)],
        mesh: "meshes/burr.stl".into(),
        material: ("burr_gold", [0.85, 0.70, 0.25, 1.0]),
    });
    joints.push(JointSpec::simple(
        "burr_joint",
        JointKind::Fixed,
        "tool",
        "burr",
        layout.burr_xyz,
        z(),
    ));

    // Extension.
    let mut ext = vec![format!(
        "<surgbench:geometry robot=\"handheld\" r_m=\"{}\" big_r_m=\"{}\" l_m=\"{}\" e_m=\"{}\" link_spacing_m=\"{}\" stroke_m=\"{}\" burr_radius_m=\"{}\"/>",
        exact(g.r_m),
        exact(g.big_r_m),
        exact(g.l_m),
        exact(g.e_m),
        exact(g.link_spacing_m),
        exact(g.stroke_m),
        exact(BURR_RADIUS_M)
    )];
    ext.push("<!-- ball joints of the tree (written as floating joints) -->".into());
    for i in 0..3 {
        for (side, _) in SIDES {
            ext.push(spherical_elem(&format!("link_{}{side}_joint", i + 1)));
        }
    }
    ext.push(spherical_elem("platform_joint"));
    ext.push(
        "<!-- the other five link-platform ball joints close the parallelogram loops -->".into(),
    );
    for i in 0..3 {
        for (k, (side, _)) in SIDES.into_iter().enumerate() {
            if i == 0 && side == 'a' {
                continue;
            }
            let (ball, rpy) = &layout.platform_ball[i][k];
            ext.push(loop_joint_elem(
                &format!("platform_ball_{}{side}", i + 1),
                "spherical",
                &format!("link_{}{side}", i + 1),
                "platform",
                &Vector3::new(0.0, 0.0, layout.link_len[i]),
                &z(),
                ball,
                rpy,
                &Vector3::z(),
            ));
        }
    }
    ext.push(
        "<!-- passive 3-RRR+C: not written as bodies; it locks the platform's rotation about x and y and leaves the rotation about the tool axis free -->"
            .into(),
    );
    ext.push(
        "<surgbench:angular_support name=\"rrr_c_support\" parent=\"base\" child=\"platform\" free_axis=\"0 0 1\"/>"
            .into(),
    );
    for i in 0..3 {
        let a = SLIDER_DRIVE.actuator(&format!("slider_{}_joint", i + 1));
        ext.push(format!(
            "<surgbench:actuator joint=\"{}\" motor=\"{}\" nominal_torque_nm=\"{}\" stall_torque_nm=\"{}\" nominal_speed_rad_s=\"{}\" no_load_speed_rad_s=\"{}\" rotor_inertia_kg_m2=\"{}\" gear_ratio=\"{}\" gear_efficiency=\"{}\" lead_m=\"{}\" screw_efficiency=\"{}\"/>",
            a.joint,
            a.motor,
            exact(a.nominal_torque_nm),
            exact(a.stall_torque_nm),
            exact(a.nominal_speed_rad_s),
            exact(a.no_load_speed_rad_s),
            exact(a.rotor_inertia_kg_m2),
            exact(a.gear_ratio),
            exact(a.gear_efficiency),
            exact(a.lead_m),
            exact(a.screw_efficiency)
        ));
    }

    let mut header = vec![
            "Handheld laminae-grinding robot H: 3-P[2-SS] parallel mechanism + passive 3-RRR+C (docs/references.md §2)".into(),
            format!(
                "Generated by the command: surgbench model handheld, with r = {}, R = {}, L = {} (mm). Do not edit: regenerate (models/README.md).",
                mm(g.r_m),
                mm(g.big_r_m),
                mm(g.l_m)
            ),
            format!(
                "r = {} mm, R = {} mm, L = {} mm, e = {} mm, link spacing d = {} mm, stroke = {} mm; SI units (m, rad, kg).",
                mm(g.r_m),
                mm(g.big_r_m),
                mm(g.l_m),
                mm(g.e_m),
                mm(g.link_spacing_m),
                mm(g.stroke_m)
            ),
            "Frame of link base = the paper's O-xyz: z along the slider motion, from the platform towards the tool; x towards limb 1.".into(),
            "Home configuration of the file: every slider at q = 0, platform centred (x = y = 0); every loop closes there.".into(),
        ];
    header.extend(unit_header);
    RobotSpec {
        name: "surgbench_handheld".into(),
        header,
        links,
        joints,
        extensions: ext,
        mesh_prefix: String::new(),
    }
}

/// H's spec at geometry `g` (the nominal layout), for the tools' files.
pub(crate) fn handheld_spec(g: &HandheldGeometry) -> RobotSpec {
    spec(g, &Layout::nominal(g), None)
}

/// The URDF text of H at geometry `g` (deterministic: the same geometry gives the same bytes).
/// Mesh paths are relative to the URDF's folder (`meshes/…`); [`handheld_meshes`] gives them.
///
/// # Panics
/// If a length of `g` is not finite. Validate first ([`HandheldGeometry::validate`]);
/// [`write_handheld_model`] does.
pub fn handheld_urdf(g: &HandheldGeometry) -> String {
    spec(g, &Layout::nominal(g), None).render()
}

/// The URDF text and meshes of one unit as built (`[unit]`): its joints where the unit's parts
/// put them, every loop closed at q_enc = 0; the `surgbench:geometry` it records is the nominal
/// one it was made to (what the controller assumes). `what` describes the unit in the header.
pub fn handheld_as_built(b: &BuiltGeometry, what: &str) -> Result<(String, Vec<MeshFile>), String> {
    let s = spec(
        &b.nominal,
        &Layout::built(b)?,
        Some(format!(
            "As built: {what}; the joint origins hold the unit's deviations."
        )),
    );
    Ok((s.render(), s.meshes()))
}

/// The mesh files [`handheld_urdf`] references (binary STL, metres, link-frame coordinates).
pub fn handheld_meshes(g: &HandheldGeometry) -> Vec<MeshFile> {
    spec(g, &Layout::nominal(g), None).meshes()
}

/// Validates `g` and writes `dir/handheld.urdf` and `dir/meshes/*.stl`, each file atomically.
/// Returns the paths written.
pub fn write_handheld_model(dir: &Path, g: &HandheldGeometry) -> Result<Vec<PathBuf>, ModelError> {
    g.validate()
        .map_err(|e| ModelError::Geometry(format!("handheld: {e}")))?;
    let s = spec(g, &Layout::nominal(g), None);
    write_files(dir, "handheld.urdf", &s.render(), &s.meshes())
}

/// Writes a URDF and its meshes under `dir` (shared with the master arm).
pub(crate) fn write_files(
    dir: &Path,
    urdf_name: &str,
    urdf: &str,
    meshes: &[MeshFile],
) -> Result<Vec<PathBuf>, ModelError> {
    let mut written = Vec::new();
    for m in meshes {
        let p = dir.join(&m.path);
        crate::output::write_atomic(&p, &m.bytes).map_err(|e| ModelError::Write(e.message))?;
        written.push(p);
    }
    let p = dir.join(urdf_name);
    crate::output::write_atomic(&p, urdf.as_bytes()).map_err(|e| ModelError::Write(e.message))?;
    written.push(p);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::super::xml::compose;
    use super::*;

    #[test]
    fn masses_sum_to_the_prototype() {
        assert!((HANDHELD_MASSES.total() - HANDHELD_TOTAL_MASS_KG).abs() < 1e-12);
        let g = HandheldGeometry::paper_optimum();
        let s = spec(&g, &Layout::nominal(&g), None);
        let sum: f64 = s.links.iter().map(|l| l.mass).sum();
        assert!((sum - HANDHELD_TOTAL_MASS_KG).abs() < 1e-12, "{sum}");
    }

    #[test]
    fn drive_figures() {
        let a = SLIDER_DRIVE.actuator("x");
        assert!(
            (a.continuous_force_n() - 200.2).abs() < 0.1,
            "{}",
            a.continuous_force_n()
        );
        assert!((a.max_speed_m_s() * 1e3 - 23.68).abs() < 0.01);
        assert!(
            (a.reflected_mass_kg() - 235.2).abs() < 0.1,
            "{}",
            a.reflected_mass_kg()
        );
    }

    #[test]
    fn burr_of_the_spec_is_at_the_forward_kinematics() {
        let g = HandheldGeometry::paper_initial();
        let s = spec(&g, &Layout::nominal(&g), None);
        let j = |n: &str| s.joints.iter().find(|j| j.name == n).unwrap();
        let chain = [
            j("slider_1_joint"),
            j("link_1a_joint"),
            j("platform_joint"),
            j("tool_joint"),
            j("burr_joint"),
        ];
        let p = compose(&chain).translation.vector;
        let fk = controller::handheld::fk(&g, &Vector3::zeros()).unwrap();
        assert!((p - fk).norm() < 1e-12, "{p} vs {fk}");
    }
}
