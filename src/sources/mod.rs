//! The error sources of a real experiment (issue 11, docs/references.md §7), beside the ideal world the bench
//! had before: the robot as built ([`unit`]: machining and assembly deviations, homing offsets,
//! ball-joint play, the tool's compliance), the tracker's volumetric bias
//! ([`crate::sensors::bias`]), the marker-to-burr (pivot) calibration and the probe registration
//! of Q₁ and Q₂ ([`RegistrationSection`]), and the operator's trial-to-trial variation
//! (`operator.*_trial_log_sd`).
//!
//! Each default comes from a cited figure (the `why` of its key, and `models/README.md`); a value
//! no figure pins down is a prior with a range ([`PRIORS`]) that `surgbench predict` samples.
//! `world = "ideal"` turns every source off at once: the ideal world is one setting.
//!
//! Every source draws from its own seeded stream: the unit's deviations from `unit.seed` (one
//! robot unit, the same for every trial, as the paper's one prototype), the tracker's bias field
//! from `tracker.unit_seed`, the registration and the operator's trial variation from each
//! repetition's seed ([`crate::run::Seeds`]).

pub mod calibration;
pub mod unit;

use crate::validate::{closed, Key, Kind, Problems};
use serde::{Deserialize, Serialize};

/// Which world a scenario runs in.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WorldKind {
    /// Every error source at its scenario value (the defaults: the cited figures).
    #[default]
    AsBuilt,
    /// Every error source off: the exact geometry the controller assumes, an unbiased tracker,
    /// exact registration, the same operator every trial.
    Ideal,
}

/// `[unit]`: the robot as built. Deviations are drawn per unit (`seed`), each normal with its
/// tolerance as 3 sd (a process capability Cp = 1: 99.7 % of parts within the band), truncated
/// at the band.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UnitSection {
    /// Which unit of the tolerance class (the seed of its deviations).
    pub seed: u64,
    /// Half-band (mm) of every position and length: the slider-side and platform-side
    /// ball-pair centres (per axis) and the link lengths. Default 0.02 mm: ISO 286-1 grade IT7
    /// is 25 µm for 30–50 mm (±12.5 µm), widened for assembly (pressed or bonded ball studs).
    pub tolerance_mm: f64,
    /// Half-band (mrad) of each slider axis's direction (two tilts). Default 0.5 mrad: a 25 mm
    /// rail whose ends hold the same ±12.5 µm IT7 band.
    pub axis_tolerance_mrad: f64,
    /// Half-band (mm) of each slider's zero (homing) offset. Default 0.02 mm: the home switch
    /// set at assembly in the same class as the parts (a switch's own repeatability, 1–5 µm, is
    /// smaller).
    pub homing_tolerance_mm: f64,
    /// Half-band (mm) of the burr centre's offset from the tool axis and its seating depth, per
    /// axis. Default 0.1 mm: a burr pushed into a collet by hand; the pivot calibration measures
    /// the offset it makes at home.
    pub burr_tolerance_mm: f64,
    /// Ball-joint clearance (mm) taken up at the burr in the direction of the cutting force.
    /// Default 0.002 mm: the paper's transverse links exist to remove the ball joints' play
    /// (docs/references.md §2), so only a residual is left.
    pub ball_play_mm: f64,
    /// Stiffness (N/mm) of the tool at the burr, against the cutting force. Default 500 N/mm:
    /// the 2.35 mm handpiece shank as a steel cantilever over its 12 mm exposed length,
    /// 3EI/l³ = 5.2e5 N/m; the handpiece's bearings and the clamp are softer, hence the prior's
    /// range down to 100 N/mm.
    pub tool_stiffness_n_per_mm: f64,
}

impl Default for UnitSection {
    fn default() -> Self {
        UnitSection {
            seed: 1,
            tolerance_mm: 0.02,
            axis_tolerance_mrad: 0.5,
            homing_tolerance_mm: 0.02,
            burr_tolerance_mm: 0.1,
            ball_play_mm: 0.002,
            tool_stiffness_n_per_mm: 500.0,
        }
    }
}

impl UnitSection {
    /// The ideal unit: every deviation zero, no play, a rigid tool.
    pub fn ideal(&self) -> UnitSection {
        UnitSection {
            seed: self.seed,
            tolerance_mm: 0.0,
            axis_tolerance_mrad: 0.0,
            homing_tolerance_mm: 0.0,
            burr_tolerance_mm: 0.0,
            ball_play_mm: 0.0,
            // 0 marks the rigid tool of the ideal world (the key's own range starts at 1).
            tool_stiffness_n_per_mm: 0.0,
        }
    }

    /// Whether the burr deflects under load (play or a finite stiffness).
    pub fn deflects(&self) -> bool {
        self.ball_play_mm > 0.0 || self.tool_stiffness_n_per_mm > 0.0
    }

    /// Whether the unit's geometry deviates at all (a perturbed model is built).
    pub fn has_deviations(&self) -> bool {
        self.tolerance_mm > 0.0
            || self.axis_tolerance_mrad > 0.0
            || self.homing_tolerance_mm > 0.0
            || self.burr_tolerance_mm > 0.0
    }

    /// Every problem of the section.
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.int(&UNIT_SEED, self.seed as i128);
        p.num(&TOLERANCE, self.tolerance_mm);
        p.num(&AXIS_TOLERANCE, self.axis_tolerance_mrad);
        p.num(&HOMING_TOLERANCE, self.homing_tolerance_mm);
        p.num(&BURR_TOLERANCE, self.burr_tolerance_mm);
        p.num(&BALL_PLAY, self.ball_play_mm);
        p.num(&TOOL_STIFFNESS, self.tool_stiffness_n_per_mm);
        p
    }
}

/// `[registration]`: what the tracked probe and the pivot calibration get wrong, drawn per trial.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RegistrationSection {
    /// Per-axis sd (mm) of the marker-to-burr (pivot) calibration's error, per trial. Default
    /// 0.15 mm / √3 ≈ 0.087 mm: Yaniv (SPIE 2015) reports FRE 0.15 mm for the algebraic pivot
    /// methods with an optical tracker, read as a 3-D RMS.
    pub pivot_sd_mm: f64,
    /// Per-axis sd (mm) of each of Q₁ and Q₂ as picked with the tracked probe, per trial.
    /// Default 0.15 mm: a line's end picked on a flat block (docs/references.md §7: far easier than the 1.69
    /// mm landmark TRE on a skull, Perwög et al. 2018); the probe's own tip calibration is of
    /// the pivot figure's order.
    pub probe_sd_mm: f64,
}

impl Default for RegistrationSection {
    fn default() -> Self {
        RegistrationSection {
            pivot_sd_mm: 0.15 / 3f64.sqrt(),
            probe_sd_mm: 0.15,
        }
    }
}

impl RegistrationSection {
    /// Exact registration.
    pub fn ideal() -> RegistrationSection {
        RegistrationSection {
            pivot_sd_mm: 0.0,
            probe_sd_mm: 0.0,
        }
    }

    /// Every problem of the section.
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&PIVOT, self.pivot_sd_mm);
        p.num(&PROBE, self.probe_sd_mm);
        p
    }
}

/// One trial's registration errors (m): the pivot calibration's (base frame) and the probe's
/// picks of Q₁ and Q₂ (bone-marker frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Registration {
    /// Believed minus true burr centre at home.
    pub pivot: nalgebra::Vector3<f64>,
    /// Picked minus true Q₁.
    pub q1: nalgebra::Vector3<f64>,
    /// Picked minus true Q₂.
    pub q2: nalgebra::Vector3<f64>,
}

impl Registration {
    /// The errors of the trial with stream `seed` (nine draws, always in the same order).
    pub fn draw(r: &RegistrationSection, seed: u64) -> Registration {
        use rand::SeedableRng;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut gauss = crate::disturbance::Gaussian::default();
        let mut v = |sd_mm: f64| gauss.vector3(&mut rng, sd_mm * 1e-3);
        Registration {
            pivot: v(r.pivot_sd_mm),
            q1: v(r.probe_sd_mm),
            q2: v(r.probe_sd_mm),
        }
    }
}

/// The keys of `[unit]`, `[registration]` and `world`.
pub const KEYS: &[Key] = &[
    WORLD,
    UNIT_SEED,
    TOLERANCE,
    AXIS_TOLERANCE,
    HOMING_TOLERANCE,
    BURR_TOLERANCE,
    BALL_PLAY,
    TOOL_STIFFNESS,
    PIVOT,
    PROBE,
];

const WORLDS: &[&str] = &["as_built", "ideal"];

/// `world`.
pub const WORLD: Key = Key::other(
    "world",
    "\"as_built\"",
    Kind::Choice(WORLDS),
    "\"ideal\" turns every error source of [unit], [registration], the tracker's bias and the operator's trial variation off",
);
const UNIT_SEED: Key = Key::integer(
    "unit.seed",
    "",
    "1",
    0,
    i64::MAX as i128,
    "which unit of the tolerance class; every trial of a scenario uses the same unit",
);
const TOLERANCE: Key = Key::number(
    "unit.tolerance_mm",
    "mm",
    "0.02",
    closed(0.0),
    closed(1.0),
    "ISO 286 IT7 (25 µm at 30–50 mm) plus assembly; 1 mm is no longer a machined part (the mechanism may not assemble)",
);
const AXIS_TOLERANCE: Key = Key::number(
    "unit.axis_tolerance_mrad",
    "mrad",
    "0.5",
    closed(0.0),
    closed(20.0),
    "±12.5 µm over the 25 mm rail; 20 mrad is a visibly crooked rail",
);
const HOMING_TOLERANCE: Key = Key::number(
    "unit.homing_tolerance_mm",
    "mm",
    "0.02",
    closed(0.0),
    closed(1.0),
    "the home switches set in the parts' class; 1 mm is 4 % of the stroke",
);
const BURR_TOLERANCE: Key = Key::number(
    "unit.burr_tolerance_mm",
    "mm",
    "0.1",
    closed(0.0),
    closed(2.0),
    "a burr seated by hand; 2 mm is more than its radius",
);
const BALL_PLAY: Key = Key::number(
    "unit.ball_play_mm",
    "mm",
    "0.002",
    closed(0.0),
    closed(0.1),
    "the transverse links remove the play (docs/references.md §2); 0.1 mm is an unpreloaded worn joint",
);
const TOOL_STIFFNESS: Key = Key::number(
    "unit.tool_stiffness_n_per_mm",
    "N/mm",
    "500",
    closed(1.0),
    closed(1e6),
    "the 2.35 mm shank as a cantilever: 520 N/mm; 1 N/mm would let a 1 N cut bend the tool by 1 mm",
);
const PIVOT: Key = Key::number(
    "registration.pivot_sd_mm",
    "mm",
    "0.0866",
    closed(0.0),
    closed(1.0),
    "Yaniv 2015: FRE 0.15 mm (3-D) for algebraic pivot calibration; 1 mm per axis is a failed calibration",
);
const PROBE: Key = Key::number(
    "registration.probe_sd_mm",
    "mm",
    "0.15",
    closed(0.0),
    closed(3.0),
    "a line's end picked on a flat block; the 1.69 mm skull-landmark TRE (Perwög 2018) is the hard case, 3 mm is past it",
);

/// A prior of one uncalibrated parameter: the scenario key `surgbench predict` sets, its range
/// (uniform over it, or log-uniform when `log`), and the figure the range comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prior {
    /// The scenario key.
    pub key: &'static str,
    /// Low end.
    pub lo: f64,
    /// High end.
    pub hi: f64,
    /// Sampled log-uniformly (scale parameters spanning a factor of several).
    pub log: bool,
    /// Where the range comes from.
    pub source: &'static str,
}

/// The priors of every parameter no figure of the papers pins down (the operator's drift is
/// calibrated on the unassisted figures and is not among them).
pub const PRIORS: &[Prior] = &[
    Prior {
        key: "operator.tremor_rms_m",
        lo: 5e-5,
        hi: 2.5e-4,
        log: true,
        source: "docs/references.md §6: 50–250 µm RMS for a held tool",
    },
    Prior {
        key: "operator.tremor_trial_log_sd",
        lo: 0.0,
        hi: 0.489,
        log: false,
        source: "up to the whole of docs/references.md §6's 50–250 µm as a 90 % range between trials",
    },
    Prior {
        key: "operator.drift_trial_log_sd",
        lo: 0.0,
        hi: 0.5,
        log: false,
        source: "no figure: from the same drift every trial to a factor 1.6 (1 sd)",
    },
    Prior {
        key: "unit.tolerance_mm",
        lo: 0.005,
        hi: 0.05,
        log: true,
        source: "ISO 286 IT5–IT9 half-bands at 30–50 mm, with assembly",
    },
    Prior {
        key: "unit.axis_tolerance_mrad",
        lo: 0.1,
        hi: 2.0,
        log: true,
        source: "the tolerance class over the 25 mm rail",
    },
    Prior {
        key: "unit.homing_tolerance_mm",
        lo: 0.002,
        hi: 0.05,
        log: true,
        source: "a switch's repeatability (a few µm) to the parts' class",
    },
    Prior {
        key: "unit.ball_play_mm",
        lo: 0.0,
        hi: 0.01,
        log: false,
        source: "removed by the transverse links (docs/references.md §2) up to a miniature unpreloaded joint",
    },
    Prior {
        key: "unit.tool_stiffness_n_per_mm",
        lo: 100.0,
        hi: 2000.0,
        log: true,
        source: "the shank cantilever (520 N/mm) with softer or stiffer handpiece bearings",
    },
    Prior {
        key: "tracker.bias_rms_m",
        lo: 5e-5,
        hi: 2.5e-4,
        log: true,
        source: "Vega 0.12 mm RMS (noise removed: 0.11) up to the Vicra's 0.25 mm acceptance",
    },
    Prior {
        key: "tracker.bias_length_m",
        lo: 0.2,
        hi: 1.5,
        log: true,
        source: "no figure: a camera-calibration error varies over the 1–2 m volume",
    },
    Prior {
        key: "registration.pivot_sd_mm",
        lo: 0.03,
        hi: 0.15,
        log: true,
        source: "Yaniv 2015: FRE 0.15 mm, precision 0.25 mm (3-D), per axis",
    },
    Prior {
        key: "registration.probe_sd_mm",
        lo: 0.05,
        hi: 0.5,
        log: true,
        source: "a flat block's line end; a skull landmark is 1.69 mm (Perwög 2018)",
    },
    Prior {
        key: "unit.seed",
        lo: 1.0,
        hi: 1e6,
        log: false,
        source: "which unit of the tolerance class was built",
    },
    Prior {
        key: "tracker.unit_seed",
        lo: 1.0,
        hi: 1e6,
        log: false,
        source: "which tracker unit (its bias field)",
    },
];

impl Prior {
    /// The value at quantile `u` ∈ [0, 1) of the prior (seeds are rounded to integers).
    pub fn at(&self, u: f64) -> f64 {
        let v = if self.log && self.lo > 0.0 {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        };
        if self.is_seed() {
            v.floor()
        } else {
            v
        }
    }

    /// Whether the prior picks a seed (a unit) rather than a value.
    pub fn is_seed(&self) -> bool {
        self.key.ends_with("seed")
    }
}
