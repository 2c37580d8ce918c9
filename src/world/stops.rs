//! The ball joints' swivel stops: each limb's links may turn at most γ_max from their home
//! direction (the cone reading of γ, docs/references.md §2: a ball joint's socket is mounted
//! along the link's home direction, and its stud swivels in a cone about it).
//!
//! The stop acts where the drives act, the same for both backends: a slider velocity that
//! would turn a link past its stop within the step is taken out of the drives' targets (the
//! least change that keeps every limb at or inside its cone). In the mechanism a stop blocks
//! the sliders' motion towards it, as a stalled drive would; with the sliders held by their
//! drives, the platform cannot move past it either (its pose is the sliders' function). What
//! this leaves out is the load the stop itself carries: the drives carry it instead.

use controller::asbuilt::AsBuilt;
use nalgebra::{Matrix3, Vector3};

/// The swivel stops of one unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwivelStops {
    /// The unit's true kinematics.
    kin: AsBuilt,
    /// Each limb's unit link direction at home.
    home: [Vector3<f64>; 3],
    /// cos γ_max.
    cos_max: f64,
    /// γ_max (rad).
    max_rad: f64,
    /// Where the swivels were last computed: the slider positions, the largest swivel there
    /// (rad) and a bound on its rate per slider travel there (rad/m). Until the bound can reach
    /// the stop, [`SwivelStops::limit`] needs no kinematics.
    cache: Option<(Vector3<f64>, f64, f64)>,
}

impl SwivelStops {
    /// Stops of `gamma_max_rad` about the link directions of `kin` at the slider positions
    /// `q_home`; None when the unit cannot be closed there.
    pub fn new(kin: AsBuilt, q_home: &Vector3<f64>, gamma_max_rad: f64) -> Option<Self> {
        let d = kin.link_vectors(q_home).ok()?;
        Some(SwivelStops {
            kin,
            home: d.map(|v| v.normalize()),
            cos_max: gamma_max_rad.cos(),
            max_rad: gamma_max_rad,
            cache: None,
        })
    }

    /// Each limb's swivel from its home direction at slider positions `q` (rad).
    pub fn angles(&self, q: &Vector3<f64>) -> Option<[f64; 3]> {
        let d = self.kin.link_vectors(q).ok()?;
        Some(std::array::from_fn(|i| {
            (d[i].dot(&self.home[i]) / d[i].norm())
                .clamp(-1.0, 1.0)
                .acos()
        }))
    }

    /// The slider velocities `v` (m/s) with what would take a limb past its stop within `dt`
    /// at positions `q` removed: unchanged (bit for bit) when no limb would pass it.
    pub fn limit(&mut self, q: &Vector3<f64>, v: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        if let Some((qc, worst, rate)) = self.cache {
            // The swivel moves by at most `rate` per metre of slider travel (twice the rate at
            // the cached point: the mechanism's Jacobian changes little over millimetres).
            if worst + rate * ((q - qc).norm() + v.norm() * dt) < self.max_rad {
                return *v;
            }
        }
        let (Ok(d), Ok(jac)) = (self.kin.link_vectors(q), self.kin.jacobian(q)) else {
            return *v;
        };
        // cos γ_i = d_i·h_i / l_i; its rate per slider velocity r_i = h_iᵀ (J − u_i e_iᵀ) / l_i.
        // |J − u_i e_iᵀ| / l_i bounds the rate of limb i's direction per slider travel: twice
        // the largest is the cache's bound.
        let mut rows = [Vector3::zeros(); 3];
        let mut cos = [0.0; 3];
        let mut rate = 0.0f64;
        for i in 0..3 {
            let l = self.kin.limbs[i].l;
            let mut dd = jac;
            let u = self.kin.limbs[i].u;
            for k in 0..3 {
                dd[(k, i)] -= u[k];
            }
            rows[i] = dd.transpose() * self.home[i] / l;
            cos[i] = d[i].dot(&self.home[i]) / l;
            rate = rate.max(dd.norm() / l);
        }
        // The cache: the largest swivel here and the rate's bound.
        let worst = cos
            .iter()
            .map(|c| c.clamp(-1.0, 1.0).acos())
            .fold(0.0, f64::max);
        self.cache = Some((*q, worst, 2.0 * rate));
        // Active set: a limb that would end the step beyond its stop is held at it.
        let mut active = [false; 3];
        let mut out = *v;
        for _ in 0..3 {
            let mut changed = false;
            for i in 0..3 {
                if !active[i] && cos[i] + dt * rows[i].dot(&out) < self.cos_max {
                    active[i] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
            // The least change of v with r_i·v' = (cos_max − cos_i)/dt on the active limbs
            // (a limb already beyond its stop is brought back to it).
            let idx: Vec<usize> = (0..3).filter(|&i| active[i]).collect();
            let n = idx.len();
            let mut g = Matrix3::<f64>::identity();
            let mut w = Vector3::zeros();
            for (a, &i) in idx.iter().enumerate() {
                for (b, &k) in idx.iter().enumerate() {
                    g[(a, b)] = rows[i].dot(&rows[k]);
                }
                w[a] = (self.cos_max - cos[i]) / dt - rows[i].dot(v);
            }
            let sub = g.view((0, 0), (n, n)).into_owned();
            let Some(inv) = sub.try_inverse() else {
                return Vector3::zeros();
            };
            let lambda = inv * w.rows(0, n);
            out = *v;
            for (a, &i) in idx.iter().enumerate() {
                out += rows[i] * lambda[a];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::handheld::HandheldGeometry;

    #[test]
    fn a_motion_towards_the_stop_ends_at_it_and_one_away_is_untouched() {
        let g = HandheldGeometry::paper_optimum();
        let kin = AsBuilt::nominal(&g);
        let home = controller::fixture::home_q(&g);
        let mut stops = SwivelStops::new(kin, &home, 15f64.to_radians()).unwrap();
        assert!(stops.angles(&home).unwrap().iter().all(|a| a.abs() < 1e-7));
        // Slider 1 down, the others up: the platform moves sideways and limb 1 turns.
        let v = Vector3::new(-5e-3, 5e-3, 5e-3);
        let dt = 1e-3;
        let mut q = home;
        let mut stopped = false;
        for _ in 0..3000 {
            let w = stops.limit(&q, &v, dt);
            if w != v {
                stopped = true;
            }
            q += w * dt;
            if q.iter().any(|x| !(0.0..=g.stroke_m).contains(x)) {
                break;
            }
        }
        assert!(stopped, "the stop never acted");
        let worst = stops.angles(&q).unwrap().into_iter().fold(0.0, f64::max);
        assert!(
            (worst - 15f64.to_radians()).abs() < 0.01f64.to_radians(),
            "ended at {}°",
            worst.to_degrees()
        );
        // Inside the cone nothing changes, bit for bit.
        assert_eq!(stops.limit(&home, &v, dt), v);
    }
}
