//! The master arm's mass model, as its embedded controller evaluates it for the motors' gravity
//! compensation (docs/references.md §5: "all motors give gravity compensation"): the URDF tree (joint origins
//! and axes, link masses and centres of mass), the passive joints following their couplings,
//! and the torques ∂V/∂θ of the potential energy V at the joint angles the encoders read.
//!
//! The model is built once from the URDF by the bench (`world::master`) and handed to the
//! controller; it holds no simulator state, so the controller sees measurements only.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// One tree joint of the model: it carries link `child` on link `parent`.
#[derive(Clone, Debug, PartialEq)]
pub struct TreeJoint {
    /// Index of the parent link in [`GravityModel::links`].
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Joint frame in the parent link at position 0.
    pub origin: Isometry3<f64>,
    /// Unit rotation axis in the joint frame.
    pub axis: Vector3<f64>,
}

/// One link's mass properties: mass (kg) and centre of mass in the link frame (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkMass {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vector3<f64>,
}

/// The arm's mass model over its six active joints (θ1, θ2, θ3, θ5, θ6, θ7).
#[derive(Clone, Debug, PartialEq)]
pub struct GravityModel {
    /// Every link's mass properties.
    pub links: Vec<LinkMass>,
    /// Index of the root link (the base).
    pub root: usize,
    /// Tree joints in topological order (every joint after the one carrying its parent link).
    pub joints: Vec<TreeJoint>,
    /// Per tree joint: its position as a linear combination of the active joints, or `None`
    /// for a joint that follows neither (the gripper), held at [`GravityModel::held`].
    pub coupling: Vec<Option<[f64; 6]>>,
    /// Per tree joint: the position of an uncoupled joint (rad; ignored for coupled ones).
    pub held: Vec<f64>,
    /// The base's pose in the world.
    pub base: Isometry3<f64>,
    /// Gravity (m/s², world).
    pub gravity: Vector3<f64>,
}

impl GravityModel {
    /// Every link frame in the world for the tree-joint positions `q`, the base at `base`.
    pub fn link_poses(&self, base: &Isometry3<f64>, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        poses[self.root] = *base;
        for (j, &qj) in self.joints.iter().zip(q) {
            let rot = UnitQuaternion::from_scaled_axis(j.axis * qj);
            poses[j.child] =
                poses[j.parent] * j.origin * Isometry3::from_parts(Translation3::identity(), rot);
        }
        poses
    }

    /// Tree-joint positions from the active joints `theta`; uncoupled joints take `uncoupled`.
    pub fn tree_positions(&self, theta: &[f64; 6], uncoupled: &[f64]) -> Vec<f64> {
        self.coupling
            .iter()
            .zip(uncoupled)
            .map(|(c, &m)| match c {
                Some(k) => k.iter().zip(theta).map(|(a, b)| a * b).sum(),
                None => m,
            })
            .collect()
    }

    /// Potential energy (J) of the arm at tree-joint positions `q`, the base at `base`, in
    /// the gravity field `g` (m/s²).
    pub fn potential(&self, base: &Isometry3<f64>, q: &[f64], g: &Vector3<f64>) -> f64 {
        self.link_poses(base, q)
            .iter()
            .zip(&self.links)
            .map(|(pose, l)| -l.mass_kg * g.dot(&(pose * Point3::from(l.com)).coords))
            .sum()
    }

    /// ∂V/∂θ (N·m) at the active joint angles `theta` for the joints `wanted` marks (0 for the
    /// others), the uncoupled joints at `uncoupled`, the base at `base` in the field `g`.
    ///
    /// Exact, from one pass over the tree: a revolute joint of world axis ω through o carries
    /// the links of its subtree, of mass M and first moment S = Σ mᵢ pᵢ, so
    /// ∂V/∂q = −g·(ω × (S − M o)), and the active joints' torques follow through the
    /// couplings (τ_k = Σ_j c_jk ∂V/∂q_j).
    pub fn torques_with(
        &self,
        theta: &[f64; 6],
        uncoupled: &[f64],
        base: &Isometry3<f64>,
        g: &Vector3<f64>,
        wanted: &[bool; 6],
    ) -> [f64; 6] {
        if !wanted.contains(&true) {
            return [0.0; 6];
        }
        let q = self.tree_positions(theta, uncoupled);
        let poses = self.link_poses(base, &q);
        // Per link, the mass and first moment of its subtree (world), summed from the leaves.
        let mut mass: Vec<f64> = self.links.iter().map(|l| l.mass_kg).collect();
        let mut moment: Vec<Vector3<f64>> = poses
            .iter()
            .zip(&self.links)
            .map(|(pose, l)| (pose * Point3::from(l.com)).coords * l.mass_kg)
            .collect();
        for j in self.joints.iter().rev() {
            mass[j.parent] += mass[j.child];
            let m = moment[j.child];
            moment[j.parent] += m;
        }
        let mut tau = [0.0; 6];
        for (j, c) in self.joints.iter().zip(&self.coupling) {
            let Some(c) = c else { continue };
            let frame = poses[j.parent] * j.origin;
            let axis = frame.rotation * j.axis;
            let arm = moment[j.child] - frame.translation.vector * mass[j.child];
            let dv = -g.dot(&axis.cross(&arm));
            for (t, k) in tau.iter_mut().zip(c) {
                *t += k * dv;
            }
        }
        for (t, w) in tau.iter_mut().zip(wanted) {
            if !w {
                *t = 0.0;
            }
        }
        tau
    }

    /// The torques (N·m) the motors of θ1, θ2, θ3, θ5, θ6, θ7 must apply to hold the arm at
    /// the active joint angles `theta` (e.g. the encoders' reading): the model's own base
    /// pose, gravity and held joints.
    pub fn torques(&self, theta: &[f64; 6]) -> [f64; 6] {
        self.torques_with(theta, &self.held, &self.base, &self.gravity, &[true; 6])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A single link of mass m with its centre of mass at distance l along x from a joint about
    /// y: V = −m g·p, τ = m |g| l cos θ about y.
    fn pendulum(m: f64, l: f64) -> GravityModel {
        let mut coupling = vec![Some([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])];
        coupling.push(None);
        GravityModel {
            links: vec![
                LinkMass {
                    mass_kg: 0.0,
                    com: Vector3::zeros(),
                },
                LinkMass {
                    mass_kg: m,
                    com: Vector3::new(l, 0.0, 0.0),
                },
                LinkMass {
                    mass_kg: 0.0,
                    com: Vector3::zeros(),
                },
            ],
            root: 0,
            joints: vec![
                TreeJoint {
                    parent: 0,
                    child: 1,
                    origin: Isometry3::identity(),
                    axis: Vector3::y(),
                },
                TreeJoint {
                    parent: 1,
                    child: 2,
                    origin: Isometry3::identity(),
                    axis: Vector3::z(),
                },
            ],
            coupling,
            held: vec![0.0, 0.3],
            base: Isometry3::identity(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        }
    }

    #[test]
    fn a_pendulum_needs_m_g_l_cos_theta() {
        let (m, l) = (0.7, 0.25);
        let model = pendulum(m, l);
        for th in [-1.2f64, -0.3, 0.0, 0.4, 1.1] {
            let tau = model.torques(&[th, 0.0, 0.0, 0.0, 0.0, 0.0]);
            // R_y(θ)·(l, 0, 0) = (l cos θ, 0, −l sin θ): V = m g z = −m g l sin θ.
            let want = -m * 9.81 * l * th.cos();
            assert!((tau[0] - want).abs() < 1e-6, "θ {th}: {} vs {want}", tau[0]);
            assert_eq!(&tau[1..], &[0.0; 5], "the other joints carry nothing");
        }
    }

    /// A branched tree of five joints with offset, tilted axes and couplings (one joint on two
    /// active ones, one held): the exact gradient against central differences of V.
    #[test]
    fn the_torques_are_the_potentials_gradient() {
        let link = |m: f64, x: f64, y: f64, z: f64| LinkMass {
            mass_kg: m,
            com: Vector3::new(x, y, z),
        };
        let joint = |parent, child, t: [f64; 3], r: [f64; 3], axis: Vector3<f64>| TreeJoint {
            parent,
            child,
            origin: Isometry3::new(Vector3::from(t), Vector3::from(r)),
            axis: axis.normalize(),
        };
        let model = GravityModel {
            links: vec![
                link(2.0, 0.0, 0.0, 0.0),
                link(0.8, 0.05, 0.0, 0.1),
                link(0.5, 0.2, -0.01, 0.0),
                link(0.3, 0.0, 0.03, 0.12),
                link(0.2, 0.1, 0.0, -0.02),
                link(0.1, 0.0, 0.05, 0.0),
            ],
            root: 0,
            joints: vec![
                joint(0, 1, [0.0, 0.0, 0.1], [0.0, 0.0, 0.3], Vector3::z()),
                joint(
                    1,
                    2,
                    [0.02, 0.0, 0.15],
                    [0.2, 0.0, 0.0],
                    Vector3::new(0.0, 1.0, 0.1),
                ),
                joint(2, 3, [0.26, 0.0, 0.0], [0.0, 0.4, 0.0], Vector3::y()),
                joint(
                    1,
                    4,
                    [0.0, 0.04, 0.1],
                    [0.0, 0.0, -0.2],
                    Vector3::new(1.0, 0.2, 0.0),
                ),
                joint(3, 5, [0.1, 0.0, 0.0], [0.1, 0.2, 0.3], Vector3::x()),
            ],
            coupling: vec![
                Some([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
                Some([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
                Some([0.0, -1.0, -1.0, 0.0, 0.0, 0.0]),
                Some([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
                None,
            ],
            held: vec![0.0, 0.0, 0.0, 0.0, 0.7],
            base: Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.05, -0.1, 0.2)),
            gravity: Vector3::new(0.3, -0.2, -9.81),
        };
        for theta in [
            [0.0; 6],
            [0.3, -0.7, 1.1, 0.0, 0.0, 0.0],
            [-1.4, 0.2, -0.5, 0.9, 0.4, -0.3],
        ] {
            let tau = model.torques(&theta);
            for k in 0..6 {
                let h = 1e-6;
                let (mut plus, mut minus) = (theta, theta);
                plus[k] += h;
                minus[k] -= h;
                let v = |t: &[f64; 6]| {
                    model.potential(
                        &model.base,
                        &model.tree_positions(t, &model.held),
                        &model.gravity,
                    )
                };
                let fd = (v(&plus) - v(&minus)) / (2.0 * h);
                assert!(
                    (tau[k] - fd).abs() < 1e-7,
                    "θ {theta:?}, joint {k}: {} against {fd}",
                    tau[k]
                );
            }
            assert_eq!(&tau[3..], &[0.0; 3], "no link hangs on θ5–θ7 here");
        }
    }

    #[test]
    fn unwanted_joints_are_zero_and_held_joints_stay_put() {
        let model = pendulum(1.0, 0.1);
        let q = model.tree_positions(&[0.5, 0.0, 0.0, 0.0, 0.0, 0.0], &model.held);
        assert_eq!(q, vec![0.5, 0.3]);
        let tau = model.torques_with(
            &[0.5; 6],
            &model.held,
            &model.base,
            &model.gravity,
            &[false; 6],
        );
        assert_eq!(tau, [0.0; 6]);
    }
}
