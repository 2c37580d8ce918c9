//! The CMM's procedures of the positioning experiment as the paper performs it
//! (docs/references.md §4): the robot's base frame established from probings of the base's
//! structural features, and the burr's geometric centre as the centre of a sphere fitted to
//! points probed on it. Each probed point carries the CMM's noise (per-axis sd).
//!
//! The base offers three datum features (`models/README.md`): its mounting face (a plane, the
//! frame's xy plane), a central bore (its axis the frame's z, its centre the origin) and a slot
//! along the x axis (towards slider 1), whose side face gives the x direction. Where they sit
//! relative to the mechanism is the unit's ([`crate::sources::unit::Deviations::datum`]).

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

/// Points probed on the mounting face (on a circle of 40 mm radius).
pub const PLANE_POINTS: usize = 8;
/// Points probed in the bore (radius 10 mm, 5 mm deep).
pub const BORE_POINTS: usize = 8;
/// Points probed along the slot's side face (x from 10 to 40 mm, 3 mm off the axis).
pub const SLOT_POINTS: usize = 4;
/// Points probed on the burr: one at its pole and two rings of four (45° and 80° from the
/// tool axis), the part of the sphere the shank leaves free.
pub const BURR_POINTS: usize = 9;

/// The frame the CMM establishes from the features of a base whose datum frame is `datum`
/// (base frame): the plane fitted to the face's points, the bore's circle fitted in it, the
/// slot's line; `noise` draws one per-axis error (m) per call.
pub fn establish_frame(
    datum: &Isometry3<f64>,
    noise: &mut dyn FnMut() -> Vector3<f64>,
) -> Isometry3<f64> {
    let probe = |p: Vector3<f64>, noise: &mut dyn FnMut() -> Vector3<f64>| {
        (datum * Point3::from(p)).coords + noise()
    };
    let ring = |n: usize, r: f64, z: f64| -> Vec<Vector3<f64>> {
        (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
                Vector3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    };
    let plane: Vec<_> = ring(PLANE_POINTS, 0.040, 0.0)
        .into_iter()
        .map(|p| probe(p, noise))
        .collect();
    let bore: Vec<_> = ring(BORE_POINTS, 0.010, -0.005)
        .into_iter()
        .map(|p| probe(p, noise))
        .collect();
    let slot: Vec<_> = (0..SLOT_POINTS)
        .map(|k| probe(Vector3::new(0.010 + 0.010 * k as f64, 0.003, -0.002), noise))
        .collect();
    // The plane: its normal is the least principal direction of the points.
    let centroid = |v: &[Vector3<f64>]| v.iter().sum::<Vector3<f64>>() / v.len() as f64;
    let c = centroid(&plane);
    let cov: Matrix3<f64> = plane.iter().map(|p| (p - c) * (p - c).transpose()).sum();
    let eig = cov.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let mut z = eig.eigenvectors.column(k).into_owned();
    if z.dot(&(datum.rotation * Vector3::z())) < 0.0 {
        z = -z;
    }
    // In-plane coordinates of the bore's points: a circle fit (Kåsa's linear least squares).
    let e1 = (Vector3::x() - z * z.x).normalize();
    let e2 = z.cross(&e1);
    let mut a = nalgebra::DMatrix::zeros(bore.len(), 3);
    let mut b = nalgebra::DVector::zeros(bore.len());
    for (i, p) in bore.iter().enumerate() {
        let (u, v) = ((p - c).dot(&e1), (p - c).dot(&e2));
        a[(i, 0)] = 2.0 * u;
        a[(i, 1)] = 2.0 * v;
        a[(i, 2)] = 1.0;
        b[i] = u * u + v * v;
    }
    let sol = a
        .svd(true, true)
        .solve(&b, 1e-18)
        .unwrap_or_else(|_| nalgebra::DVector::zeros(3));
    let origin = c + e1 * sol[0] + e2 * sol[1];
    // The slot's direction, in the plane.
    let sc = centroid(&slot);
    let scov: Matrix3<f64> = slot.iter().map(|p| (p - sc) * (p - sc).transpose()).sum();
    let se = scov.symmetric_eigen();
    let mut x = se.eigenvectors.column(se.eigenvalues.imax()).into_owned();
    x = (x - z * x.dot(&z)).normalize();
    if x.dot(&(datum.rotation * Vector3::x())) < 0.0 {
        x = -x;
    }
    let y = z.cross(&x);
    let rot = UnitQuaternion::from_matrix(&Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(Translation3::from(origin), rot)
}

/// The centre of a sphere of radius about `radius` fitted (Gauss–Newton, centre and radius
/// free) to points probed on a burr centred at `centre` (base frame), its tool axis along +z;
/// `noise` as for [`establish_frame`].
pub fn fit_burr(
    centre: &Vector3<f64>,
    radius: f64,
    noise: &mut dyn FnMut() -> Vector3<f64>,
) -> Vector3<f64> {
    let mut dirs = vec![Vector3::z()];
    for polar in [45f64, 80.0] {
        for k in 0..4 {
            let a = std::f64::consts::FRAC_PI_2 * k as f64;
            let t = polar.to_radians();
            dirs.push(Vector3::new(t.sin() * a.cos(), t.sin() * a.sin(), t.cos()));
        }
    }
    let pts: Vec<Vector3<f64>> = dirs.iter().map(|d| centre + d * radius + noise()).collect();
    // Start: the nominal radius inward from the mean point along the tool axis.
    let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let (mut c, mut r) = (mean - Vector3::z() * (0.5 * radius), radius);
    for _ in 0..20 {
        let mut jtj = nalgebra::Matrix4::<f64>::zeros();
        let mut jtr = nalgebra::Vector4::<f64>::zeros();
        for p in &pts {
            let d = p - c;
            let n = d.norm();
            let res = n - r;
            let j = nalgebra::Vector4::new(-d.x / n, -d.y / n, -d.z / n, -1.0);
            jtj += j * j.transpose();
            jtr += j * res;
        }
        let Some(step) = jtj.lu().solve(&(-jtr)) else {
            break;
        };
        c += Vector3::new(step[0], step[1], step[2]);
        r += step[3];
        if step.norm() < 1e-13 {
            break;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_probings_recover_the_frame_and_the_centre() {
        let datum = Isometry3::from_parts(
            Translation3::new(1e-4, -2e-4, 3e-5),
            UnitQuaternion::from_euler_angles(1e-3, -2e-3, 5e-3),
        );
        let f = establish_frame(&datum, &mut Vector3::zeros);
        assert!((f.translation.vector - datum.translation.vector).norm() < 1e-12);
        assert!(f.rotation.angle_to(&datum.rotation) < 1e-12);
        let c = Vector3::new(0.001, 0.002, 0.178);
        assert!((fit_burr(&c, 0.0015, &mut Vector3::zeros) - c).norm() < 1e-12);
    }

    #[test]
    fn with_the_cmm_s_noise_the_fits_err_by_micrometres() {
        use rand::SeedableRng;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let mut gauss = crate::disturbance::Gaussian::default();
        let mut noise = || gauss.vector3(&mut rng, 1e-6);
        let c = Vector3::new(0.0, 0.0, 0.178);
        let (mut worst_c, mut worst_f) = (0.0f64, 0.0f64);
        for _ in 0..200 {
            worst_c = worst_c.max((fit_burr(&c, 0.0015, &mut noise) - c).norm());
            // The frame's error where the burr is, 178 mm above the face.
            let f = establish_frame(&Isometry3::identity(), &mut noise);
            worst_f = worst_f.max((f * Point3::from(c)).coords.metric_distance(&c));
        }
        // Nine points on a cap of the 1.5 mm sphere: the centre within a few µm (measured
        // 200 fits: under 6 µm); the frame's tilt from eight points over 80 mm, times 178 mm:
        // under 20 µm.
        assert!(worst_c < 8e-6 && worst_c > 0.5e-6, "centre {worst_c}");
        assert!(worst_f < 25e-6 && worst_f > 1e-6, "frame {worst_f}");
    }
}
