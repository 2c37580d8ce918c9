//! The bone pressing on a burr that does not spin (the guard stopped the spindle): a stopped
//! burr cuts nothing, so the material it touches holds it.
//!
//! The model (`run::plant::Plant::cut`): the filled voxels about the burr
//! ([`super::Bone::patch`], taken again whenever the burr has moved 1 mm or a cut removed
//! something) are a parry `Voxels` collider on the bone's body, and a ball on the burr rests on
//! them through rapier's own contact: as stiff as the bone, against every voxel it touches (a
//! groove's floor and walls at once), with the cutting model's Coulomb friction of steel on
//! bone (`bone.friction_coefficient`, 0.3). A frictionless contact, the first reading, was not
//! the conservative one: a held burr pushed at an angle slid off the groove's wall and off the
//! block's side in air, below the boundary's plane (encoder fault, seed 99: 15 mm sideways in
//! 1.4 s). The ball is the burr less the voxels' half
//! diagonal (0.17 mm at 0.2 mm): a cut removes the voxels whose centres lie inside the burr,
//! so the voxels it leaves can reach that far into it, and a ball of the full radius would
//! start every stop interpenetrating the surface it had just cut (a 50–180 N kick at 300 N/mm).
//!
//! # Stiffness, a prior
//!
//! A 3 mm steel sphere on 50 PCF bone foam (compressive modulus about 1.1 GPa, ν ≈ 0.3) has
//! the Hertz stiffness `k = (6 E*² R F)^⅓`: 2.1 × 10⁵ N/m at 1 N, 3.2 × 10⁵ at 3 N,
//! 4.8 × 10⁵ at 10 N. So `contact_stiffness_n_per_mm` = 300 (the hand's few newtons), a prior
//! over 200–500 N/mm; the tool's own 500 N/mm (`[unit] tool_stiffness_n_per_mm`) comes in
//! series through the burr's deflection under the contact's force. rapier's soft contact is a
//! spring on the contact's projected mass, implicit, so the stiffness sets its natural
//! frequency `√(k/m)` and any of these holds at the 1 kHz step; its damping is raised until
//! 40 N fits under rapier's 3 mm/s position-correction cap (critically damped it creeps through
//! under a few newtons), so it settles with the time constant 40 N / (k · 3 mm/s), 44 ms at
//! 300 N/mm (the key's lowest, 100 N/mm, 0.13 s). The
//! bench's first contact, an explicit penalty spring on the overlap read as a spherical cap
//! ([`cap_depth_m`]) with one plane, did not: at 100 N/mm guarded runs burst 26–46 mm through the
//! boundary, the 20 N/mm it was held to let the hand's 19 N sink a stopped burr 0.95 mm, and
//! one plane cannot hold a burr between a groove's walls (it slid down one and through).

use nalgebra::Vector3;

/// Default contact stiffness (N/m): Hertz at 3 N, see the module docs.
pub const DEFAULT_CONTACT_STIFFNESS_N_PER_M: f64 = 3.0e5;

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

/// The direction in which the material inside a stopped burr at `centre` (its centroid
/// `centroid`, from [`super::Bone::overlap`]) pushes it: the unit normal out of the bone, from
/// the centroid to the burr centre (bone frame); `None` when nothing is inside the burr or the
/// centroid is its centre. The contact sets its stiffness along it (the projected mass).
pub fn contact_normal(
    centroid: Option<Vector3<f64>>,
    centre: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let d = centre - centroid?;
    let n = d.norm();
    (n > 0.0 && n.is_finite()).then(|| d / n)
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
    fn the_contact_normal_points_from_the_material_to_the_burr() {
        let centre = Vector3::new(0.0, 0.0, -1.0e-3);
        // Material below the burr: the normal faces up.
        let n = contact_normal(Some(Vector3::new(0.0, 0.0, -2.3e-3)), &centre).unwrap();
        assert!((n - Vector3::z()).norm() < 1e-12);
        // Material ahead along +x: it faces −x.
        let n = contact_normal(Some(Vector3::new(1.2e-3, 0.0, -1.0e-3)), &centre).unwrap();
        assert!((n + Vector3::x()).norm() < 1e-12);
        // Nothing inside, or a centroid at the centre: no normal.
        assert!(contact_normal(None, &centre).is_none());
        assert!(contact_normal(Some(centre), &centre).is_none());
    }
}
