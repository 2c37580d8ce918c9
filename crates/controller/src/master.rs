//! Kinematics of the master manipulator M (docs/references.md §5): an 8-joint serial force-feedback arm with
//! mechanical position/orientation decoupling.
//!
//! * Position part: active joints J1, J2, J3 and a passive J4 made by a double parallelogram,
//!   θ4 = −θ2 − θ3, which keeps the wrist base level.
//! * Orientation part: J5, J6, J7, a spherical wrist whose axes meet at the wrist point P (the
//!   common origin of frames 5, 6 and 7).
//! * J8 (the gripper) carries no kinematics and is not modelled here.
//!
//! Conventions: SI units (metres, radians); modified (Craig) Denavit–Hartenberg parameters of
//! the paper's Table 1, `T_{i−1,i} = RotX(α_{i−1})·TransX(a_{i−1})·RotZ(θ_i)·TransZ(d_i)`; the six
//! active joints are ordered (θ1, θ2, θ3, θ5, θ6, θ7) everywhere ([`ActiveJoints`]).
//!
//! Derivations used below (checked by the tests of this module):
//!
//! * Position (eq. 3): with ρ = a4 + a3·c23 + a2·c2,
//!   `p = (c1·ρ, s1·ρ, a3·s23 − d5 + a2·s2)`. The wrist base (frame 4) has the constant
//!   orientation `R_0^4 = Rz(θ1)·Rx(90°)` because θ2 + θ3 + θ4 = 0.
//! * Orientation: `R_4^7 = Rx(90°)Rz(θ5)Rx(−90°)Rz(θ6)Rx(90°)Rz(θ7)`. Since
//!   `Rx(90°)Rz(θ)Rx(−90°) = Ry(−θ)`, this is `R_4^7 = Ry(−θ5)·Rz(θ6)·Ry(−θ7)·Rx(90°)`, i.e.
//!   `R_4^7·Rx(−90°) = Ry(−θ5)·Rz(θ6)·Ry(−θ7)`: a Y-Z-Y Euler decomposition. With θ6 ∈ [0°, 180°]
//!   (sin θ6 ≥ 0) the decomposition is unique away from θ6 ∈ {0, π}. The orientation depends on
//!   θ1, θ5, θ6, θ7 only.
//! * Jacobian at P: the wrist joints do not move P, the passive joint cancels the angular
//!   velocity of θ2 and θ3, so `J = [[Jp, 0], [z1 0 0, z5 z6 z7]]` (block lower triangular).
//!   `Jp` equals the analytic derivative of eq. 3 ([`jacobian_position`]).
//! * d5 only adds the constant −d5 to p_z: neither the Jacobian at P nor any index built from it
//!   depends on d5 (see [`DEFAULT_D5_M`]).
//!
//! **About the paper's eq. 16.** The printed Jacobian (eq. 13–16) is to be checked against
//! finite differences (docs/references.md §5). The printed entries of eq. 16 are not available
//! to the bench (the references do not reproduce them), so they cannot be compared. What the
//! tests check instead is
//! the Jacobian derived here from eq. 3 and from the D-H chain: [`jacobian_position`] and
//! [`jacobian`] against central finite differences of [`fk`] (position, and for the angular part
//! ω = log(R(q+h)·R(q−h)ᵀ)/2h), and against each other.

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Offset d5 (metres) used when the paper gives none (docs/references.md §5: "d5 is not given").
///
/// The value 0 is a documented choice, not a paper figure. It is immaterial for everything
/// the bench computes from the Jacobian: d5 enters the forward kinematics only as the constant
/// −d5 in p_z (eq. 3), so the Jacobian at the wrist point P, the condition number κ and all the
/// dexterity indices are independent of d5 (proved by a test). It only shifts the workspace
/// vertically.
pub const DEFAULT_D5_M: f64 = 0.0;

/// Link lengths of M (metres): `a2`, `a3`, `a4` of Table 1 and the offset `d5`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MasterGeometry {
    /// Upper-arm length a2 (J2 → J3), metres.
    pub a2_m: f64,
    /// Forearm length a3 (J3 → J4), metres.
    pub a3_m: f64,
    /// Wrist-base offset a4 (J4 → wrist point, along the level wrist base), metres.
    pub a4_m: f64,
    /// Offset d5 along the axis of J5, metres (not given by the paper; see [`DEFAULT_D5_M`]).
    pub d5_m: f64,
}

impl MasterGeometry {
    /// A geometry from link lengths in millimetres, with `d5 = DEFAULT_D5_M`.
    pub fn from_mm(a2_mm: f64, a3_mm: f64, a4_mm: f64) -> Self {
        Self {
            a2_m: a2_mm * 1e-3,
            a3_m: a3_mm * 1e-3,
            a4_m: a4_mm * 1e-3,
            d5_m: DEFAULT_D5_M,
        }
    }

    /// The paper's initial design: the mid-points of the search box, a2 = 250, a3 = 175,
    /// a4 = 100 mm.
    pub fn paper_initial() -> Self {
        Self::from_mm(250.0, 175.0, 100.0)
    }

    /// The paper's optimum: a2 = 266.08, a3 = 151.69, a4 = 92.02 mm.
    pub fn paper_optimum() -> Self {
        Self::from_mm(266.08, 151.69, 92.02)
    }

    /// Characteristic length L_c = a2 + a3 + a4 (metres), used to make the 6×6 Jacobian
    /// dimensionless.
    pub fn characteristic_length_m(&self) -> f64 {
        self.a2_m + self.a3_m + self.a4_m
    }
}

/// The six active joint angles (θ1, θ2, θ3, θ5, θ6, θ7), radians. θ4 = −θ2 − θ3 is passive.
pub type ActiveJoints = [f64; 6];

/// A closed joint interval `[min, max]`, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointRange {
    /// Lower limit, radians.
    pub min: f64,
    /// Upper limit, radians.
    pub max: f64,
}

impl JointRange {
    const fn deg(min: f64, max: f64) -> Self {
        Self {
            min: min * (PI / 180.0),
            max: max * (PI / 180.0),
        }
    }

    /// `true` when `min ≤ x ≤ max`.
    pub fn contains(&self, x: f64) -> bool {
        self.min <= x && x <= self.max
    }

    /// The range widened by `margin` (radians) at both ends.
    pub fn widened(&self, margin: f64) -> JointRange {
        JointRange {
            min: self.min - margin,
            max: self.max + margin,
        }
    }

    /// Width `max − min`, radians.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }

    /// The point `min + u·(max − min)` (u ∈ [0, 1] maps onto the range).
    pub fn lerp(&self, u: f64) -> f64 {
        self.min + u * (self.max - self.min)
    }
}

/// Joint ranges of Table 1 for the active joints, in the order (θ1, θ2, θ3, θ5, θ6, θ7):
/// θ1 −80…80°, θ2 −120…−30°, θ3 45…135°, θ5 −90…90°, θ6 0…180°, θ7 −90…90°.
/// θ4 = −θ2 − θ3 is passive and has no range of its own.
pub const JOINT_RANGES: [JointRange; 6] = [
    JointRange::deg(-80.0, 80.0),
    JointRange::deg(-120.0, -30.0),
    JointRange::deg(45.0, 135.0),
    JointRange::deg(-90.0, 90.0),
    JointRange::deg(0.0, 180.0),
    JointRange::deg(-90.0, 90.0),
];

/// Names of the active joints, in the order of [`ActiveJoints`].
pub const JOINT_NAMES: [&str; 6] = ["theta1", "theta2", "theta3", "theta5", "theta6", "theta7"];

/// Tolerance (radians) by which an IK solution may leave a range and still be accepted (it is
/// then clamped onto the range). Covers rounding at the limits.
pub const RANGE_TOLERANCE_RAD: f64 = 1e-9;

/// `true` when every active joint lies within [`JOINT_RANGES`].
pub fn within_ranges(q: &ActiveJoints) -> bool {
    q.iter()
        .zip(JOINT_RANGES.iter())
        .all(|(x, r)| r.contains(*x))
}

/// The passive joint angle θ4 = −θ2 − θ3 (double parallelogram).
pub fn passive_theta4(q: &ActiveJoints) -> f64 {
    -q[1] - q[2]
}

/// Why the closed-form inverse kinematics found no solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MasterIkError {
    /// The target contains NaN or an infinite value.
    NonFinite,
    /// The wrist point is out of reach of the two-link arm a2, a3 (|cos θ3| > 1).
    Unreachable {
        /// The value of cos θ3 the target requires.
        cos_theta3: f64,
    },
    /// Every solution branch puts at least one joint outside its range; the reported joint is
    /// the first violated one of the principal branch.
    OutOfRange {
        /// Index into [`ActiveJoints`] / [`JOINT_NAMES`].
        joint: usize,
        /// The joint value the principal branch requires, radians.
        value_rad: f64,
    },
}

impl std::fmt::Display for MasterIkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NonFinite => write!(f, "master IK: target is not finite"),
            Self::Unreachable { cos_theta3 } => write!(
                f,
                "master IK: wrist point out of reach (cos theta3 = {cos_theta3})"
            ),
            Self::OutOfRange { joint, value_rad } => {
                let r = JOINT_RANGES[*joint];
                write!(
                    f,
                    "master IK: {} = {:.4} deg outside [{:.1}, {:.1}] deg",
                    JOINT_NAMES[*joint],
                    value_rad.to_degrees(),
                    r.min.to_degrees(),
                    r.max.to_degrees()
                )
            }
        }
    }
}

impl std::error::Error for MasterIkError {}

/// One modified D-H transform `RotX(α)·TransX(a)·RotZ(θ)·TransZ(d)`.
fn dh(alpha: f64, a: f64, theta: f64, d: f64) -> Isometry3<f64> {
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha);
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
    // RotX(α)·TransX(a) = (t = Rx·(a,0,0), Rx); then ·RotZ(θ)·TransZ(d).
    let rot = rx * rz;
    let t = rx * Vector3::new(a, 0.0, 0.0) + rot * Vector3::new(0.0, 0.0, d);
    Isometry3::from_parts(Translation3::from(t), rot)
}

/// All D-H frames of M in base coordinates: index 0 is the base frame (identity), index i the
/// frame of joint i (1..=7). Frames 5, 6, 7 share their origin, the wrist point P.
pub fn dh_frames(geom: &MasterGeometry, q: &ActiveJoints) -> [Isometry3<f64>; 8] {
    let [t1, t2, t3, t5, t6, t7] = *q;
    let t4 = -t2 - t3;
    let links = [
        dh(0.0, 0.0, t1, 0.0),
        dh(FRAC_PI_2, 0.0, t2, 0.0),
        dh(0.0, geom.a2_m, t3, 0.0),
        dh(0.0, geom.a3_m, t4, 0.0),
        dh(FRAC_PI_2, geom.a4_m, t5, geom.d5_m),
        dh(-FRAC_PI_2, 0.0, t6, 0.0),
        dh(FRAC_PI_2, 0.0, t7, 0.0),
    ];
    let mut frames = [Isometry3::identity(); 8];
    for (i, link) in links.iter().enumerate() {
        frames[i + 1] = frames[i] * link;
    }
    frames
}

/// Forward kinematics: the pose of frame 7 (origin at the wrist point P) in the base frame.
pub fn fk(geom: &MasterGeometry, q: &ActiveJoints) -> Isometry3<f64> {
    dh_frames(geom, q)[7]
}

/// Closed-form position of the wrist point P (eq. 3):
/// `p = (c1·ρ, s1·ρ, a3·s23 − d5 + a2·s2)` with `ρ = a4 + a3·c23 + a2·c2`.
pub fn fk_position(geom: &MasterGeometry, theta1: f64, theta2: f64, theta3: f64) -> Vector3<f64> {
    let (s1, c1) = theta1.sin_cos();
    let (s2, c2) = theta2.sin_cos();
    let (s23, c23) = (theta2 + theta3).sin_cos();
    let rho = geom.a4_m + geom.a3_m * c23 + geom.a2_m * c2;
    Vector3::new(
        c1 * rho,
        s1 * rho,
        geom.a3_m * s23 - geom.d5_m + geom.a2_m * s2,
    )
}

/// Clamp `x` onto range `r` if it lies within [`RANGE_TOLERANCE_RAD`] of it.
fn snap(x: f64, r: &JointRange) -> Option<f64> {
    if x >= r.min - RANGE_TOLERANCE_RAD && x <= r.max + RANGE_TOLERANCE_RAD {
        Some(x.clamp(r.min, r.max))
    } else {
        None
    }
}

/// Closed-form position IK: (θ1, θ2, θ3) placing the wrist point at `p` (metres, base frame).
///
/// θ1 = atan2(p_y, p_x) (or the branch with ρ < 0, θ1 + π), then the planar two-link problem
/// `(ρ − a4, p_z + d5) = a2·(c2, s2) + a3·(c23, s23)` with both elbow signs of θ3. The first
/// branch (in the order ρ > 0 / θ3 > 0, ρ > 0 / θ3 < 0, ρ < 0 / θ3 > 0, ρ < 0 / θ3 < 0) whose
/// joints all lie in [`JOINT_RANGES`] is returned. Over these ranges (θ3 ∈ [45°, 135°]) the
/// solution is unique whenever it exists. On the J1 axis (ρ = 0) θ1 is arbitrary and 0 is chosen.
pub fn ik_position(geom: &MasterGeometry, p: &Vector3<f64>) -> Result<[f64; 3], MasterIkError> {
    if !(p.iter().all(|v| v.is_finite())) {
        return Err(MasterIkError::NonFinite);
    }
    let r = p.x.hypot(p.y);
    let theta1_pos = if r > 0.0 { p.y.atan2(p.x) } else { 0.0 };
    let theta1_neg = if r > 0.0 { (-p.y).atan2(-p.x) } else { 0.0 };
    let w = p.z + geom.d5_m;
    let (a2, a3) = (geom.a2_m, geom.a3_m);
    let mut first_err: Option<MasterIkError> = None;
    for (rho, t1) in [(r, theta1_pos), (-r, theta1_neg)] {
        let u = rho - geom.a4_m;
        let mut c3 = (u * u + w * w - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
        if !(-1.0 - 1e-12..=1.0 + 1e-12).contains(&c3) {
            first_err.get_or_insert(MasterIkError::Unreachable { cos_theta3: c3 });
            continue;
        }
        c3 = c3.clamp(-1.0, 1.0);
        let t3_abs = c3.acos();
        for t3 in [t3_abs, -t3_abs] {
            let s3 = t3.sin();
            let t2 = w.atan2(u) - (a3 * s3).atan2(a2 + a3 * c3);
            // Wrap θ2 into (−π, π].
            let t2 = (t2 + PI).rem_euclid(2.0 * PI) - PI;
            let cand = [t1, t2, t3];
            let mut out = [0.0; 3];
            let mut bad = None;
            for (j, (o, x)) in out.iter_mut().zip(cand).enumerate() {
                match snap(x, &JOINT_RANGES[j]) {
                    Some(v) => *o = v,
                    None => {
                        bad = Some(j);
                        break;
                    }
                }
            }
            match bad {
                None => return Ok(out),
                Some(j) => {
                    first_err.get_or_insert(MasterIkError::OutOfRange {
                        joint: j,
                        value_rad: cand[j],
                    });
                }
            }
        }
    }
    Err(first_err.unwrap_or(MasterIkError::NonFinite))
}

/// Threshold on sin θ6 below which the wrist is treated as singular (θ6 ∈ {0, π}).
const WRIST_SINGULAR_SIN: f64 = 1e-12;

/// Closed-form IK of the whole arm: active joints giving frame 7 the pose `pose`.
///
/// Position by [`ik_position`]; orientation from `M = R_4^7·Rx(−90°) = Ry(−θ5)·Rz(θ6)·Ry(−θ7)`
/// with `R_4^7 = (Rz(θ1)·Rx(90°))ᵀ·R`. Writing `M = Ry(a)·Rz(b)·Ry(c)`:
/// `M11 = cos b`, `(M10, M12) = sin b·(cos c, sin c)`, `(M21, −M01) = sin b·(sin a, cos a)`, so
/// `θ6 = b = atan2(√(M10² + M12²), M11) ∈ [0, π]` (the range of θ6 selects the branch
/// sin b ≥ 0), `θ7 = −atan2(M12, M10)`, `θ5 = −atan2(M21, −M01)`. At the wrist singularity
/// (sin θ6 = 0) only θ5 + θ7 (θ6 = 0) or θ5 − θ7 (θ6 = π) is determined; it is split equally,
/// which keeps both inside ±90°.
pub fn ik(geom: &MasterGeometry, pose: &Isometry3<f64>) -> Result<ActiveJoints, MasterIkError> {
    let r = pose.rotation.to_rotation_matrix();
    if !(r.matrix().iter().all(|v| v.is_finite())) {
        return Err(MasterIkError::NonFinite);
    }
    let [t1, t2, t3] = ik_position(geom, &pose.translation.vector)?;
    let r04 = Rotation3::from_axis_angle(&Vector3::z_axis(), t1)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2);
    let rx_m90 = Rotation3::from_axis_angle(&Vector3::x_axis(), -FRAC_PI_2);
    let m = (r04.inverse() * r * rx_m90).into_inner();
    let sb = m[(1, 0)].hypot(m[(1, 2)]);
    let b = sb.atan2(m[(1, 1)]);
    let (a, c) = if sb > WRIST_SINGULAR_SIN {
        (m[(2, 1)].atan2(-m[(0, 1)]), m[(1, 2)].atan2(m[(1, 0)]))
    } else if m[(1, 1)] > 0.0 {
        // M = Ry(a + c).
        let sum = m[(0, 2)].atan2(m[(0, 0)]);
        (0.5 * sum, 0.5 * sum)
    } else {
        // M = Ry(a)·Rz(π)·Ry(c) = Ry(a − c)·Rz(π).
        let diff = m[(0, 2)].atan2(m[(2, 2)]);
        (0.5 * diff, -0.5 * diff)
    };
    let cand = [-a, b, -c];
    let mut q = [t1, t2, t3, 0.0, 0.0, 0.0];
    for (k, x) in cand.into_iter().enumerate() {
        let j = 3 + k;
        q[j] = snap(x, &JOINT_RANGES[j]).ok_or(MasterIkError::OutOfRange {
            joint: j,
            value_rad: x,
        })?;
    }
    Ok(q)
}

/// Geometric Jacobian at the wrist point P over the six active joints (θ1, θ2, θ3, θ5, θ6, θ7):
/// rows 0–2 the linear velocity of P (m/s per rad/s), rows 3–5 the angular velocity of frame 7,
/// both in base coordinates. The passive θ4 = −θ2 − θ3 is folded into the θ2 and θ3 columns
/// (column_i = J_i − J_4 for i = 2, 3), which cancels their angular part. Built from the D-H
/// chain ([`dh_frames`]); independent of d5 and of θ7.
pub fn jacobian(geom: &MasterGeometry, q: &ActiveJoints) -> Matrix6<f64> {
    let f = dh_frames(geom, q);
    let p = f[7].translation.vector;
    let axis = |i: usize| f[i].rotation * Vector3::z();
    let origin = |i: usize| f[i].translation.vector;
    let lin = |i: usize| axis(i).cross(&(p - origin(i)));
    let v4 = lin(4);
    let w4 = axis(4);
    let cols: [(Vector3<f64>, Vector3<f64>); 6] = [
        (lin(1), axis(1)),
        (lin(2) - v4, axis(2) - w4),
        (lin(3) - v4, axis(3) - w4),
        (lin(5), axis(5)),
        (lin(6), axis(6)),
        (lin(7), axis(7)),
    ];
    let mut j = Matrix6::zeros();
    for (c, (v, w)) in cols.iter().enumerate() {
        j.fixed_view_mut::<3, 1>(0, c).copy_from(v);
        j.fixed_view_mut::<3, 1>(3, c).copy_from(w);
    }
    j
}

/// Analytic position Jacobian ∂p/∂(θ1, θ2, θ3) of eq. 3 (metres per radian); equals the
/// top-left 3×3 block of [`jacobian`].
pub fn jacobian_position(
    geom: &MasterGeometry,
    theta1: f64,
    theta2: f64,
    theta3: f64,
) -> Matrix3<f64> {
    let (s1, c1) = theta1.sin_cos();
    let (s2, c2) = theta2.sin_cos();
    let (s23, c23) = (theta2 + theta3).sin_cos();
    let (a2, a3) = (geom.a2_m, geom.a3_m);
    let rho = geom.a4_m + a3 * c23 + a2 * c2;
    let drho2 = -a3 * s23 - a2 * s2;
    let drho3 = -a3 * s23;
    let dz2 = a3 * c23 + a2 * c2;
    let dz3 = a3 * c23;
    Matrix3::new(
        -s1 * rho,
        c1 * drho2,
        c1 * drho3,
        c1 * rho,
        s1 * drho2,
        s1 * drho3,
        0.0,
        dz2,
        dz3,
    )
}

/// Relative threshold below which the smallest singular value counts as zero: κ is reported as
/// +∞ when `σ_min ≤ SINGULAR_REL_TOL · σ_max` (below that, rounding dominates σ_min anyway).
pub const SINGULAR_REL_TOL: f64 = 8.0 * f64::EPSILON;

/// Eigenvalues of a real symmetric 3×3 matrix `a` (only its upper triangle is read), in
/// descending order, in closed form: [`symmetric_eigenvalues_3_with_invariants`] with the
/// second invariant and the determinant computed from the entries.
pub fn symmetric_eigenvalues_3(a: &Matrix3<f64>) -> [f64; 3] {
    let (a00, a11, a22) = (a[(0, 0)], a[(1, 1)], a[(2, 2)]);
    let (a01, a02, a12) = (a[(0, 1)], a[(0, 2)], a[(1, 2)]);
    let e2 = a00 * a11 - a01 * a01 + a00 * a22 - a02 * a02 + a11 * a22 - a12 * a12;
    let det = a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02)
        + a02 * (a01 * a12 - a11 * a02);
    symmetric_eigenvalues_3_with_invariants(a, e2, det)
}

/// Eigenvalues of a real symmetric 3×3 matrix `a` (upper triangle read), descending, given
/// also its second invariant `e2` (sum of the principal 2×2 minors) and determinant `det`,
/// which the caller may know more accurately than the entries would give them.
///
/// The largest eigenvalue comes from the trigonometric solution of the characteristic cubic
/// (Smith 1961), evaluated on the shifted matrix `(a − q·I)/p`; the other two from the
/// quadratic `λ² − Sλ + P = 0` with `P = det/λmax`, `S = (e2 − P)/λmax`, in the
/// cancellation-free form, so that a small eigenvalue keeps its relative accuracy when `e2` and
/// `det` are accurate. Accuracy: about 1e-15 relative to the largest eigenvalue, except when the
/// two largest nearly coincide, where the closed form degrades to about 1e-8 (an intrinsic
/// property of solving the cubic; irrelevant for the dexterity indices).
pub fn symmetric_eigenvalues_3_with_invariants(a: &Matrix3<f64>, e2: f64, det: f64) -> [f64; 3] {
    let (a00, a11, a22) = (a[(0, 0)], a[(1, 1)], a[(2, 2)]);
    let (a01, a02, a12) = (a[(0, 1)], a[(0, 2)], a[(1, 2)]);
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let (b00, b11, b22) = (a00 - q, a11 - q, a22 - q);
    let p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0;
    let lmax = if p2 == 0.0 {
        q
    } else {
        let p = p2.sqrt();
        // det(B)/2 with B = (a − qI)/p.
        let det_b = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
            + a02 * (a01 * a12 - b11 * a02);
        let r = (det_b / (2.0 * p2 * p)).clamp(-1.0, 1.0);
        q + 2.0 * p * (r.acos() / 3.0).cos()
    };
    if lmax.is_nan() || lmax <= 0.0 {
        // Not positive semi-definite with a positive top eigenvalue: fall back to the plain
        // trigonometric values.
        return trig_all(q, p2, a, lmax);
    }
    let prod = det / lmax;
    let sum = (e2 - prod) / lmax;
    let disc = (sum * sum - 4.0 * prod).max(0.0).sqrt();
    let big = 0.5 * (sum + disc);
    let small = if big > 0.0 { prod / big } else { 0.0 };
    [lmax, big, small]
}

/// All three eigenvalues by the plain trigonometric method (used when λmax ≤ 0).
fn trig_all(q: f64, p2: f64, a: &Matrix3<f64>, lmax: f64) -> [f64; 3] {
    if p2 == 0.0 {
        return [q, q, q];
    }
    let p = p2.sqrt();
    let b = (a - Matrix3::identity() * q) / p;
    let r = (0.5 * b.determinant()).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let lmin = q + 2.0 * p * (phi + 2.0 * PI / 3.0).cos();
    [lmax, 3.0 * q - lmax - lmin, lmin]
}

/// Condition number κ = σ_max/σ_min of a 3×3 matrix, fast and allocation-free: the eigenvalues
/// of the symmetric JᵀJ in closed form ([`symmetric_eigenvalues_3_with_invariants`]; the
/// invariants of JᵀJ are computed from J itself, e2 = ‖adj J‖²_F and det = (det J)², which
/// keeps σ_min accurate), then κ = √(λmax/λmin).
/// Returns +∞ at a singularity (see [`SINGULAR_REL_TOL`]) and NaN for a non-finite input.
pub fn condition_number_3(j: &Matrix3<f64>) -> f64 {
    if !j.iter().all(|v| v.is_finite()) {
        return f64::NAN;
    }
    let e2 = minors_norm_squared(j);
    let det = j.determinant();
    let jtj = j.transpose() * j;
    let [lmax, _, lmin] = symmetric_eigenvalues_3_with_invariants(&jtj, e2, det * det);
    kappa_from_eigen(lmax, lmin)
}

/// Sum of the squares of all 2×2 minors of `m` (= ‖adj m‖²_F = e2(mᵀm) by Cauchy–Binet).
fn minors_norm_squared(m: &Matrix3<f64>) -> f64 {
    let mut acc = 0.0;
    for (r0, r1) in [(0, 1), (0, 2), (1, 2)] {
        for (c0, c1) in [(0, 1), (0, 2), (1, 2)] {
            let minor = m[(r0, c0)] * m[(r1, c1)] - m[(r0, c1)] * m[(r1, c0)];
            acc += minor * minor;
        }
    }
    acc
}

/// κ = √(λmax/λmin) from the extreme eigenvalues of JᵀJ; +∞ at a singularity.
pub fn kappa_from_eigen(lmax: f64, lmin: f64) -> f64 {
    // Written so that NaN also yields +∞.
    if lmax.is_nan() || lmax <= 0.0 || lmin.is_nan() {
        return f64::INFINITY;
    }
    if lmin <= SINGULAR_REL_TOL * SINGULAR_REL_TOL * lmax {
        return f64::INFINITY;
    }
    (lmax / lmin).sqrt()
}

/// Condition number κ = σ_max/σ_min of a 6×6 matrix by nalgebra's SVD. +∞ at a singularity
/// (see [`SINGULAR_REL_TOL`]), NaN for a non-finite input.
pub fn condition_number_6(j: &Matrix6<f64>) -> f64 {
    if !j.iter().all(|v| v.is_finite()) {
        return f64::NAN;
    }
    let sv = j.svd(false, false).singular_values;
    let smax = sv.max();
    let smin = sv.min();
    if smax.is_nan() || smax <= 0.0 || smin.is_nan() || smin <= SINGULAR_REL_TOL * smax {
        return f64::INFINITY;
    }
    smax / smin
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_rng::Rng;

    impl Rng {
        fn joints(&mut self) -> ActiveJoints {
            let mut q = [0.0; 6];
            for (x, r) in q.iter_mut().zip(JOINT_RANGES.iter()) {
                *x = r.lerp(self.next_f64());
            }
            q
        }
    }

    /// Accurate rotation logarithm (rotation vector), also for tiny angles: the axis from the
    /// antisymmetric part, the angle by atan2 (nalgebra's acos-based angle loses ~1e-8).
    fn log(r: &Rotation3<f64>) -> Vector3<f64> {
        let m = r.matrix();
        let v = 0.5
            * Vector3::new(
                m[(2, 1)] - m[(1, 2)],
                m[(0, 2)] - m[(2, 0)],
                m[(1, 0)] - m[(0, 1)],
            );
        let s = v.norm();
        if s == 0.0 {
            return v;
        }
        v * (s.atan2(0.5 * (m.trace() - 1.0)) / s)
    }

    /// Angle between two orientations, accurate near zero.
    fn dist(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
        log(&(a.inverse() * b).to_rotation_matrix()).norm()
    }

    fn geoms() -> [MasterGeometry; 3] {
        let mut g = MasterGeometry::paper_optimum();
        g.d5_m = 0.037;
        [
            MasterGeometry::paper_initial(),
            g,
            MasterGeometry::from_mm(300.0, 150.0, 90.0),
        ]
    }

    #[test]
    fn table1_ranges_in_radians() {
        assert!((JOINT_RANGES[0].max - 80f64.to_radians()).abs() < 1e-15);
        assert!((JOINT_RANGES[1].min + 120f64.to_radians()).abs() < 1e-15);
        assert!((JOINT_RANGES[4].max - PI).abs() < 1e-15);
        assert!(within_ranges(&[0.0, -1.0, 1.0, 0.0, 1.0, 0.0]));
        assert!(!within_ranges(&[0.0, 0.0, 1.0, 0.0, 1.0, 0.0]));
    }

    #[test]
    fn closed_form_position_equals_dh_chain() {
        let mut rng = Rng(0x1234_5678);
        for g in geoms() {
            for _ in 0..2000 {
                let mut q = rng.joints();
                // Also outside the ranges: eq. 3 is an identity.
                q[1] += 2.0 * (rng.next_f64() - 0.5);
                let p = fk_position(&g, q[0], q[1], q[2]);
                let f = dh_frames(&g, &q);
                for frame in &f[5..8] {
                    assert!((frame.translation.vector - p).norm() < 1e-14);
                }
                assert_eq!(f[0], Isometry3::identity());
            }
        }
    }

    #[test]
    fn wrist_base_is_level() {
        let g = MasterGeometry::paper_initial();
        let mut rng = Rng(7);
        for _ in 0..200 {
            let q = rng.joints();
            let f = dh_frames(&g, &q);
            let r04 = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[0])
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2);
            assert!(dist(&f[4].rotation, &r04) < 1e-14);
        }
    }

    #[test]
    fn yzy_decomposition_of_the_wrist() {
        let mut rng = Rng(99);
        for _ in 0..200 {
            let (t5, t6, t7) = (
                rng.next_f64() * 6.0,
                rng.next_f64() * 6.0,
                rng.next_f64() * 6.0,
            );
            let rx = |a: f64| Rotation3::from_axis_angle(&Vector3::x_axis(), a);
            let ry = |a: f64| Rotation3::from_axis_angle(&Vector3::y_axis(), a);
            let rz = |a: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), a);
            let r47 = rx(FRAC_PI_2) * rz(t5) * rx(-FRAC_PI_2) * rz(t6) * rx(FRAC_PI_2) * rz(t7);
            let yzy = ry(-t5) * rz(t6) * ry(-t7);
            assert!(log(&((r47 * rx(-FRAC_PI_2)).inverse() * yzy)).norm() < 1e-14);
        }
    }

    #[test]
    fn fk_ik_round_trip() {
        let mut rng = Rng(0xDEAD_BEEF);
        for g in geoms() {
            for _ in 0..20_000 {
                let q = rng.joints();
                let pose = fk(&g, &q);
                let qs = ik(&g, &pose).expect("in-range configuration must be solvable");
                assert!(within_ranges(&qs));
                let back = fk(&g, &qs);
                let dp = (back.translation.vector - pose.translation.vector).norm();
                assert!(dp < 1e-12, "position error {dp}");
                assert!(dist(&back.rotation, &pose.rotation) < 1e-12);
                // Away from the wrist singularity the joints themselves come back.
                if q[4].sin() > 1e-3 {
                    for k in 0..6 {
                        assert!((qs[k] - q[k]).abs() < 1e-8, "joint {k}: {qs:?} vs {q:?}");
                    }
                }
                let qp = ik_position(&g, &pose.translation.vector).unwrap();
                for k in 0..3 {
                    assert!((qp[k] - q[k]).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn ik_at_wrist_singularity_and_limits() {
        let g = MasterGeometry::paper_initial();
        for q in [
            [0.3, -1.0, 1.2, 0.4, 0.0, -0.2],
            [0.3, -1.0, 1.2, 0.4, PI, -0.2],
            [
                -80f64.to_radians(),
                -120f64.to_radians(),
                135f64.to_radians(),
                0.0,
                1.0,
                0.0,
            ],
            [
                80f64.to_radians(),
                -30f64.to_radians(),
                45f64.to_radians(),
                1.5,
                2.0,
                -1.5,
            ],
        ] {
            let pose = fk(&g, &q);
            let qs = ik(&g, &pose).unwrap();
            let back = fk(&g, &qs);
            assert!((back.translation.vector - pose.translation.vector).norm() < 1e-12);
            assert!(dist(&back.rotation, &pose.rotation) < 1e-12);
        }
    }

    #[test]
    fn ik_errors() {
        let g = MasterGeometry::paper_initial();
        let far = Isometry3::translation(2.0, 0.0, 0.0);
        assert!(matches!(
            ik(&g, &far),
            Err(MasterIkError::Unreachable { .. })
        ));
        // Behind the base: θ1 would be 180°.
        let q = [0.0, -1.0, 1.2, 0.0, 1.0, 0.0];
        let p = fk_position(&g, q[0], q[1], q[2]);
        let behind = Vector3::new(-p.x, 0.3 * p.x, p.z);
        let e = ik_position(&g, &behind).unwrap_err();
        assert!(
            matches!(e, MasterIkError::OutOfRange { joint: 0, .. }),
            "{e}"
        );
        // θ2 outside its range (arm straight up).
        let up = fk_position(&g, 0.0, -0.1, 1.0);
        assert!(matches!(
            ik_position(&g, &up),
            Err(MasterIkError::OutOfRange { .. })
        ));
        // Orientation out of range: θ5 = 120°.
        let mut q = [0.0, -1.0, 1.2, 0.0, 1.0, 0.0];
        q[3] = 120f64.to_radians();
        let e = ik(&g, &fk(&g, &q)).unwrap_err();
        assert!(matches!(e, MasterIkError::OutOfRange { .. }), "{e}");
        assert!(!e.to_string().is_empty());
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
        assert_eq!(ik(&g, &nan), Err(MasterIkError::NonFinite));
    }

    #[test]
    fn orientation_depends_only_on_theta1_5_6_7() {
        let mut rng = Rng(42);
        for g in geoms() {
            for _ in 0..500 {
                let q = rng.joints();
                let mut q2 = rng.joints();
                q2[0] = q[0];
                q2[3] = q[3];
                q2[4] = q[4];
                q2[5] = q[5];
                let mut g2 = g;
                g2.a2_m *= 1.3;
                g2.d5_m += 0.05;
                let r1 = fk(&g, &q).rotation;
                let r2 = fk(&g2, &q2).rotation;
                assert!(dist(&r1, &r2) < 1e-14);
            }
        }
    }

    fn rot(g: &MasterGeometry, q: &ActiveJoints) -> Rotation3<f64> {
        fk(g, q).rotation.to_rotation_matrix()
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let h = 1e-6;
        let mut rng = Rng(2024);
        for g in geoms() {
            for _ in 0..300 {
                let q = rng.joints();
                let j = jacobian(&g, &q);
                let jp = jacobian_position(&g, q[0], q[1], q[2]);
                assert!((j.fixed_view::<3, 3>(0, 0) - jp).norm() < 1e-13);
                assert!(j.fixed_view::<3, 3>(0, 3).norm() < 1e-13);
                for c in 0..6 {
                    let (mut qp, mut qm) = (q, q);
                    qp[c] += h;
                    qm[c] -= h;
                    let dp = (fk(&g, &qp).translation.vector - fk(&g, &qm).translation.vector)
                        / (2.0 * h);
                    let w = log(&(rot(&g, &qp) * rot(&g, &qm).inverse())) / (2.0 * h);
                    for r in 0..3 {
                        assert!((j[(r, c)] - dp[r]).abs() < 1e-8, "lin ({r},{c})");
                        assert!((j[(r + 3, c)] - w[r]).abs() < 1e-8, "ang ({r},{c})");
                    }
                    if c < 3 {
                        let (mut a, mut b) = ([q[0], q[1], q[2]], [q[0], q[1], q[2]]);
                        a[c] += h;
                        b[c] -= h;
                        let d = (fk_position(&g, a[0], a[1], a[2])
                            - fk_position(&g, b[0], b[1], b[2]))
                            / (2.0 * h);
                        assert!((jp.column(c) - d).norm() < 1e-8);
                    }
                }
            }
        }
    }

    #[test]
    fn jacobian_and_indices_independent_of_d5_and_theta7() {
        let mut rng = Rng(5);
        for _ in 0..500 {
            let q = rng.joints();
            let g0 = MasterGeometry::paper_initial();
            let mut g1 = g0;
            g1.d5_m = 0.08;
            let mut g2 = g0;
            g2.d5_m = -0.03;
            let j0 = jacobian(&g0, &q);
            for g in [g1, g2] {
                assert!((jacobian(&g, &q) - j0).norm() < 1e-14);
                let k3 = condition_number_3(&jacobian_position(&g, q[0], q[1], q[2]));
                let k3_0 = condition_number_3(&jacobian_position(&g0, q[0], q[1], q[2]));
                assert_eq!(k3, k3_0);
            }
            let mut q7 = q;
            q7[5] = JOINT_RANGES[5].lerp(rng.next_f64());
            assert!((jacobian(&g0, &q7) - j0).norm() < 1e-14);
        }
    }

    #[test]
    fn fast_condition_number_matches_svd() {
        let mut rng = Rng(31337);
        for k in 0..20_000 {
            let mut m = Matrix3::from_fn(|_, _| 2.0 * rng.next_f64() - 1.0);
            if k % 3 == 0 {
                // Make it ill-conditioned: shrink one direction.
                let s = 10f64.powf(-8.0 * rng.next_f64());
                let svd = m.svd(true, true);
                let mut sv = svd.singular_values;
                sv[2] *= s;
                m = svd.u.unwrap() * Matrix3::from_diagonal(&sv) * svd.v_t.unwrap();
            }
            let sv = m.svd(false, false).singular_values;
            let reference = sv.max() / sv.min();
            let fast = condition_number_3(&m);
            let rel = (fast - reference).abs() / reference;
            // Both have σ_min errors of order ε·σ_max, i.e. relative κ errors of order ε·κ.
            assert!(rel < 1e-12 + 1e-14 * reference, "{fast} vs {reference}");
        }
        assert_eq!(condition_number_3(&Matrix3::zeros()), f64::INFINITY);
        let rank2 = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 5.0, 7.0, 9.0);
        assert!(condition_number_3(&rank2) > 1e13);
        assert_eq!(condition_number_3(&Matrix3::identity()), 1.0);
        assert!(
            (condition_number_3(&Matrix3::from_diagonal(&Vector3::new(3.0, 3.0, 3.0))) - 1.0).abs()
                < 1e-14
        );
        assert!(condition_number_3(&Matrix3::from_element(f64::NAN)).is_nan());
        // Kinematic singularity: θ3 = 0 (arm stretched).
        let g = MasterGeometry::paper_initial();
        assert!(condition_number_3(&jacobian_position(&g, 0.2, -1.0, 0.0)) > 1e12);
        // 6×6: at the wrist singularity θ6 = 0.
        let j = jacobian(&g, &[0.2, -1.0, 1.0, 0.3, 0.0, 0.1]);
        assert!(condition_number_6(&j) > 1e12);
        assert_eq!(condition_number_6(&Matrix6::identity()), 1.0);
    }

    #[test]
    fn symmetric_eigenvalues_from_invariants() {
        let mut rng = Rng(11);
        for _ in 0..2000 {
            let b = Matrix3::from_fn(|_, _| rng.next_f64() - 0.5);
            let a = b.transpose() * b;
            let ev = symmetric_eigenvalues_3(&a);
            let mut reference: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
            reference.sort_by(|x, y| y.total_cmp(x));
            for k in 0..3 {
                assert!((ev[k] - reference[k]).abs() < 1e-10 * reference[0]);
            }
        }
        // Repeated eigenvalues.
        for e in symmetric_eigenvalues_3(&(Matrix3::identity() * 2.0)) {
            assert!((e - 2.0).abs() < 1e-15);
        }
        let ev = symmetric_eigenvalues_3(&Matrix3::from_diagonal(&Vector3::new(1.0, 3.0, 3.0)));
        assert!((ev[0] - 3.0).abs() < 1e-7 && (ev[2] - 1.0).abs() < 1e-7);
        // Indefinite input falls back to the plain method.
        let ev = symmetric_eigenvalues_3(&Matrix3::from_diagonal(&Vector3::new(-1.0, -2.0, -5.0)));
        assert!((ev[0] + 1.0).abs() < 1e-12 && (ev[2] + 5.0).abs() < 1e-12);
    }
}
