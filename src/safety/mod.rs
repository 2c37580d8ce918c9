//! Beyond the paper's controller: the safety guard's settings (`[guard]`) and the faults a
//! device meets in surgery (`[faults.*]`), injected seeded and deterministic into the run.
//! The guard's law is the controller crate's [`controller::guard`].

pub mod faults;

use crate::validate::{closed, Key, Kind, Problems};
use serde::{Deserialize, Serialize};

/// `[guard]`: the safety guard around the scenario's law.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuardSection {
    /// Guard the law (off by default: the paper's device has no guard).
    pub enabled: bool,
    /// The burr's lowest point is kept this far above the safety boundary (mm). Default 0.5:
    /// about 4× the tracker's 0.12 mm RMS volumetric accuracy (docs/references.md §7), so that the
    /// guard's estimate of the burr is inside it with margin; a prior 0.2–1 mm.
    pub margin_mm: f64,
    /// Tracking is lost after this long without a complete sample (s). Default 0.2: four
    /// frames at 20 Hz, beyond the tracker's usual 3-frame occlusion bursts; a hand drifting
    /// at 2 mm/s moves 0.4 mm in it, inside the margin. A prior 0.05–0.5 s.
    pub tracking_loss_s: f64,
    /// How far ahead the burr is predicted with the base's velocity (s). Default 0.01: the
    /// position loop's time constant 1/kp = 6.7 ms plus a servo tick.
    pub lookahead_s: f64,
    /// A drive fault: a slider's encoder more than this far from its command (mm) ...
    pub following_error_mm: f64,
    /// ... for this long (s). Defaults 1 mm and 0.02 s: at the 50 mm/s command-rate limit the
    /// loop (kp 150/s) follows within 0.33 mm.
    pub following_time_s: f64,
    /// Besides its view from the tracker alone (constant-velocity filters of both markers), the
    /// guard has one that fuses the handle's IMU (`[imu]`, the ADIS16470) with the tracker, as
    /// `imu_fusion` does, whatever law it guards; the lowest clearance of its views (and the
    /// law's) decides. Default true: between the 20 Hz frames the hand moves the burr by up to
    /// a millimetre (the tracker-only view's error at the start of the safety pilots), more
    /// than any margin that leaves room to cut; false guards on the tracker alone.
    pub imu: bool,
    /// After the burr was too deep, the spindle restarts only once every view has had the burr
    /// clear for this long (s). Default 0.1: two of the tracker's 20 Hz frames, so that a
    /// restart never rests on the IMU's view alone (misled for about 0.1 s when a bias jump
    /// starts or ends) or on the tracker's view between frames, and a hand still pushing on the
    /// held burr has time to show in both. A prior 0–0.3 s.
    pub restart_dwell_s: f64,
    /// The guard's two views may disagree by this many sd of the tracker view's prediction
    /// (its filter's covariance carried to the tick: 0.2–1.0 mm along the normal from a
    /// frame's arrival to the next, translation and rotation at the burr, with the defaults)
    /// before it takes the excess off the clearance it vouches for. Default 1: a prior 0–3.
    /// Measured on the IMU-fault pilot (100 seeds, 4 s runs): 0 (every disagreement off) stopped
    /// the spindle 1.5–2.3 s of the 4 s; 2 stopped it 0.8–1.2 s but let `locked` cross on 2
    /// seeds of 100 (the 50 ms after a bias jump ends, before the fusion notices); 1 in between
    /// (docs/scenarios.md, "Beyond the paper's controller").
    pub disagreement_sigmas: f64,
}

impl Default for GuardSection {
    fn default() -> Self {
        GuardSection {
            enabled: false,
            margin_mm: 0.5,
            tracking_loss_s: 0.2,
            lookahead_s: 0.01,
            following_error_mm: 1.0,
            following_time_s: 0.02,
            imu: true,
            restart_dwell_s: 0.1,
            disagreement_sigmas: 1.0,
        }
    }
}

/// The `[guard]` keys.
pub const GUARD_KEYS: &[Key] = &[
    Key::other(
        "guard.enabled",
        "false",
        Kind::Bool,
        "the paper's device has no guard",
    ),
    Key::other(
        "guard.imu",
        "true",
        Kind::Bool,
        "the guard also fuses the handle's IMU with the tracker; false: the tracker alone",
    ),
    Key::number(
        "guard.margin_mm",
        "mm",
        "0.5",
        closed(0.0),
        closed(5.0),
        "a prior 0.2–1 mm (4× the tracker's 0.12 mm RMS); 5 mm is the whole lamina",
    ),
    Key::number(
        "guard.tracking_loss_s",
        "s",
        "0.2",
        closed(0.0),
        closed(10.0),
        "a prior 0.05–0.5 s; a guard that waits 10 s for the tracker guards nothing",
    ),
    Key::number(
        "guard.lookahead_s",
        "s",
        "0.01",
        closed(0.0),
        closed(1.0),
        "the position loop's time constant and a tick; a second ahead a hand is anywhere",
    ),
    Key::number(
        "guard.following_error_mm",
        "mm",
        "1",
        closed(0.01),
        closed(20.0),
        "above the loop's 0.33 mm at the rate limit; the stroke is 20 mm",
    ),
    Key::number(
        "guard.following_time_s",
        "s",
        "0.02",
        closed(0.0),
        closed(1.0),
        "three of the loop's time constants; a second of a runaway slider is no guard",
    ),
    Key::number(
        "guard.restart_dwell_s",
        "s",
        "0.1",
        closed(0.0),
        closed(5.0),
        "a prior 0–0.3 s (two 20 Hz frames); beyond 5 s the burr no longer cuts",
    ),
    Key::number(
        "guard.disagreement_sigmas",
        "",
        "1",
        closed(0.0),
        closed(10.0),
        "a prior 0–3 sd of the tracker view's prediction; 0 takes every disagreement of the views off the clearance",
    ),
];

impl GuardSection {
    /// Every problem, with its `guard.` key.
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        let v = [
            self.margin_mm,
            self.tracking_loss_s,
            self.lookahead_s,
            self.following_error_mm,
            self.following_time_s,
            self.restart_dwell_s,
            self.disagreement_sigmas,
        ];
        for (k, x) in GUARD_KEYS[2..].iter().zip(v) {
            p.num(k, x);
        }
        p
    }
}
