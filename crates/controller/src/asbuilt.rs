//! Kinematics of one handheld robot H *as built* (or as identified by calibration), in a reduced,
//! identifiable parameterisation of 18 numbers (6 per limb). Everything is SI (m, rad).
//!
//! # Model
//!
//! P is the burr centre in the base frame. Limb i (i = 0, 1, 2 here; 1, 2, 3 in reports) is
//! described by
//!
//! * c_i ∈ R³: a constant offset,
//! * u_i ∈ R³, |u_i| = 1: the direction of the slider axis (oriented like +z, u_i · ẑ > 0),
//! * l_i > 0: the length of the equivalent link,
//!
//! and the one constraint
//!
//! ```text
//! d_i = P + c_i − q_i u_i,   |d_i| = l_i,
//! ```
//!
//! where q_i is the slider reading and d_i the equivalent link vector from the slider to the
//! platform. Geometrically, for fixed q, P lies on the sphere of radius l_i around
//! S_i = q_i u_i − c_i; forward kinematics intersects the three spheres.
//!
//! Physically, with a_i the midpoint of the two platform-side ball centres of limb i (platform
//! frame, translated with the platform), b_i the midpoint of the two slider-side ball centres at
//! reading q_i = 0, t the offset of the burr centre from the platform reference point, and δq_i
//! the homing offset (true slider travel = q_i + δq_i along u_i):
//!
//! ```text
//! c_i = a_i − b_i − t − δq_i u_i.
//! ```
//!
//! The nominal robot of [`HandheldGeometry`] has c_i = (r − R)(cos α_i, sin α_i, 0) − (0, 0, e),
//! u_i = ẑ, l_i = L, and then the inverse kinematics reduces exactly to the paper's
//! q_i = z − e − sqrt(L² − Δx² − Δy²) ([`crate::handheld::ik`]).
//!
//! # Why these 18 parameters
//!
//! A geometric error model with every physical quantity (two ball centres per side and per limb,
//! two link lengths, the slider line, the homing offsets, the burr offset) has far more than 18
//! parameters, but kinematic data — pairs of slider readings q and burr positions P — only see the
//! combinations above:
//!
//! * **The two ball pairs of a parallelogram act as one equivalent link.** While the platform
//!   only translates, the two links of a 2-SS parallelogram with ball centres A ± s and B ± s
//!   obey |A + s − B − s| = |A − s − B + s| = |A − B|: both constraints are the single constraint
//!   between the two midpoints, with the common link length. (Unequal link lengths or ball
//!   spacings would tilt the platform slightly; that second-order effect is outside this
//!   translational model, which then describes the mean link.)
//! * **Only a_i − b_i matters**, not a_i and b_i separately (3 numbers instead of 6), and moving
//!   b_i along the slider line is indistinguishable from a reading offset.
//! * **A homing offset only shifts c_i along u_i**: B_i = b_i + (q_i + δq_i) u_i, so δq_i enters
//!   as −δq_i u_i in c_i and needs no parameter of its own.
//! * **A burr-offset error equals a common shift of all c_i** (−t in every c_i), so it is absorbed
//!   as well; so is a translation of the frame in which P is measured. (A small rotation R of that
//!   frame maps c_i → R c_i, u_i → R u_i and is absorbed too.)
//! * The slider direction u_i is a unit vector: 2 numbers, stored as the tilts
//!   (u_x/u_z, u_y/u_z), which are 0 for the nominal axis and well-conditioned near it.
//!
//! What remains per limb is one sphere centre moving along a line with the reading (the offset
//! c_i and the direction u_i, 3 + 2) and one radius l_i: 6 numbers, 18 for the robot. Each is
//! visible in q ↦ P over a workspace that is not degenerate, since each limb's constraint
//! surface in (P, q_i) space determines its sphere centre at q_i = 0 (c_i), the centre's velocity
//! (u_i) and the radius (l_i).

use crate::handheld::{alpha, HandheldGeometry, KinematicsError};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Number of identifiable parameters (6 per limb: c (3), axis tilt (2), l (1)).
pub const N_PARAMS: usize = 18;

/// Parameters per limb in [`AsBuilt::params`].
const PER_LIMB: usize = 6;

/// Maximum Newton iterations of [`AsBuilt::fk`].
const FK_MAX_ITER: usize = 50;

/// Newton stops once the step is shorter than this (metres).
const FK_STEP_TOL_M: f64 = 1e-14;

/// The link Jacobian D (rows d_iᵀ) counts as singular when |det D| / (|d_0| |d_1| |d_2|), the
/// volume spanned by the three unit link directions, is at most this.
const SINGULAR_TOL: f64 = 1e-10;

/// One limb of the as-built robot: constraint |P + c − q u| = l.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limb {
    /// Offset c (m): platform ball-pair midpoint − slider ball-pair midpoint at q = 0 − burr
    /// offset − homing offset along u.
    pub c: Vector3<f64>,
    /// Unit direction of the slider axis (u · ẑ > 0 for [`AsBuilt::params`] to be meaningful).
    pub u: Vector3<f64>,
    /// Length l of the equivalent link (m), > 0.
    pub l: f64,
}

impl Limb {
    /// The link vector d = P + c − q u of this limb.
    #[inline]
    fn link(&self, p: &Vector3<f64>, q: f64) -> Vector3<f64> {
        p + self.c - self.u * q
    }
}

/// The kinematics of one robot as built: three limbs and the slider stroke.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AsBuilt {
    /// The three limbs (0-based, at α_i = 2πi/3 in the nominal robot).
    pub limbs: [Limb; 3],
    /// Slider stroke q_max (m), carried for the caller's limit checks; the kinematics here do
    /// not check it (as [`crate::handheld::ik`]).
    pub stroke_m: f64,
}

impl AsBuilt {
    /// The nominal robot of `g`: c_i = (r − R)(cos α_i, sin α_i, 0) − (0, 0, e), u_i = ẑ,
    /// l_i = L, stroke from `g`.
    pub fn nominal(g: &HandheldGeometry) -> AsBuilt {
        let d = g.r_m - g.big_r_m;
        let limbs = std::array::from_fn(|i| {
            let a = alpha(i);
            Limb {
                c: Vector3::new(d * a.cos(), d * a.sin(), -g.e_m),
                u: Vector3::z(),
                l: g.l_m,
            }
        });
        AsBuilt {
            limbs,
            stroke_m: g.stroke_m,
        }
    }

    /// IK, closed form per limb: with d0 = P + c_i, q_i = u·d0 − sqrt((u·d0)² − |d0|² + l²) (the
    /// slider below the platform: the smaller root, so that d_i · u_i ≥ 0). Requires unit u_i.
    /// Err(LimbOutOfReach{limb}) when the discriminant < 0 or not finite (the first such limb).
    /// No stroke check (as [`crate::handheld::ik`]).
    pub fn ik(&self, p: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        let mut q = Vector3::zeros();
        for (i, limb) in self.limbs.iter().enumerate() {
            let d0 = p + limb.c;
            let ud = limb.u.dot(&d0);
            let disc = ud * ud - d0.norm_squared() + limb.l * limb.l;
            if !disc.is_finite() || disc < 0.0 {
                return Err(KinematicsError::LimbOutOfReach { limb: i });
            }
            q[i] = ud - disc.sqrt();
        }
        Ok(q)
    }

    /// FK by Newton on f_i(P) = |d_i|² − l_i² (rows 2 d_iᵀ), from the start
    /// P0 = mean_i(q_i u_i − c_i) + (0, 0, mean l); at most 50 iterations, stopping when the step is
    /// shorter than 1e-14 m. Err(NoIntersection) if it does not converge or goes non-finite,
    /// Err(Singular) if the Jacobian is singular (see the module's tolerance on the normalised
    /// determinant).
    ///
    /// Branch: of the two mirror solutions about the plane through the sphere centres
    /// S_i = q_i u_i − c_i, the one on the side of the mean slider direction (for the nominal robot
    /// the one at larger z, the branch of [`crate::handheld::fk`]). Newton from P0 normally lands
    /// there; should it land on the mirror root, that root is reflected and polished.
    pub fn fk(&self, q: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
        let n = self.limbs.len() as f64;
        let mut p0 = Vector3::zeros();
        let mut l_mean = 0.0;
        for (i, limb) in self.limbs.iter().enumerate() {
            p0 += limb.u * q[i] - limb.c;
            l_mean += limb.l;
        }
        p0 /= n;
        p0.z += l_mean / n;
        self.fk_from(q, &p0)
    }

    /// Newton from `start`, then the branch selection of [`AsBuilt::fk`].
    fn fk_from(
        &self,
        q: &Vector3<f64>,
        start: &Vector3<f64>,
    ) -> Result<Vector3<f64>, KinematicsError> {
        let p = self.newton(q, start)?;
        let s: [Vector3<f64>; 3] =
            std::array::from_fn(|i| self.limbs[i].u * q[i] - self.limbs[i].c);
        let normal = (s[1] - s[0]).cross(&(s[2] - s[0]));
        let axis: Vector3<f64> = self.limbs.iter().map(|l| l.u).sum();
        let nn = normal.norm_squared();
        if nn.is_nan() || nn <= 0.0 {
            return Err(KinematicsError::Singular);
        }
        let side = (p - s[0]).dot(&normal) * normal.dot(&axis);
        if side >= 0.0 {
            return Ok(p);
        }
        // Mirror root: reflect about the plane of the centres and polish.
        let mirrored = p - normal * (2.0 * (p - s[0]).dot(&normal) / nn);
        self.newton(q, &mirrored)
    }

    /// Plain Newton iteration on f_i(P) = |d_i|² − l_i² from `start`.
    fn newton(
        &self,
        q: &Vector3<f64>,
        start: &Vector3<f64>,
    ) -> Result<Vector3<f64>, KinematicsError> {
        let mut p = *start;
        for _ in 0..FK_MAX_ITER {
            let (dm, d) = self.link_matrix(&p, q)?;
            let f = Vector3::from_fn(|i, _| d[i].norm_squared() - self.limbs[i].l.powi(2));
            let step = dm.lu().solve(&f).ok_or(KinematicsError::Singular)? * -0.5;
            if !step.iter().all(|v| v.is_finite()) {
                return Err(KinematicsError::NoIntersection);
            }
            p += step;
            if !p.iter().all(|v| v.is_finite()) {
                return Err(KinematicsError::NoIntersection);
            }
            if step.norm() < FK_STEP_TOL_M {
                return Ok(p);
            }
        }
        Err(KinematicsError::NoIntersection)
    }

    /// The matrix D with rows d_iᵀ at (P, q) and the link vectors d_i; Err(Singular) when D is
    /// (numerically) singular or not finite.
    fn link_matrix(
        &self,
        p: &Vector3<f64>,
        q: &Vector3<f64>,
    ) -> Result<(Matrix3<f64>, [Vector3<f64>; 3]), KinematicsError> {
        let d: [Vector3<f64>; 3] = std::array::from_fn(|i| self.limbs[i].link(p, q[i]));
        let dm = Matrix3::from_rows(&[d[0].transpose(), d[1].transpose(), d[2].transpose()]);
        let scale = d[0].norm() * d[1].norm() * d[2].norm();
        let det = dm.determinant();
        if !scale.is_finite() || !det.is_finite() {
            return Err(KinematicsError::NoIntersection);
        }
        if scale <= 0.0 || det.abs() <= SINGULAR_TOL * scale {
            return Err(KinematicsError::Singular);
        }
        Ok((dm, d))
    }

    /// FK at `q`, then D⁻¹ and the link vectors there (shared by the two Jacobians).
    fn solved_links(
        &self,
        q: &Vector3<f64>,
    ) -> Result<(Matrix3<f64>, [Vector3<f64>; 3]), KinematicsError> {
        let p = self.fk(q)?;
        let (dm, d) = self.link_matrix(&p, q)?;
        let inv = dm.try_inverse().ok_or(KinematicsError::Singular)?;
        Ok((inv, d))
    }

    /// The link vectors d_i = P + c_i − q_i u_i at q (P by [`AsBuilt::fk`]). Errors as
    /// [`AsBuilt::fk`].
    pub fn link_vectors(&self, q: &Vector3<f64>) -> Result<[Vector3<f64>; 3], KinematicsError> {
        let p = self.fk(q)?;
        Ok(std::array::from_fn(|i| self.limbs[i].link(&p, q[i])))
    }

    /// dP/dq (3×3) at q (implicit function theorem): with F_i = |d_i|² − l_i²,
    /// ∂F/∂P = 2D (rows d_iᵀ) and ∂F_i/∂q_i = −2 d_i·u_i, so dP/dq = D⁻¹ diag(d_i·u_i).
    /// Errors as [`AsBuilt::fk`].
    pub fn jacobian(&self, q: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
        let (inv, d) = self.solved_links(q)?;
        let mut j = inv;
        for (i, limb) in self.limbs.iter().enumerate() {
            j.column_mut(i).scale_mut(d[i].dot(&limb.u));
        }
        Ok(j)
    }

    /// The 18 parameters, limb by limb: c (3), the axis tilt (u_x/u_z, u_y/u_z) (2), l (1).
    /// Meaningful for u_z > 0 (an axis with u_z ≤ 0 gives infinite or sign-flipped tilts).
    pub fn params(&self) -> [f64; N_PARAMS] {
        let mut out = [0.0; N_PARAMS];
        for (chunk, limb) in out.chunks_exact_mut(PER_LIMB).zip(self.limbs.iter()) {
            chunk[..3].copy_from_slice(limb.c.as_slice());
            chunk[3] = limb.u.x / limb.u.z;
            chunk[4] = limb.u.y / limb.u.z;
            chunk[5] = limb.l;
        }
        out
    }

    /// Inverse of [`AsBuilt::params`] (u = normalize(tilt_x, tilt_y, 1)).
    pub fn from_params(p: &[f64; N_PARAMS], stroke_m: f64) -> AsBuilt {
        let limbs = std::array::from_fn(|i| {
            let k = &p[i * PER_LIMB..(i + 1) * PER_LIMB];
            Limb {
                c: Vector3::new(k[0], k[1], k[2]),
                u: Vector3::new(k[3], k[4], 1.0).normalize(),
                l: k[5],
            }
        });
        AsBuilt { limbs, stroke_m }
    }

    /// Names for reports, in the order of [`AsBuilt::params`]: "c1.x", "c1.y", "c1.z",
    /// "u1.tilt_x", "u1.tilt_y", "l1", then limb 2, 3 (1-based as in the paper).
    pub fn param_names() -> [&'static str; N_PARAMS] {
        [
            "c1.x",
            "c1.y",
            "c1.z",
            "u1.tilt_x",
            "u1.tilt_y",
            "l1",
            "c2.x",
            "c2.y",
            "c2.z",
            "u2.tilt_x",
            "u2.tilt_y",
            "l2",
            "c3.x",
            "c3.y",
            "c3.z",
            "u3.tilt_x",
            "u3.tilt_y",
            "l3",
        ]
    }

    /// dP/dparams (3×18) at fixed slider positions q, analytic (implicit function theorem).
    ///
    /// With F_i = |d_i|² − l_i² and m_i = D⁻¹ e_i (column i of D⁻¹): ∂F_i/∂c_i = 2 d_iᵀ,
    /// ∂F_i/∂u_i = −2 q_i d_iᵀ, ∂F_i/∂l_i = −2 l_i, and dP/dθ = −(2D)⁻¹ ∂F/∂θ, so
    /// dP/dc_i = −m_i d_iᵀ, dP/dl_i = m_i l_i, and, through u = w/|w| with w = (t_x, t_y, 1),
    /// ∂u/∂t_j = u_z (e_j − u u_j): dP/dt_{i,j} = m_i q_i u_z (d_i,j − (d_i·u_i) u_j).
    /// Errors as [`AsBuilt::fk`].
    pub fn param_jacobian(
        &self,
        q: &Vector3<f64>,
    ) -> Result<SMatrix<f64, 3, N_PARAMS>, KinematicsError> {
        let (inv, d) = self.solved_links(q)?;
        let mut jac = SMatrix::<f64, 3, N_PARAMS>::zeros();
        for (i, limb) in self.limbs.iter().enumerate() {
            let m: Vector3<f64> = inv.column(i).into_owned();
            let di = d[i];
            let base = i * PER_LIMB;
            for k in 0..3 {
                jac.set_column(base + k, &(m * -di[k]));
            }
            let du = di.dot(&limb.u);
            for j in 0..2 {
                let coef = q[i] * limb.u.z * (di[j] - du * limb.u[j]);
                jac.set_column(base + 3 + j, &(m * coef));
            }
            jac.set_column(base + 5, &(m * limb.l));
        }
        Ok(jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::handheld;

    const GEOMETRIES: [fn() -> HandheldGeometry; 2] = [
        HandheldGeometry::paper_optimum,
        HandheldGeometry::paper_initial,
    ];

    /// The home point at mid-stroke and the points ±8 mm along x, y, z around it, plus two
    /// off-axis points (no symmetric zero components).
    fn test_points(g: &HandheldGeometry) -> Vec<Vector3<f64>> {
        let h = g.home_point(0.0125);
        let mut pts = vec![h];
        for axis in 0..3 {
            for s in [-0.008, 0.008] {
                let mut p = h;
                p[axis] += s;
                pts.push(p);
            }
        }
        pts.push(h + Vector3::new(0.003, -0.005, 0.002));
        pts.push(h + Vector3::new(-0.006, 0.004, -0.004));
        pts
    }

    /// A robot off nominal by ~20 µm in every c and l and ~1 mrad in every axis tilt.
    fn perturbed(g: &HandheldGeometry) -> AsBuilt {
        let mut p = AsBuilt::nominal(g).params();
        let pattern = [
            1.0, -0.7, 0.4, 0.9, -1.1, 0.6, //
            -0.8, 1.2, -0.5, -0.6, 0.8, -1.0, //
            0.5, 0.3, 1.1, 1.0, 0.7, 0.8,
        ];
        for (k, (v, s)) in p.iter_mut().zip(pattern).enumerate() {
            *v += if k % PER_LIMB == 3 || k % PER_LIMB == 4 {
                1e-3 * s
            } else {
                20e-6 * s
            };
        }
        AsBuilt::from_params(&p, g.stroke_m)
    }

    #[test]
    fn nominal_matches_handheld_ik_and_fk() {
        for make in GEOMETRIES {
            let g = make();
            let robot = AsBuilt::nominal(&g);
            for p in test_points(&g) {
                let q_ref = handheld::ik(&g, &p).unwrap();
                let q = robot.ik(&p).unwrap();
                assert!((q - q_ref).amax() < 1e-12, "ik {q:?} vs {q_ref:?}");
                let p_ref = handheld::fk(&g, &q_ref).unwrap();
                let p_fk = robot.fk(&q_ref).unwrap();
                assert!((p_fk - p_ref).amax() < 1e-12, "fk {p_fk:?} vs {p_ref:?}");
                assert!((p_fk - p).amax() < 1e-12);
            }
        }
    }

    #[test]
    fn nominal_jacobian_matches_handheld() {
        let g = HandheldGeometry::paper_optimum();
        let robot = AsBuilt::nominal(&g);
        for p in test_points(&g) {
            let j_ref = handheld::jacobian(&g, &p).unwrap();
            let j = robot.jacobian(&handheld::ik(&g, &p).unwrap()).unwrap();
            assert!((j - j_ref).amax() < 1e-10 * j_ref.amax(), "{j} vs {j_ref}");
        }
    }

    #[test]
    fn perturbed_fk_inverts_ik() {
        for make in GEOMETRIES {
            let g = make();
            let robot = perturbed(&g);
            assert_ne!(robot, AsBuilt::nominal(&g));
            for p in test_points(&g) {
                let q = robot.ik(&p).unwrap();
                // The perturbation is visible in q (tens of µm), so the test can fail.
                assert!((q - handheld::ik(&g, &p).unwrap()).amax() > 1e-6);
                let p2 = robot.fk(&q).unwrap();
                assert!((p2 - p).amax() < 1e-12, "fk(ik(P)) − P = {:?}", p2 - p);
                // The IK branch: every slider below its platform point along its axis.
                for (i, limb) in robot.limbs.iter().enumerate() {
                    let d = p + limb.c - limb.u * q[i];
                    assert!((d.norm() - limb.l).abs() < 1e-15);
                    assert!(d.dot(&limb.u) > 0.0);
                }
            }
        }
    }

    #[test]
    fn fk_selects_the_ik_branch_from_a_mirrored_start() {
        let g = HandheldGeometry::paper_optimum();
        let robot = perturbed(&g);
        for p in test_points(&g) {
            let q = robot.ik(&p).unwrap();
            // Start well below the sliders: plain Newton would find the mirror root.
            let below = p - Vector3::new(0.0, 0.0, 2.0 * g.home_link_height());
            let mirror = robot.newton(&q, &below).unwrap();
            assert!((mirror - p).norm() > 0.05, "Newton found the mirror root");
            let p2 = robot.fk_from(&q, &below).unwrap();
            assert!((p2 - p).amax() < 1e-12, "{:?}", p2 - p);
        }
    }

    #[test]
    fn homing_offset_shifts_fk_along_the_axis() {
        // c_i −= δ u_i turns d_i = P + c_i − q_i u_i into P' + c_i − (q_i + δ) u_i: the same q is
        // the old robot at q + δ on every slider. With u_i = ẑ, moving all sliders by δ moves the
        // platform by δ along +z, so P' = P + δ ẑ; and ik' = ik − δ.
        let delta = 0.37e-3;
        for make in GEOMETRIES {
            let g = make();
            let robot = AsBuilt::nominal(&g);
            let mut shifted = robot;
            for limb in shifted.limbs.iter_mut() {
                limb.c -= limb.u * delta;
            }
            for p in test_points(&g) {
                let q = robot.ik(&p).unwrap();
                let moved = shifted.fk(&q).unwrap() - robot.fk(&q).unwrap();
                assert!(
                    (moved - Vector3::new(0.0, 0.0, delta)).amax() < 1e-12,
                    "moved {moved:?}"
                );
                let dq = shifted.ik(&p).unwrap() - q;
                assert!((dq.add_scalar(delta)).amax() < 1e-12, "dq {dq:?}");
            }
        }
        // With tilted axes a homing change on one limb is exactly a reading offset on that limb.
        let g = HandheldGeometry::paper_optimum();
        let robot = perturbed(&g);
        let mut shifted = robot;
        let u1 = shifted.limbs[1].u;
        shifted.limbs[1].c -= u1 * delta;
        for p in test_points(&g) {
            let dq = shifted.ik(&p).unwrap() - robot.ik(&p).unwrap();
            assert!(
                (dq - Vector3::new(0.0, -delta, 0.0)).amax() < 1e-12,
                "{dq:?}"
            );
        }
    }

    #[test]
    fn burr_offset_is_a_common_shift_of_c() {
        // c_i −= t for every limb: P' + c_i − t = P + c_i, so P' = P + t at the same q.
        let t = Vector3::new(0.2e-3, -0.1e-3, 0.5e-3);
        let g = HandheldGeometry::paper_optimum();
        let robot = perturbed(&g);
        let mut shifted = robot;
        for limb in shifted.limbs.iter_mut() {
            limb.c -= t;
        }
        for p in test_points(&g) {
            let q = robot.ik(&p).unwrap();
            let moved = shifted.fk(&q).unwrap() - p;
            assert!((moved - t).amax() < 1e-12, "{moved:?}");
        }
    }

    #[test]
    fn params_round_trip() {
        for make in GEOMETRIES {
            let g = make();
            for robot in [AsBuilt::nominal(&g), perturbed(&g)] {
                let back = AsBuilt::from_params(&robot.params(), robot.stroke_m);
                assert_eq!(back.stroke_m, robot.stroke_m);
                for (a, b) in back.limbs.iter().zip(robot.limbs.iter()) {
                    assert!((a.c - b.c).amax() < 1e-16);
                    assert!((a.u - b.u).amax() < 1e-15);
                    assert!((a.u.norm() - 1.0).abs() < 1e-15);
                    assert!((a.l - b.l).abs() < 1e-16);
                }
                let again = back.params();
                for (x, y) in again.iter().zip(robot.params().iter()) {
                    assert!((x - y).abs() < 1e-15, "{x} vs {y}");
                }
            }
        }
        // The nominal parameters, in the documented order.
        let g = HandheldGeometry::paper_optimum();
        let p = AsBuilt::nominal(&g).params();
        let names = AsBuilt::param_names();
        assert_eq!(names[0], "c1.x");
        assert_eq!(names[10], "u2.tilt_y");
        assert_eq!(names[17], "l3");
        assert!((p[0] - (g.r_m - g.big_r_m)).abs() < 1e-16);
        assert!((p[2] + g.e_m).abs() < 1e-16);
        assert_eq!((p[3], p[4]), (0.0, 0.0));
        assert_eq!(p[5], g.l_m);
        assert_eq!(p[11], g.l_m);
    }

    /// Checks each column of `an` against `fd`: |fd − an| < 1e-6 |an|.
    fn assert_columns_close<const C: usize>(
        an: &SMatrix<f64, 3, C>,
        fd: &SMatrix<f64, 3, C>,
        what: &str,
    ) {
        for c in 0..C {
            let a = an.column(c);
            let err = (fd.column(c) - a).norm();
            assert!(a.norm() > 0.0, "{what} column {c} is zero");
            assert!(
                err < 1e-6 * a.norm(),
                "{what} column {c}: relative error {:e}",
                err / a.norm()
            );
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let h = 1e-7;
        for make in GEOMETRIES {
            let g = make();
            for robot in [AsBuilt::nominal(&g), perturbed(&g)] {
                for p in test_points(&g) {
                    let q = robot.ik(&p).unwrap();
                    let j = robot.jacobian(&q).unwrap();
                    let fd = Matrix3::from_fn(|r, c| {
                        let mut dq = Vector3::zeros();
                        dq[c] = h;
                        let plus = robot.fk(&(q + dq)).unwrap();
                        let minus = robot.fk(&(q - dq)).unwrap();
                        (plus[r] - minus[r]) / (2.0 * h)
                    });
                    assert_columns_close(&j, &fd, "dP/dq");
                }
            }
        }
    }

    #[test]
    fn param_jacobian_matches_central_differences() {
        for make in GEOMETRIES {
            let g = make();
            let robot = perturbed(&g);
            let theta = robot.params();
            // Off-axis points, so that no column vanishes by symmetry.
            for p in test_points(&g).into_iter().skip(7) {
                let q = robot.ik(&p).unwrap();
                let jac = robot.param_jacobian(&q).unwrap();
                let mut fd = SMatrix::<f64, 3, N_PARAMS>::zeros();
                for k in 0..N_PARAMS {
                    let h = if k % PER_LIMB == 3 || k % PER_LIMB == 4 {
                        1e-6
                    } else {
                        1e-7
                    };
                    let mut plus = theta;
                    plus[k] += h;
                    let mut minus = theta;
                    minus[k] -= h;
                    let pp = AsBuilt::from_params(&plus, robot.stroke_m).fk(&q).unwrap();
                    let pm = AsBuilt::from_params(&minus, robot.stroke_m).fk(&q).unwrap();
                    fd.set_column(k, &((pp - pm) / (2.0 * h)));
                }
                assert_columns_close(&jac, &fd, "dP/dparams");
            }
        }
    }

    #[test]
    fn unreachable_point_is_out_of_reach() {
        let g = HandheldGeometry::paper_optimum();
        let h = g.home_point(0.0125);
        for robot in [AsBuilt::nominal(&g), perturbed(&g)] {
            // 10 cm along +x: limb 1 (on +x) is the first that cannot span it.
            assert_eq!(
                robot.ik(&(h + Vector3::new(0.1, 0.0, 0.0))),
                Err(KinematicsError::LimbOutOfReach { limb: 0 })
            );
            // 4 cm away from limb 2 (at α = 120°): only limb 2 is out of reach (58 mm > 53 mm).
            let a = alpha(1);
            let away = h - Vector3::new(a.cos(), a.sin(), 0.0) * 0.04;
            assert_eq!(
                robot.ik(&away),
                Err(KinematicsError::LimbOutOfReach { limb: 1 })
            );
            assert_eq!(
                robot.ik(&Vector3::new(f64::NAN, 0.0, 0.1)),
                Err(KinematicsError::LimbOutOfReach { limb: 0 })
            );
        }
    }

    #[test]
    fn fk_without_assembly_is_an_error() {
        let g = HandheldGeometry::paper_optimum();
        let robot = perturbed(&g);
        // Sliders 20 cm apart: the three spheres of radius ~5 cm cannot meet.
        let r = robot.fk(&Vector3::new(0.0, 0.2, 0.0));
        assert!(
            matches!(
                r,
                Err(KinematicsError::NoIntersection) | Err(KinematicsError::Singular)
            ),
            "{r:?}"
        );
        assert!(robot.fk(&Vector3::new(f64::NAN, 0.0, 0.0)).is_err());
        assert!(robot.jacobian(&Vector3::new(0.0, 0.2, 0.0)).is_err());
        assert!(robot.param_jacobian(&Vector3::new(0.0, 0.2, 0.0)).is_err());
    }
}
