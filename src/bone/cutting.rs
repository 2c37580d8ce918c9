//! Specific-energy cutting force (docs/references.md §6: "force × feed speed ≈ u × removal rate; u is a
//! calibration constant").

use super::error::{invalid, BoneError};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Feed speed below which the feed force fades linearly to zero, m/s (0.5 mm/s, a quarter of
/// the nominal 2 mm/s feed): `F = u·A·min(|v| / v_min, 1)`. From docs/references.md §6's balance
/// `F·|v| = u·MRR` with `MRR = A·|v|`, regularised as `F = u·MRR / max(|v|, v_min)`: a burr
/// standing still in material removes nothing and is pushed by nothing.
pub const MIN_FEED_SPEED_M_PER_S: f64 = 0.5e-3;

/// What the force model needs of the material being cut ([`super::Bone`] is one).
pub trait Material {
    /// The engaged cross-section (m²) of a burr of `radius_m` at `c` moving along the unit
    /// vector `dir`, and the unit vector from `c` towards the engaged material
    /// (for the bone, see the implementation on [`super::Bone`]).
    fn engaged(
        &self,
        c: &Vector3<f64>,
        radius_m: f64,
        dir: &Vector3<f64>,
    ) -> (f64, Option<Vector3<f64>>);
}

/// Parameters of the cutting-force model (SI units).
///
/// # Defaults and their sources
///
/// * `specific_energy_j_per_m3` u = 2.5 × 10⁵ J/m³ (0.25 N/mm²). No measured feed-force
///   specific energy of Sawbones 50 PCF foam or of cancellous bone under a high-speed burr was
///   found in the stored literature, so u is calibrated on a reported burring force: Clinical
///   Biomechanics 2023 (S0268-0033(23)00029-3, fluted burr vs fluteless resurfacing tool in
///   cadaveric metatarsals) burred bone at the "common cutting forces" of 1.0 N and 1.7 N. With
///   the nominal cut (3 mm burr centred 1 mm below the surface, groove depth 2.5 mm, cross-section
///   A = 6.29 mm², [`groove_cross_section_m2`]) the steady feed force is u·A = 1.57 N, between
///   those two loads. Note the size: u here is an *effective feed* specific energy, about two
///   orders of magnitude below any crushing strength of bone or bone foam (tens of MPa), because
///   the spindle, not the feed, supplies almost all the cutting power (u_material · MRR ≈ 0.6 W at
///   50 MPa and 12.6 mm³/s, against 1.5 N × 2 mm/s = 3 mW of feed power). It is a calibration
///   constant (docs/references.md §6), not a material property.
/// * `friction_coefficient` μ = 0.3: the order of measured bone-tissue friction (Shacham,
///   Castel & Gefen, J. Biomech. Eng. 132(8), 2010: bone-muscle μ 0.29–0.36, plateau ≈ 0.3). No
///   burr-on-bone "walking" coefficient was found; treat it as a calibration constant too.
/// * `spindle_rpm` 15 000 (the paper's grinder, docs/references.md §2). Only its sign (rotation sense about
///   the spindle axis) and whether it is zero enter the model.
/// * `filter_time_constant_s` 20 ms: the burr velocity, whose direction is the feed's, is
///   low-pass filtered (tremor turns it at 6–12 Hz; the window is the one the earlier
///   removal-rate model used: a 100 ms window destabilised the hand–tool loop, 10 mm
///   excursions).
/// * `max_force_n` 10 N: a clamp (a buried burr's `u·πr²` is 1.8 N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CuttingModel {
    /// Effective specific cutting energy u of the feed, J/m³ (= N/m²).
    pub specific_energy_j_per_m3: f64,
    /// Ratio of the tangential ("walking") friction force to the feed-resisting force.
    pub friction_coefficient: f64,
    /// Spindle speed, rpm; the sign gives the rotation sense about the spindle axis
    /// (right-hand rule); 0 = spindle stopped (no walking force).
    pub spindle_rpm: f64,
    /// Time constant of the first-order low-pass filter on the burr's velocity, s (0 = none).
    pub filter_time_constant_s: f64,
    /// Largest force magnitude returned, N.
    pub max_force_n: f64,
}

impl Default for CuttingModel {
    fn default() -> Self {
        Self {
            specific_energy_j_per_m3: 2.5e5,
            friction_coefficient: 0.3,
            spindle_rpm: 15_000.0,
            filter_time_constant_s: 0.020,
            max_force_n: 10.0,
        }
    }
}

impl CuttingModel {
    /// Checks every field; the error names the first invalid one.
    pub fn validate(&self) -> Result<(), BoneError> {
        let checks: [(&'static str, f64, bool); 5] = [
            (
                "specific_energy_j_per_m3",
                self.specific_energy_j_per_m3,
                false,
            ),
            ("friction_coefficient", self.friction_coefficient, true),
            ("spindle_rpm", self.spindle_rpm, true),
            ("filter_time_constant_s", self.filter_time_constant_s, true),
            ("max_force_n", self.max_force_n, false),
        ];
        for (field, v, zero_ok) in checks {
            if !v.is_finite() {
                return Err(invalid(field, format!("must be finite, got {v}")));
            }
            if field == "spindle_rpm" {
                continue; // any sign
            }
            if v < 0.0 || (v == 0.0 && !zero_ok) {
                let bound = if zero_ok { "≥ 0" } else { "> 0" };
                return Err(invalid(field, format!("must be {bound}, got {v}")));
            }
        }
        Ok(())
    }

    /// The analytic steady state of a straight cut at constant speed with the engaged
    /// cross-section `A`: `u·A` (for `|v| ≥ v_min`), N.
    pub fn steady_state_feed_force_n(&self, cross_section_m2: f64) -> f64 {
        self.specific_energy_j_per_m3 * cross_section_m2
    }
}

/// Area of the groove cross-section cut by a sphere of `radius_m` whose centre is
/// `centre_depth_m` below the flat top face (`z = −centre_depth`): the part of the burr's disk
/// below `z = 0`, `πr² − r² acos(d/r) + d √(r² − d²)`, m² (0 above the surface, πr² when buried).
pub fn groove_cross_section_m2(radius_m: f64, centre_depth_m: f64) -> f64 {
    let r = radius_m;
    let d = centre_depth_m.clamp(-r, r);
    std::f64::consts::PI * r * r - r * r * (d / r).acos() + d * (r * r - d * d).max(0.0).sqrt()
}

/// The stateful force model: call [`CuttingForce::step`] once per time step, after
/// [`super::Bone::cut`] at the burr's pose.
///
/// Model (docs/references.md §6, specific energy: `F·|v| = u·MRR`, and for a steady cut `MRR = A·|v|`, so
/// `F = u·A`): the feed-resisting force is `u·A·min(|v| / v_min, 1)` along `−v̂`, `v` the burr's
/// velocity relative to the bone (low-pass filtered, exact discretisation
/// `α = 1 − e^{−Δt/τ}`) and `A` the engaged cross-section: the projection on the plane normal
/// to `v̂` of the material touching the burr's front, from the voxels within two voxels of its
/// surface ([`Material::engaged`] of [`super::Bone`]). It is a function of where the burr is
/// in the material, not of how many voxels happened to vanish in the step: the earlier
/// estimate `A = MRR/|v|` (removed volume over speed) burst to 3–7 N whenever several voxel
/// layers vanished together while the burr slowed, and those bursts set the loop closures'
/// largest errors (BENCHMARKS.md). The walking
/// friction is `μ·F` along `−(ω̂ × n̂)/|ω̂ × n̂|`, opposite to the burr surface's velocity at
/// the contact, `n̂` the unit vector from the burr centre to the engaged material's centroid and
/// `ω̂` the spindle axis signed by the rotation sense; zero when the spindle is stopped or
/// `n̂ ∥ ω̂`. The sum is clamped to `max_force_n`. The result is the force on the tool, bone
/// frame, N. A burr that does not cut (its spindle stopped) feels none of it.
#[derive(Debug, Clone, PartialEq)]
pub struct CuttingForce {
    model: CuttingModel,
    velocity: Vector3<f64>,
    area_m2: f64,
    feed: Vector3<f64>,
    friction: Vector3<f64>,
    total: Vector3<f64>,
}

impl CuttingForce {
    /// A force model at rest.
    pub fn new(model: CuttingModel) -> Self {
        Self {
            model,
            velocity: Vector3::zeros(),
            area_m2: 0.0,
            feed: Vector3::zeros(),
            friction: Vector3::zeros(),
            total: Vector3::zeros(),
        }
    }

    /// The model parameters.
    pub fn model(&self) -> &CuttingModel {
        &self.model
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        *self = Self::new(self.model);
    }

    /// Advances one step of `dt_s` and returns the force on the tool (bone frame, N) of a burr
    /// of `radius_m` centred at `centre_bone` in `bone`, moving at `velocity_m_per_s` relative
    /// to it; `cutting` says whether it cuts (its spindle runs and the bone was cut at this
    /// pose), `spindle_axis` is the spindle's unit axis. A `dt_s ≤ 0` changes nothing and
    /// returns the previous force.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        bone: &impl Material,
        centre_bone: &Vector3<f64>,
        radius_m: f64,
        cutting: bool,
        dt_s: f64,
        velocity_m_per_s: &Vector3<f64>,
        spindle_axis: &Vector3<f64>,
    ) -> Vector3<f64> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return self.total;
        }
        let m = &self.model;
        let alpha = if m.filter_time_constant_s > 0.0 {
            1.0 - (-dt_s / m.filter_time_constant_s).exp()
        } else {
            1.0
        };
        if velocity_m_per_s.iter().all(|v| v.is_finite()) {
            self.velocity += (velocity_m_per_s - self.velocity) * alpha;
        }
        self.area_m2 = 0.0;
        self.feed = Vector3::zeros();
        self.friction = Vector3::zeros();
        let speed = self.velocity.norm();
        if cutting && speed > 1e-9 {
            let dir = self.velocity / speed;
            let (area, towards) = bone.engaged(centre_bone, radius_m, &dir);
            self.area_m2 = area;
            let magnitude = m.specific_energy_j_per_m3
                * self.area_m2
                * (speed / MIN_FEED_SPEED_M_PER_S).min(1.0);
            self.feed = -dir * magnitude;
            let axis_norm = spindle_axis.norm();
            let spinning = m.spindle_rpm != 0.0 && axis_norm > 0.0;
            if let Some(n) = towards.filter(|_| spinning) {
                let omega = spindle_axis / axis_norm * m.spindle_rpm.signum();
                let t = omega.cross(&n);
                let tn = t.norm();
                if tn > 1e-9 {
                    self.friction = -t / tn * (m.friction_coefficient * magnitude);
                }
            }
        }
        let mut total = self.feed + self.friction;
        let f = total.norm();
        if f > m.max_force_n {
            total *= m.max_force_n / f;
        }
        self.total = total;
        total
    }

    /// The engaged cross-section of the last step, m² (0 when not cutting).
    pub fn engaged_area_m2(&self) -> f64 {
        self.area_m2
    }

    /// The feed-resisting component of the last force, before the clamp, N.
    pub fn feed_force(&self) -> Vector3<f64> {
        self.feed
    }

    /// The walking-friction component of the last force, before the clamp, N.
    pub fn friction_force(&self) -> Vector3<f64> {
        self.friction
    }

    /// The last returned (clamped) force on the tool, N.
    pub fn force(&self) -> Vector3<f64> {
        self.total
    }
}
