//! Deterministic URDF text: number formatting and the shared link/joint writer of both robots.

use super::files::MeshFile;
use super::solids::{mass_properties, Solid};
use super::stl::write_binary_stl;
#[cfg(test)]
use nalgebra::Isometry3;
use nalgebra::Vector3;
use std::fmt::Write;

/// A length or angle with 9 decimals (nanometres, nanoradians), trailing zeros removed, never
/// `-0`. Rounding moves a point by at most 0.5 nm, far below anything the bench resolves.
pub(crate) fn num(v: f64) -> String {
    assert!(v.is_finite(), "non-finite value in a generated model");
    if FULL_PRECISION.with(|p| p.get()) {
        return exact(v);
    }
    let s = format!("{v:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" | "" => "0".to_string(),
        _ => s.to_string(),
    }
}

thread_local! {
    static FULL_PRECISION: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f` with [`num`] writing every length and angle with the shortest text that reads back
/// to the same `f64` instead of 9 decimals. The files for other tools (`--mesh-uri`, the ROS 2
/// package, MJCF) are written so, because their checks compare the tools' forward kinematics
/// with the bench's closed forms within 1e-6 mm, finer than the 0.5 nm rounding of 9 decimals
/// summed along a chain. The bench's own files keep 9 decimals.
pub(crate) fn with_full_precision<T>(f: impl FnOnce() -> T) -> T {
    struct Reset(bool);
    impl Drop for Reset {
        fn drop(&mut self) {
            FULL_PRECISION.with(|p| p.set(self.0));
        }
    }
    let _reset = Reset(FULL_PRECISION.with(|p| p.replace(true)));
    f()
}

/// Three numbers separated by spaces.
pub(crate) fn vec3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

/// A mass or inertia in scientific notation with 7 significant digits.
pub(crate) fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else {
        format!("{v:.6e}")
    }
}

/// A parameter with the shortest representation that reads back to the same `f64` (used for
/// the design parameters, so that a geometry read from a file equals the one it came from).
pub(crate) fn exact(v: f64) -> String {
    let s = format!("{v}");
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

/// Escapes an attribute value.
pub(crate) fn attr(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
        .replace('>', "&gt;")
}

/// An `<origin>`-like element: `xyz` and `rpy` (URDF convention R = Rz(y)·Ry(p)·Rx(r)).
pub(crate) fn origin_elem(tag: &str, xyz: &Vector3<f64>, rpy: &Vector3<f64>) -> String {
    format!("<{tag} xyz=\"{}\" rpy=\"{}\"/>", vec3(xyz), vec3(rpy))
}

/// One link of a robot: its mass, its solids (visual, collision and inertia) and the mesh file.
pub(crate) struct LinkSpec {
    /// Link name.
    pub name: String,
    /// A line of description written as a comment above the link.
    pub comment: String,
    /// Mass (kg).
    pub mass: f64,
    /// The solids making up the link, in the link frame.
    pub solids: Vec<Solid>,
    /// Mesh file name (relative to the URDF's folder); links sharing a mesh share the name.
    pub mesh: String,
    /// Material name and RGBA colour.
    pub material: (&'static str, [f64; 4]),
}

/// The type of a tree joint as written in the file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum JointKind {
    Revolute,
    Prismatic,
    Fixed,
    /// Written `floating`; the extension may mark it spherical.
    Floating,
}

/// One tree joint.
pub(crate) struct JointSpec {
    pub name: String,
    pub comment: Option<String>,
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    pub xyz: Vector3<f64>,
    pub rpy: Vector3<f64>,
    pub axis: Vector3<f64>,
    /// lower, upper, effort, velocity.
    pub limit: Option<[f64; 4]>,
    /// `<mimic joint multiplier>`: this joint's position is `multiplier` × that joint's.
    pub mimic: Option<(String, f64)>,
}

impl JointSpec {
    /// A joint without limit or axis (fixed or floating).
    pub fn simple(
        name: &str,
        kind: JointKind,
        parent: &str,
        child: &str,
        xyz: Vector3<f64>,
        rpy: Vector3<f64>,
    ) -> Self {
        JointSpec {
            name: name.to_string(),
            comment: None,
            kind,
            parent: parent.to_string(),
            child: child.to_string(),
            xyz,
            rpy,
            axis: Vector3::z(),
            limit: None,
            mimic: None,
        }
    }

    /// The joint's origin as an isometry (for the generators' own consistency checks).
    #[cfg(test)]
    pub fn origin(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            nalgebra::Translation3::from(self.xyz),
            super::extensions::rpy_rotation([self.rpy.x, self.rpy.y, self.rpy.z]),
        )
    }
}

/// A whole generated robot.
pub(crate) struct RobotSpec {
    pub name: String,
    /// Comment lines at the top of the file.
    pub header: Vec<String>,
    pub links: Vec<LinkSpec>,
    pub joints: Vec<JointSpec>,
    /// Extension elements, already rendered (one element or comment per entry, unindented).
    pub extensions: Vec<String>,
    /// Written before every mesh path in the file (`""`: relative to the URDF's folder;
    /// `package://NAME/` or `file:///…/`, see [`MeshUri`](super::interop::MeshUri)).
    pub mesh_prefix: String,
}

impl RobotSpec {
    /// The URDF text.
    pub fn render(&self) -> String {
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\"?>\n");
        for line in &self.header {
            let _ = writeln!(s, "<!-- {} -->", line.replace("--", "- -"));
        }
        let _ = writeln!(
            s,
            "<robot name=\"{}\" xmlns:surgbench=\"{}\">",
            attr(&self.name),
            super::files::SURGBENCH_NS
        );
        for l in &self.links {
            s.push('\n');
            render_link(&mut s, l, &self.mesh_prefix);
        }
        for j in &self.joints {
            s.push('\n');
            render_joint(&mut s, j);
        }
        s.push_str("\n  <!-- surgbench extension (models/README.md): ignored by standard URDF parsers -->\n");
        for e in &self.extensions {
            for line in e.lines() {
                let _ = writeln!(s, "  {line}");
            }
        }
        s.push_str("</robot>\n");
        s
    }

    /// The mesh files, one per distinct mesh name, in the order of first use.
    pub fn meshes(&self) -> Vec<MeshFile> {
        let mut out: Vec<MeshFile> = Vec::new();
        for l in &self.links {
            if l.mesh.is_empty() || out.iter().any(|m| m.path == l.mesh) {
                continue;
            }
            let tris: Vec<_> = l.solids.iter().flat_map(|s| s.triangles()).collect();
            out.push(MeshFile {
                path: l.mesh.clone(),
                bytes: write_binary_stl(&tris),
            });
        }
        out
    }
}

fn render_link(s: &mut String, l: &LinkSpec, mesh_prefix: &str) {
    if l.solids.is_empty() {
        // A frame without a body (the intermediate links of a ball joint written as three
        // revolute joints): no mass, no geometry.
        let _ = writeln!(s, "  <!-- {} -->", l.comment.replace("--", "- -"));
        let _ = writeln!(s, "  <link name=\"{}\"/>", attr(&l.name));
        return;
    }
    let mesh = format!("{mesh_prefix}{}", l.mesh);
    let mp = mass_properties(&l.solids, l.mass);
    let i = mp.inertia;
    let _ = writeln!(s, "  <!-- {} -->", l.comment.replace("--", "- -"));
    let _ = writeln!(s, "  <link name=\"{}\">", attr(&l.name));
    let _ = writeln!(s, "    <inertial>");
    let _ = writeln!(
        s,
        "      {}",
        origin_elem("origin", &mp.com, &Vector3::zeros())
    );
    let _ = writeln!(s, "      <mass value=\"{}\"/>", num(mp.mass));
    let _ = writeln!(
        s,
        "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>",
        sci(i[(0, 0)]),
        sci(i[(0, 1)]),
        sci(i[(0, 2)]),
        sci(i[(1, 1)]),
        sci(i[(1, 2)]),
        sci(i[(2, 2)])
    );
    let _ = writeln!(s, "    </inertial>");
    let (mat, rgba) = l.material;
    let _ = writeln!(s, "    <visual>");
    let _ = writeln!(s, "      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>");
    let _ = writeln!(
        s,
        "      <geometry><mesh filename=\"{}\"/></geometry>",
        attr(&mesh)
    );
    let _ = writeln!(
        s,
        "      <material name=\"{mat}\"><color rgba=\"{} {} {} {}\"/></material>",
        num(rgba[0]),
        num(rgba[1]),
        num(rgba[2]),
        num(rgba[3])
    );
    let _ = writeln!(s, "    </visual>");
    let _ = writeln!(s, "    <collision>");
    let _ = writeln!(s, "      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>");
    let _ = writeln!(
        s,
        "      <geometry><mesh filename=\"{}\"/></geometry>",
        attr(&mesh)
    );
    let _ = writeln!(s, "    </collision>");
    let _ = writeln!(s, "  </link>");
}

fn render_joint(s: &mut String, j: &JointSpec) {
    if let Some(c) = &j.comment {
        let _ = writeln!(s, "  <!-- {} -->", c.replace("--", "- -"));
    }
    let kind = match j.kind {
        JointKind::Revolute => "revolute",
        JointKind::Prismatic => "prismatic",
        JointKind::Fixed => "fixed",
        JointKind::Floating => "floating",
    };
    let _ = writeln!(s, "  <joint name=\"{}\" type=\"{kind}\">", attr(&j.name));
    let _ = writeln!(s, "    <parent link=\"{}\"/>", attr(&j.parent));
    let _ = writeln!(s, "    <child link=\"{}\"/>", attr(&j.child));
    let _ = writeln!(s, "    {}", origin_elem("origin", &j.xyz, &j.rpy));
    if matches!(j.kind, JointKind::Revolute | JointKind::Prismatic) {
        let _ = writeln!(s, "    <axis xyz=\"{}\"/>", vec3(&j.axis));
    }
    if let Some([lo, hi, effort, velocity]) = j.limit {
        let _ = writeln!(
            s,
            "    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
            num(lo),
            num(hi),
            num(effort),
            num(velocity)
        );
    }
    if let Some((joint, multiplier)) = &j.mimic {
        let _ = writeln!(
            s,
            "    <mimic joint=\"{}\" multiplier=\"{}\" offset=\"0\"/>",
            attr(joint),
            num(*multiplier)
        );
    }
    let _ = writeln!(s, "  </joint>");
}

/// `<surgbench:spherical joint="…"/>`.
pub(crate) fn spherical_elem(joint: &str) -> String {
    format!("<surgbench:spherical joint=\"{}\"/>", attr(joint))
}

/// The joint a [`spherical_elem`] names (`None` for any other element).
pub(crate) fn spherical_joint_of(elem: &str) -> Option<&str> {
    elem.strip_prefix("<surgbench:spherical joint=\"")?
        .strip_suffix("\"/>")
}

/// A `<surgbench:loop_joint>` element.
#[allow(clippy::too_many_arguments)]
pub(crate) fn loop_joint_elem(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    parent_xyz: &Vector3<f64>,
    parent_rpy: &Vector3<f64>,
    child_xyz: &Vector3<f64>,
    child_rpy: &Vector3<f64>,
    axis: &Vector3<f64>,
) -> String {
    format!(
        "<surgbench:loop_joint name=\"{}\" type=\"{kind}\" parent=\"{}\" child=\"{}\">\n  \
         {}\n  {}\n  <axis xyz=\"{}\"/>\n</surgbench:loop_joint>",
        attr(name),
        attr(parent),
        attr(child),
        origin_elem("origin_parent", parent_xyz, parent_rpy),
        origin_elem("origin_child", child_xyz, child_rpy),
        vec3(axis)
    )
}

/// The pose written for a link by an origin (used by tests of the generators).
#[cfg(test)]
pub(crate) fn compose(chain: &[&JointSpec]) -> Isometry3<f64> {
    chain
        .iter()
        .fold(Isometry3::identity(), |acc, j| acc * j.origin())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_deterministic_and_clean() {
        assert_eq!(num(0.038), "0.038");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(-1e-12), "0");
        assert_eq!(num(std::f64::consts::FRAC_PI_2), "1.570796327");
        assert_eq!(num(25.0), "25");
        assert_eq!(sci(1.234_567_89e-7), "1.234568e-7");
        assert_eq!(exact(0.1 + 0.2).parse::<f64>().unwrap(), 0.1 + 0.2);
        assert_eq!(attr("a<\"b\">&"), "a&lt;&quot;b&quot;&gt;&amp;");
    }
}
