//! The optical tracker: an NDI Polaris Vega ST at 20 Hz tracking the robot base's marker and the
//! bone marker (docs/references.md §3), with the accuracy and latency figures of docs/references.md §6.
//!
//! Per tracker frame k, at its own clock t_k = k / rate, each marker frame is measured with
//!
//! * translation noise, per axis N(0, σ(v)²), σ(v)² = σ_s² + (c·v)², where σ_s is the static
//!   per-axis sd, v the marker's speed over the last frame and c fixed by the dynamic figure;
//! * rotation noise: a rotation vector with per-axis sd `rotation_noise_sd_rad`, applied in the
//!   tracker frame about the marker origin;
//! * occlusion: a two-state (Gilbert) Markov chain per marker, independent for base and bone, so
//!   dropouts come in bursts of geometric length with mean `dropout_burst_mean` and occupy
//!   `dropout_probability` of the frames in the long run. An occluded marker is delivered as
//!   `None`.
//!
//! The frame is delivered after its latency (nominal + Gaussian jitter, clipped at 0, never
//! before the previous frame).
//!
//! The random draws per frame are fixed in number and order (noise is drawn for occluded markers
//! too), so the noise sequence does not depend on the occlusions, and a seed reproduces the whole
//! sample sequence.

use crate::disturbance::{Gaussian, ParamError};
use crate::validate::{closed, number, Key, Kind, Problems};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Tolerance on the tracker's clock and delivery times, so that a call at t = k / rate up to
/// floating-point rounding counts as reaching frame k.
const TIME_EPS: f64 = 1e-9;

/// Interquartile range of a standard normal, 2·Φ⁻¹(0.75).
pub const NORMAL_IQR: f64 = 1.348_979_500_392_163_5;

/// Parameters of the tracker model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerParams {
    /// Frame rate (Hz). Default 20: docs/references.md §3, "NDI Polaris Vega ST at 20 Hz".
    pub rate_hz: f64,
    /// Mean latency from measurement to delivery (s). Default 0.0142: docs/references.md §6, 14.2 ms.
    pub latency_s: f64,
    /// Sd of the latency (s). Default 0.0018: docs/references.md §6, ± 1.8 ms.
    pub latency_jitter_s: f64,
    /// Static translation noise, per-axis sd (m). Default 0.045 mm / √3 ≈ 0.026 mm: docs/references.md
    /// §6's static 0.045 mm RMSE read as a 3-D RMS of isotropic noise (RMSE² = 3σ²).
    pub noise_sd_m: f64,
    /// Per-axis sd of the translation noise at `dynamic_reference_speed_m_s`, static part
    /// included (m). Default 0.09 mm / 1.349 ≈ 0.0667 mm: docs/references.md §6's dynamic 0.09 mm IQR
    /// (below 20 cm/s) read as the per-axis IQR of a normal error (IQR = 1.349σ), taken at the
    /// upper speed 20 cm/s (conservative). Had the IQR been that of the 3-D error magnitude
    /// (Maxwell, IQR ≈ 0.87σ) the sd would be ≈ 0.10 mm.
    pub dynamic_noise_sd_m: f64,
    /// Speed at which `dynamic_noise_sd_m` applies (m/s). Default 0.2: docs/references.md §6, 20 cm/s.
    /// The extra term grows linearly with speed, c·v with c = √(σ_d² − σ_s²)/v_ref ≈ 0.31 ms
    /// (like a marker moving during an effective exposure / trigger skew of 0.31 ms); it is
    /// about 2 µm at the hand-held 6 mm/s.
    pub dynamic_reference_speed_m_s: f64,
    /// Long-run fraction of frames in which a marker is occluded (per marker). Default 0.01: a
    /// model choice (the brief), docs/references.md gives no figure.
    pub dropout_probability: f64,
    /// Mean length of an occlusion burst (frames, ≥ 1). Default 3: a model choice (the brief;
    /// a hand or instrument crossing the line of sight covers a marker for a few frames).
    pub dropout_burst_mean: f64,
    /// Rotation noise, per-axis sd of the rotation vector (rad). Default 2e-4: a model choice
    /// ("a few 1e-4"); at the ~0.18 m lever arm from a base marker to the burr it adds
    /// ≈ 0.036 mm per axis, comparable with the static translation noise.
    pub rotation_noise_sd_rad: f64,
    /// 3-D RMS (m) over the working volume of the tracker unit's volumetric bias, a smooth field
    /// fixed per unit ([`super::bias`]). Default √(0.12² − 0.045²) mm ≈ 0.111 mm: the Vega's
    /// volumetric accuracy, 0.12 mm RMS (NDI datasheet, docs/references.md §7), holds the static noise too,
    /// which the model draws separately.
    pub bias_rms_m: f64,
    /// Correlation length (m) of the bias field. Default 0.5 m: no figure; a prior (0.2–1.5 m)
    /// for an error that comes from the camera's calibration over its 1–2 m volume.
    pub bias_length_m: f64,
    /// Which tracker unit (the seed of its bias field).
    pub unit_seed: u64,
    /// What "the recorded trajectory of the tool centre" (docs/references.md §4) reads, for the
    /// runs' `errors_as_tracked`. Default a marker on the tool side: the literal reading.
    pub record: RecordReading,
}

/// Which marker the tracker's record of the grinding reads the burr from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordReading {
    /// A marker on the grinder (a rigid body on the tool side, with its own pivot calibration):
    /// it sees the robot's own geometric error too, not the burr's deflection under load.
    #[default]
    ToolMarker,
    /// The base's marker and the controller's believed forward kinematics at the encoders
    /// (what the bench read before; blind to the robot's own geometric error).
    BaseAndFk,
}

impl RecordReading {
    /// The reading's name as written in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            RecordReading::ToolMarker => "tool_marker",
            RecordReading::BaseAndFk => "base_and_fk",
        }
    }
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            rate_hz: 20.0,
            latency_s: 0.0142,
            latency_jitter_s: 0.0018,
            noise_sd_m: 0.045e-3 / 3f64.sqrt(),
            dynamic_noise_sd_m: 0.09e-3 / NORMAL_IQR,
            dynamic_reference_speed_m_s: 0.2,
            dropout_probability: 0.01,
            dropout_burst_mean: 3.0,
            rotation_noise_sd_rad: 2e-4,
            bias_rms_m: (0.12e-3f64.powi(2) - 0.045e-3f64.powi(2)).sqrt(),
            bias_length_m: 0.5,
            unit_seed: 1,
            record: RecordReading::default(),
        }
    }
}

/// The `[tracker]` keys of a scenario, with the range of each.
pub const KEYS: &[Key] = &[
    RATE,
    LATENCY,
    JITTER,
    NOISE,
    DYNAMIC_NOISE,
    DYNAMIC_SPEED,
    DROPOUT,
    BURST,
    ROTATION_NOISE,
    BIAS_RMS,
    BIAS_LENGTH,
    UNIT_SEED,
    RECORD,
];

const RECORD: Key = Key::other(
    "tracker.record",
    "\"tool_marker\"",
    Kind::Choice(&["tool_marker", "base_and_fk"]),
    "what the as-tracked record reads: a marker on the grinder with its own pivot calibration (docs/references.md §4: the recorded trajectory of the tool centre), or the base's marker with the believed FK",
);

const BIAS_RMS: Key = Key::number(
    "tracker.bias_rms_m",
    "m",
    "0.0001112",
    closed(0.0),
    closed(0.002),
    "Vega 0.12 mm RMS volumetric accuracy less its 0.045 mm noise (docs/references.md §7); 2 mm is no navigation tracker",
);
const BIAS_LENGTH: Key = Key::number(
    "tracker.bias_length_m",
    "m",
    "0.5",
    closed(0.01),
    closed(100.0),
    "no figure (prior 0.2–1.5 m); below 1 cm the field is noise, beyond 100 m a constant",
);
const UNIT_SEED: Key = Key::integer(
    "tracker.unit_seed",
    "",
    "1",
    0,
    i64::MAX as i128,
    "which tracker unit: the seed of its bias field, the same for every trial",
);

const RATE: Key = Key::number(
    "tracker.rate_hz",
    "Hz",
    "20",
    closed(1.0),
    closed(10_000.0),
    "optical trackers deliver 20–400 Hz (docs/references.md §3: 20 Hz); the delivery queue holds (latency + 6 jitter) × rate frames",
);
const LATENCY: Key = Key::number(
    "tracker.latency_s",
    "s",
    "0.0142",
    closed(0.0),
    closed(1.0),
    "docs/references.md §6: 14.2 ms; a navigation system a second late is broken; sizes the delivery queue",
);
const JITTER: Key = Key::number(
    "tracker.latency_jitter_s",
    "s",
    "0.0018",
    closed(0.0),
    closed(0.1),
    "docs/references.md §6: ± 1.8 ms; sizes the delivery queue (6 sd of it), which 1e9 s would make 17 TB",
);
const NOISE: Key = Key::number(
    "tracker.noise_sd_m",
    "m",
    "2.598e-5",
    closed(0.0),
    closed(0.001),
    "docs/references.md §6: 0.045 mm RMSE; a tracker with 1 mm of static noise cannot guide a 1 mm margin",
);
const DYNAMIC_NOISE: Key = Key::number(
    "tracker.dynamic_noise_sd_m",
    "m",
    "6.672e-5",
    closed(0.0),
    closed(0.002),
    "docs/references.md §6: 0.09 mm IQR below 20 cm/s; includes the static noise",
)
.rule("≥ tracker.noise_sd_m");
const DYNAMIC_SPEED: Key = Key::number(
    "tracker.dynamic_reference_speed_m_s",
    "m/s",
    "0.2",
    closed(0.01),
    closed(10.0),
    "docs/references.md §6 quotes the dynamic figure up to 20 cm/s; the speed term is divided by it",
);
const DROPOUT: Key = Key::number(
    "tracker.dropout_probability",
    "",
    "0.01",
    closed(0.0),
    closed(0.5),
    "a model choice (1 %); a tracker that loses half its frames is not navigating",
)
.rule("≤ b / (1 + b) with b = tracker.dropout_burst_mean");
const BURST: Key = Key::number(
    "tracker.dropout_burst_mean",
    "frames",
    "3",
    closed(1.0),
    closed(1000.0),
    "a burst is at least one frame; 1000 frames is 50 s at 20 Hz, longer than a pass",
);
const ROTATION_NOISE: Key = Key::number(
    "tracker.rotation_noise_sd_rad",
    "rad",
    "0.0002",
    closed(0.0),
    closed(0.01),
    "a few 1e-4 rad; 0.01 rad already moves the burr by 1.8 mm at the marker's lever arm",
);

impl TrackerParams {
    /// Every problem of the parameters, each with its `tracker.` key (empty when valid).
    // The rules are written `!(a < b)` so that a NaN, reported by its key's own range, does
    // not break a rule as well.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&RATE, self.rate_hz);
        p.num(&LATENCY, self.latency_s);
        p.num(&JITTER, self.latency_jitter_s);
        p.num(&NOISE, self.noise_sd_m);
        p.num(&DYNAMIC_NOISE, self.dynamic_noise_sd_m);
        p.check(
            DYNAMIC_NOISE.key,
            number(self.dynamic_noise_sd_m),
            !(self.dynamic_noise_sd_m < self.noise_sd_m),
            format!(
                "≥ tracker.noise_sd_m = {} (it includes the static noise)",
                number(self.noise_sd_m)
            ),
        );
        p.num(&DYNAMIC_SPEED, self.dynamic_reference_speed_m_s);
        p.num(&DROPOUT, self.dropout_probability);
        p.num(&BURST, self.dropout_burst_mean);
        let b = self.dropout_burst_mean;
        p.check(
            DROPOUT.key,
            number(self.dropout_probability),
            !(self.enter_probability() > 1.0),
            format!(
                "≤ b / (1 + b) = {} with b = tracker.dropout_burst_mean = {} (bursts of b frames cannot occupy more)",
                number(b / (1.0 + b)),
                number(b)
            ),
        );
        p.num(&ROTATION_NOISE, self.rotation_noise_sd_rad);
        p.num(&BIAS_RMS, self.bias_rms_m);
        p.num(&BIAS_LENGTH, self.bias_length_m);
        p.int(&UNIT_SEED, self.unit_seed as i128);
        p
    }

    /// The unit's bias field over the working volume: a 1 m cube about the world's origin (the
    /// bone block; the scene spans 0.5 m), a stand-in for the Vega's measurement volume.
    pub fn bias_field(&self) -> super::bias::BiasField {
        if self.bias_rms_m > 0.0 {
            super::bias::BiasField::new(
                self.bias_rms_m,
                self.bias_length_m,
                Vector3::zeros(),
                Vector3::repeat(0.5),
                self.unit_seed,
            )
        } else {
            super::bias::BiasField::zero()
        }
    }

    /// `Ok` when [`TrackerParams::problems`] finds none; the error lists them all.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.problems().into_result()
    }

    /// Per-frame probability that a visible marker becomes occluded: with stay probability
    /// 1 − 1/b the stationary occluded fraction p needs p_enter = p / (b (1 − p)).
    fn enter_probability(&self) -> f64 {
        self.dropout_probability / (self.dropout_burst_mean * (1.0 - self.dropout_probability))
    }
}

/// One tracker frame as delivered to the consumer. `None` marks an occluded marker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerSample {
    /// When the tracker took the frame (its own clock, k / rate) (s).
    pub t_measured: f64,
    /// When the frame becomes available to the consumer (s).
    pub t_delivered: f64,
    /// Measured robot-base marker pose (tracker frame), `None` if occluded.
    pub base: Option<Isometry3<f64>>,
    /// Measured bone marker pose (tracker frame), `None` if occluded.
    pub bone: Option<Isometry3<f64>>,
}

/// Occlusion state and last true position of one marker.
#[derive(Clone, Copy, Debug, Default)]
struct Marker {
    occluded: bool,
    last: Option<(f64, Vector3<f64>)>,
}

/// The seeded tracker model (see the module documentation).
///
/// Sampling: [`step`](Self::step) is meant to be called at the simulation rate (1 kHz). At the
/// first call with t ≥ t_k it measures the poses passed in, so the pose is the one at the call
/// time (at most one call period after t_k) while the sample is stamped t_k. Frames whose
/// instants fall entirely between two calls are skipped (only possible when calling slower than
/// the tracker rate). Delivery: each call returns at most one frame, the oldest whose delivery
/// time is ≤ t; since frames are 50 ms apart and calls 1 ms apart, nothing waits at 1 kHz. The
/// delivery queue is allocated at construction.
#[derive(Clone, Debug)]
pub struct Tracker {
    params: TrackerParams,
    rng: Pcg64Mcg,
    gauss: Gaussian,
    next_frame: u64,
    queue: Vec<TrackerSample>,
    queue_head: usize,
    queue_len: usize,
    last_delivery: f64,
    markers: [Marker; 2],
    p_enter: f64,
    p_stay: f64,
    dynamic_coeff: f64,
    bias: super::bias::BiasField,
}

impl Tracker {
    /// A new tracker; `seed` fixes its noise, latency and occlusion sequences. Frame 0 is at
    /// t = 0.
    pub fn new(params: TrackerParams, seed: u64) -> Result<Tracker, ParamError> {
        params.validate()?;
        let bias = params.bias_field();
        Ok(Tracker::build(params, seed, bias))
    }

    /// [`Tracker::new`] with the unit's bias field already built
    /// ([`TrackerParams::bias_field`] of the same `params`: it depends on them alone, and takes
    /// 30 M instructions to build, 2 % of a grinding repetition).
    pub fn with_bias(
        params: TrackerParams,
        seed: u64,
        bias: super::bias::BiasField,
    ) -> Result<Tracker, ParamError> {
        params.validate()?;
        Ok(Tracker::build(params, seed, bias))
    }

    /// The tracker of valid `params`.
    fn build(params: TrackerParams, seed: u64, bias: super::bias::BiasField) -> Tracker {
        let cap = ((params.latency_s + 6.0 * params.latency_jitter_s) * params.rate_hz).ceil()
            as usize
            + 2;
        let empty = TrackerSample {
            t_measured: 0.0,
            t_delivered: 0.0,
            base: None,
            bone: None,
        };
        let extra2 = params.dynamic_noise_sd_m.powi(2) - params.noise_sd_m.powi(2);
        Tracker {
            rng: Pcg64Mcg::seed_from_u64(seed),
            gauss: Gaussian::default(),
            next_frame: 0,
            queue: vec![empty; cap],
            queue_head: 0,
            queue_len: 0,
            last_delivery: f64::NEG_INFINITY,
            markers: [Marker::default(); 2],
            p_enter: params.enter_probability(),
            p_stay: 1.0 - 1.0 / params.dropout_burst_mean,
            dynamic_coeff: extra2.max(0.0).sqrt() / params.dynamic_reference_speed_m_s,
            bias,
            params,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// Time of the next frame the tracker will take (s).
    pub fn next_frame_time(&self) -> f64 {
        self.next_frame as f64 / self.params.rate_hz
    }

    /// Advances the tracker to time `t` (s, non-decreasing) with the true marker poses at `t`
    /// (tracker frame), and returns the frame due for delivery, if any (see the type's
    /// documentation). Does not allocate.
    pub fn step(
        &mut self,
        t: f64,
        base_true: &Isometry3<f64>,
        bone_true: &Isometry3<f64>,
    ) -> Option<TrackerSample> {
        let t_k = self.next_frame_time();
        if t + TIME_EPS >= t_k {
            let base = self.measure(0, t_k, base_true);
            let bone = self.measure(1, t_k, bone_true);
            let jitter = self.gauss.sample(&mut self.rng) * self.params.latency_jitter_s;
            let latency = (self.params.latency_s + jitter).max(0.0);
            let t_delivered = (t_k + latency).max(self.last_delivery);
            self.last_delivery = t_delivered;
            self.push(TrackerSample {
                t_measured: t_k,
                t_delivered,
                base,
                bone,
            });
            // The next frame after t (frames entirely between calls are skipped).
            let k_now = ((t * self.params.rate_hz) + TIME_EPS).floor().max(0.0) as u64;
            self.next_frame = (k_now + 1).max(self.next_frame + 1);
        }
        if self.queue_len > 0 && self.queue[self.queue_head].t_delivered <= t + TIME_EPS {
            let s = self.queue[self.queue_head];
            self.queue_head = (self.queue_head + 1) % self.queue.len();
            self.queue_len -= 1;
            return Some(s);
        }
        None
    }

    /// The pose of marker `base` relative to marker `bone` (bone⁻¹ · base) as a registration
    /// at rest reads it: the mean of `frames` frames in which neither marker is occluded (the
    /// frames' noise averaged down, the unit's bias whole). None when every frame lost a marker.
    pub fn register_at_rest(
        &mut self,
        base: &Isometry3<f64>,
        bone: &Isometry3<f64>,
        frames: usize,
    ) -> Option<Isometry3<f64>> {
        let mut seen: Vec<Isometry3<f64>> = Vec::with_capacity(frames);
        for k in 0..frames {
            let t_k = k as f64 / self.params.rate_hz;
            let (b, o) = (self.measure(0, t_k, base), self.measure(1, t_k, bone));
            if let (Some(b), Some(o)) = (b, o) {
                seen.push(o.inverse() * b);
            }
        }
        let first = *seen.first()?;
        let n = seen.len() as f64;
        let p = seen
            .iter()
            .map(|x| x.translation.vector)
            .sum::<Vector3<f64>>()
            / n;
        // Rotations a few 1e-4 rad apart: the mean of their offsets from the first.
        let w = seen
            .iter()
            .map(|x| (x.rotation * first.rotation.inverse()).scaled_axis())
            .sum::<Vector3<f64>>()
            / n;
        Some(Isometry3::from_parts(
            Translation3::from(p),
            UnitQuaternion::from_scaled_axis(w) * first.rotation,
        ))
    }

    /// One marker's measurement at frame time `t_k`.
    fn measure(
        &mut self,
        which: usize,
        t_k: f64,
        truth: &Isometry3<f64>,
    ) -> Option<Isometry3<f64>> {
        let p = truth.translation.vector;
        let m = self.markers[which];
        let speed = match m.last {
            Some((t_prev, p_prev)) if t_k > t_prev => (p - p_prev).norm() / (t_k - t_prev),
            _ => 0.0,
        };
        let sd = self.params.noise_sd_m.hypot(self.dynamic_coeff * speed);
        let mut n_t = Vector3::zeros();
        let mut n_r = Vector3::zeros();
        for i in 0..3 {
            n_t[i] = self.gauss.sample(&mut self.rng) * sd;
        }
        for i in 0..3 {
            n_r[i] = self.gauss.sample(&mut self.rng) * self.params.rotation_noise_sd_rad;
        }
        let u: f64 = self.rng.random();
        let occluded = if m.occluded {
            u < self.p_stay
        } else {
            u < self.p_enter
        };
        self.markers[which] = Marker {
            occluded,
            last: Some((t_k, p)),
        };
        if occluded {
            return None;
        }
        // The unit's volumetric bias, as the marker's fit from its fiducials sees it.
        let biased;
        let (p, r) = if self.bias.is_zero() {
            (p, truth.rotation)
        } else {
            biased = self
                .bias
                .marker_pose(truth, &super::bias::DEFAULT_FIDUCIALS_M);
            (biased.translation.vector, biased.rotation)
        };
        let rotation = UnitQuaternion::from_scaled_axis(n_r) * r;
        Some(Isometry3::from_parts(Translation3::from(p + n_t), rotation))
    }

    fn push(&mut self, s: TrackerSample) {
        let cap = self.queue.len();
        if self.queue_len == cap {
            // Only when the consumer has not called for a long time: drop the oldest frame.
            self.queue_head = (self.queue_head + 1) % cap;
            self.queue_len -= 1;
        }
        self.queue[(self.queue_head + self.queue_len) % cap] = s;
        self.queue_len += 1;
    }
}

#[cfg(test)]
mod tests;
