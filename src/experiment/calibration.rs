//! Kinematic calibration of one unit (beyond the paper): its burr measured by a CMM at poses
//! that span the stroke, the unit's parameters identified by Levenberg–Marquardt, written as a
//! calibration file ([`crate::sources::calibration`]).

pub use crate::sources::calibration::{read_calibration, CalibrationFile, NominalMm, FORMAT};
use controller::asbuilt::{AsBuilt, N_PARAMS};
use controller::handheld::HandheldGeometry;
use serde::Serialize;

/// One measurement of the calibration: the encoders' slider positions and the measured burr
/// centre (base frame, m).
#[derive(Clone, Copy, Debug)]
pub struct Measurement {
    /// Slider positions read by the encoders (m).
    pub q: nalgebra::Vector3<f64>,
    /// The burr centre as the CMM measured it (m).
    pub p: nalgebra::Vector3<f64>,
}

/// The calibration poses: a 5 × 5 × 5 grid of burr positions, ±8 mm in x and y and ±10 mm in z
/// about the paper's target centre, kept where the nominal IK puts every slider within its
/// stroke. The grid spans the sliders' stroke, so the axis tilts (seen only through q) and the
/// link lengths (seen through the limbs' inclination) are identifiable; a test checks the rank.
pub fn poses(g: &HandheldGeometry) -> Vec<nalgebra::Vector3<f64>> {
    let c = controller::handheld::PAPER_TARGET_CENTRE_M;
    let mut v = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                let s = |n: usize| n as f64 / 2.0 - 1.0;
                let p = nalgebra::Vector3::new(
                    c[0] + 8e-3 * s(i),
                    c[1] + 8e-3 * s(j),
                    c[2] + 10e-3 * s(k),
                );
                if let Ok(q) = controller::handheld::ik(g, &p) {
                    if q.iter().all(|x| (0.0..=g.stroke_m).contains(x)) {
                        v.push(p);
                    }
                }
            }
        }
    }
    v
}

/// The identification of one unit.
#[derive(Clone, Debug, Serialize)]
pub struct Identification {
    /// Parameter names.
    pub names: Vec<String>,
    /// The unit's true parameters.
    pub truth: Vec<f64>,
    /// The nominal parameters (the start).
    pub nominal: Vec<f64>,
    /// The identified parameters.
    pub identified: Vec<f64>,
    /// Each parameter's predicted sd from the measurement noise, σ·sqrt(diag((JᵀJ)⁻¹)).
    pub predicted_sd: Vec<f64>,
    /// Singular values of the identification Jacobian (m per unit parameter), largest first.
    pub singular_values: Vec<f64>,
    /// RMS of the residuals after the fit (mm).
    pub residual_rms_mm: f64,
    /// Poses measured.
    pub poses: usize,
    /// Whether MINPACK's termination reports success.
    pub converged: bool,
}

/// Whether parameter `i` is identified from the poses (the link lengths are not: see
/// [`identify`]).
pub fn is_identified(i: usize) -> bool {
    i % 6 != 5
}

/// Least squares of the measured burr centres against the kinematics with the identified
/// parameters θ (the others held at `fixed`).
struct Problem<'a> {
    theta: nalgebra034::DVector<f64>,
    fixed: [f64; N_PARAMS],
    data: &'a [Measurement],
    stroke_m: f64,
}

impl Problem<'_> {
    fn kin(&self) -> AsBuilt {
        let mut p = self.fixed;
        let mut it = self.theta.iter();
        for (i, v) in p.iter_mut().enumerate() {
            if is_identified(i) {
                *v = *it.next().unwrap_or(v);
            }
        }
        AsBuilt::from_params(&p, self.stroke_m)
    }
}

impl levenberg_marquardt::LeastSquaresProblem<f64, nalgebra034::Dyn, nalgebra034::Dyn>
    for Problem<'_>
{
    type ResidualStorage = nalgebra034::VecStorage<f64, nalgebra034::Dyn, nalgebra034::U1>;
    type JacobianStorage = nalgebra034::VecStorage<f64, nalgebra034::Dyn, nalgebra034::Dyn>;
    type ParameterStorage = nalgebra034::VecStorage<f64, nalgebra034::Dyn, nalgebra034::U1>;

    fn set_params(&mut self, x: &nalgebra034::DVector<f64>) {
        self.theta.copy_from(x);
    }

    fn params(&self) -> nalgebra034::DVector<f64> {
        self.theta.clone()
    }

    fn residuals(&self) -> Option<nalgebra034::DVector<f64>> {
        let k = self.kin();
        let mut r = nalgebra034::DVector::zeros(3 * self.data.len());
        for (j, m) in self.data.iter().enumerate() {
            let p = k.fk(&m.q).ok()?;
            for a in 0..3 {
                r[3 * j + a] = p[a] - m.p[a];
            }
        }
        Some(r)
    }

    fn jacobian(&self) -> Option<nalgebra034::DMatrix<f64>> {
        let k = self.kin();
        let cols: Vec<usize> = (0..N_PARAMS).filter(|&i| is_identified(i)).collect();
        let mut jac = nalgebra034::DMatrix::zeros(3 * self.data.len(), cols.len());
        for (j, m) in self.data.iter().enumerate() {
            let pj = k.param_jacobian(&m.q).ok()?;
            for a in 0..3 {
                for (c, &col) in cols.iter().enumerate() {
                    jac[(3 * j + a, c)] = pj[(a, col)];
                }
            }
        }
        Some(jac)
    }
}

/// Identifies the unit's parameters from `data` (Levenberg–Marquardt from the nominal
/// kinematics of `g`); `cmm_sd_m` sizes the predicted sd; `truth` is reported beside.
///
/// The link lengths `link_lengths_m` are measured on the parts before assembly (a CMM reads a
/// link's two ball centres directly) and held fixed: from burr positions alone a link's length
/// and its limb's c_z are nearly collinear (the links stand within 20° of the z axis), so
/// identifying both would trade one against the other. The other 15 parameters are identified.
pub fn identify(
    g: &HandheldGeometry,
    data: &[Measurement],
    cmm_sd_m: f64,
    link_lengths_m: [f64; 3],
    truth: &AsBuilt,
) -> Result<(AsBuilt, Identification), String> {
    let nominal = AsBuilt::nominal(g);
    let mut fixed = nominal.params();
    for (i, l) in link_lengths_m.iter().enumerate() {
        fixed[6 * i + 5] = *l;
    }
    let start: Vec<f64> = (0..N_PARAMS)
        .filter(|&i| is_identified(i))
        .map(|i| fixed[i])
        .collect();
    let problem = Problem {
        theta: nalgebra034::DVector::from_column_slice(&start),
        fixed,
        data,
        stroke_m: g.stroke_m,
    };
    let (fit, report) = levenberg_marquardt::LevenbergMarquardt::new()
        .with_xtol(1e-15)
        .with_ftol(1e-15)
        .minimize(problem);
    let k = fit.kin();
    let jac = levenberg_marquardt::LeastSquaresProblem::jacobian(&fit)
        .ok_or("the identified kinematics do not reach every measured pose")?;
    let res = levenberg_marquardt::LeastSquaresProblem::residuals(&fit)
        .ok_or("the identified kinematics do not reach every measured pose")?;
    let jt_j = jac.transpose() * &jac;
    let cov = jt_j.clone().try_inverse().ok_or(
        "the identification Jacobian is rank-deficient: the poses do not identify every parameter",
    )?;
    let svd = jac.svd(false, false);
    let mut sv: Vec<f64> = svd.singular_values.iter().cloned().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    let n = res.len().max(1) as f64;
    Ok((
        k,
        Identification {
            names: AsBuilt::param_names()
                .iter()
                .map(|s| s.to_string())
                .collect(),
            truth: truth.params().to_vec(),
            nominal: nominal.params().to_vec(),
            identified: k.params().to_vec(),
            predicted_sd: {
                let mut c = 0;
                (0..N_PARAMS)
                    .map(|i| {
                        if is_identified(i) {
                            c += 1;
                            cmm_sd_m * cov[(c - 1, c - 1)].max(0.0).sqrt()
                        } else {
                            cmm_sd_m
                        }
                    })
                    .collect()
            },
            singular_values: sv,
            residual_rms_mm: (res.norm_squared() / n).sqrt() * 1e3,
            poses: data.len(),
            converged: report.termination.was_successful(),
        },
    ))
}

/// Measures the unit of `model` at every calibration pose (commanded through the nominal IK)
/// with a CMM of per-axis sd `cmm_sd_m`, noise from `seed`.
pub fn measure(
    model: &crate::run::Model,
    cmm_sd_m: f64,
    seed: u64,
) -> Result<Vec<Measurement>, crate::output::UserError> {
    use rand::SeedableRng;
    let mut bench = super::bench::Bench::new(model, seed)?;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut gauss = crate::disturbance::Gaussian::default();
    let mut out = Vec::new();
    for p in poses(&model.geometry) {
        let Ok(q) = controller::handheld::ik(&model.geometry, &p) else {
            continue;
        };
        let truth = bench.move_to(&q);
        let noise = gauss.vector3(&mut rng, cmm_sd_m);
        out.push(Measurement {
            q: bench.encoders(),
            p: truth + noise,
        });
    }
    Ok(out)
}

/// The unit's link lengths as a CMM measures them on the parts (true length + noise of sd
/// `cmm_sd_m` on each ball centre's axial coordinate, the pair's mean per limb).
pub fn measure_links(model: &crate::run::Model, cmm_sd_m: f64, seed: u64) -> [f64; 3] {
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 0x6c69_6e6b);
    let mut gauss = crate::disturbance::Gaussian::default();
    std::array::from_fn(|i| {
        // Two links, two ball centres each: the mean of two lengths, each the difference of two
        // readings.
        let noise: f64 = (0..4).map(|_| gauss.sample(&mut rng)).sum::<f64>() * cmm_sd_m / 2.0;
        model.truth.limbs[i].l + noise
    })
}

/// Measurements of kinematics `truth` itself at `poses` (the IK's slider positions, the pose
/// plus CMM noise of sd `cmm_sd_m`): the identification's check without the simulated world.
pub fn synthetic(
    truth: &AsBuilt,
    poses: &[nalgebra::Vector3<f64>],
    cmm_sd_m: f64,
    seed: u64,
) -> Vec<Measurement> {
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut gauss = crate::disturbance::Gaussian::default();
    poses
        .iter()
        .filter_map(|p| {
            let q = truth.ik(p).ok()?;
            let noise = gauss.vector3(&mut rng, cmm_sd_m);
            Some(Measurement { q, p: p + noise })
        })
        .collect()
}
