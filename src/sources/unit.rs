//! One robot unit as built: the deviations of its parts from the nominal geometry, drawn from the
//! tolerance class of `[unit]`, the as-built kinematics they give ([`controller::asbuilt`]), and
//! the burr's deflection under the cutting force (tool compliance and ball-joint play).
//!
//! The deviations (base frame, per limb i):
//!
//! * δb_i (3): the slider-side ball-pair centre B_i at q = 0;
//! * δa_i (3): the platform-side ball-pair centre relative to the platform centre;
//! * the slider axis u_i tilted about the slider's own x and y axes (2 angles);
//! * δq_i: the homing offset (the carriage sits at q_enc + δq_i along u_i);
//! * δl_i: the length of the limb's two links;
//! * δt (3, once): the burr centre's offset from its nominal place on the tool (its seating);
//! * the tool clamp's bore offset (x, y) and the tool axis's two tilts, which move the burr by
//!   the offset plus e times the tilt (the platform does not rotate, so the move is constant).
//!
//! Each is drawn normal with sd = band / 3, truncated at the band, from the unit's own stream;
//! the bands are the unit's tolerance class's ([`super::BuildClass::bands`]). The ball screws'
//! lead errors ([`lead_errors`]) come from a stream of their own, so that the screws' class does
//! not change a unit's geometry.
//! The two links and the two ball pairs of a parallelogram deviate together (the pair acts as
//! one equivalent link): a difference within a pair would tilt the platform, which the 3-RRR+C
//! support holds (it is rigid in rotation in this model), so it loads the mechanism without
//! moving the burr.

use super::UnitSection;
use crate::disturbance::Gaussian;
use controller::asbuilt::{AsBuilt, Limb};
use controller::handheld::{alpha, HandheldGeometry};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// The deviations of one unit (m, rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviations {
    /// δb_i.
    pub db: [Vector3<f64>; 3],
    /// δa_i.
    pub da: [Vector3<f64>; 3],
    /// Tilt of u_i about the slider frame's x and y axes (rad).
    pub tilt: [[f64; 2]; 3],
    /// δq_i.
    pub dq: [f64; 3],
    /// δl_i.
    pub dl: [f64; 3],
    /// δt.
    pub dt: Vector3<f64>,
    /// The tool clamp's bore: the tool axis's offset from the platform centre (x, y; m).
    pub mount: [f64; 2],
    /// The tool axis's tilts about x and y (rad).
    pub mount_tilt: [f64; 2],
    /// The base's datum frame against the mechanism: turns about x, y, z (rad) and offset
    /// (m).
    pub datum: [f64; 6],
}

impl Deviations {
    /// No deviation.
    pub fn zero() -> Deviations {
        Deviations {
            db: [Vector3::zeros(); 3],
            da: [Vector3::zeros(); 3],
            tilt: [[0.0; 2]; 3],
            dq: [0.0; 3],
            dl: [0.0; 3],
            dt: Vector3::zeros(),
            mount: [0.0; 2],
            mount_tilt: [0.0; 2],
            datum: [0.0; 6],
        }
    }

    /// The deviations of unit `u.seed` of the tolerance class of `u`. The draws are fixed in
    /// number and order, so one band's value does not change another's draws.
    pub fn draw(u: &UnitSection) -> Deviations {
        let mut draw = truncated(u.seed ^ 0x756e_6974_5f64_6576);
        let b = u.bands();
        let (slider, platform, link) = (
            b.slider_ball_mm * 1e-3,
            b.platform_ball_mm * 1e-3,
            b.link_mm * 1e-3,
        );
        let axis = b.axis_mrad * 1e-3;
        let switch = b.switch_mm * 1e-3;
        let burr = b.burr_mm * 1e-3;
        let mut d = Deviations::zero();
        for i in 0..3 {
            d.db[i] = Vector3::new(draw(slider), draw(slider), draw(slider));
            d.da[i] = Vector3::new(draw(platform), draw(platform), draw(platform));
            d.tilt[i] = [draw(axis), draw(axis)];
            d.dq[i] = draw(switch);
            d.dl[i] = draw(link);
        }
        d.dt = Vector3::new(draw(burr), draw(burr), draw(burr));
        let (mount, tilt) = (b.mount_mm * 1e-3, b.mount_tilt_mrad * 1e-3);
        d.mount = [draw(mount), draw(mount)];
        d.mount_tilt = [draw(tilt), draw(tilt)];
        let (dm, dr) = (b.datum_mm * 1e-3, b.datum_mrad * 1e-3);
        d.datum = [draw(dr), draw(dr), draw(dr), draw(dm), draw(dm), draw(dm)];
        d
    }

    /// Whether every deviation is zero.
    pub fn is_zero(&self) -> bool {
        *self == Deviations::zero()
    }
}

/// A stream of draws normal with sd = band / 3, truncated at the band (by redrawing: 0.3 % of
/// draws fall outside), from `seed`.
pub fn truncated(seed: u64) -> impl FnMut(f64) -> f64 {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut gauss = Gaussian::default();
    move |band: f64| {
        let mut z;
        loop {
            z = gauss.sample(&mut rng);
            if z.abs() <= 3.0 {
                break;
            }
        }
        z * band / 3.0
    }
}

/// The relative lead errors of unit `u`'s three ball screws (true travel per encoder travel,
/// minus 1), drawn from the screws' class.
pub fn lead_errors(u: &UnitSection) -> [f64; 3] {
    let mut draw = truncated(u.seed ^ 0x6c65_6164_5f65_7272);
    let band = u.screw_class.lead_band();
    std::array::from_fn(|_| draw(band))
}

/// Where one homing leaves each slider's zero (m, along the slider from the switch's place),
/// within the homing's repeatability; `seed` is the homing's own stream.
pub fn homing_offsets(u: &UnitSection, seed: u64) -> [f64; 3] {
    let mut draw = truncated(seed ^ 0x686f_6d69_6e67_5f5f);
    let band = u.homing_repeatability_mm * 1e-3;
    std::array::from_fn(|_| draw(band))
}

/// The parts of a unit as built, in the base frame at q_enc = 0 (what the URDF of the unit is
/// written from).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuiltGeometry {
    /// The nominal geometry the unit was made to.
    pub nominal: HandheldGeometry,
    /// The deviations.
    pub dev: Deviations,
}

impl BuiltGeometry {
    /// Slider i's frame: rotated by α_i about z, then tilted about its own x and y.
    pub fn slider_rotation(&self, i: usize) -> UnitQuaternion<f64> {
        let [tx, ty] = self.dev.tilt[i];
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), alpha(i))
            * UnitQuaternion::from_euler_angles(tx, ty, 0.0)
    }

    /// u_i, the slider axis in the base frame.
    pub fn axis(&self, i: usize) -> Vector3<f64> {
        self.slider_rotation(i) * Vector3::z()
    }

    /// B_i at q_enc = 0 (the homing offset included), base frame.
    pub fn slider_point(&self, i: usize) -> Vector3<f64> {
        let g = &self.nominal;
        let a = alpha(i);
        Vector3::new(g.big_r_m * a.cos(), g.big_r_m * a.sin(), 0.0)
            + self.dev.db[i]
            + self.axis(i) * self.dev.dq[i]
    }

    /// a_i: the platform-side ball-pair centre relative to the platform centre.
    pub fn platform_point(&self, i: usize) -> Vector3<f64> {
        let g = &self.nominal;
        let a = alpha(i);
        Vector3::new(g.r_m * a.cos(), g.r_m * a.sin(), 0.0) + self.dev.da[i]
    }

    /// The base's datum frame (its features' frame, which the CMM establishes) in the base
    /// frame.
    pub fn datum(&self) -> nalgebra::Isometry3<f64> {
        let d = self.dev.datum;
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(d[3], d[4], d[5]),
            UnitQuaternion::from_euler_angles(d[0], d[1], d[2]),
        )
    }

    /// t: the burr centre relative to the platform centre.
    pub fn burr_offset(&self) -> Vector3<f64> {
        let e = self.nominal.e_m;
        let [mx, my] = self.dev.mount;
        let [tx, ty] = self.dev.mount_tilt;
        // The tool axis tilted by tx about x and ty about y: its point e below the clamp moves
        // by e·(ty, −tx) (small angles).
        Vector3::new(mx + e * ty, my - e * tx, e) + self.dev.dt
    }

    /// l_i.
    pub fn link_length(&self, i: usize) -> f64 {
        self.nominal.l_m + self.dev.dl[i]
    }

    /// The unit's true kinematics in the reduced parameters the controller's calibration
    /// identifies: c_i = a_i − B_i(0) − t, u_i, l_i.
    pub fn kinematics(&self) -> AsBuilt {
        let t = self.burr_offset();
        AsBuilt {
            limbs: std::array::from_fn(|i| Limb {
                c: self.platform_point(i) - self.slider_point(i) - t,
                u: self.axis(i),
                l: self.link_length(i),
            }),
            stroke_m: self.nominal.stroke_m,
        }
    }

    /// The rotation taking z to `dir` (unit), as the URDF's link frames use.
    pub fn rotation_to(dir: &Vector3<f64>) -> UnitQuaternion<f64> {
        UnitQuaternion::rotation_between(&Vector3::z(), dir).unwrap_or_else(|| {
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(
                &Vector3::x_axis(),
                std::f64::consts::PI,
            ))
        })
    }
}

/// The burr's deflection (m) from its rigid place under the cutting force `f` (N, on the tool):
/// the tool's compliance f / k plus the ball joints' clearance taken up in the force's
/// direction, fully from 0.2 N on (a model choice: below it the joints' friction holds them) and
/// in proportion below.
pub fn deflection(u: &UnitSection, f: &Vector3<f64>) -> Vector3<f64> {
    /// The force (N) that takes up the whole clearance.
    const PLAY_FORCE_N: f64 = 0.2;
    let k = u.tool_stiffness_n_per_mm * 1e3;
    let mut d = Vector3::zeros();
    if k > 0.0 {
        d += f / k;
    }
    let n = f.norm();
    if u.ball_play_mm > 0.0 && n > 0.0 {
        d += f / n.max(PLAY_FORCE_N) * (u.ball_play_mm * 1e-3);
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_in_their_bands_and_repeat_for_a_seed() {
        let u = UnitSection::default();
        let d = Deviations::draw(&u);
        assert_eq!(d, Deviations::draw(&u));
        let other = Deviations::draw(&UnitSection {
            seed: 2,
            ..u.clone()
        });
        assert_ne!(d, other);
        // ISO 2768-fH: 0.15 mm at R and L, 0.1 mm at r and the switch, 4 mrad of tilt.
        for i in 0..3 {
            assert!(d.db[i].amax() <= 0.15e-3 && d.dl[i].abs() <= 0.15e-3);
            assert!(d.da[i].amax() <= 0.1e-3 && d.dq[i].abs() <= 0.1e-3);
            assert!(d.tilt[i][0].abs() <= 4e-3);
        }
        assert!(d.dt.amax() <= 0.1e-3 && d.mount[0].abs() <= 0.1e-3);
        assert!(d.mount_tilt[1].abs() <= 4e-3);
        // Some draw uses most of its band (42 draws: the largest |z| is about 2.3 sd).
        assert!(d.db.iter().any(|b| b.amax() > 0.05e-3), "{d:?}");
        assert!(Deviations::draw(&u.ideal()).is_zero());
    }

    #[test]
    fn a_zero_unit_has_the_nominal_kinematics() {
        let g = HandheldGeometry::paper_optimum();
        let b = BuiltGeometry {
            nominal: g,
            dev: Deviations::zero(),
        };
        let k = b.kinematics();
        let n = AsBuilt::nominal(&g);
        for i in 0..3 {
            assert!((k.limbs[i].c - n.limbs[i].c).norm() < 1e-15);
            assert!((k.limbs[i].u - n.limbs[i].u).norm() < 1e-15);
        }
    }

    #[test]
    fn deflection_is_compliance_plus_play() {
        let u = UnitSection {
            ball_play_mm: 0.005,
            tool_stiffness_n_per_mm: 500.0,
            ..UnitSection::default()
        };
        let f = Vector3::new(0.0, 2.0, 0.0);
        let d = deflection(&u, &f);
        // 2 N / 500 N/mm = 4 µm, plus the 5 µm of play.
        assert!((d.y - 9e-6).abs() < 1e-12, "{d}");
        assert_eq!(deflection(&u.ideal(), &f), Vector3::zeros());
        // Below the take-up force the play is engaged in proportion.
        let small = deflection(&u, &Vector3::new(0.1, 0.0, 0.0));
        assert!((small.x - (0.1 / 5e5 + 2.5e-6)).abs() < 1e-12);
    }
}
