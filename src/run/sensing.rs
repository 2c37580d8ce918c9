//! The sensors of one repetition, between the plant and the controller: the optical tracker
//! (handheld runs), the slider encoders, and the master's encoders (teleoperated runs). What
//! they return is all the controller sees.

use super::plant::{MasterPlant, Plant};
use crate::sensors::{Encoder, Tracker, TrackerSample};
use controller::fixture::TrackerMeasurement;
use nalgebra::{Isometry3, Vector3};

/// The master's joint encoders: J1–J3's on their capstan motors, the wrist's on its joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MasterEncoders {
    /// Resolution of the wrist's joint encoders (rad per count).
    pub wrist_resolution_rad: f64,
}

impl MasterEncoders {
    /// θ1–θ3 from the capstan motors' encoders, the cables' stretch under the last torque
    /// command `tau_cmd` corrected (the controller knows its command and the cable's
    /// stiffness), and θ5–θ7 from the wrist's encoders (rad), the joints at `angles` (read
    /// from the bodies once per step by the plant).
    pub fn read(
        &self,
        m: &MasterPlant,
        angles: &[f64; 7],
        tau_cmd: &[f64; 3],
    ) -> ([f64; 3], [f64; 3]) {
        let theta = std::array::from_fn(|i| {
            let c = &m.capstans[i];
            c.encoder_angle() - tau_cmd[i] / c.params.cable_stiffness_nm_per_rad
        });
        let a = angles;
        let res = self.wrist_resolution_rad;
        let wrist = [a[4], a[5], a[6]].map(|x| (x / res).round() * res);
        (theta, wrist)
    }
}

/// Every sensor of a repetition.
pub struct Sensors {
    /// The optical tracker of the robot base's and the bone's markers (handheld runs).
    pub tracker: Option<Tracker>,
    /// A tracker sample delivered since the last controller tick.
    pending: Option<TrackerSample>,
    /// The slider encoders.
    pub sliders: Encoder,
    /// The master's encoders (teleoperated runs).
    pub master: Option<MasterEncoders>,
    /// The slider encoders' readings when each tracker frame in flight was taken (its frame
    /// time), for the tracker's record of the burr (the paper's protocol).
    frame_encoders: std::collections::VecDeque<(f64, Vector3<f64>)>,
}

/// Tracker frames in flight whose encoder readings are kept (latency over frame period, with
/// room to spare: 14 ms at 20 Hz needs one).
const FRAMES_IN_FLIGHT: usize = 64;

impl Sensors {
    /// Sensors with the given parts.
    pub fn new(
        tracker: Option<Tracker>,
        sliders: Encoder,
        master: Option<MasterEncoders>,
    ) -> Sensors {
        Sensors {
            tracker,
            pending: None,
            sliders,
            master,
            frame_encoders: std::collections::VecDeque::with_capacity(FRAMES_IN_FLIGHT),
        }
    }

    /// The tracker at physics time `t` with the true poses of the base and the bone: the sample
    /// it delivers now, if any (kept for the next controller tick), with the slider encoders'
    /// readings at the time that sample's frame was taken (`plant` now, when a frame is taken).
    pub fn track(
        &mut self,
        t: f64,
        base: &Isometry3<f64>,
        bone: &Isometry3<f64>,
        plant: &Plant,
    ) -> Option<(TrackerSample, Option<Vector3<f64>>)> {
        let tracker = self.tracker.as_mut()?;
        let before = tracker.next_frame_time();
        let sample = tracker.step(t, base, bone);
        if tracker.next_frame_time() != before {
            if self.frame_encoders.len() == FRAMES_IN_FLIGHT {
                self.frame_encoders.pop_front();
            }
            let q = self.sliders.read3(&plant.robot.slider_positions());
            self.frame_encoders.push_back((before, q));
        }
        let sample = sample?;
        self.pending = Some(sample);
        // Frames older than this one were dropped on the way (the queue delivers in order).
        while self
            .frame_encoders
            .front()
            .is_some_and(|(tk, _)| *tk < sample.t_measured - 1e-9)
        {
            self.frame_encoders.pop_front();
        }
        let q = self
            .frame_encoders
            .front()
            .filter(|(tk, _)| (tk - sample.t_measured).abs() <= 1e-9)
            .map(|(_, q)| *q);
        Some((sample, q))
    }

    /// The tracker sample waiting for the controller, taken.
    pub fn take_sample(&mut self) -> Option<TrackerMeasurement> {
        self.pending.take().map(|m| TrackerMeasurement {
            t_measured: m.t_measured,
            base: m.base,
            bone: m.bone,
        })
    }

    /// The slider encoders' readings (m).
    pub fn slider_encoders(&self, plant: &Plant) -> Vector3<f64> {
        self.sliders.read3(&plant.robot.slider_positions())
    }
}
