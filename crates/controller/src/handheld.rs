//! Kinematics of the handheld laminae-grinding robot H: a 3-P[2-SS] translational parallel
//! mechanism (docs/references.md §2).
//!
//! Frame O-xyz: origin at the centre of the circle through the three slider positions at q = 0,
//! x along O→O₁, z along the slider motion, from the platform towards the tool centre. Limb i
//! (i = 0, 1, 2 here; 1, 2, 3 in the paper) sits at α_i = 2πi/3. Everything is SI (m, rad).
//!
//! * B_i = [R cos α_i, R sin α_i, q_i]: midpoint of the two base-side ball centres on slider i.
//! * A_i = [x + r cos α_i, y + r sin α_i, z − e]: midpoint of the two platform-side ball centres,
//!   where P = [x, y, z] is the burr centre and e the tool offset below the platform.
//! * IK (eq. 6–7): q_i = z − e − sqrt(L² − Δx² − Δy²), Δx = x + (r−R) cos α_i,
//!   Δy = y + (r−R) sin α_i (slider below the platform, i.e. at smaller z).
//!
//! Since the sliders follow z and the platform only translates, the link directions n_b,i (and so
//! every ball-joint angle and every transmission index) depend on (x, y) only; z enters only
//! through the stroke limits. The workspace analysis exploits this.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// Geometry of H. All lengths in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandheldGeometry {
    /// Moving-platform radius r (centre to A_i).
    pub r_m: f64,
    /// Static-platform (base) radius R (axis to slider line).
    pub big_r_m: f64,
    /// Link length L (ball centre to ball centre).
    pub l_m: f64,
    /// Tool offset e: distance from the moving-platform plane to the burr centre along +z.
    pub e_m: f64,
    /// Distance between the two parallel links of a 2-SS parallelogram (ball-centre spacing
    /// along n_a). Not given by the paper; 12 mm as in docs/references.md §9.
    pub link_spacing_m: f64,
    /// Slider stroke q_max (eq. 18: 0 ≤ q_i ≤ q_max = 25 mm).
    pub stroke_m: f64,
}

/// Stroke of the sliders, eq. 18.
pub const PAPER_STROKE_M: f64 = 0.025;
/// Parallelogram width: not in the paper; the value used by the rapier probe of docs/references.md §9.
pub const DEFAULT_LINK_SPACING_M: f64 = 0.012;
/// Centre of the paper's positioning-accuracy target sphere (docs/references.md §4), base frame, metres.
pub const PAPER_TARGET_CENTRE_M: [f64; 3] = [0.0, 0.0, 0.178_192];

impl HandheldGeometry {
    /// A geometry from the paper's design variables in millimetres, with the tool offset chosen
    /// so that the paper's target-sphere centre (0, 0, 178.192 mm) is at mid-stroke with the
    /// platform centred (see [`HandheldGeometry::mid_stroke_tool_offset`]).
    pub fn from_mm(r_mm: f64, big_r_mm: f64, l_mm: f64) -> Self {
        let mut g = HandheldGeometry {
            r_m: r_mm * 1e-3,
            big_r_m: big_r_mm * 1e-3,
            l_m: l_mm * 1e-3,
            e_m: 0.0,
            link_spacing_m: DEFAULT_LINK_SPACING_M,
            stroke_m: PAPER_STROKE_M,
        };
        g.e_m = g.mid_stroke_tool_offset();
        g
    }

    /// The paper's initial design r = 23, R = 40, L = 50 mm.
    pub fn paper_initial() -> Self {
        Self::from_mm(23.0, 40.0, 50.0)
    }

    /// The paper's (rounded) optimum and the built prototype: r = 20, R = 38, L = 53 mm.
    pub fn paper_optimum() -> Self {
        Self::from_mm(20.0, 38.0, 53.0)
    }

    /// The paper does not give e. This choice puts the burr centre at the paper's target-sphere
    /// centre z = 178.192 mm when x = y = 0 and every slider is at q_max / 2:
    /// e = 178.192 mm − q_max/2 − sqrt(L² − (R−r)²). For r = 20, R = 38, L = 53: e = 115.84 mm
    /// (docs/references.md §9 used 120 mm). e only shifts the workspace along z.
    pub fn mid_stroke_tool_offset(&self) -> f64 {
        PAPER_TARGET_CENTRE_M[2] - 0.5 * self.stroke_m - self.home_link_height()
    }

    /// Vertical extent of a link at x = y = 0: s₀ = sqrt(L² − (R−r)²).
    pub fn home_link_height(&self) -> f64 {
        let d = self.big_r_m - self.r_m;
        (self.l_m * self.l_m - d * d).max(0.0).sqrt()
    }

    /// The burr-centre position at x = y = 0 with every slider at q.
    pub fn home_point(&self, q: f64) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, q + self.e_m + self.home_link_height())
    }

    /// Checks the paper's constraints (eq. 23: R − r < L) and that every length is finite and
    /// positive. The message names the offending quantity.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let fields = [
            ("r", self.r_m),
            ("R", self.big_r_m),
            ("L", self.l_m),
            ("link_spacing", self.link_spacing_m),
            ("stroke", self.stroke_m),
        ];
        for (name, v) in fields {
            if !v.is_finite() {
                return Err(GeometryError::NotFinite(name));
            }
            if v <= 0.0 {
                return Err(GeometryError::NotPositive(name, v));
            }
        }
        if !self.e_m.is_finite() {
            return Err(GeometryError::NotFinite("e"));
        }
        if self.big_r_m - self.r_m >= self.l_m {
            return Err(GeometryError::LinkTooShort {
                r_m: self.r_m,
                big_r_m: self.big_r_m,
                l_m: self.l_m,
            });
        }
        if self.big_r_m <= self.r_m {
            return Err(GeometryError::BaseNotLarger {
                r_m: self.r_m,
                big_r_m: self.big_r_m,
            });
        }
        Ok(())
    }
}

/// Why a geometry is rejected.
#[derive(Clone, Debug, PartialEq)]
pub enum GeometryError {
    /// A length is NaN or infinite.
    NotFinite(&'static str),
    /// A length is zero or negative.
    NotPositive(&'static str, f64),
    /// Eq. 23 requires R − r < L.
    LinkTooShort { r_m: f64, big_r_m: f64, l_m: f64 },
    /// The paper's mechanism has the base wider than the platform (R > r).
    BaseNotLarger { r_m: f64, big_r_m: f64 },
}

impl fmt::Display for GeometryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GeometryError::NotFinite(n) => write!(f, "{n} must be a finite number"),
            GeometryError::NotPositive(n, v) => {
                write!(f, "{n} must be positive (got {:.6} mm)", v * 1e3)
            }
            GeometryError::LinkTooShort { r_m, big_r_m, l_m } => write!(
                f,
                "R - r must be smaller than L (eq. 23): R - r = {:.3} mm, L = {:.3} mm",
                (big_r_m - r_m) * 1e3,
                l_m * 1e3
            ),
            GeometryError::BaseNotLarger { r_m, big_r_m } => write!(
                f,
                "R must be larger than r: R = {:.3} mm, r = {:.3} mm",
                big_r_m * 1e3,
                r_m * 1e3
            ),
        }
    }
}

impl std::error::Error for GeometryError {}

/// A pose the mechanism cannot reach, or a configuration without a forward solution.
#[derive(Clone, Debug, PartialEq)]
pub enum KinematicsError {
    /// IK: limb `limb` (0-based) cannot span the horizontal distance (Δx² + Δy² > L²).
    LimbOutOfReach { limb: usize },
    /// FK: the three spheres of radius L around the slider points do not intersect.
    NoIntersection,
    /// The Jacobian is singular here.
    Singular,
}

impl fmt::Display for KinematicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KinematicsError::LimbOutOfReach { limb } => {
                write!(f, "limb {} cannot reach the point", limb + 1)
            }
            KinematicsError::NoIntersection => write!(f, "slider positions have no assembly"),
            KinematicsError::Singular => write!(f, "singular configuration"),
        }
    }
}

impl std::error::Error for KinematicsError {}

/// Limb angle α_i = 2π i / 3 (0-based i).
pub fn alpha(i: usize) -> f64 {
    2.0 * PI * i as f64 / 3.0
}

/// n_a,i = [cos β_i, sin β_i, 0], β_i = −π/2 + α_i: the direction joining the two ball centres
/// of a parallelogram (tangential to the base circle).
pub fn n_a(i: usize) -> Vector3<f64> {
    let b = -PI / 2.0 + alpha(i);
    Vector3::new(b.cos(), b.sin(), 0.0)
}

/// Horizontal offsets (Δx, Δy) of A_i relative to B_i at burr position (x, y).
#[inline]
pub fn limb_offset(g: &HandheldGeometry, i: usize, x: f64, y: f64) -> (f64, f64) {
    let a = alpha(i);
    let d = g.r_m - g.big_r_m;
    (x + d * a.cos(), y + d * a.sin())
}

/// Inverse kinematics (eq. 6–7): slider positions q for burr centre `p`.
pub fn ik(g: &HandheldGeometry, p: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
    let mut q = Vector3::zeros();
    for i in 0..3 {
        let (dx, dy) = limb_offset(g, i, p.x, p.y);
        let s2 = g.l_m * g.l_m - dx * dx - dy * dy;
        if s2 < 0.0 {
            return Err(KinematicsError::LimbOutOfReach { limb: i });
        }
        q[i] = p.z - g.e_m - s2.sqrt();
    }
    Ok(q)
}

/// Closed-form forward kinematics: the platform centre C is the intersection of three spheres
/// of radius L around B'_i = [(R−r) cos α_i, (R−r) sin α_i, q_i]; of the two intersections the one
/// at larger z (platform beyond the sliders along +z, as the IK assumes) is taken; P = C + e ẑ.
pub fn fk(g: &HandheldGeometry, q: &Vector3<f64>) -> Result<Vector3<f64>, KinematicsError> {
    let d = g.big_r_m - g.r_m;
    let c: [Vector3<f64>; 3] =
        std::array::from_fn(|i| Vector3::new(d * alpha(i).cos(), d * alpha(i).sin(), q[i]));
    let c21 = c[1] - c[0];
    let c31 = c[2] - c[0];
    let dist = c21.norm();
    let ex = c21 / dist;
    let i_ = ex.dot(&c31);
    let ey_raw = c31 - ex * i_;
    let ey = ey_raw / ey_raw.norm();
    let ez = ex.cross(&ey);
    let j = ey.dot(&c31);
    // Equal radii: x = d/2, y = (i² + j² − 2 i x) / (2 j).
    let xx = 0.5 * dist;
    let yy = (i_ * i_ + j * j - 2.0 * i_ * xx) / (2.0 * j);
    let z2 = g.l_m * g.l_m - xx * xx - yy * yy;
    if z2 < 0.0 {
        return Err(KinematicsError::NoIntersection);
    }
    let zz = z2.sqrt();
    let base = c[0] + ex * xx + ey * yy;
    let c_plus = base + ez * zz;
    let c_minus = base - ez * zz;
    let centre = if c_plus.z >= c_minus.z {
        c_plus
    } else {
        c_minus
    };
    Ok(centre + Vector3::new(0.0, 0.0, g.e_m))
}

/// Unit link directions n_b,i = (A_i − B_i)/L at burr position `p` (they depend on x, y only).
pub fn link_directions(
    g: &HandheldGeometry,
    p: &Vector3<f64>,
) -> Result<[Vector3<f64>; 3], KinematicsError> {
    let mut out = [Vector3::zeros(); 3];
    for (i, n) in out.iter_mut().enumerate() {
        let (dx, dy) = limb_offset(g, i, p.x, p.y);
        let s2 = g.l_m * g.l_m - dx * dx - dy * dy;
        if s2 < 0.0 {
            return Err(KinematicsError::LimbOutOfReach { limb: i });
        }
        *n = Vector3::new(dx, dy, s2.sqrt()) / g.l_m;
    }
    Ok(out)
}

/// Link direction of limb i at x = y = 0 (the "home" direction of the ball-joint readings).
pub fn home_link_direction(g: &HandheldGeometry, i: usize) -> Vector3<f64> {
    let (dx, dy) = limb_offset(g, i, 0.0, 0.0);
    Vector3::new(dx, dy, g.home_link_height()) / g.l_m
}

/// Inverse Jacobian J⁻¹ = ∂q/∂p, rows n_b,iᵀ / (n_b,i · ẑ) (differentiating eq. 6).
pub fn inverse_jacobian(
    g: &HandheldGeometry,
    p: &Vector3<f64>,
) -> Result<Matrix3<f64>, KinematicsError> {
    let n = link_directions(g, p)?;
    let mut m = Matrix3::zeros();
    for (i, ni) in n.iter().enumerate() {
        if ni.z <= 0.0 {
            return Err(KinematicsError::Singular);
        }
        m.set_row(i, &(ni / ni.z).transpose());
    }
    Ok(m)
}

/// The 3×3 Jacobian J = ∂p/∂q (burr velocity from slider velocities).
pub fn jacobian(g: &HandheldGeometry, p: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
    inverse_jacobian(g, p)?
        .try_inverse()
        .ok_or(KinematicsError::Singular)
}

/// How the ball-joint rotation γ_i of eq. 18 is read. The paper does not define it; each reading
/// is a documented model choice (docs/references.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GammaReading {
    /// Angle between the link and its home direction (x = y = 0): a ball joint whose socket axis
    /// is aligned with the home link direction, limited by a cone. The physical default.
    Cone,
    /// Angle by which the link leaves the home parallelogram plane span(n_a, n_b,home):
    /// asin |n_b · m̂|, m̂ = n_a × n_b,home / |…|.
    OutOfPlane,
    /// Rotation of the link about n_a relative to home: the angle between the projections of
    /// n_b and n_b,home on the plane normal to n_a.
    AboutNa,
    /// Shear of the parallelogram: the link's tilt towards n_a, asin |n_b · n_a| (the rotation a
    /// hinge about n_a could not provide, which is why the joints are spherical).
    InPlane,
}

impl GammaReading {
    /// Every reading, in a fixed order (used by reports).
    pub const ALL: [GammaReading; 4] = [
        GammaReading::Cone,
        GammaReading::OutOfPlane,
        GammaReading::AboutNa,
        GammaReading::InPlane,
    ];

    /// The command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            GammaReading::Cone => "cone",
            GammaReading::OutOfPlane => "out-of-plane",
            GammaReading::AboutNa => "about-na",
            GammaReading::InPlane => "in-plane",
        }
    }

    /// A one-line description for reports.
    pub fn describe(&self) -> &'static str {
        match self {
            GammaReading::Cone => "cone about the link's home direction",
            GammaReading::OutOfPlane => "tilt out of the home parallelogram plane",
            GammaReading::AboutNa => "rotation about n_a",
            GammaReading::InPlane => "parallelogram shear (tilt towards n_a)",
        }
    }
}

impl fmt::Display for GammaReading {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for GammaReading {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        GammaReading::ALL
            .iter()
            .copied()
            .find(|r| r.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = GammaReading::ALL.iter().map(|r| r.name()).collect();
                format!(
                    "unknown gamma reading '{s}' (expected one of {})",
                    names.join(", ")
                )
            })
    }
}

/// Ball-joint angle γ of one limb with link direction `n` under `reading` (radians, ≥ 0).
pub fn ball_joint_angle(
    g: &HandheldGeometry,
    i: usize,
    n: &Vector3<f64>,
    reading: GammaReading,
) -> f64 {
    let home = home_link_direction(g, i);
    let na = n_a(i);
    match reading {
        GammaReading::Cone => n.dot(&home).clamp(-1.0, 1.0).acos(),
        GammaReading::OutOfPlane => {
            let m = na.cross(&home).normalize();
            n.dot(&m).abs().clamp(0.0, 1.0).asin()
        }
        GammaReading::AboutNa => {
            let u = n - na * n.dot(&na);
            // home ⟂ n_a, so home is its own projection.
            (u.dot(&home) / u.norm()).clamp(-1.0, 1.0).acos()
        }
        GammaReading::InPlane => n.dot(&na).abs().clamp(0.0, 1.0).asin(),
    }
}

/// Ball-joint angles of the three limbs at burr position `p`.
pub fn ball_joint_angles(
    g: &HandheldGeometry,
    p: &Vector3<f64>,
    reading: GammaReading,
) -> Result<[f64; 3], KinematicsError> {
    let n = link_directions(g, p)?;
    Ok(std::array::from_fn(|i| {
        ball_joint_angle(g, i, &n[i], reading)
    }))
}

/// Motion/force transmission indices of eq. 8–17 at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transmission {
    /// Input transmission index λ_I,i of each limb.
    pub input: [f64; 3],
    /// Output transmission index λ_O,i of each limb.
    pub output: [f64; 3],
}

impl Transmission {
    /// LTI = min over limbs of both indices (range 0–1).
    pub fn lti(&self) -> f64 {
        self.input
            .iter()
            .chain(self.output.iter())
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

/// Closed-form transmission indices of the translational 3-P[2-SS] mechanism.
///
/// Each limb transmits a pure force along n_b,i (its transmission wrench screw) and a constraint
/// couple along n_a,i × n_b,i; the three couples lock the rotations. Input: the actuated twist is a
/// translation along ẑ, so λ_I,i = |n_b,i · ẑ|. Output: with the other two actuators locked, the
/// platform twist is a translation v ⟂ n_b,j, n_b,k, so
/// λ_O,i = |n_b,i · (n_b,j × n_b,k)| / |n_b,j × n_b,k|.
pub fn transmission(
    g: &HandheldGeometry,
    p: &Vector3<f64>,
) -> Result<Transmission, KinematicsError> {
    let n = link_directions(g, p)?;
    Ok(transmission_from_directions(&n))
}

/// [`transmission`] from the three unit link directions.
pub fn transmission_from_directions(n: &[Vector3<f64>; 3]) -> Transmission {
    let det = n[0].dot(&n[1].cross(&n[2])).abs();
    let output = std::array::from_fn(|i| {
        let c = n[(i + 1) % 3].cross(&n[(i + 2) % 3]);
        let cn = c.norm();
        if cn > 0.0 {
            det / cn
        } else {
            0.0
        }
    });
    Transmission {
        input: std::array::from_fn(|i| n[i].z.abs()),
        output,
    }
}

/// Reciprocal product of a twist (ω; v) and a wrench (f; m): ω·m + v·f.
pub fn reciprocal_product(twist: &Vector6<f64>, wrench: &Vector6<f64>) -> f64 {
    twist.fixed_rows::<3>(0).dot(&wrench.fixed_rows::<3>(3))
        + twist.fixed_rows::<3>(3).dot(&wrench.fixed_rows::<3>(0))
}

/// A pure force of unit direction `dir` through point `at`, as a wrench (f; at × f).
pub fn line_force(dir: &Vector3<f64>, at: &Vector3<f64>) -> Vector6<f64> {
    let mut w = Vector6::zeros();
    w.fixed_rows_mut::<3>(0).copy_from(dir);
    w.fixed_rows_mut::<3>(3).copy_from(&at.cross(dir));
    w
}

/// Transmission indices computed by general screw theory, without using the mechanism's special
/// structure: each 2-SS limb is the span of the two link forces along n_b,i through the actual
/// ball centres A_i ± (d/2) n_a,i. For limb i, the constraint wrench is the combination of its own
/// two link forces reciprocal to its actuated twist (0; ẑ), the transmission wrench their sum;
/// locking the other two actuators adds all four of their link forces. The output twist $_O is
/// the null space of the five-wrench system U_i (eq. 14), taken from an SVD. The indices are
/// |$∘$_T| / |$∘$_T|max with the maximum of a pure translation against a pure force (1).
///
/// Returns the indices and the largest |ω| found among the normalised output twists (which must
/// be ~0 for this translational mechanism: a test checks it).
pub fn transmission_screw(
    g: &HandheldGeometry,
    p: &Vector3<f64>,
) -> Result<(Transmission, f64), KinematicsError> {
    let n = link_directions(g, p)?;
    let half = 0.5 * g.link_spacing_m;
    let mut forces = [[Vector6::zeros(); 2]; 3];
    for i in 0..3 {
        let a = alpha(i);
        let ai = Vector3::new(p.x + g.r_m * a.cos(), p.y + g.r_m * a.sin(), p.z - g.e_m);
        let na = n_a(i);
        forces[i][0] = line_force(&n[i], &(ai + na * half));
        forces[i][1] = line_force(&n[i], &(ai - na * half));
    }
    let input_twist = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let mut input = [0.0; 3];
    let mut output = [0.0; 3];
    let mut max_omega: f64 = 0.0;
    for i in 0..3 {
        let [w1, w2] = forces[i];
        // Constraint wrench of limb i: c1 w1 + c2 w2 with zero work on the actuated twist.
        let p1 = reciprocal_product(&input_twist, &w1);
        let p2 = reciprocal_product(&input_twist, &w2);
        let constraint = w1 * p2 - w2 * p1;
        // Transmission wrench: the sum of the two link forces, scaled to a unit force.
        let tws_raw = w1 + w2;
        let f = tws_raw.fixed_rows::<3>(0).norm();
        let tws = tws_raw / f;
        // Wrench system with the other two actuators locked.
        let j = (i + 1) % 3;
        let k = (i + 2) % 3;
        let system = [
            forces[j][0],
            forces[j][1],
            forces[k][0],
            forces[k][1],
            constraint,
        ];
        // Twist T reciprocal to every wrench: rows [m; f] · [ω; v] = 0.
        let mut a = Matrix6::zeros();
        for (row, w) in system.iter().enumerate() {
            let mut r = Vector6::zeros();
            r.fixed_rows_mut::<3>(0).copy_from(&w.fixed_rows::<3>(3));
            r.fixed_rows_mut::<3>(3).copy_from(&w.fixed_rows::<3>(0));
            let scale = r.norm();
            a.set_row(row, &(r / scale).transpose());
        }
        let svd = a.svd(false, true);
        let v_t = svd.v_t.ok_or(KinematicsError::Singular)?;
        let (idx, _) = svd.singular_values.iter().enumerate().fold(
            (0, f64::INFINITY),
            |(bi, bv), (ii, &v)| {
                if v < bv {
                    (ii, v)
                } else {
                    (bi, bv)
                }
            },
        );
        let twist: Vector6<f64> = v_t.row(idx).transpose();
        let lin = twist.fixed_rows::<3>(3).norm();
        if lin == 0.0 {
            return Err(KinematicsError::Singular);
        }
        let unit = twist / lin;
        max_omega = max_omega.max(unit.fixed_rows::<3>(0).norm());
        output[i] = reciprocal_product(&unit, &tws).abs();
        input[i] = reciprocal_product(&input_twist, &tws).abs();
    }
    Ok((Transmission { input, output }, max_omega))
}

/// Occupied space of the mechanism (eq. 21): the frustum envelope
/// V_R = π/3 (R² + R r + r²) sqrt(L² − (R−r)²), in m³.
pub fn occupied_volume(g: &HandheldGeometry) -> f64 {
    let (r, rr) = (g.r_m, g.big_r_m);
    PI / 3.0 * (rr * rr + rr * r + r * r) * g.home_link_height()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Small deterministic generator for test points (the crate depends on nalgebra only).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    fn random_point(g: &HandheldGeometry, rng: &mut Lcg) -> Vector3<f64> {
        let c = g.home_point(0.5 * g.stroke_m);
        c + Vector3::new(
            rng.range(-0.015, 0.015),
            rng.range(-0.015, 0.015),
            rng.range(-0.012, 0.012),
        )
    }

    #[test]
    fn fk_ik_round_trip_below_1e_9_mm() {
        let mut rng = Lcg(7);
        for g in [
            HandheldGeometry::paper_initial(),
            HandheldGeometry::paper_optimum(),
            HandheldGeometry::from_mm(30.0, 50.0, 45.0),
        ] {
            let mut worst: f64 = 0.0;
            for _ in 0..20_000 {
                let p = random_point(&g, &mut rng);
                let q = ik(&g, &p).unwrap();
                let p2 = fk(&g, &q).unwrap();
                worst = worst.max((p2 - p).norm());
                let q2 = ik(&g, &p2).unwrap();
                worst = worst.max((q2 - q).norm());
            }
            assert!(worst < 1e-12, "worst round-trip error {worst:e} m");
        }
    }

    #[test]
    fn ik_matches_geometry_of_the_links() {
        let g = HandheldGeometry::paper_optimum();
        let p = Vector3::new(0.004, -0.003, 0.180);
        let q = ik(&g, &p).unwrap();
        for i in 0..3 {
            let a = alpha(i);
            let b = Vector3::new(g.big_r_m * a.cos(), g.big_r_m * a.sin(), q[i]);
            let ai = Vector3::new(p.x + g.r_m * a.cos(), p.y + g.r_m * a.sin(), p.z - g.e_m);
            assert!(((ai - b).norm() - g.l_m).abs() < 1e-15);
            assert!(ai.z > b.z, "slider must be below the platform");
        }
    }

    #[test]
    fn paper_target_centre_is_mid_stroke() {
        let g = HandheldGeometry::paper_optimum();
        let q = ik(&g, &Vector3::from(PAPER_TARGET_CENTRE_M)).unwrap();
        for i in 0..3 {
            assert!((q[i] - 0.0125).abs() < 1e-12);
        }
        assert!((g.e_m * 1e3 - 115.842).abs() < 1e-3, "e = {}", g.e_m * 1e3);
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let mut rng = Lcg(11);
        let g = HandheldGeometry::paper_optimum();
        let h = 1e-6;
        for _ in 0..500 {
            let p = random_point(&g, &mut rng);
            let q = ik(&g, &p).unwrap();
            let jinv = inverse_jacobian(&g, &p).unwrap();
            let j = jacobian(&g, &p).unwrap();
            for c in 0..3 {
                let mut dp = Vector3::zeros();
                dp[c] = h;
                let fd = (ik(&g, &(p + dp)).unwrap() - ik(&g, &(p - dp)).unwrap()) / (2.0 * h);
                assert!((fd - jinv.column(c)).norm() < 1e-7, "J⁻¹ column {c}");
                let mut dq = Vector3::zeros();
                dq[c] = h;
                let fd = (fk(&g, &(q + dq)).unwrap() - fk(&g, &(q - dq)).unwrap()) / (2.0 * h);
                assert!((fd - j.column(c)).norm() < 1e-7, "J column {c}");
            }
        }
    }

    #[test]
    fn lti_closed_form_equals_general_screw_theory() {
        let mut rng = Lcg(3);
        for g in [
            HandheldGeometry::paper_optimum(),
            HandheldGeometry::paper_initial(),
        ] {
            for _ in 0..2_000 {
                let p = random_point(&g, &mut rng);
                let t = transmission(&g, &p).unwrap();
                let (s, omega) = transmission_screw(&g, &p).unwrap();
                assert!(omega < 1e-9, "output twist has rotation {omega}");
                for i in 0..3 {
                    assert!((t.input[i] - s.input[i]).abs() < 1e-9);
                    assert!(
                        (t.output[i] - s.output[i]).abs() < 1e-9,
                        "λ_O {} vs {}",
                        t.output[i],
                        s.output[i]
                    );
                }
                assert!(t.lti() > 0.0 && t.lti() <= 1.0);
            }
        }
    }

    #[test]
    fn gamma_readings_are_zero_at_home_and_differ_away_from_it() {
        let g = HandheldGeometry::paper_optimum();
        let home = g.home_point(0.01);
        for r in GammaReading::ALL {
            let a = ball_joint_angles(&g, &home, r).unwrap();
            assert!(a.iter().all(|v| v.abs() < 1e-7), "{r}: {a:?}");
        }
        let p = home + Vector3::new(0.006, 0.004, 0.0);
        let vals: Vec<f64> = GammaReading::ALL
            .iter()
            .map(|&r| ball_joint_angles(&g, &p, r).unwrap()[0])
            .collect();
        // The cone angle bounds every component reading from above.
        for v in &vals[1..] {
            assert!(*v <= vals[0] + 1e-12);
        }
        assert!(vals.iter().all(|v| *v > 0.0));
        // Limb 1 sits on +x, its n_a is −y: moving along y by 5 mm shears it by asin(5/L).
        let p = home + Vector3::new(0.0, 0.005, 0.0);
        let s = ball_joint_angles(&g, &p, GammaReading::InPlane).unwrap();
        assert!((s[0] - (0.005 / g.l_m).asin()).abs() < 1e-12);
        // In-plane and about-n_a are the two angles of a universal-joint decomposition of the
        // link rotation (shear first, then about n_a): cos(cone) = cos(about n_a)·cos(in-plane).
        let mut rng = Lcg(5);
        for _ in 0..100 {
            let p = random_point(&g, &mut rng);
            let cone = ball_joint_angles(&g, &p, GammaReading::Cone).unwrap();
            let about = ball_joint_angles(&g, &p, GammaReading::AboutNa).unwrap();
            let shear = ball_joint_angles(&g, &p, GammaReading::InPlane).unwrap();
            for i in 0..3 {
                assert!((cone[i].cos() - about[i].cos() * shear[i].cos()).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn occupied_volume_matches_paper_figures() {
        // Eq. 21 is a formula, so the paper's figures must come out (docs/references.md §2).
        let v0 = occupied_volume(&HandheldGeometry::paper_initial()) * 1e9;
        let v1 = occupied_volume(&HandheldGeometry::paper_optimum()) * 1e9;
        assert!((v0 / 1.50e5 - 1.0).abs() < 0.005, "{v0}");
        assert!((v1 / 1.36e5 - 1.0).abs() < 0.005, "{v1}");
    }

    #[test]
    fn validation_names_the_problem() {
        let mut g = HandheldGeometry::from_mm(20.0, 38.0, 53.0);
        assert!(g.validate().is_ok());
        g.l_m = 0.017;
        assert!(matches!(
            g.validate(),
            Err(GeometryError::LinkTooShort { .. })
        ));
        g.l_m = f64::NAN;
        assert_eq!(g.validate(), Err(GeometryError::NotFinite("L")));
        let g = HandheldGeometry::from_mm(-1.0, 38.0, 53.0);
        assert!(matches!(
            g.validate(),
            Err(GeometryError::NotPositive("r", _))
        ));
    }

    #[test]
    fn gamma_reading_parses_its_names() {
        for r in GammaReading::ALL {
            assert_eq!(r.name().parse::<GammaReading>().unwrap(), r);
        }
        assert!("sideways".parse::<GammaReading>().is_err());
    }
}
