//! The simulated surgeon's hand: where the operator wants the tool's reference point P_N to be,
//! in the task frame S of docs/references.md §4 (origin at the path start Q₁, X_s along Q₁→Q₂, Y_s lateral,
//! Z_s normal to the bone surface pointing out of the bone).
//!
//! The hand target is the sum of five parts, each available through its own getter so a recorder
//! can plot them:
//!
//! ```text
//! target(t) = start_offset + voluntary(t) + drift(t) + tremor(t) + correction(t)
//! ```
//!
//! * **voluntary**: steady motion along +X_s at `speed_m_s` (docs/references.md §4: "about 2 mm/s").
//! * **drift**: a Gauss–Markov process per axis, sub-Hz corner, mm scale (docs/references.md §6:
//!   "low-frequency drift / voluntary error, sub-Hz, mm scale; dominates the unassisted 1.38 mm
//!   error"): by default two cascaded Ornstein–Uhlenbeck stages (see
//!   [`OperatorParams::drift_order`] for why not one).
//! * **tremor**: a sum of sinusoids in the 6–12 Hz band with random phases and slowly varying
//!   amplitudes (docs/references.md §6: "band 6–12 Hz, multi-frequency, not one sine; 50–250 µm RMS for a
//!   held tool").
//! * **correction**: intermittent visuomotor corrections after McRuer's crossover model (docs/references.md
//!   §6: "effective delay about 0.1–0.3 s; crossover about 2–5 rad/s; corrections are
//!   intermittent and sub-Hz"), see [`OperatorParams::correction_gain`] for the crossover
//!   relation.
//!
//! [`HandImpedance`] couples the target to the handle (docs/references.md §6 hand–arm impedance), and
//! [`Replay`] replays a recorded hand trajectory from CSV instead of the model.

use super::random::Gaussian;
use crate::validate::Problems as ParamError;
use crate::validate::{closed, number, Key, Kind, Problems};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::path::Path;
use thiserror::Error;

/// Tolerance on event times (decision instants), so that a step landing on `k·interval` up to
/// floating-point rounding counts as reaching it.
const TIME_EPS: f64 = 1e-9;

/// Resolution of the visual-delay buffer (s): a perceived error is stored at most once per
/// `DELAY_BUFFER_RESOLUTION_S`. Callers stepping faster than 10 kHz get their percepts decimated
/// to this resolution; at the bench's 1 kHz every percept is stored.
pub const DELAY_BUFFER_RESOLUTION_S: f64 = 1e-4;

/// Parameters of the operator model. Every field has a documented default (see [`Default`]);
/// a parameter file may give any subset of them, unknown names are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OperatorParams {
    /// Voluntary speed along +X_s (m/s). Default 0.002: docs/references.md §4, "one operator moves at
    /// about 2 mm/s along Q₁Q₂".
    pub speed_m_s: f64,
    /// Initial placement error of the reference point in the task frame (m). Default
    /// [0, 0, 0]: the paper gives no figure; scenarios set it.
    pub start_offset_m: [f64; 3],
    /// Stationary RMS of the drift per axis [X_s, Y_s, Z_s] (m). Default [1.1, 2.3, 1.5] mm:
    /// calibrated (docs/references.md §4 says to calibrate the operator on the unassisted run) so that the
    /// closed unassisted loop (burr = hand target, the operator correcting the Y_s, Z_s
    /// deviation it sees, all other defaults) gives mean depth 0.77 mm and mean horizontal
    /// 1.06 mm over 10 s runs (paper: 0.77 ± 0.29 and 1.08 ± 0.41 mm; the mean 3-D distance is
    /// then 1.45 mm against the paper's "combined" 1.380 mm); the test
    /// `unassisted_kinematic_loop_matches_the_paper` checks it. The corrections bring the
    /// open-loop 2.27 mm down to those 1.45 mm. X_s is about half of Y_s: the along-path error
    /// only modulates the speed, is not corrected (the operator cannot see it) and is not
    /// measured by the paper. Recalibrate if the handle dynamics or `drift_order` change.
    pub drift_rms_m: [f64; 3],
    /// Order of the drift process. 1: one Ornstein–Uhlenbeck process, dx = −x/τ dt + σ√(2/τ) dW,
    /// PSD ∝ 1/(1 + (f/f_c)²). 2 (default): that process low-passed once more by 1/(1 + sτ)
    /// (a critically damped second-order Gauss–Markov process), PSD ∝ 1/(1 + (f/f_c)²)².
    /// Why 2: a first-order process falls only 20 dB/decade, so at f_c = 0.2 Hz it keeps 6 % of
    /// its variance above 2 Hz and 1.3 % above 10 Hz: with σ = 2.3 mm that is ≈ 0.26 mm RMS
    /// above 10 Hz alone, more than the tremor itself, and its velocity is white noise
    /// (no hand moves like that). The second-order process keeps < 0.01 % above 10 Hz, has a
    /// continuous velocity, and stays correlated over the operator's ≈ 0.6 s loop delay
    /// (ρ = (1 + t/τ)e^{−t/τ} = 0.83 instead of 0.47), so that visual corrections can act on it.
    /// Both are scaled to the stationary RMS `drift_rms_m`.
    pub drift_order: u8,
    /// Corner frequency f_c = 1/(2π τ) of each drift stage (Hz); with `drift_order` 2 the
    /// −3 dB point of the PSD is at 0.644 f_c. Default 0.2 Hz: docs/references.md §6, "sub-Hz".
    pub drift_corner_hz: f64,
    /// Effective visual delay τ between what the operator sees and the correction it triggers
    /// (s). Default 0.2 s: docs/references.md §6, "effective delay about 0.1–0.3 s".
    pub visual_delay_s: f64,
    /// Dead zone (m): a component of the perceived error with magnitude at or below this is
    /// not acted upon. Default 0.3 mm: a model choice (about half the width of a drawn pen
    /// line, the unassisted operator's reference), not a docs/references.md figure.
    pub visual_threshold_m: f64,
    /// Interval T between correction decisions (s). Default 0.5 s (2 Hz): docs/references.md §6,
    /// "corrections are intermittent and sub-Hz"; 0.5 s also covers delay + sub-movement
    /// (0.2 + 0.3 s), so that each decision sees the completed effect of the previous one.
    pub correction_interval_s: f64,
    /// Fraction g of the (estimated) current error removed by each correction (0–1). Each
    /// decision multiplies the error by (1 − g), so the loop's error decays as
    /// exp(−ω_c t) with ω_c = −ln(1 − g)/T, which is the closed-loop bandwidth of McRuer's
    /// crossover model Y_p·Y_c ≈ ω_c e^{−τs}/s. docs/references.md §6's 2–5 rad/s with T = 0.5 s gives
    /// g = 1 − e^{−ω_c T} ∈ [0.63, 0.92]. Default 0.78 (ω_c = 3.0 rad/s, mid-range). The
    /// delay, the intermittency and the sub-movement duration (≈ 0.6 s of effective lag) make
    /// the rejection of a moving drift much weaker than ω_c suggests: with the defaults the
    /// corrections lower the unassisted mean error from 2.27 to 1.45 mm.
    pub correction_gain: f64,
    /// Duration D of each corrective sub-movement, a minimum-jerk profile (s). Default 0.3 s:
    /// a model choice in the range of the sub-movement durations of the motor-control
    /// literature (not a docs/references.md figure); must be > 0 (a correction is never a step).
    pub correction_duration_s: f64,
    /// Number of tremor sinusoids per axis. Default 12: the brief; docs/references.md §6 only says
    /// "multi-frequency, not one sine".
    pub tremor_components: usize,
    /// Tremor RMS per axis (m). Default 100 µm: docs/references.md §6, "50–250 µm RMS for a held tool".
    pub tremor_rms_m: f64,
    /// Tremor band [low, high] (Hz); component frequencies are drawn stratified in it.
    /// Default [6, 12]: docs/references.md §6, "band 6–12 Hz".
    pub tremor_band_hz: [f64; 2],
    /// Range [low, high] of the frequencies of the tremor components' amplitude envelopes (Hz).
    /// Default [0.5, 1.0]: the brief ("slowly varying amplitudes").
    pub tremor_envelope_hz: [f64; 2],
    /// Depth m of the amplitude modulation: each component's amplitude is
    /// A·(1 + m·sin(2π f_e t + φ_e)), 0 ≤ m ≤ 1. Default 0.5: a model choice.
    pub tremor_envelope_depth: f64,
    /// Log-sd of the tremor RMS between trials: each trial's RMS is `tremor_rms_m` · e^(σZ).
    /// Default 0.489 = ln(250/50) / (2 · 1.645): docs/references.md §6's 50–250 µm read as the 90 % range of
    /// a log-normal (an upper figure: it spans operators as well as one operator's trials).
    pub tremor_trial_log_sd: f64,
    /// Log-sd of the drift RMS between trials (every axis by one factor e^(σZ)). Default 0.3:
    /// no figure; a prior (0–0.5) that `surgbench predict` samples.
    pub drift_trial_log_sd: f64,
    /// A handheld surgeon who hears the burr stop (a guard stopping the spindle) holds the
    /// handle where it is until it runs again, reacting to each change after `visual_delay_s`
    /// (docs/references.md §6's 0.1–0.3 s; a simple auditory reaction falls within it). Default true;
    /// false is the worst case, a hand whose intended course and corrections go on while the
    /// bone holds the burr (the grip's spring winds up and flings the tool when it cuts again).
    /// Handheld runs of the operator model only.
    pub holds_when_stopped: bool,
}

impl OperatorParams {
    /// One trial's operator: the tremor and drift RMS scaled by their log-normal trial factors,
    /// drawn from `seed`'s stream.
    pub fn for_trial(&self, seed: u64) -> OperatorParams {
        if self.tremor_trial_log_sd == 0.0 && self.drift_trial_log_sd == 0.0 {
            return self.clone();
        }
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut gauss = Gaussian::default();
        let zt = gauss.sample(&mut rng);
        let zd = gauss.sample(&mut rng);
        let mut p = self.clone();
        p.tremor_rms_m *= (self.tremor_trial_log_sd * zt).exp();
        let k = (self.drift_trial_log_sd * zd).exp();
        for d in &mut p.drift_rms_m {
            *d *= k;
        }
        // The trial's operator stays within the model's ranges.
        p.tremor_rms_m = p.tremor_rms_m.min(1e-3);
        for d in &mut p.drift_rms_m {
            *d = d.min(1e-2);
        }
        p
    }
}

impl Default for OperatorParams {
    fn default() -> Self {
        OperatorParams {
            speed_m_s: 0.002,
            start_offset_m: [0.0; 3],
            drift_rms_m: [1.1e-3, 2.3e-3, 1.5e-3],
            drift_order: 2,
            drift_corner_hz: 0.2,
            visual_delay_s: 0.2,
            visual_threshold_m: 0.3e-3,
            correction_interval_s: 0.5,
            correction_gain: 0.78,
            correction_duration_s: 0.3,
            tremor_components: 12,
            tremor_rms_m: 100e-6,
            tremor_trial_log_sd: 0.489,
            drift_trial_log_sd: 0.3,
            tremor_band_hz: [6.0, 12.0],
            tremor_envelope_hz: [0.5, 1.0],
            tremor_envelope_depth: 0.5,
            holds_when_stopped: true,
        }
    }
}

/// The `[operator]` keys of a scenario, with the range of each (see [`crate::validate`]).
pub const KEYS: &[Key] = &[
    SPEED,
    START_OFFSET,
    DRIFT_RMS,
    DRIFT_ORDER,
    DRIFT_CORNER,
    VISUAL_DELAY,
    VISUAL_THRESHOLD,
    CORRECTION_INTERVAL,
    CORRECTION_GAIN,
    CORRECTION_DURATION,
    TREMOR_COMPONENTS,
    TREMOR_RMS,
    TREMOR_BAND,
    TREMOR_ENVELOPE,
    TREMOR_ENVELOPE_DEPTH,
    TREMOR_TRIAL,
    DRIFT_TRIAL,
    HOLDS_WHEN_STOPPED,
];
const HOLDS_WHEN_STOPPED: Key = Key::other(
    "operator.holds_when_stopped",
    "true",
    Kind::Bool,
    "a surgeon who hears the burr stop holds the handle until it runs again (after operator.visual_delay_s); false: the hand pushes on (the worst case)",
);

const TREMOR_TRIAL: Key = Key::number(
    "operator.tremor_trial_log_sd",
    "",
    "0.489",
    closed(0.0),
    closed(1.5),
    "docs/references.md §6's 50–250 µm as a 90 % range; 1.5 puts 5 % of trials beyond 12× the median",
);
const DRIFT_TRIAL: Key = Key::number(
    "operator.drift_trial_log_sd",
    "",
    "0.3",
    closed(0.0),
    closed(1.5),
    "no figure (prior 0–0.5); 1.5 lets one trial drift 12× another",
);

const SPEED: Key = Key::number(
    "operator.speed_m_s",
    "m/s",
    "0.002",
    closed(0.0),
    closed(0.05),
    "bone is ground at a few mm/s (docs/references.md §4: 2 mm/s); at 50 mm/s the 20 mm pass lasts 0.4 s",
)
.rule("with teleoperation, × teleop.scale (the hand's speed) ≤ 0.05 m/s too");
const START_OFFSET: Key = Key::number(
    "operator.start_offset_m",
    "m",
    "[0, 0, 0]",
    closed(-0.02),
    closed(0.02),
    "an initial placement error beyond twice the 10 mm compensation workspace is no longer a placement error",
)
.array(3)
.rule("with teleoperation, × teleop.scale within the range too");
const DRIFT_RMS: Key = Key::number(
    "operator.drift_rms_m",
    "m",
    "[0.0011, 0.0023, 0.0015]",
    closed(0.0),
    closed(0.01),
    "the calibrated drift is about 2 mm (docs/references.md §6: mm scale); 10 mm of RMS drift leaves the compensation workspace",
)
.array(3);
const DRIFT_ORDER: Key = Key::integer(
    "operator.drift_order",
    "",
    "2",
    1,
    2,
    "the two drift processes the model has (one or two Ornstein–Uhlenbeck stages)",
);
const DRIFT_CORNER: Key = Key::number(
    "operator.drift_corner_hz",
    "Hz",
    "0.2",
    closed(0.001),
    closed(10.0),
    "drift is sub-Hz (docs/references.md §6); below 1 mHz the correlation time exceeds any run (the noise increments vanish in floating point), above 10 Hz it is tremor",
);
const VISUAL_DELAY: Key = Key::number(
    "operator.visual_delay_s",
    "s",
    "0.2",
    closed(0.0),
    closed(2.0),
    "docs/references.md §6: 0.1–0.3 s; sizes the percept buffer (delay / 0.1 ms entries)",
);
const VISUAL_THRESHOLD: Key = Key::number(
    "operator.visual_threshold_m",
    "m",
    "0.0003",
    closed(0.0),
    closed(0.01),
    "a dead zone as wide as the compensation workspace would never correct",
)
.rule("with teleoperation, × teleop.scale ≤ 0.01 m too");
const CORRECTION_INTERVAL: Key = Key::number(
    "operator.correction_interval_s",
    "s",
    "0.5",
    closed(0.01),
    closed(10.0),
    "corrections are intermittent and sub-Hz (docs/references.md §6); the model takes one decision per interval, so a tiny interval would spin through billions of decisions",
);
const CORRECTION_GAIN: Key = Key::number(
    "operator.correction_gain",
    "",
    "0.78",
    closed(0.0),
    closed(1.0),
    "the fraction of the seen error removed by a correction",
);
const CORRECTION_DURATION: Key = Key::number(
    "operator.correction_duration_s",
    "s",
    "0.3",
    closed(0.01),
    closed(2.0),
    "a sub-movement lasts 0.1–1 s; duration / interval sizes the table of overlapping sub-movements",
);
const TREMOR_COMPONENTS: Key = Key::integer(
    "operator.tremor_components",
    "",
    "12",
    0,
    100,
    "12 sinusoids per axis span the 6–12 Hz band; each costs two sin/cos per step",
)
.rule("≥ 1 when tremor_rms_m > 0");
const TREMOR_RMS: Key = Key::number(
    "operator.tremor_rms_m",
    "m",
    "0.0001",
    closed(0.0),
    closed(0.001),
    "docs/references.md §6: 50–250 µm RMS for a held tool",
);
const TREMOR_BAND: Key = Key::number(
    "operator.tremor_band_hz",
    "Hz",
    "[6, 12]",
    closed(0.0),
    closed(50.0),
    "physiological tremor lies in 6–12 Hz (docs/references.md §6); 50 Hz keeps 20 physics steps per period at 1 kHz",
)
.array(2)
.rule("[low, high] with low ≤ high and high > 0");
const TREMOR_ENVELOPE: Key = Key::number(
    "operator.tremor_envelope_hz",
    "Hz",
    "[0.5, 1]",
    closed(0.0),
    closed(10.0),
    "the amplitudes vary slowly; an envelope faster than the tremor is no envelope",
)
.array(2)
.rule("[low, high] with low ≤ high and high > 0");
const TREMOR_ENVELOPE_DEPTH: Key = Key::number(
    "operator.tremor_envelope_depth",
    "",
    "0.5",
    closed(0.0),
    closed(1.0),
    "a modulation depth above 1 would flip the sign of the amplitude",
);

impl OperatorParams {
    /// Every problem of the parameters, each with its `operator.` key (empty when valid).
    // The rules are written `!(a < b)` so that a NaN, reported by its key's own range, does
    // not break a rule as well.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&SPEED, self.speed_m_s);
        p.nums(&START_OFFSET, &self.start_offset_m);
        p.nums(&DRIFT_RMS, &self.drift_rms_m);
        p.int(&DRIFT_ORDER, self.drift_order);
        p.num(&DRIFT_CORNER, self.drift_corner_hz);
        p.num(&VISUAL_DELAY, self.visual_delay_s);
        p.num(&VISUAL_THRESHOLD, self.visual_threshold_m);
        p.num(&CORRECTION_INTERVAL, self.correction_interval_s);
        p.num(&CORRECTION_GAIN, self.correction_gain);
        p.num(&CORRECTION_DURATION, self.correction_duration_s);
        p.int(&TREMOR_COMPONENTS, self.tremor_components as u64);
        p.num(&TREMOR_RMS, self.tremor_rms_m);
        p.check(
            TREMOR_COMPONENTS.key,
            self.tremor_components,
            self.tremor_components >= 1 || !(self.tremor_rms_m > 0.0),
            "≥ 1 when operator.tremor_rms_m > 0",
        );
        check_band(&mut p, &TREMOR_BAND, self.tremor_band_hz);
        check_band(&mut p, &TREMOR_ENVELOPE, self.tremor_envelope_hz);
        p.num(&TREMOR_ENVELOPE_DEPTH, self.tremor_envelope_depth);
        p.num(&TREMOR_TRIAL, self.tremor_trial_log_sd);
        p.num(&DRIFT_TRIAL, self.drift_trial_log_sd);
        p
    }

    /// `Ok` when [`OperatorParams::problems`] finds none; the error lists them all.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.problems().into_result()
    }

    /// The effective crossover frequency ω_c = −ln(1 − g)/T (rad/s) that the intermittent
    /// corrections amount to (infinite for g = 1).
    pub fn crossover_rad_s(&self) -> f64 {
        -(1.0 - self.correction_gain).ln() / self.correction_interval_s
    }
}

/// A `[low, high]` band: each end in the key's range, low ≤ high, high > 0.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN end is reported by the range
fn check_band(p: &mut Problems, key: &Key, band: [f64; 2]) {
    p.nums(key, &band);
    p.check(
        key.key,
        format!("[{}, {}]", number(band[0]), number(band[1])),
        !(band[1] < band[0]) && !(band[1] <= 0.0),
        "[low, high] with low ≤ high and high > 0",
    );
}

/// One tremor sinusoid A·(1 + m sin(ω_e t + φ_e))·sin(ω t + φ).
#[derive(Clone, Copy, Debug)]
struct TremorComponent {
    amp: f64,
    omega: f64,
    phase: f64,
    env_omega: f64,
    env_phase: f64,
}

/// What the operator saw at time `t`, with the correction it had applied by then (its
/// efference copy).
#[derive(Clone, Copy, Debug)]
struct Percept {
    t: f64,
    error: Option<Vector3<f64>>,
    correction: Vector3<f64>,
}

/// A minimum-jerk corrective sub-movement of amplitude `amp` starting at `t0`.
#[derive(Clone, Copy, Debug)]
struct SubMovement {
    t0: f64,
    amp: Vector3<f64>,
}

/// Minimum-jerk profile s(u) = 10u³ − 15u⁴ + 6u⁵ on [0, 1] and its derivative ds/du.
fn min_jerk(u: f64) -> (f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let u2 = u * u;
    let u3 = u2 * u;
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - 2.0 * u + u2),
    )
}

/// The tremor sinusoids of an operator, drawn from `rng` (the first draws of its seed).
fn tremor_components(params: &OperatorParams, rng: &mut Pcg64Mcg) -> Vec<TremorComponent> {
    // Tremor: per axis, `n` components with frequencies stratified in the band (one in each
    // of n equal sub-bands, so no two nearly coincide and the band is covered evenly),
    // uniform phases, envelope frequencies uniform in the envelope range.
    let n = params.tremor_components;
    let m = params.tremor_envelope_depth;
    // Each component's mean square is A²(1 + m²/2)/2; n independent ones sum to the target.
    let amp = if n == 0 {
        0.0
    } else {
        params.tremor_rms_m * (2.0 / (n as f64 * (1.0 + 0.5 * m * m))).sqrt()
    };
    let [f_lo, f_hi] = params.tremor_band_hz;
    let [e_lo, e_hi] = params.tremor_envelope_hz;
    let width = (f_hi - f_lo) / n.max(1) as f64;
    let mut tremor = Vec::with_capacity(3 * n);
    for _axis in 0..3 {
        for i in 0..n {
            let f = f_lo + width * (i as f64 + rng.random::<f64>());
            let phase = TAU * rng.random::<f64>();
            let f_env = e_lo + (e_hi - e_lo) * rng.random::<f64>();
            let env_phase = TAU * rng.random::<f64>();
            tremor.push(TremorComponent {
                amp,
                omega: TAU * f,
                phase,
                env_omega: TAU * f_env,
                env_phase,
            });
        }
    }
    tremor
}

/// The tremor of `components` (`n` per axis, modulation depth `m`) at `t`, and its velocity.
fn tremor_sum(
    components: &[TremorComponent],
    n: usize,
    m: f64,
    t: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let mut pos = Vector3::zeros();
    let mut vel = Vector3::zeros();
    if n == 0 {
        return (pos, vel);
    }
    for (i, c) in components.iter().enumerate() {
        let axis = i / n;
        let (se, ce) = (c.env_omega * t + c.env_phase).sin_cos();
        let (s, co) = (c.omega * t + c.phase).sin_cos();
        let env = 1.0 + m * se;
        pos[axis] += c.amp * env * s;
        vel[axis] += c.amp * (m * c.env_omega * ce * s + env * c.omega * co);
    }
    (pos, vel)
}

/// The simulated surgeon's hand (see the module documentation).
///
/// Visual delay: the perceived errors are kept in a ring buffer allocated at construction with
/// room for `visual_delay_s / DELAY_BUFFER_RESOLUTION_S + 4` percepts; a percept is stored when
/// at least [`DELAY_BUFFER_RESOLUTION_S`] has passed since the last stored one, so any step size
/// works without allocation (steps shorter than 0.1 ms are decimated). At a decision instant
/// t_d the operator uses the latest stored percept taken at or before t_d − τ.
///
/// Corrections: at t_d = k·T (k ≥ 1) the operator takes the delayed percept e(t_d − τ). A
/// component with |e_i| ≤ `visual_threshold_m` is ignored (dead zone); otherwise the operator
/// estimates the current error as e_i + (c_end,i − c_i(t_d − τ)), i.e. it accounts for the
/// corrections it has already commanded but could not yet see (an efference copy, as in a
/// Smith-predictor reading of the visuomotor loop; with the defaults T ≥ τ + D this term is
/// zero), and issues a minimum-jerk sub-movement of amplitude −g times that estimate over
/// `correction_duration_s`. Sub-movements superpose. The correction acts on every component the
/// simulation supplies: pass 0 for what the operator cannot see (X_s when unassisted).
#[derive(Clone, Debug)]
pub struct Operator {
    params: OperatorParams,
    rng: Pcg64Mcg,
    gauss: Gaussian,
    drift_tau: f64,
    tremor: Vec<TremorComponent>,
    percepts: Vec<Percept>,
    percept_head: usize,
    percept_len: usize,
    subs: Vec<Option<SubMovement>>,
    correction_done: Vector3<f64>,
    next_decision: u64,
    t: f64,
    voluntary: Vector3<f64>,
    drift_stage1: Vector3<f64>,
    drift: Vector3<f64>,
    tremor_now: Vector3<f64>,
    correction_now: Vector3<f64>,
    target: Vector3<f64>,
    velocity: Vector3<f64>,
    /// The path the voluntary motion follows (task frame, from its origin), when it is not the
    /// straight line along X_s.
    course: Option<controller::fixture::PlannedPath>,
}

impl Operator {
    /// A new operator; `seed` fixes its tremor frequencies, phases and envelopes and its drift
    /// noise sequence. The drift starts at 0 (the initial error is `start_offset_m`).
    pub fn new(params: OperatorParams, seed: u64) -> Result<Operator, ParamError> {
        params.validate()?;
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let tremor = tremor_components(&params, &mut rng);
        let cap = (params.visual_delay_s / DELAY_BUFFER_RESOLUTION_S).ceil() as usize + 4;
        let empty = Percept {
            t: f64::NEG_INFINITY,
            error: None,
            correction: Vector3::zeros(),
        };
        let n_subs =
            (params.correction_duration_s / params.correction_interval_s).ceil() as usize + 1;
        let start = Vector3::from(params.start_offset_m);
        Ok(Operator {
            drift_tau: 1.0 / (TAU * params.drift_corner_hz),
            params,
            rng,
            gauss: Gaussian::default(),
            tremor,
            percepts: vec![empty; cap],
            percept_head: 0,
            percept_len: 0,
            subs: vec![None; n_subs],
            correction_done: Vector3::zeros(),
            next_decision: 1,
            t: 0.0,
            voluntary: Vector3::zeros(),
            drift_stage1: Vector3::zeros(),
            drift: Vector3::zeros(),
            tremor_now: Vector3::zeros(),
            correction_now: Vector3::zeros(),
            target: start,
            velocity: Vector3::zeros(),
            course: None,
        })
    }

    /// The operator with its voluntary motion along `course` (task frame, starting at the
    /// origin) at `speed_m_s`, instead of along X_s; it stops at the course's end. A course
    /// of one segment along X_s is the straight line and changes nothing.
    pub fn with_course(mut self, course: &controller::fixture::PlannedPath) -> Operator {
        self.course = (!course.via.is_empty()).then(|| course.clone());
        self
    }

    /// The voluntary position and velocity at `t` (task frame).
    fn voluntary_at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let v = self.params.speed_m_s;
        match &self.course {
            None => (Vector3::new(v * t, 0.0, 0.0), Vector3::new(v, 0.0, 0.0)),
            Some(c) => {
                let s = v * t;
                let dir = if s < c.length() {
                    c.direction_at(s).unwrap_or_default()
                } else {
                    Vector3::zeros()
                };
                (c.point_at(s) - c.q1, dir * v)
            }
        }
    }

    /// The parameters.
    pub fn params(&self) -> &OperatorParams {
        &self.params
    }

    /// Advances the model to time `t` (s; non-decreasing across calls) after a step `dt` (s;
    /// the drift advances by `dt`, exactly for any step size; `dt ≤ 0` leaves it unchanged) and
    /// returns the hand target of the reference point P_N in the task frame (m).
    ///
    /// `perceived_error_task` is what the operator sees at `t` (task frame, m): unassisted, the
    /// burr centre's deviation from the drawn line with X_s = 0; assisted, the displayed P_N
    /// deviation; `None` (or a non-finite vector) when nothing is visible. It is acted upon
    /// `visual_delay_s` later, at the next decision instant. Does not allocate.
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        perceived_error_task: Option<Vector3<f64>>,
    ) -> Vector3<f64> {
        if dt > 0.0 && dt.is_finite() {
            self.advance_drift(dt);
        }
        // Store what is seen now, with the correction applied so far.
        let (c_now, _) = self.correction_at(t);
        let error = perceived_error_task.filter(|e| e.iter().all(|v| v.is_finite()));
        self.push_percept(Percept {
            t,
            error,
            correction: c_now,
        });
        // Decisions due by now.
        loop {
            let t_d = self.next_decision as f64 * self.params.correction_interval_s;
            if t < t_d - TIME_EPS {
                break;
            }
            self.decide(t_d);
            self.next_decision += 1;
        }
        let (c, c_vel) = self.correction_at(t);
        let (tremor, tremor_vel) = self.tremor_at(t);
        self.t = t;
        let (voluntary, voluntary_vel) = self.voluntary_at(t);
        self.voluntary = voluntary;
        self.tremor_now = tremor;
        self.correction_now = c;
        self.target = Vector3::from(self.params.start_offset_m)
            + self.voluntary
            + self.drift
            + self.tremor_now
            + self.correction_now;
        self.velocity = voluntary_vel + self.drift_velocity() + tremor_vel + c_vel;
        self.target
    }

    /// Time of the last [`step`](Self::step) (s).
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The hand target returned by the last step (m, task frame).
    pub fn target(&self) -> Vector3<f64> {
        self.target
    }

    /// Velocity of the hand target at the last step (m/s, task frame), for the damping term of
    /// [`HandImpedance::force`]. Every part is differentiated exactly, except a first-order
    /// drift (`drift_order` 1), which has no derivative: its contribution is then the
    /// mean-reverting velocity −drift/τ (the conditional mean of d drift/dt).
    pub fn velocity(&self) -> Vector3<f64> {
        self.velocity
    }

    /// The constant initial placement error (m, task frame).
    pub fn start_offset(&self) -> Vector3<f64> {
        Vector3::from(self.params.start_offset_m)
    }

    /// The voluntary part, `speed_m_s · t` along X_s (m).
    pub fn voluntary(&self) -> Vector3<f64> {
        self.voluntary
    }

    /// The drift part (m).
    pub fn drift(&self) -> Vector3<f64> {
        self.drift
    }

    /// The tremor part (m).
    pub fn tremor(&self) -> Vector3<f64> {
        self.tremor_now
    }

    /// The accumulated visuomotor correction (m).
    pub fn correction(&self) -> Vector3<f64> {
        self.correction_now
    }

    /// The tremor at any time `t` (m), a pure function of `t` and the seed, and its velocity
    /// (m/s).
    pub fn tremor_at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        tremor_sum(
            &self.tremor,
            self.params.tremor_components,
            self.params.tremor_envelope_depth,
            t,
        )
    }

    /// The hand target the first step returns, `Operator::new(params, seed)?.step(0.0, 0.0,
    /// None)` (the start offset plus the tremor at t = 0; drift, voluntary motion and
    /// corrections are still 0), without allocating the operator's buffers: a check of where
    /// the hand starts (the master arm's reach) over many seeds costs microseconds each.
    /// `params` must be valid.
    pub fn start_target(params: &OperatorParams, seed: u64) -> Vector3<f64> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let tremor = tremor_components(params, &mut rng);
        let (tremor, _) = tremor_sum(
            &tremor,
            params.tremor_components,
            params.tremor_envelope_depth,
            0.0,
        );
        let voluntary = Vector3::new(params.speed_m_s * 0.0, 0.0, 0.0);
        Vector3::from(params.start_offset_m)
            + voluntary
            + Vector3::zeros()
            + tremor
            + Vector3::zeros()
    }

    /// The drift's velocity (exact for order 2, the conditional mean for order 1).
    fn drift_velocity(&self) -> Vector3<f64> {
        match self.params.drift_order {
            1 => -self.drift / self.drift_tau,
            _ => (self.drift_stage1 - self.drift) / self.drift_tau,
        }
    }

    /// Advances the drift by `dt` > 0, exactly (the discretisation of the linear SDE over dt).
    fn advance_drift(&mut self, dt: f64) {
        let h = dt / self.drift_tau;
        let a = (-h).exp();
        let one_minus_a2 = -(-2.0 * h).exp_m1(); // 1 − e^{−2h}
        if self.params.drift_order == 1 {
            let s = one_minus_a2.sqrt();
            for i in 0..3 {
                let z = self.gauss.sample(&mut self.rng);
                self.drift[i] = a * self.drift[i] + self.params.drift_rms_m[i] * s * z;
            }
            return;
        }
        // Stage 1: OU with variance σ₁² = 2σ² (the second stage halves it); stage 2:
        // dx₂ = (x₁ − x₂)/τ dt. State transition e^{A dt} = e^{−h}[[1, 0], [h, 1]]; noise
        // covariance Q = σ₁²·[[1 − e^{−2h}, (1 − e^{−2h}(1 + 2h))/2],
        //                     [·, (1 − e^{−2h}(1 + 2h + 2h²))/2]], sampled by Cholesky.
        let a2 = a * a;
        let q11 = one_minus_a2;
        let q12 = 0.5 * (one_minus_a2 - 2.0 * h * a2);
        let q22 = 0.5 * (one_minus_a2 - a2 * (2.0 * h + 2.0 * h * h));
        let l11 = q11.sqrt();
        let l21 = q12 / l11;
        let l22 = (q22 - l21 * l21).max(0.0).sqrt();
        for i in 0..3 {
            let s1 = std::f64::consts::SQRT_2 * self.params.drift_rms_m[i];
            let z1 = self.gauss.sample(&mut self.rng);
            let z2 = self.gauss.sample(&mut self.rng);
            let x1 = self.drift_stage1[i];
            let x2 = self.drift[i];
            self.drift_stage1[i] = a * x1 + s1 * l11 * z1;
            self.drift[i] = a * (x2 + h * x1) + s1 * (l21 * z1 + l22 * z2);
        }
    }

    /// The correction and its velocity at `t`, folding completed sub-movements.
    fn correction_at(&mut self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let d = self.params.correction_duration_s;
        let mut pos = Vector3::zeros();
        let mut vel = Vector3::zeros();
        for slot in self.subs.iter_mut() {
            if let Some(sm) = *slot {
                let u = (t - sm.t0) / d;
                if u >= 1.0 {
                    self.correction_done += sm.amp;
                    *slot = None;
                } else {
                    let (s, ds) = min_jerk(u);
                    pos += sm.amp * s;
                    vel += sm.amp * (ds / d);
                }
            }
        }
        (self.correction_done + pos, vel)
    }

    /// Where the corrections commanded so far will have brought the hand.
    fn correction_end(&self) -> Vector3<f64> {
        self.subs
            .iter()
            .flatten()
            .fold(self.correction_done, |acc, sm| acc + sm.amp)
    }

    fn push_percept(&mut self, p: Percept) {
        let cap = self.percepts.len();
        if self.percept_len > 0 {
            let newest = (self.percept_head + self.percept_len - 1) % cap;
            if p.t - self.percepts[newest].t < DELAY_BUFFER_RESOLUTION_S * (1.0 - 1e-6) {
                return;
            }
        }
        if self.percept_len < cap {
            self.percepts[(self.percept_head + self.percept_len) % cap] = p;
            self.percept_len += 1;
        } else {
            self.percepts[self.percept_head] = p;
            self.percept_head = (self.percept_head + 1) % cap;
        }
    }

    /// The latest stored percept taken at or before `t`.
    fn percept_at(&self, t: f64) -> Option<Percept> {
        let cap = self.percepts.len();
        (0..self.percept_len).rev().find_map(|i| {
            let p = self.percepts[(self.percept_head + i) % cap];
            (p.t <= t + TIME_EPS).then_some(p)
        })
    }

    fn decide(&mut self, t_d: f64) {
        let Some(p) = self.percept_at(t_d - self.params.visual_delay_s) else {
            return;
        };
        let Some(e) = p.error else {
            return;
        };
        let c_end = self.correction_end();
        let mut amp = Vector3::zeros();
        for i in 0..3 {
            if e[i].abs() > self.params.visual_threshold_m {
                amp[i] = -self.params.correction_gain * (e[i] + c_end[i] - p.correction[i]);
            }
        }
        if amp == Vector3::zeros() {
            return;
        }
        // Fold sub-movements already complete at t_d, then take a free slot (the slot count
        // covers every overlap; if none is free the oldest is completed at once).
        let d = self.params.correction_duration_s;
        for slot in self.subs.iter_mut() {
            if let Some(sm) = *slot {
                if t_d - sm.t0 >= d {
                    self.correction_done += sm.amp;
                    *slot = None;
                }
            }
        }
        let idx = match self.subs.iter().position(Option::is_none) {
            Some(i) => i,
            None => {
                let (i, sm) = self
                    .subs
                    .iter()
                    .enumerate()
                    .filter_map(|(i, s)| s.map(|s| (i, s)))
                    .min_by(|a, b| a.1.t0.total_cmp(&b.1.t0))
                    .expect("all slots are occupied");
                self.correction_done += sm.amp;
                i
            }
        };
        self.subs[idx] = Some(SubMovement { t0: t_d, amp });
    }
}

/// The hand–arm impedance coupling the operator's target to the handle (docs/references.md §6, haptics
/// literature, order of magnitude: mass 0.1–1 kg, damping 2–10 N·s/m, stiffness 100–1000 N/m,
/// rising with grip force). Defaults are mid-range: 0.5 kg, 6 N·s/m, 500 N/m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandImpedance {
    /// Effective hand mass moving with the handle (kg). Default 0.5 (docs/references.md §6: 0.1–1).
    pub mass_kg: f64,
    /// Damping (N·s/m). Default 6 (docs/references.md §6: 2–10).
    pub damping_n_s_m: f64,
    /// Stiffness (N/m). Default 500 (docs/references.md §6: 100–1000).
    pub stiffness_n_m: f64,
    /// Time constant (s) with which the operator learns a steady load on the tool (the mean
    /// cutting force) and pushes against it, as against the tool's weight. Default 0.5 s: a
    /// model choice, slower than the 0.1–0.3 s visuomotor delay of docs/references.md §6 (adaptation to
    /// a load builds over several corrections). Without it the 500 N/m grip would yield
    /// millimetres under a newton of feed force; 0 disables it.
    pub load_adaptation_time_s: f64,
}

impl Default for HandImpedance {
    fn default() -> Self {
        HandImpedance {
            mass_kg: 0.5,
            damping_n_s_m: 6.0,
            stiffness_n_m: 500.0,
            load_adaptation_time_s: 0.5,
        }
    }
}

/// The `[hand]` keys of a scenario, with the range of each.
pub const HAND_KEYS: &[Key] = &[
    HAND_MASS,
    HAND_DAMPING,
    HAND_STIFFNESS,
    HAND_LOAD_ADAPTATION,
];

const HAND_MASS: Key = Key::number(
    "hand.mass_kg",
    "kg",
    "0.5",
    closed(0.0),
    closed(5.0),
    "docs/references.md §6: 0.1–1 kg of hand moves with the handle",
);
const HAND_DAMPING: Key = Key::number(
    "hand.damping_n_s_m",
    "N·s/m",
    "6",
    closed(0.0),
    closed(100.0),
    "docs/references.md §6: 2–10 N·s/m; the hand's force is applied explicitly once per step, so a much stiffer damper would make it unstable",
);
const HAND_STIFFNESS: Key = Key::number(
    "hand.stiffness_n_m",
    "N/m",
    "500",
    closed(0.0),
    closed(10000.0),
    "docs/references.md §6: 100–1000 N/m, rising with grip force; 10× the upper figure still leaves the explicit spring stable at 1 kHz",
);
const HAND_LOAD_ADAPTATION: Key = Key::number(
    "hand.load_adaptation_time_s",
    "s",
    "0.5",
    closed(0.0),
    closed(60.0),
    "adaptation to a load builds over a few corrections; a minute is longer than any pass (0 turns it off)",
);

impl HandImpedance {
    /// Every problem of the parameters, each with its `hand.` key (empty when valid).
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&HAND_MASS, self.mass_kg);
        p.num(&HAND_DAMPING, self.damping_n_s_m);
        p.num(&HAND_STIFFNESS, self.stiffness_n_m);
        p.num(&HAND_LOAD_ADAPTATION, self.load_adaptation_time_s);
        p
    }

    /// `Ok` when [`HandImpedance::problems`] finds none; the error lists them all.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.problems().into_result()
    }

    /// The force the hand exerts on the handle (N): F = K (target − pos) + B (target_vel − vel).
    /// The hand's mass is not in F: the simulation adds `mass_kg` to the handle's inertia (the
    /// hand moves with the handle).
    pub fn force(
        &self,
        target: &Vector3<f64>,
        target_vel: &Vector3<f64>,
        pos: &Vector3<f64>,
        vel: &Vector3<f64>,
    ) -> Vector3<f64> {
        (target - pos) * self.stiffness_n_m + (target_vel - vel) * self.damping_n_s_m
    }

    /// Steady-state amplitude ratio |X/X_target| at `freq_hz` of a free handle of mass
    /// `handle_mass_kg` (plus the hand's mass) driven through this impedance:
    /// |K + iωB| / |K − (m_hand + m_handle)ω² + iωB|. It tells how much of the target's tremor
    /// reaches the handle.
    pub fn transmissibility(&self, handle_mass_kg: f64, freq_hz: f64) -> f64 {
        let w = TAU * freq_hz;
        let m = self.mass_kg + handle_mass_kg;
        let num = self.stiffness_n_m.hypot(w * self.damping_n_s_m);
        let den = (self.stiffness_n_m - m * w * w).hypot(w * self.damping_n_s_m);
        num / den
    }
}

/// An error loading a [`Replay`] CSV; the message names the file and, for content errors, the
/// line (1-based).
#[derive(Debug, Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The path is not a readable regular file of at most [`MAX_REPLAY_BYTES`].
    #[error("{file} {reason}")]
    File {
        /// The file.
        file: String,
        /// Why it cannot be read.
        reason: String,
    },
    /// A content error at a line.
    #[error("{file}:{line}: {reason}")]
    Parse {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// A recorded hand trajectory (task frame), replayed by linear interpolation.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    t: Vec<f64>,
    p: Vec<Vector3<f64>>,
}

/// The header a replay CSV must start with.
pub const REPLAY_HEADER: &str = "t_s,x_mm,y_mm,z_mm";

/// Largest replay CSV read (bytes): 600 s at 1 kHz is 600 000 rows, about 25 MB.
pub const MAX_REPLAY_BYTES: u64 = 64 << 20;

/// Largest |coordinate| of a replayed hand position (mm, task frame): the path's bound (a
/// vertebra-sized block lies within 100 mm); farther, the handle would fly off the bench.
pub const MAX_REPLAY_MM: f64 = 100.0;

/// Largest replayed time (s): an hour, longer than any run.
pub const MAX_REPLAY_T_S: f64 = 3600.0;

impl Replay {
    /// Loads a CSV file with the header `t_s,x_mm,y_mm,z_mm` (task frame, millimetres; blank
    /// lines and lines starting with `#` are skipped; at least one data row; times strictly
    /// increasing within 0…[`MAX_REPLAY_T_S`]; coordinates within ±[`MAX_REPLAY_MM`]; a regular
    /// file of at most [`MAX_REPLAY_BYTES`]).
    pub fn from_csv_file(path: impl AsRef<Path>) -> Result<Replay, ReplayError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        if let Some(reason) = crate::output::unreadable(path, MAX_REPLAY_BYTES) {
            return Err(ReplayError::File { file, reason });
        }
        let text = std::fs::read_to_string(path).map_err(|source| ReplayError::Io {
            file: file.clone(),
            source,
        })?;
        Replay::from_csv_str(&text, &file)
    }

    /// Parses CSV text as [`from_csv_file`](Self::from_csv_file) does; `file` names it in errors.
    pub fn from_csv_str(text: &str, file: &str) -> Result<Replay, ReplayError> {
        let err = |line: usize, reason: String| ReplayError::Parse {
            file: file.to_string(),
            line,
            reason,
        };
        let mut header_seen = false;
        let mut t = Vec::new();
        let mut p = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if !header_seen {
                let cols: Vec<&str> = line.split(',').map(str::trim).collect();
                if cols.join(",") != REPLAY_HEADER {
                    return Err(err(
                        line_no,
                        format!("expected the header `{REPLAY_HEADER}`, got `{line}`"),
                    ));
                }
                header_seen = true;
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 4 {
                return Err(err(
                    line_no,
                    format!("expected 4 comma-separated values, got {}", fields.len()),
                ));
            }
            let mut v = [0.0; 4];
            for (k, (f, name)) in fields.iter().zip(REPLAY_HEADER.split(',')).enumerate() {
                let x: f64 = f
                    .parse()
                    .map_err(|_| err(line_no, format!("{name}: `{f}` is not a number")))?;
                if !x.is_finite() {
                    return Err(err(line_no, format!("{name}: {f} is not finite")));
                }
                let (lo, hi) = if k == 0 {
                    (0.0, MAX_REPLAY_T_S)
                } else {
                    (-MAX_REPLAY_MM, MAX_REPLAY_MM)
                };
                if !(lo..=hi).contains(&x) {
                    return Err(err(
                        line_no,
                        format!("{name} = {f}: must be {lo} ≤ x ≤ {hi}"),
                    ));
                }
                v[k] = x;
            }
            if let Some(&prev) = t.last() {
                if v[0] <= prev {
                    return Err(err(
                        line_no,
                        format!("t_s must increase strictly: {} after {prev}", v[0]),
                    ));
                }
            }
            t.push(v[0]);
            p.push(Vector3::new(v[1], v[2], v[3]) * 1e-3);
        }
        if !header_seen {
            return Err(err(1, format!("missing the header `{REPLAY_HEADER}`")));
        }
        if t.is_empty() {
            return Err(err(text.lines().count().max(1), "no data rows".to_string()));
        }
        Ok(Replay { t, p })
    }

    /// The position at `t` (m, task frame): linear interpolation between samples, held at the
    /// first / last sample outside the recorded span. Does not allocate.
    pub fn at(&self, t: f64) -> Vector3<f64> {
        let n = self.t.len();
        if t <= self.t[0] {
            return self.p[0];
        }
        if t >= self.t[n - 1] {
            return self.p[n - 1];
        }
        let j = self.t.partition_point(|&x| x <= t); // t[j−1] ≤ t < t[j]
        let (t0, t1) = (self.t[j - 1], self.t[j]);
        let w = (t - t0) / (t1 - t0);
        self.p[j - 1] * (1.0 - w) + self.p[j] * w
    }

    /// First and last recorded time (s).
    pub fn span(&self) -> (f64, f64) {
        (self.t[0], self.t[self.t.len() - 1])
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Always false: a replay holds at least one sample.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

#[cfg(test)]
mod tests;
