//! The capstan (cable) drive of one of the master's position joints J1–J3 (docs/references.md §5: "Maxon DC
//! motor + encoder, cable/capstan drive: multi-turn single-layer winding in a helical grooved
//! drum, with a tensioner"): a two-mass model, motor rotor and joint coupled by the cable's
//! elasticity.
//!
//! ```text
//!  τ_cmd ──► motor rotor (J_r·N², friction) ══ cable k ══ joint (the link chain in rapier)
//! ```
//!
//! Everything is expressed on the joint side: the motor angle θ_m is the rotor angle divided by
//! the reduction N, the rotor inertia J_r appears as J_r·N², the motor torque as N·τ_motor, the
//! motor's friction as N times its friction torque. The cable acts as a torsional spring
//! k·(θ_m − θ_j) between rotor and joint: on the joint it is rapier's implicit multibody joint
//! spring (rest angle θ_m, updated every step), so a stiff cable on a light link stays stable;
//! on the rotor it is integrated here, sub-stepped (the rotor's cable mode is at
//! √(k / J_r N²) ≈ 1.5 kHz with the defaults, above the 1 kHz physics rate).
//!
//! Friction is Coulomb (Karnopp's stick–slip model: the rotor sticks while the net driving
//! torque stays below the friction level) plus viscous.

use crate::validate::{closed, Key, Problems};
use serde::{Deserialize, Serialize};

/// Parameters of one capstan drive. Defaults describe a maxon RE 40 (150 W) driving the joint
/// through a 10:1 single-stage capstan (see each field for the figure's source).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CapstanParams {
    /// Reduction N (motor turns per joint turn). Default 10: single-stage capstan drives are
    /// commonly 5:1 to 10:1 (the drum/sector radius ratio; here a 5 mm drum on a 50 mm sector).
    pub reduction: f64,
    /// Motor's maximum continuous torque (N·m, motor side): the limit of every rendered torque.
    /// Default 0.177 N·m: maxon RE 40, 150 W, 24 V catalogue nominal torque (about 0.18 N·m);
    /// 1.77 N·m at the joint, above the 1.2 N·m the arm's weight puts on J2 at mid-range.
    pub max_motor_torque_nm: f64,
    /// Rotor inertia (kg·m², motor side). Default 1.34e-5 (RE 40 catalogue: 134 g·cm²).
    pub rotor_inertia_kg_m2: f64,
    /// Torsional stiffness of the cable loop at the joint (N·m/rad). Default 2800: two strands
    /// of 0.6 mm 7×19 steel rope (EA ≈ 17 kN on the metallic section), 30 mm free span each,
    /// on a 50 mm sector: k = 2·(EA/ℓ)·r² ≈ 2.8e3 N·m/rad (a model choice: docs/references.md gives no
    /// figure).
    pub cable_stiffness_nm_per_rad: f64,
    /// Coulomb friction of motor and capstan, joint side (N·m). Default 0.02: a graphite-brush
    /// motor's no-load friction of about 2 mN·m times the reduction (capstans themselves are
    /// nearly frictionless; a model choice).
    pub coulomb_friction_nm: f64,
    /// Viscous friction, joint side (N·m·s/rad). Default 0.001 (a model choice).
    pub viscous_friction_nm_s: f64,
    /// Encoder counts per motor revolution (after quadrature). Default 16384: a 4096-line
    /// incremental encoder read ×4 (38 µrad per count at the joint with N = 10).
    pub encoder_counts_per_rev: u32,
}

impl Default for CapstanParams {
    fn default() -> Self {
        CapstanParams {
            reduction: 10.0,
            max_motor_torque_nm: 0.177,
            rotor_inertia_kg_m2: 1.34e-5,
            cable_stiffness_nm_per_rad: 2800.0,
            coulomb_friction_nm: 0.02,
            viscous_friction_nm_s: 0.001,
            encoder_counts_per_rev: 16384,
        }
    }
}

/// The `[master.capstan]` keys of a scenario, with the range of each.
pub const KEYS: &[Key] = &[
    REDUCTION,
    MAX_TORQUE,
    ROTOR_INERTIA,
    CABLE_STIFFNESS,
    COULOMB,
    VISCOUS,
    ENCODER_COUNTS,
];

const REDUCTION: Key = Key::number(
    "master.capstan.reduction",
    "",
    "10",
    closed(1.0),
    closed(50.0),
    "single-stage capstans are 5:1 to 10:1; the rotor's cable mode (sub-stepped here) rises with the reduction",
);
const MAX_TORQUE: Key = Key::number(
    "master.capstan.max_motor_torque_nm",
    "N·m",
    "0.177",
    closed(0.001),
    closed(10.0),
    "maxon RE 40: 0.177 N·m continuous; 10 N·m is a motor the size of the arm",
);
const ROTOR_INERTIA: Key = Key::number(
    "master.capstan.rotor_inertia_kg_m2",
    "kg·m²",
    "1.34e-5",
    closed(1e-8),
    closed(0.01),
    "RE 40: 1.34e-5 kg·m²; the sub-steps that resolve the cable mode grow as 1/√inertia (1e-8 with the default cable needs 265 per 1 ms step)",
);
const CABLE_STIFFNESS: Key = Key::number(
    "master.capstan.cable_stiffness_nm_per_rad",
    "N·m/rad",
    "2800",
    closed(1.0),
    closed(1e6),
    "two 0.6 mm steel ropes give 2.8e3 N·m/rad; the sub-steps grow as √stiffness",
);
const COULOMB: Key = Key::number(
    "master.capstan.coulomb_friction_nm",
    "N·m",
    "0.02",
    closed(0.0),
    closed(10.0),
    "about 2 mN·m at the motor times the reduction; more than the motor's torque would lock the joint",
);
const VISCOUS: Key = Key::number(
    "master.capstan.viscous_friction_nm_s",
    "N·m·s/rad",
    "0.001",
    closed(0.0),
    closed(10.0),
    "a model choice (1e-3); integrated explicitly in the rotor sub-steps",
);
const ENCODER_COUNTS: Key = Key::integer(
    "master.capstan.encoder_counts_per_rev",
    "",
    "16384",
    1,
    1 << 24,
    "a 4096-line encoder read ×4; 24 bits is the finest motor encoder sold",
);

impl CapstanParams {
    /// Every problem of the parameters, each with its `master.capstan.` key (empty when valid).
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&REDUCTION, self.reduction);
        p.num(&MAX_TORQUE, self.max_motor_torque_nm);
        p.num(&ROTOR_INERTIA, self.rotor_inertia_kg_m2);
        p.num(&CABLE_STIFFNESS, self.cable_stiffness_nm_per_rad);
        p.num(&COULOMB, self.coulomb_friction_nm);
        p.num(&VISCOUS, self.viscous_friction_nm_s);
        p.int(&ENCODER_COUNTS, self.encoder_counts_per_rev);
        p
    }

    /// The largest joint torque the motor renders continuously (N·m): N · τ_max.
    pub fn joint_torque_limit_nm(&self) -> f64 {
        self.reduction * self.max_motor_torque_nm
    }

    /// Rotor inertia seen at the joint (kg·m²): J_r · N².
    pub fn reflected_inertia_kg_m2(&self) -> f64 {
        self.rotor_inertia_kg_m2 * self.reduction * self.reduction
    }

    /// Joint angle per encoder count (rad).
    pub fn encoder_resolution_rad(&self) -> f64 {
        std::f64::consts::TAU / (self.encoder_counts_per_rev as f64 * self.reduction)
    }

    /// Number of sub-steps per physics step of `dt` seconds that keeps the rotor's cable mode
    /// well resolved (ω·h ≤ 0.2).
    pub fn substeps(&self, dt: f64) -> usize {
        let w = (self.cable_stiffness_nm_per_rad / self.reflected_inertia_kg_m2()).sqrt();
        ((w * dt / 0.2).ceil() as usize).max(1)
    }
}

/// The state of one capstan drive (joint side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capstan {
    /// Parameters.
    pub params: CapstanParams,
    /// Motor angle θ_m (rad, joint side).
    pub angle: f64,
    /// Motor angular velocity (rad/s, joint side).
    pub velocity: f64,
    /// Mean cable torque on the joint over the last step (N·m).
    pub cable_torque: f64,
    /// Motor torque applied over the last step (N·m, joint side), after saturation.
    pub motor_torque: f64,
    /// Mean motor angle over the last step: the rest angle of the joint-side cable spring.
    pub mean_angle: f64,
}

impl Capstan {
    /// A drive at rest with the cable unstretched at joint angle `theta_joint`.
    pub fn new(params: CapstanParams, theta_joint: f64) -> Self {
        Capstan {
            params,
            angle: theta_joint,
            velocity: 0.0,
            cable_torque: 0.0,
            motor_torque: 0.0,
            mean_angle: theta_joint,
        }
    }

    /// A drive at rest holding a joint at `theta_joint` against a static load: the cable
    /// pre-stretched by `torque / k` (so that the first step does not drop the arm).
    pub fn preloaded(params: CapstanParams, theta_joint: f64, torque: f64) -> Self {
        let mut c = Capstan::new(params, theta_joint);
        c.angle = theta_joint + torque / params.cable_stiffness_nm_per_rad;
        c.mean_angle = c.angle;
        c
    }

    /// The encoder reading of the motor angle (rad, joint side): the motor's angle quantised
    /// to whole counts (the encoder sits on the motor, before the cable).
    pub fn encoder_angle(&self) -> f64 {
        let res = self.params.encoder_resolution_rad();
        (self.angle / res).floor() * res
    }

    /// Advances the rotor over one physics step `dt` under the torque command `tau_cmd`
    /// (N·m, joint side; saturated here at [`CapstanParams::joint_torque_limit_nm`]) while the
    /// joint moves from `theta_joint` with velocity `omega_joint` (taken as constant over the
    /// step). Sets [`Capstan::mean_angle`] (the joint spring's rest angle for this step) and
    /// [`Capstan::cable_torque`].
    pub fn step(&mut self, tau_cmd: f64, theta_joint: f64, omega_joint: f64, dt: f64) {
        let p = self.params;
        let limit = p.joint_torque_limit_nm();
        let tau = if tau_cmd.is_finite() {
            tau_cmd.clamp(-limit, limit)
        } else {
            0.0
        };
        self.motor_torque = tau;
        let j = p.reflected_inertia_kg_m2();
        let k = p.cable_stiffness_nm_per_rad;
        let n = p.substeps(dt);
        let h = dt / n as f64;
        let mut sum_angle = 0.0;
        let mut sum_cable = 0.0;
        for i in 0..n {
            let theta_j = theta_joint + omega_joint * (i as f64 + 0.5) * h;
            let cable = k * (self.angle - theta_j);
            // Driving torque without Coulomb friction.
            let drive = tau - cable - p.viscous_friction_nm_s * self.velocity;
            let fc = p.coulomb_friction_nm;
            let v_free = self.velocity + h * drive / j;
            // Karnopp: a rotor at rest (or about to reverse) sticks while |drive| ≤ friction.
            let v_new =
                if (self.velocity == 0.0 || v_free * self.velocity <= 0.0) && drive.abs() <= fc {
                    0.0
                } else {
                    let dir = if self.velocity != 0.0 {
                        self.velocity.signum()
                    } else {
                        drive.signum()
                    };
                    let v = self.velocity + h * (drive - fc * dir) / j;
                    // Friction stops the rotor; it does not reverse it.
                    if self.velocity != 0.0 && v * self.velocity < 0.0 {
                        0.0
                    } else {
                        v
                    }
                };
            self.velocity = v_new;
            self.angle += h * self.velocity;
            sum_angle += self.angle;
            sum_cable += k * (self.angle - theta_j);
        }
        self.mean_angle = sum_angle / n as f64;
        self.cable_torque = sum_cable / n as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_resolve_the_cable_mode() {
        let p = CapstanParams::default();
        assert!(p.problems().is_empty());
        assert!((p.joint_torque_limit_nm() - 1.77).abs() < 1e-9);
        let n = p.substeps(1e-3);
        let w = (p.cable_stiffness_nm_per_rad / p.reflected_inertia_kg_m2()).sqrt();
        assert!(
            w * 1e-3 / n as f64 <= 0.2 + 1e-12,
            "ω·h too large with {n} sub-steps"
        );
    }

    #[test]
    fn bad_parameters_are_named() {
        let p = CapstanParams {
            reduction: -1.0,
            cable_stiffness_nm_per_rad: f64::NAN,
            coulomb_friction_nm: -0.1,
            ..CapstanParams::default()
        };
        let msgs = p.problems().to_string();
        assert_eq!(p.problems().0.len(), 3, "{msgs}");
        for k in [
            "master.capstan.reduction",
            "master.capstan.cable_stiffness_nm_per_rad",
            "master.capstan.coulomb_friction_nm",
        ] {
            assert!(msgs.contains(k), "{msgs}");
        }
    }

    /// Against a joint held still, a constant command settles (the viscous term damps the
    /// rotor's cable mode) with the cable carrying the command within the Coulomb band.
    #[test]
    fn a_held_joint_carries_the_commanded_torque_through_the_cable() {
        let p = CapstanParams {
            viscous_friction_nm_s: 0.05,
            ..CapstanParams::default()
        };
        let mut c = Capstan::new(p, 0.3);
        for _ in 0..5000 {
            c.step(0.8, 0.3, 0.0, 1e-3);
        }
        assert!(
            (c.cable_torque - 0.8).abs() <= p.coulomb_friction_nm + 1e-6,
            "cable torque {}",
            c.cable_torque
        );
    }

    #[test]
    fn commands_are_saturated_at_the_motor_limit() {
        let p = CapstanParams::default();
        let mut c = Capstan::new(p, 0.0);
        c.step(100.0, 0.0, 0.0, 1e-3);
        assert_eq!(c.motor_torque, p.joint_torque_limit_nm());
        c.step(f64::NAN, 0.0, 0.0, 1e-3);
        assert_eq!(c.motor_torque, 0.0);
    }

    #[test]
    fn friction_holds_a_small_load_and_yields_to_a_large_one() {
        let p = CapstanParams::default();
        let mut c = Capstan::new(p, 0.0);
        // A cable torque below the friction level (joint displaced by 0.5·fc/k) holds.
        let th = 0.5 * p.coulomb_friction_nm / p.cable_stiffness_nm_per_rad;
        for _ in 0..100 {
            c.step(0.0, th, 0.0, 1e-3);
        }
        assert_eq!(c.velocity, 0.0);
        assert_eq!(c.angle, 0.0);
        // Three times the friction level moves the rotor towards the joint.
        let th = 3.0 * p.coulomb_friction_nm / p.cable_stiffness_nm_per_rad;
        c.step(0.0, th, 0.0, 1e-3);
        assert!(c.angle > 0.0);
    }

    #[test]
    fn the_encoder_quantises_to_whole_counts() {
        let p = CapstanParams::default();
        let c = Capstan::new(p, 0.123456);
        let res = p.encoder_resolution_rad();
        let e = c.encoder_angle();
        assert!((e / res - (e / res).round()).abs() < 1e-6);
        assert!((0.0..res).contains(&(0.123456 - e)));
    }
}
