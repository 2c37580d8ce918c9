//! Link–link and link–platform interference of the handheld robot, from its links' collision
//! meshes with parry's distance queries, posed as the world puts the links: each body is its
//! mesh's convex hull (the links' and the platform's meshes are convex solids: cylinders and a
//! disc), and a pair's clearance is the least distance from either body's surface points (its
//! mesh's vertices, a link's shaft resampled in rings at most [`RING_SPACING_M`] apart) to the
//! other's hull, by parry's point queries on the hull's triangles (a `TriMesh`, oriented, so
//! that a point inside counts as 0).
//!
//! Why not parry's GJK: parry 0.31.1's `query::distance` between a disc and a link tilted by a
//! few degrees came out up to 0.7 mm too large at 3 mm of true clearance (convex hulls, its own
//! cylinders and capsules alike; exact untilted), and its point query on a `ConvexPolyhedron`
//! (GJK too) put a point 2.9 mm below the disc's 50 mm face inside it, and another 0.14 mm too
//! far. Triangle projections are exact; the tests below check them against the disc's own
//! geometry.
//!
//! A link touches the platform and its slider at its ball joints by design, so the last
//! [`JOINT_ZONE_M`] at each end of a link (its joint's socket) is left out of the check: a
//! link's shaft is its mesh clipped to the slab between the zones. The pairs are the links of
//! different limbs with each other (the two links of one parallelogram stay parallel) and every
//! link with the platform and with the tool.

use crate::convert::vec_to_glam;
use crate::output::UserError;
use crate::world::Urdf;
use nalgebra::{Isometry3, Vector3};

use parry3d::shape::{SharedShape, TriMeshFlags};

/// The length (m) at each end of a link that belongs to its ball joint (a model choice): the
/// socket body of a miniature DIN 71802 angle joint is about this long, and in the bench's
/// simplified meshes a link's last 4.4 mm lies under the platform disc's overhang at home
/// (the disc reaches 5 mm beyond the ball circle), where the real joint's stud stands off.
/// With 6 mm the links clear the platform by about 1.4 mm at home.
pub const JOINT_ZONE_M: f64 = 6e-3;

/// One body of the check.
#[derive(Clone)]
struct Body {
    /// Its URDF link.
    link: String,
    /// Its mesh's convex hull in the link's frame (the collision origin applied), as its
    /// triangles.
    hull: SharedShape,
    /// The hull's face planes (outward normal n, offset d: inside where n·p ≤ d).
    planes: Vec<(Vector3<f64>, f64)>,
    /// Its surface points in the link's frame.
    samples: Vec<nalgebra::Point3<f64>>,
}

impl Body {
    /// The distance (m) from `p` (the body's frame) to its hull: 0 inside (every face plane's
    /// inner side), else to the nearest triangle.
    fn distance_to(&self, p: &nalgebra::Point3<f64>) -> f64 {
        if self.planes.iter().all(|(n, d)| n.dot(&p.coords) <= *d) {
            return 0.0;
        }
        self.hull.distance_to_point(
            &parry3d::math::Pose::IDENTITY,
            vec_to_glam(&p.coords),
            false,
        ) as f64
    }
}

/// Rings of a link's shaft are resampled at most this far apart (m), each of the mesh's own rim
/// points. Against a flat face the distance along the shaft is linear, so its least value lies
/// at an end ring and is found exactly; a body's corner nearest the shaft between two rings is
/// found at most half the spacing (1 mm) too far.
pub const RING_SPACING_M: f64 = 2e-3;

impl std::fmt::Debug for Interference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.bodies.iter().map(|b| b.link.as_str()).collect();
        f.debug_struct("Interference")
            .field("bodies", &names)
            .field("pairs", &self.pairs.len())
            .finish()
    }
}

/// The bodies and pairs of the check.
#[derive(Clone)]
pub struct Interference {
    bodies: Vec<Body>,
    pairs: Vec<(usize, usize)>,
}

/// The nearest pair of bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct Clearance {
    /// Their distance (m; 0 when they touch or overlap).
    pub distance_m: f64,
    /// The two links.
    pub between: [String; 2],
}

impl Interference {
    /// The check of the handheld robot of `urdf`: its links `link_*`, `platform` and `tool`.
    pub fn from_urdf(urdf: &Urdf) -> Result<Interference, UserError> {
        let file = urdf.path.display().to_string();
        let mut bodies = Vec::new();
        for link in &urdf.robot.links {
            let is_link = link.name.starts_with("link_");
            if !(is_link || link.name == "platform" || link.name == "tool") {
                continue;
            }
            let mut points = Vec::new();
            for c in &link.collision {
                let urdf_rs::Geometry::Mesh { filename, scale } = &c.geometry else {
                    continue;
                };
                let path = crate::models::mesh_path(&urdf.path, filename);
                let bytes = std::fs::read(&path).map_err(|e| {
                    UserError::input(format!(
                        "{file}: link '{}': {}: {e}",
                        link.name,
                        path.display()
                    ))
                })?;
                let tris = crate::models::read_binary_stl(&bytes, &path.display().to_string())
                    .map_err(|e| UserError::input(e.to_string()))?;
                let s = scale
                    .map(|s| Vector3::from(s.0))
                    .unwrap_or(Vector3::repeat(1.0));
                let origin = crate::models::pose_from_origin(&c.origin);
                for t in tris {
                    for v in t {
                        points.push(
                            origin * nalgebra::Point3::from(Vector3::from(v).component_mul(&s)),
                        );
                    }
                }
            }
            if points.is_empty() {
                continue;
            }
            if is_link {
                // The shaft: the mesh clipped to the slab between the two joints' zones (its z
                // runs from one ball centre to the other), resampled in rings between its two
                // clipped ends.
                let (lo, hi) = points
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                        (a.min(p.z), b.max(p.z))
                    });
                let (lo, hi) = (lo + JOINT_ZONE_M, hi - JOINT_ZONE_M);
                if lo >= hi {
                    continue;
                }
                let rim: Vec<_> = points.iter().map(|p| (p.x, p.y)).collect();
                let rings = ((hi - lo) / RING_SPACING_M).ceil() as usize;
                points = (0..=rings)
                    .flat_map(|k| {
                        let z = lo + (hi - lo) * k as f64 / rings as f64;
                        rim.iter()
                            .map(move |&(x, y)| nalgebra::Point3::new(x, y, z))
                    })
                    .collect();
            }
            points.sort_by(|a, b| {
                a.x.total_cmp(&b.x)
                    .then(a.y.total_cmp(&b.y))
                    .then(a.z.total_cmp(&b.z))
            });
            points.dedup_by(|a, b| (a.coords - b.coords).norm() < 1e-9);
            let no_hull = || {
                UserError::input(format!(
                    "{file}: link '{}': its collision mesh has no convex hull",
                    link.name
                ))
            };
            let hull: Vec<_> = points.iter().map(|p| vec_to_glam(&p.coords)).collect();
            let convex =
                parry3d::shape::ConvexPolyhedron::from_convex_hull(&hull).ok_or_else(no_hull)?;
            // Queried as the hull's triangles (exact projections), not by GJK on the hull.
            let planes: Vec<(Vector3<f64>, f64)> = convex
                .faces()
                .iter()
                .map(|f| {
                    let n = Vector3::new(f.normal.x as f64, f.normal.y as f64, f.normal.z as f64);
                    let v = convex.points()
                        [convex.vertices_adj_to_face()[f.first_vertex_or_edge as usize] as usize];
                    (n, n.dot(&Vector3::new(v.x as f64, v.y as f64, v.z as f64)))
                })
                .collect();
            let (v, idx) = convex.to_trimesh();
            let hull = SharedShape::trimesh_with_flags(v, idx, TriMeshFlags::ORIENTED)
                .map_err(|_| no_hull())?;
            bodies.push(Body {
                link: link.name.clone(),
                hull,
                planes,
                samples: points,
            });
        }
        let limb = |name: &str| name.strip_prefix("link_").and_then(|s| s.chars().next());
        let mut pairs = Vec::new();
        for i in 0..bodies.len() {
            for k in i + 1..bodies.len() {
                let (a, b) = (limb(&bodies[i].link), limb(&bodies[k].link));
                let wanted = match (a, b) {
                    (Some(x), Some(y)) => x != y,
                    (None, None) => false,
                    _ => true,
                };
                if wanted {
                    pairs.push((i, k));
                }
            }
        }
        Ok(Interference { bodies, pairs })
    }

    /// The nearest pair with the links posed by `pose` (their frames, any common frame); None
    /// when a link has no pose.
    pub fn clearance(&self, pose: &dyn Fn(&str) -> Option<Isometry3<f64>>) -> Option<Clearance> {
        self.nearest(pose, f64::INFINITY)?
    }

    /// The nearest pair if it is closer than `limit` (m): Some(None) when none is. Pairs and
    /// points that cannot come closer than the best so far (their boxes apart by more) are
    /// skipped, so a check with a small limit costs little.
    pub fn nearest(
        &self,
        pose: &dyn Fn(&str) -> Option<Isometry3<f64>>,
        limit: f64,
    ) -> Option<Option<Clearance>> {
        let poses: Vec<Isometry3<f64>> = self
            .bodies
            .iter()
            .map(|b| pose(&b.link))
            .collect::<Option<_>>()?;
        // Every body's surface points in the common frame, and their box.
        let world: Vec<Vec<nalgebra::Point3<f64>>> = self
            .bodies
            .iter()
            .zip(&poses)
            .map(|(b, p)| b.samples.iter().map(|x| p * x).collect())
            .collect();
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = world
            .iter()
            .map(|pts| {
                pts.iter().fold(
                    (
                        Vector3::repeat(f64::INFINITY),
                        Vector3::repeat(f64::NEG_INFINITY),
                    ),
                    |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
                )
            })
            .collect();
        let gap = |a: &(Vector3<f64>, Vector3<f64>), b: &(Vector3<f64>, Vector3<f64>)| {
            Vector3::from_fn(|i, _| (a.0[i] - b.1[i]).max(b.0[i] - a.1[i]).max(0.0)).norm()
        };
        let mut order: Vec<(f64, usize, usize)> = self
            .pairs
            .iter()
            .map(|&(i, k)| (gap(&boxes[i], &boxes[k]), i, k))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best = limit;
        let mut found = None;
        for (lower, i, k) in order {
            if lower >= best {
                break;
            }
            // The points of `from` that can be nearer than `best` to `to`'s box, against
            // `to`'s hull.
            let one_way = |from: usize, to: usize, best: f64| -> f64 {
                let inv = poses[to].inverse();
                let (lo, hi) = boxes[to];
                let mut d = f64::INFINITY;
                for p in &world[from] {
                    let out = Vector3::from_fn(|j, _| (lo[j] - p[j]).max(p[j] - hi[j]).max(0.0));
                    if out.norm() < best.min(d) {
                        d = d.min(self.bodies[to].distance_to(&(inv * p)));
                    }
                }
                d
            };
            let d = one_way(i, k, best).min(one_way(k, i, best));
            if d < best {
                best = d;
                found = Some(Clearance {
                    distance_m: d,
                    between: [self.bodies[i].link.clone(), self.bodies[k].link.clone()],
                });
            }
        }
        Some(found)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Interference {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/handheld/handheld.urdf");
        Interference::from_urdf(&Urdf::load(std::path::Path::new(path)).unwrap()).unwrap()
    }

    #[test]
    fn point_queries_on_the_platform_match_its_disc() {
        let i = shipped();
        let plat = i.bodies.iter().find(|b| b.link == "platform").unwrap();
        // The disc: centre (−20, 6) mm in the platform frame, radius 25 mm, 4 mm thick.
        let exact = |p: &Vector3<f64>| {
            let r = ((p.x + 0.020).powi(2) + (p.y - 0.006).powi(2)).sqrt();
            let dr = (r - 0.025).max(0.0);
            let dz = (p.z.abs() - 0.002).max(0.0);
            (dr * dr + dz * dz).sqrt()
        };
        // Placed as the world places it (turned over, as the base is, tool down).
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.02, 0.006, 0.116),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        for local in [
            Vector3::new(0.002, 0.0, -0.0049), // under the overhang: GJK said inside
            Vector3::new(0.002, 0.0, -0.05),   // far below: GJK 0.14 mm off
            Vector3::new(0.018, 0.0, -0.05),
            Vector3::new(-0.02, 0.006, -0.01),
            Vector3::new(0.01, 0.006, 0.0),  // beside the rim
            Vector3::new(-0.02, 0.006, 0.0), // inside
        ] {
            let w = pose * nalgebra::Point3::from(local);
            let d = plat.distance_to(&(pose.inverse() * w));
            // The 48-gon's flats lie within 25·(1 − cos 3.75°) = 0.05 mm of the circle.
            assert!(
                (d - exact(&local)).abs() < 0.06e-3,
                "{local:?}: {d} vs {}",
                exact(&local)
            );
        }
    }
}
