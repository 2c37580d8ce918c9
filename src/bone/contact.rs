//! The bone pressing on a burr that does not spin (the guard stopped the spindle): a stopped
//! burr cuts nothing, so the material inside its sphere pushes it out, a penalty contact.
//!
//! The model: the filled material inside the burr sphere ([`super::Bone::overlap`]) is read
//! as a spherical cap of the same volume, `V = π h² (3r − h) / 3`, whose depth `h` is the
//! contact's penetration; the force on the tool is `(k h + c ḣ)` along the normal from the
//! material's centroid to the burr centre (Kelvin–Voigt, `ḣ = −v·n̂` the approach rate, the
//! force never pulls), frictionless along the surface: a held burr may slide along the bone,
//! the conservative case for the safety boundary.
//!
//! # Stiffness, a prior
//!
//! The true contact is far stiffer than anything the hand can push through: a 3 mm sphere on
//! 50 PCF bone foam (compressive modulus about 1 GPa) has a Hertz stiffness above 10⁶ N/m at
//! 1 N, in series with the tool's 5 × 10⁵ N/m (`[unit] tool_stiffness_n_per_mm`). Neither can
//! be stepped explicitly at 1 kHz on the tool's 0.35 kg, and the 0.2 mm voxels quantise the
//! depth to tens of µm, so the contact is a stand-in: `contact_stiffness_n_per_mm` = 20 N/mm
//! (20× the hand's stiffest grip, 1000 N/m, SPEC §6), a prior over 10–100 N/mm. What it
//! decides is how far the hand's few newtons sink a stopped burr into the bone, 0.2 mm at
//! 4 N. The explicit spring does not hold the whole range: at 100 N/mm guarded safety runs
//! burst 26–46 mm through the boundary (5 of 94, README), so the stable upper end is lower
//! and not yet measured; the safety statistics are reported at the default only. The damping
//! `c = k τ` with τ = 5 ms (about 0.6 of critical on the tool's mass at 20 N/mm).

use nalgebra::Vector3;

/// Relaxation time τ = c / k of the contact's damper (s).
pub const CONTACT_DAMPING_TIME_S: f64 = 0.005;

/// Default contact stiffness (N/m).
pub const DEFAULT_CONTACT_STIFFNESS_N_PER_M: f64 = 2.0e4;

/// Depth (m) of the spherical cap of a sphere of radius `r` whose volume is `v`, by bisection
/// (the cap's volume is monotone in its depth on [0, 2r]).
pub fn cap_depth_m(v: f64, r: f64) -> f64 {
    let full = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    if !(v > 0.0 && r > 0.0) {
        return 0.0;
    }
    if v >= full {
        return 2.0 * r;
    }
    let cap = |h: f64| std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0;
    let (mut lo, mut hi) = (0.0, 2.0 * r);
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if cap(mid) < v {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The force (N, bone frame) of the material (`volume_m3` with centroid `centroid`) inside a
/// stopped burr of radius `radius_m` at `centre` moving at `velocity` (bone frame), for the
/// contact stiffness `k_n_per_m`.
pub fn idle_contact_force(
    k_n_per_m: f64,
    volume_m3: f64,
    centroid: Option<Vector3<f64>>,
    centre: &Vector3<f64>,
    radius_m: f64,
    velocity: &Vector3<f64>,
) -> Vector3<f64> {
    let Some(c) = centroid else {
        return Vector3::zeros();
    };
    let d = centre - c;
    let n = d.norm();
    if !(n > 0.0 && n.is_finite()) {
        return Vector3::zeros();
    }
    let normal = d / n;
    let h = cap_depth_m(volume_m3, radius_m);
    let approach = if velocity.iter().all(|x| x.is_finite()) {
        -velocity.dot(&normal)
    } else {
        0.0
    };
    let f = k_n_per_m * (h + CONTACT_DAMPING_TIME_S * approach);
    normal * f.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_depth_inverts_the_cap_volume() {
        let r = 1.5e-3;
        for h in [1e-5, 2e-4, 1.5e-3, 2.9e-3] {
            let v = std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0;
            assert!((cap_depth_m(v, r) - h).abs() < 1e-12, "{h}");
        }
        assert_eq!(cap_depth_m(0.0, r), 0.0);
        assert_eq!(cap_depth_m(1.0, r), 2.0 * r);
    }

    #[test]
    fn the_bone_pushes_a_stopped_burr_out_and_never_pulls() {
        let r = 1.5e-3;
        let centre = Vector3::new(0.0, 0.0, -1.0e-3);
        // Material below the burr: the force points up, k h at rest.
        let below = Some(Vector3::new(0.0, 0.0, -2.3e-3));
        let v = 1e-9;
        let f = idle_contact_force(2e4, v, below, &centre, r, &Vector3::zeros());
        assert!(f.x == 0.0 && f.y == 0.0 && f.z > 0.0);
        assert!((f.z - 2e4 * cap_depth_m(v, r)).abs() < 1e-12);
        // Moving into it stiffens the push; leaving it fast enough, no pull.
        let into = idle_contact_force(2e4, v, below, &centre, r, &Vector3::new(0.0, 0.0, -0.01));
        assert!(into.z > f.z);
        let out = idle_contact_force(2e4, v, below, &centre, r, &Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(out, Vector3::zeros());
        assert_eq!(
            idle_contact_force(2e4, 0.0, None, &centre, r, &Vector3::zeros()),
            Vector3::zeros()
        );
    }
}
