//! Primitive solids (cylinder, box, sphere) as the bench's link shapes: their triangle meshes and
//! their mass properties by the solid-body formulas.
//!
//! A link is a set of solids that do not overlap, of one uniform density scaled so that the set
//! has the link's mass; its centre of mass and inertia tensor (about the centre of mass, in the
//! link frame's axes) follow from the parallel-axis theorem. Inertias are given in the link's
//! axes because rapier's URDF importer ignores the rotation of `<inertial><origin>`.

use super::stl::Triangle;
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// Segments around a cylinder (the polygon's volume is 0.3 % below the circle's).
const CYLINDER_SEGMENTS: usize = 48;
/// Segments around a sphere's axis.
const SPHERE_SEGMENTS: usize = 32;
/// Rings from pole to pole of a sphere.
const SPHERE_RINGS: usize = 16;

/// The shape of a solid in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Shape {
    /// Solid cylinder along the local z axis, centred on the origin.
    Cylinder { radius: f64, length: f64 },
    /// Box centred on the origin with these edge lengths along the local axes.
    Cuboid { size: Vector3<f64> },
    /// Solid sphere centred on the origin.
    Sphere { radius: f64 },
}

/// A solid placed in a link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Solid {
    /// Pose of the solid's own frame in the link frame.
    pub pose: Isometry3<f64>,
    /// Its shape.
    pub shape: Shape,
}

/// Rotation taking +z onto `dir` (deterministic; a half turn about x for −z).
fn z_onto(dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    let d = dir.normalize();
    UnitQuaternion::rotation_between(&Vector3::z(), &d)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI))
}

impl Solid {
    /// A cylinder of `radius` whose axis runs from `a` to `b` (link frame).
    pub fn cylinder(a: Vector3<f64>, b: Vector3<f64>, radius: f64) -> Self {
        let d = b - a;
        Solid {
            pose: Isometry3::from_parts(Translation3::from((a + b) * 0.5), z_onto(&d)),
            shape: Shape::Cylinder {
                radius,
                length: d.norm(),
            },
        }
    }

    /// A cylinder along the link frame's z axis from `z0` to `z1`, centred on (x, y).
    pub fn z_cylinder(x: f64, y: f64, z0: f64, z1: f64, radius: f64) -> Self {
        Self::cylinder(Vector3::new(x, y, z0), Vector3::new(x, y, z1), radius)
    }

    /// An axis-aligned box between corners `lo` and `hi`.
    pub fn aabb(lo: Vector3<f64>, hi: Vector3<f64>) -> Self {
        Solid {
            pose: Isometry3::translation(
                0.5 * (lo.x + hi.x),
                0.5 * (lo.y + hi.y),
                0.5 * (lo.z + hi.z),
            ),
            shape: Shape::Cuboid { size: hi - lo },
        }
    }

    /// A box of edge lengths `size` with its centre and orientation given by `pose`.
    pub fn cuboid(pose: Isometry3<f64>, size: Vector3<f64>) -> Self {
        Solid {
            pose,
            shape: Shape::Cuboid { size },
        }
    }

    /// A sphere.
    pub fn sphere(centre: Vector3<f64>, radius: f64) -> Self {
        Solid {
            pose: Isometry3::translation(centre.x, centre.y, centre.z),
            shape: Shape::Sphere { radius },
        }
    }

    /// Volume (m³).
    pub fn volume(&self) -> f64 {
        match self.shape {
            Shape::Cylinder { radius, length } => PI * radius * radius * length,
            Shape::Cuboid { size } => size.x * size.y * size.z,
            Shape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
        }
    }

    /// Inertia tensor per unit mass about the centre, in the solid's own axes.
    fn unit_inertia_local(&self) -> Matrix3<f64> {
        match self.shape {
            Shape::Cylinder { radius, length } => {
                let t = (3.0 * radius * radius + length * length) / 12.0;
                Matrix3::from_diagonal(&Vector3::new(t, t, 0.5 * radius * radius))
            }
            Shape::Cuboid { size } => {
                let s = size.component_mul(&size);
                Matrix3::from_diagonal(&Vector3::new(s.y + s.z, s.x + s.z, s.x + s.y)) / 12.0
            }
            Shape::Sphere { radius } => Matrix3::identity() * (0.4 * radius * radius),
        }
    }

    /// The closed triangle mesh of the solid in the link frame, outward-facing.
    pub fn triangles(&self) -> Vec<Triangle> {
        let local = match self.shape {
            Shape::Cylinder { radius, length } => cylinder_mesh(radius, length),
            Shape::Cuboid { size } => box_mesh(size),
            Shape::Sphere { radius } => sphere_mesh(radius),
        };
        local
            .into_iter()
            .map(|t| {
                t.map(|v| {
                    let p = self.pose * Point3::from(v);
                    [p.x, p.y, p.z]
                })
            })
            .collect()
    }
}

fn cylinder_mesh(r: f64, h: f64) -> Vec<Triangle> {
    let n = CYLINDER_SEGMENTS;
    let ring = |k: usize, z: f64| {
        let phi = 2.0 * PI * (k % n) as f64 / n as f64;
        Vector3::new(r * phi.cos(), r * phi.sin(), z)
    };
    let (z0, z1) = (-0.5 * h, 0.5 * h);
    let mut out = Vec::with_capacity(4 * n);
    let top = Vector3::new(0.0, 0.0, z1);
    let bottom = Vector3::new(0.0, 0.0, z0);
    for k in 0..n {
        let (a0, a1) = (ring(k, z0), ring(k + 1, z0));
        let (b0, b1) = (ring(k, z1), ring(k + 1, z1));
        out.push([a0, a1, b1]);
        out.push([a0, b1, b0]);
        out.push([top, b0, b1]);
        out.push([bottom, a1, a0]);
    }
    out.into_iter()
        .map(|t| t.map(|v| [v.x, v.y, v.z]))
        .collect()
}

fn box_mesh(size: Vector3<f64>) -> Vec<Triangle> {
    let h = size * 0.5;
    let c = |i: usize| {
        [
            if i & 1 == 0 { -h.x } else { h.x },
            if i & 2 == 0 { -h.y } else { h.y },
            if i & 4 == 0 { -h.z } else { h.z },
        ]
    };
    // Faces as corner-index quads, counter-clockwise seen from outside.
    const QUADS: [[usize; 4]; 6] = [
        [0, 2, 3, 1], // −z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // −y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // −x
        [1, 3, 7, 5], // +x
    ];
    QUADS
        .iter()
        .flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]])
        .collect()
}

fn sphere_mesh(r: f64) -> Vec<Triangle> {
    let (n, m) = (SPHERE_SEGMENTS, SPHERE_RINGS);
    let v = |ring: usize, k: usize| {
        let theta = PI * ring as f64 / m as f64;
        let phi = 2.0 * PI * (k % n) as f64 / n as f64;
        if ring == 0 {
            [0.0, 0.0, r]
        } else if ring == m {
            [0.0, 0.0, -r]
        } else {
            [
                r * theta.sin() * phi.cos(),
                r * theta.sin() * phi.sin(),
                r * theta.cos(),
            ]
        }
    };
    let mut out = Vec::new();
    for ring in 0..m {
        for k in 0..n {
            let (a, b) = (v(ring, k), v(ring, k + 1));
            let (c, d) = (v(ring + 1, k), v(ring + 1, k + 1));
            if ring != 0 {
                out.push([a, c, b]);
            }
            if ring != m - 1 {
                out.push([b, c, d]);
            }
        }
    }
    out
}

/// Mass properties of a rigid link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MassProperties {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, link-frame axes (kg·m²).
    pub inertia: Matrix3<f64>,
}

/// Mass properties of `solids` with total mass `mass` spread at uniform density.
pub(crate) fn mass_properties(solids: &[Solid], mass: f64) -> MassProperties {
    let total_volume: f64 = solids.iter().map(Solid::volume).sum();
    assert!(
        total_volume > 0.0,
        "a link needs a solid of positive volume"
    );
    let parts: Vec<(f64, Vector3<f64>)> = solids
        .iter()
        .map(|s| (mass * s.volume() / total_volume, s.pose.translation.vector))
        .collect();
    let com = parts.iter().map(|(m, c)| c * *m).sum::<Vector3<f64>>() / mass;
    let mut inertia = Matrix3::zeros();
    for (s, (m, c)) in solids.iter().zip(&parts) {
        let r = s.pose.rotation.to_rotation_matrix();
        let local = r.matrix() * s.unit_inertia_local() * r.matrix().transpose() * *m;
        let d = c - com;
        inertia += local + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * *m;
    }
    // Symmetrise and clear rounding noise so the printed tensor is clean.
    let scale = inertia.diagonal().max();
    let mut clean = (inertia + inertia.transpose()) * 0.5;
    clean.iter_mut().for_each(|v| {
        if v.abs() < 1e-12 * scale {
            *v = 0.0;
        }
    });
    let com = com.map(|v| if v.abs() < 1e-15 { 0.0 } else { v });
    MassProperties {
        mass,
        com,
        inertia: clean,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Volume, centroid and inertia (about the centroid, unit density) of a closed mesh by the
    /// divergence theorem over signed tetrahedra from the origin.
    pub(crate) fn mesh_mass_properties(tris: &[Triangle]) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let mut vol = 0.0;
        let mut first = Vector3::zeros();
        // Second moments ∫ x_i x_j dV.
        let mut second = Matrix3::zeros();
        for t in tris {
            let [a, b, c] = t.map(Vector3::from);
            let v = a.dot(&b.cross(&c)) / 6.0;
            vol += v;
            first += (a + b + c) * (v / 4.0);
            for i in 0..3 {
                for j in 0..3 {
                    second[(i, j)] += v / 20.0
                        * (2.0 * (a[i] * a[j] + b[i] * b[j] + c[i] * c[j])
                            + a[i] * b[j]
                            + a[j] * b[i]
                            + a[i] * c[j]
                            + a[j] * c[i]
                            + b[i] * c[j]
                            + b[j] * c[i]);
                }
            }
        }
        let com = first / vol;
        let second_c = second - com * com.transpose() * vol;
        let inertia = Matrix3::identity() * second_c.trace() - second_c;
        (vol, com, inertia)
    }

    /// Every directed edge appears once and its reverse once: a closed, consistently oriented
    /// surface.
    pub(crate) fn assert_closed(tris: &[Triangle]) {
        if let Some(e) = super::super::stl::open_edge(tris) {
            panic!("{e}");
        }
    }

    #[test]
    fn meshes_are_closed_and_match_the_solid_formulas() {
        let rot = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
        let solids = [
            Solid::cylinder(
                Vector3::new(0.01, 0.02, 0.0),
                Vector3::new(0.05, -0.01, 0.08),
                0.01,
            ),
            Solid::z_cylinder(0.0, 0.0, 0.1, -0.2, 0.02),
            Solid::cuboid(
                Isometry3::from_parts(Translation3::new(0.1, 0.0, -0.05), rot),
                Vector3::new(0.02, 0.05, 0.01),
            ),
            Solid::sphere(Vector3::new(0.0, 0.03, 0.0), 0.0015),
        ];
        for s in &solids {
            let tris = s.triangles();
            assert_closed(&tris);
            let (vol, com, inertia) = mesh_mass_properties(&tris);
            let tol = match s.shape {
                Shape::Cuboid { .. } => 1e-9,
                Shape::Cylinder { .. } => 6e-3,
                Shape::Sphere { .. } => 2e-2,
            };
            assert!(
                (vol / s.volume() - 1.0).abs() < tol,
                "volume {vol} vs {}",
                s.volume()
            );
            assert!((com - s.pose.translation.vector).norm() < 1e-9);
            let mp = mass_properties(std::slice::from_ref(s), 1.0);
            let want = mp.inertia;
            let got = inertia / vol;
            assert!(
                (got - want).norm() < 2.0 * tol * want.norm(),
                "inertia\n{got}\nvs\n{want}"
            );
        }
    }

    #[test]
    fn composite_uses_the_parallel_axis_theorem() {
        // Two unit cubes side by side = a 2×1×1 box.
        let a = Solid::aabb(Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 1.0, 1.0));
        let b = Solid::aabb(Vector3::new(1.0, 0.0, 0.0), Vector3::new(2.0, 1.0, 1.0));
        let whole = Solid::aabb(Vector3::new(0.0, 0.0, 0.0), Vector3::new(2.0, 1.0, 1.0));
        let m1 = mass_properties(&[a, b], 3.0);
        let m2 = mass_properties(&[whole], 3.0);
        assert!((m1.com - m2.com).norm() < 1e-15);
        assert!((m1.inertia - m2.inertia).norm() < 1e-12);
    }
}
