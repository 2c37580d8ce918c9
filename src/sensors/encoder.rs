//! The slider encoders: an incremental encoder on each servo motor, read through the planetary
//! gearbox and the ball screw (docs/references.md §2: "servo motor + planetary gearbox + ball screw";
//! §2 prototype: "incremental encoder").

use crate::disturbance::ParamError;
use crate::validate::{closed, open, Problems};
use serde::{Deserialize, Serialize};

/// Quantisation of a slider position by a motor encoder. The slider moves `lead_m` per screw
/// turn, the motor turns `gear_ratio` times per screw turn, and the encoder gives
/// `counts_per_rev` counts per motor turn, so one count is lead / (gear · counts) of slider
/// travel.
///
/// Defaults (Maxon-like; docs/references.md gives no figures, the URDF's actuator data will replace them):
/// a 2048-line incremental encoder read in ×4 quadrature = 8192 counts/rev, a 19:1 planetary
/// gearhead (a standard ratio of small planetary gearheads), a 1 mm-lead ball screw. Resolution
/// 1 mm / (19 · 8192) ≈ 6.4 nm per count.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Encoder {
    /// Counts per motor revolution (after quadrature decoding). Default 8192 (2048 lines × 4).
    pub counts_per_rev: u32,
    /// Motor turns per screw turn. Default 19.
    pub gear_ratio: f64,
    /// Slider travel per screw turn (m). Default 0.001.
    pub lead_m: f64,
}

impl Default for Encoder {
    fn default() -> Self {
        Encoder {
            counts_per_rev: 8192,
            gear_ratio: 19.0,
            lead_m: 1e-3,
        }
    }
}

impl Encoder {
    /// Every problem of the parameters (empty when valid).
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.check(
            "counts_per_rev",
            self.counts_per_rev,
            self.counts_per_rev > 0,
            "an integer ≥ 1",
        );
        p.range("gear_ratio", self.gear_ratio, open(0.0), closed(1e6), "");
        p.range("lead_m", self.lead_m, open(0.0), closed(1.0), "m");
        p
    }

    /// `Ok` when [`Encoder::problems`] finds none; the error lists them all.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.problems().into_result()
    }

    /// Slider travel per count (m).
    pub fn resolution_m(&self) -> f64 {
        self.lead_m / (self.gear_ratio * self.counts_per_rev as f64)
    }

    /// The count reading at slider position `slider_pos_m` (m from the encoder's zero). The
    /// reading is rounded to the nearest count (a count is taken to stand for the centre of its
    /// interval), so the round-trip error is at most half a count.
    pub fn counts(&self, slider_pos_m: f64) -> i64 {
        (slider_pos_m / self.resolution_m()).round() as i64
    }

    /// The slider position a count reading stands for (m).
    pub fn position(&self, counts: i64) -> f64 {
        counts as f64 * self.resolution_m()
    }

    /// The quantised reading of `slider_pos_m`: `position(counts(slider_pos_m))` (m).
    pub fn quantise(&self, slider_pos_m: f64) -> f64 {
        self.position(self.counts(slider_pos_m))
    }

    /// The readings of three sliders at positions `q` (m): each quantised.
    pub fn read3(&self, q: &nalgebra::Vector3<f64>) -> nalgebra::Vector3<f64> {
        q.map(|x| self.quantise(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_error_is_at_most_half_a_count() {
        let e = Encoder::default();
        let res = e.resolution_m();
        assert!((res - 1e-3 / (19.0 * 8192.0)).abs() < 1e-20);
        let mut worst: f64 = 0.0;
        for k in -100_000..=100_000 {
            let x = k as f64 * 2.5e-7 + 1.234e-9; // −25 … 25 mm
            let err = (e.quantise(x) - x).abs();
            worst = worst.max(err);
        }
        assert!(
            worst <= 0.5 * res * (1.0 + 1e-9),
            "worst {worst}, half count {}",
            0.5 * res
        );
        assert!(worst > 0.4 * res);
        assert_eq!(e.counts(e.position(12345)), 12345);
        assert_eq!(e.counts(-0.4 * res), 0);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = Encoder {
            gear_ratio: 0.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().0[0].key, "gear_ratio");
        let bad = Encoder {
            counts_per_rev: 0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().0[0].key, "counts_per_rev");
        let bad = Encoder {
            lead_m: f64::NAN,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().0[0].key, "lead_m");
        assert!(Encoder::default().validate().is_ok());
    }
}
