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

/// How the unit's parts were made: the tolerance class every geometric deviation is drawn from
/// ([`ClassBands`], docs/references.md §7). A prototype's class is not known from the paper, so
/// `surgbench predict` samples it ([`PRIORS`]).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BuildClass {
    /// Every part exact: the nominal geometry (the ideal world's unit).
    Exact,
    /// Functional dimensions toleranced as precision parts: ISO 286 IT7 (25 µm at 30–50 mm)
    /// widened for assembly to ±0.02 mm, slider axes within ±0.5 mrad.
    Precision,
    /// Parts drawn without tolerances, made to ISO 2768-1 class f (fine) with ISO 2768-2 class H
    /// for the implied right angles ("ISO 2768-fH").
    #[default]
    #[serde(rename = "iso2768_f")]
    Iso2768F,
    /// The same to ISO 2768-1 class m (medium) with ISO 2768-2 class K ("ISO 2768-mK", the
    /// commonest title-block note).
    #[serde(rename = "iso2768_m")]
    Iso2768M,
}

/// The choices of `unit.class`, as written.
pub const CLASSES: &[&str] = &["exact", "precision", "iso2768_f", "iso2768_m"];

impl BuildClass {
    /// The class's name as written in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            BuildClass::Exact => "exact",
            BuildClass::Precision => "precision",
            BuildClass::Iso2768F => "iso2768_f",
            BuildClass::Iso2768M => "iso2768_m",
        }
    }

    /// The half-bands of every geometric deviation of a part of this class.
    ///
    /// ISO 2768-1 gives the permissible deviation of a linear dimension by its nominal size:
    /// over 6–30 mm ±0.1 (f) / ±0.2 (m), over 30–120 mm ±0.15 (f) / ±0.3 (m). ISO 2768-2 gives
    /// the perpendicularity tolerance of an implied right angle by the shorter side's length:
    /// up to 100 mm a 0.2 mm (H) / 0.4 mm (K) zone. Each deviation takes the band of the
    /// dimension that places it: the slider-side ball centres by R = 38 mm (30–120), the
    /// platform-side ones by r = 20 mm (6–30), the links by L = 53 mm (30–120), the home
    /// switch's bracket and the tool clamp's bore by a 6–30 mm dimension; the slider axes and
    /// the tool's axis by the perpendicularity zone over a 25 mm side (the stroke; half the zone
    /// over it: 4 / 8 mrad); the base's datum features (the CMM's frame) by R's band and by the
    /// perpendicularity zone over the 100 mm base (1 / 2 mrad; precision: ±0.02 mm and
    /// ±12.5 µm over 50 mm). The burr's seating in the collet is the same ±0.1 mm in every
    /// class: it is set by hand, not machined.
    pub fn bands(self) -> ClassBands {
        let perpendicularity = |zone_mm: f64| 0.5 * zone_mm / RAIL_MM * 1e3;
        match self {
            BuildClass::Exact => ClassBands::default(),
            BuildClass::Precision => ClassBands {
                slider_ball_mm: 0.02,
                platform_ball_mm: 0.02,
                link_mm: 0.02,
                axis_mrad: 0.5,
                switch_mm: 0.02,
                mount_mm: 0.02,
                mount_tilt_mrad: 0.5,
                burr_mm: BURR_SEATING_MM,
                datum_mm: 0.02,
                datum_mrad: 0.25,
            },
            BuildClass::Iso2768F => ClassBands {
                slider_ball_mm: 0.15,
                platform_ball_mm: 0.1,
                link_mm: 0.15,
                axis_mrad: perpendicularity(0.2),
                switch_mm: 0.1,
                mount_mm: 0.1,
                mount_tilt_mrad: perpendicularity(0.2),
                burr_mm: BURR_SEATING_MM,
                datum_mm: 0.15,
                datum_mrad: 0.5 * 0.2 / BASE_MM * 1e3,
            },
            BuildClass::Iso2768M => ClassBands {
                slider_ball_mm: 0.3,
                platform_ball_mm: 0.2,
                link_mm: 0.3,
                axis_mrad: perpendicularity(0.4),
                switch_mm: 0.2,
                mount_mm: 0.2,
                mount_tilt_mrad: perpendicularity(0.4),
                burr_mm: BURR_SEATING_MM,
                datum_mm: 0.3,
                datum_mrad: 0.5 * 0.4 / BASE_MM * 1e3,
            },
        }
    }
}

/// The side over which a slider axis's (and the tool's) perpendicularity is toleranced (mm):
/// the 25 mm stroke (docs/references.md §2).
const RAIL_MM: f64 = 25.0;

/// The base's diameter (mm, docs/references.md §2): the side over which its datum face's
/// perpendicularity to the sliders is toleranced.
const BASE_MM: f64 = 100.0;

/// The burr's seating in the collet and its run-out (mm, half-band): set by hand in every class.
const BURR_SEATING_MM: f64 = 0.1;

/// The half-bands (3 sd, truncated) of a unit's geometric deviations (mm, mrad).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ClassBands {
    /// The slider-side ball-pair centres B_i, per axis.
    pub slider_ball_mm: f64,
    /// The platform-side ball-pair centres a_i, per axis.
    pub platform_ball_mm: f64,
    /// The links' length.
    pub link_mm: f64,
    /// Each slider axis's two tilts.
    pub axis_mrad: f64,
    /// Where each home switch trips along its slider (the slider's zero).
    pub switch_mm: f64,
    /// The tool clamp's bore: the tool axis's offset from the platform centre, in x and y.
    pub mount_mm: f64,
    /// The tool axis's two tilts (the burr moves by e times the tilt).
    pub mount_tilt_mrad: f64,
    /// The burr centre's seating and run-out, per axis.
    pub burr_mm: f64,
    /// The base's datum features (its mounting face, bore and slot) against the mechanism:
    /// their frame's offset, per axis.
    pub datum_mm: f64,
    /// The same frame's tilts and its turn about z.
    pub datum_mrad: f64,
}

/// The accuracy class of the ball screws' lead (JIS B1192, docs/references.md §7): the
/// permissible travel deviation per 300 mm.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
pub enum ScrewClass {
    /// No lead error.
    #[serde(rename = "exact")]
    Exact,
    /// C3: ±8 µm per 300 mm (ground).
    C3,
    /// C5: ±18 µm per 300 mm (ground).
    C5,
    /// C7: ±50 µm per 300 mm (the rolled screws of small drives).
    #[default]
    C7,
}

/// The choices of `unit.screw_class`, as written.
pub const SCREW_CLASSES: &[&str] = &["exact", "C3", "C5", "C7"];

impl ScrewClass {
    /// The class's name as written in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            ScrewClass::Exact => "exact",
            ScrewClass::C3 => "C3",
            ScrewClass::C5 => "C5",
            ScrewClass::C7 => "C7",
        }
    }

    /// The half-band of the lead's relative error (travel deviation per travel).
    pub fn lead_band(self) -> f64 {
        let um_per_300mm = match self {
            ScrewClass::Exact => 0.0,
            ScrewClass::C3 => 8.0,
            ScrewClass::C5 => 18.0,
            ScrewClass::C7 => 50.0,
        };
        um_per_300mm * 1e-6 / 0.3
    }
}

/// `[unit]`: the robot as built. Its geometric deviations are drawn per unit (`seed`) from the
/// bands of its tolerance class (`class`), each normal with its band as 3 sd (a process
/// capability Cp = 1: 99.7 % of parts within the band), truncated at the band; the four
/// `*_tolerance_*` keys, when given, override the class's bands. The drive train's errors (the
/// screws' lead, the lost motion at reversal, the homing's repeatability) and the joints' play
/// are figures of the parts bought, not of the class.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UnitSection {
    /// Which unit of the tolerance class (the seed of its deviations).
    pub seed: u64,
    /// The tolerance class of the parts. Default ISO 2768 fine: a prototype's class is not
    /// known, and fine is the middle of `predict`'s prior (precision, fine, medium).
    pub class: BuildClass,
    /// Overrides the half-band (mm) of every position and length: ball-pair centres, links,
    /// the home switches, the tool clamp.
    pub tolerance_mm: Option<f64>,
    /// Overrides the half-band (mrad) of the slider axes' and the tool axis's tilts.
    pub axis_tolerance_mrad: Option<f64>,
    /// Overrides the half-band (mm) of each home switch's place (the slider's zero).
    pub homing_tolerance_mm: Option<f64>,
    /// Overrides the half-band (mm) of the burr centre's seating, per axis.
    pub burr_tolerance_mm: Option<f64>,
    /// The ball screws' lead accuracy class (JIS B1192). Default C7: the rolled screws of
    /// miniature drives.
    pub screw_class: ScrewClass,
    /// The ball screw's axial play (mm): lost motion at each reversal. Default 0.01 mm, a
    /// lightly preloaded or ground nut; 0 is a preloaded one, and a rolled C7 screw without
    /// preload has 0.05–0.2 mm (docs/references.md §7).
    pub screw_play_mm: f64,
    /// The planetary gearhead's backlash (degrees at its output): lost motion at reversal of
    /// backlash/360° × lead at the slider. Default 0.5°, the upper end of small
    /// reduced-backlash planetary gearheads (0.15–0.5°, docs/references.md §7).
    pub gearhead_backlash_deg: f64,
    /// Half-band (mm) of the homing's repeatability: where the zeroing leaves each slider's
    /// zero, drawn anew at every homing. Default 0.005 mm: a home switch with the motor
    /// encoder's index pulse (a few µm; a mechanical microswitch alone is 0.01–0.1 mm,
    /// docs/references.md §7).
    pub homing_repeatability_mm: f64,
    /// Ball-joint clearance (mm) taken up at the burr in the direction of the cutting force.
    /// Default 0.002 mm: a miniature ball joint's radial clearance is of tens of µm
    /// (spherical plain bearings of 12–20 mm bore: C2 10–40 µm, docs/references.md §7), but
    /// the paper's transverse links exist to remove it (docs/references.md §2), so only a
    /// residual is left.
    pub ball_play_mm: f64,
    /// Each ball joint's swivel range (degrees, a cone about the link's home direction): a
    /// stop in both solvers. Default 15°: a DIN 71802 angle joint with its safety clip (18°
    /// without), the γ_max of the paper's design analysis (docs/references.md §2, §7).
    pub swivel_range_deg: f64,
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
            class: BuildClass::default(),
            tolerance_mm: None,
            axis_tolerance_mrad: None,
            homing_tolerance_mm: None,
            burr_tolerance_mm: None,
            screw_class: ScrewClass::default(),
            screw_play_mm: 0.01,
            gearhead_backlash_deg: 0.5,
            homing_repeatability_mm: 0.005,
            ball_play_mm: 0.002,
            swivel_range_deg: 15.0,
            tool_stiffness_n_per_mm: 500.0,
        }
    }
}

impl UnitSection {
    /// The ideal unit: every deviation zero, no play, a rigid tool.
    pub fn ideal(&self) -> UnitSection {
        UnitSection {
            seed: self.seed,
            class: BuildClass::Exact,
            tolerance_mm: None,
            axis_tolerance_mrad: None,
            homing_tolerance_mm: None,
            burr_tolerance_mm: None,
            screw_class: ScrewClass::Exact,
            screw_play_mm: 0.0,
            gearhead_backlash_deg: 0.0,
            homing_repeatability_mm: 0.0,
            ball_play_mm: 0.0,
            // The joints' range is the mechanism's, not an error: the ideal unit has it too.
            swivel_range_deg: self.swivel_range_deg,
            // 0 marks the rigid tool of the ideal world (the key's own range starts at 1).
            tool_stiffness_n_per_mm: 0.0,
        }
    }

    /// The half-bands of the unit's geometric deviations: its class's, with the overrides.
    pub fn bands(&self) -> ClassBands {
        let mut b = self.class.bands();
        if let Some(t) = self.tolerance_mm {
            b.slider_ball_mm = t;
            b.platform_ball_mm = t;
            b.link_mm = t;
            b.switch_mm = t;
            b.mount_mm = t;
        }
        if let Some(a) = self.axis_tolerance_mrad {
            b.axis_mrad = a;
            b.mount_tilt_mrad = a;
        }
        if let Some(h) = self.homing_tolerance_mm {
            b.switch_mm = h;
        }
        if let Some(t) = self.burr_tolerance_mm {
            b.burr_mm = t;
        }
        b
    }

    /// The lost motion (m) at a slider's reversal: the gearhead's backlash through a screw of
    /// lead `lead_m`, plus the screw's axial play.
    pub fn lost_motion_m(&self, lead_m: f64) -> f64 {
        self.gearhead_backlash_deg / 360.0 * lead_m + self.screw_play_mm * 1e-3
    }

    /// Whether the burr deflects under load (play or a finite stiffness).
    pub fn deflects(&self) -> bool {
        self.ball_play_mm > 0.0 || self.tool_stiffness_n_per_mm > 0.0
    }

    /// Whether the unit's geometry deviates at all (a perturbed model is built).
    pub fn has_deviations(&self) -> bool {
        self.bands() != ClassBands::default()
    }

    /// Every problem of the section.
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.int(&UNIT_SEED, self.seed as i128);
        let opt = |p: &mut Problems, k: &Key, v: Option<f64>| {
            if let Some(v) = v {
                p.num(k, v);
            }
        };
        opt(&mut p, &TOLERANCE, self.tolerance_mm);
        opt(&mut p, &AXIS_TOLERANCE, self.axis_tolerance_mrad);
        opt(&mut p, &HOMING_TOLERANCE, self.homing_tolerance_mm);
        opt(&mut p, &BURR_TOLERANCE, self.burr_tolerance_mm);
        p.num(&SCREW_PLAY, self.screw_play_mm);
        p.num(&BACKLASH, self.gearhead_backlash_deg);
        p.num(&HOMING_REPEATABILITY, self.homing_repeatability_mm);
        p.num(&BALL_PLAY, self.ball_play_mm);
        p.num(&SWIVEL, self.swivel_range_deg);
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
    /// Tracker frames the registration of a teleoperated trial's fixed slave base averages
    /// (its base marker against the bone's, at rest); 0 takes the base's pose as known
    /// exactly. Default 20: the markers held still for a second at 20 Hz, a procedure's choice;
    /// the tracker unit's bias, which no averaging removes, is the larger part of its error.
    pub base_frames: u32,
}

impl Default for RegistrationSection {
    fn default() -> Self {
        RegistrationSection {
            pivot_sd_mm: 0.15 / 3f64.sqrt(),
            probe_sd_mm: 0.15,
            base_frames: 20,
        }
    }
}

impl RegistrationSection {
    /// Exact registration.
    pub fn ideal() -> RegistrationSection {
        RegistrationSection {
            pivot_sd_mm: 0.0,
            probe_sd_mm: 0.0,
            base_frames: 0,
        }
    }

    /// Every problem of the section.
    pub fn problems(&self) -> Problems {
        let mut p = Problems::new();
        p.num(&PIVOT, self.pivot_sd_mm);
        p.num(&PROBE, self.probe_sd_mm);
        p.int(&BASE_FRAMES, self.base_frames as i128);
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
    UNIT_CLASS,
    TOLERANCE,
    AXIS_TOLERANCE,
    HOMING_TOLERANCE,
    BURR_TOLERANCE,
    SCREW_CLASS,
    SCREW_PLAY,
    BACKLASH,
    HOMING_REPEATABILITY,
    BALL_PLAY,
    SWIVEL,
    TOOL_STIFFNESS,
    PIVOT,
    PROBE,
    BASE_FRAMES,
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
const UNIT_CLASS: Key = Key::other(
    "unit.class",
    "\"iso2768_f\"",
    Kind::Choice(CLASSES),
    "the parts' tolerance class: precision (IT7 plus assembly), ISO 2768-1 f or m with ISO 2768-2 H or K; exact is the nominal geometry",
);
const TOLERANCE: Key = Key::number(
    "unit.tolerance_mm",
    "mm",
    "the class's",
    closed(0.0),
    closed(1.0),
    "overrides the class's linear bands; ISO 2768-1 m is ±0.3 mm at 30–120 mm, 1 mm is no longer a machined part (the mechanism may not assemble)",
);
const AXIS_TOLERANCE: Key = Key::number(
    "unit.axis_tolerance_mrad",
    "mrad",
    "the class's",
    closed(0.0),
    closed(20.0),
    "overrides the class's tilts; ISO 2768-2 K is 8 mrad over the 25 mm rail, 20 mrad is a visibly crooked rail",
);
const HOMING_TOLERANCE: Key = Key::number(
    "unit.homing_tolerance_mm",
    "mm",
    "the class's",
    closed(0.0),
    closed(1.0),
    "overrides where the home switches sit (the class's linear band); 1 mm is 4 % of the stroke",
);
const BURR_TOLERANCE: Key = Key::number(
    "unit.burr_tolerance_mm",
    "mm",
    "the class's",
    closed(0.0),
    closed(2.0),
    "overrides the burr's seating (±0.1 mm in every class: set by hand); 2 mm is more than its radius",
);
const SCREW_CLASS: Key = Key::other(
    "unit.screw_class",
    "\"C7\"",
    Kind::Choice(SCREW_CLASSES),
    "JIS B1192 lead accuracy: C3 ±8, C5 ±18, C7 ±50 µm per 300 mm (docs/references.md §7)",
);
const SCREW_PLAY: Key = Key::number(
    "unit.screw_play_mm",
    "mm",
    "0.01",
    closed(0.0),
    closed(0.2),
    "0 is a preloaded nut; 0.2 mm is the top of a rolled C7 screw's axial play (docs/references.md §7)",
);
const BACKLASH: Key = Key::number(
    "unit.gearhead_backlash_deg",
    "°",
    "0.5",
    closed(0.0),
    closed(5.0),
    "small reduced-backlash planetary gearheads 0.15–0.5° (docs/references.md §7); 5° is a worn toy gearbox",
);
const HOMING_REPEATABILITY: Key = Key::number(
    "unit.homing_repeatability_mm",
    "mm",
    "0.005",
    closed(0.0),
    closed(0.5),
    "an index pulse a few µm, a microswitch 0.01–0.1 mm (docs/references.md §7); 0.5 mm is a switch that does not repeat",
);
const BALL_PLAY: Key = Key::number(
    "unit.ball_play_mm",
    "mm",
    "0.002",
    closed(0.0),
    closed(0.1),
    "the transverse links remove the play (docs/references.md §2); 0.1 mm is an unpreloaded worn joint",
);
const SWIVEL: Key = Key::number(
    "unit.swivel_range_deg",
    "°",
    "15",
    closed(5.0),
    closed(45.0),
    "DIN 71802 angle joints swivel about 15° with the safety clip, 18° without (docs/references.md §7); below 5° the mechanism hardly moves, 45° is past any ball joint sold",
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
const BASE_FRAMES: Key = Key::integer(
    "registration.base_frames",
    "frames",
    "20",
    0,
    10_000,
    "a teleoperated slave base registered at rest over this many tracker frames (0: known exactly); 10 000 is over 8 minutes at 20 Hz",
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
    /// For a choice key (`unit.class`): its values with their weights (summing to 1), in the
    /// order the quantile walks them; empty for a number.
    pub choices: &'static [(&'static str, f64)],
}

/// The priors of every parameter no figure of the papers pins down (the operator's drift is
/// calibrated on the unassisted figures and is not among them).
pub const PRIORS: &[Prior] = &[
    Prior {
        key: "operator.tremor_rms_m",
        lo: 5e-5,
        hi: 2.5e-4,
        log: true,
        choices: &[],
        source: "docs/references.md §6: 50–250 µm RMS for a held tool",
    },
    Prior {
        key: "operator.tremor_trial_log_sd",
        lo: 0.0,
        hi: 0.489,
        log: false,
        choices: &[],
        source: "up to the whole of docs/references.md §6's 50–250 µm as a 90 % range between trials",
    },
    Prior {
        key: "operator.drift_trial_log_sd",
        lo: 0.0,
        hi: 0.5,
        log: false,
        choices: &[],
        source: "no figure: from the same drift every trial to a factor 1.6 (1 sd)",
    },
    Prior {
        key: "operator.visual_delay_s",
        lo: 0.1,
        hi: 0.3,
        log: false,
        choices: &[],
        source: "docs/references.md §6: effective visuomotor delay about 0.1–0.3 s",
    },
    Prior {
        key: "operator.correction_gain",
        lo: 0.63,
        hi: 0.92,
        log: false,
        choices: &[],
        source: "docs/references.md §6: crossover 2–5 rad/s, g = 1 − exp(−ω_c · 0.5 s)",
    },
    Prior {
        key: "operator.visual_threshold_m",
        lo: 1e-4,
        hi: 5e-4,
        log: true,
        choices: &[],
        source: "docs/references.md §6: the eye resolves about 1′ (0.09 mm at 0.3 m); up to a drawn line's width (0.5 mm, no figure)",
    },
    Prior {
        key: "hand.mass_kg",
        lo: 0.1,
        hi: 1.0,
        log: true,
        choices: &[],
        source: "docs/references.md §6: 0.1–1 kg of hand moves with a gripped stylus",
    },
    Prior {
        key: "hand.damping_n_s_m",
        lo: 2.0,
        hi: 10.0,
        log: true,
        choices: &[],
        source: "docs/references.md §6: 2–10 N·s/m",
    },
    Prior {
        key: "hand.stiffness_n_m",
        lo: 100.0,
        hi: 1000.0,
        log: true,
        choices: &[],
        source: "docs/references.md §6: 100–1000 N/m (drawn apart from the damping and mass, though all three rise with grip force)",
    },
    Prior {
        key: "unit.class",
        lo: 0.0,
        hi: 1.0,
        log: false,
        choices: &[("precision", 0.25), ("iso2768_f", 0.5), ("iso2768_m", 0.25)],
        source: "not known: fine most likely (a workshop's CNC parts under a general-tolerance note), precision (the functional dimensions toleranced for a CMM test) and medium (the commonest title-block note) a quarter each",
    },
    Prior {
        key: "unit.screw_class",
        lo: 0.0,
        hi: 1.0,
        log: false,
        choices: &[("C3", 0.2), ("C5", 0.3), ("C7", 0.5)],
        source: "JIS B1192; a miniature drive's screw is most often rolled C7, a ground C5 or C3 less often",
    },
    Prior {
        key: "unit.screw_play_mm",
        lo: 0.0,
        hi: 0.05,
        log: false,
        choices: &[],
        source: "a preloaded nut (0) up to the low end of a rolled C7 screw's 0.05–0.2 mm",
    },
    Prior {
        key: "unit.gearhead_backlash_deg",
        lo: 0.15,
        hi: 1.0,
        log: true,
        choices: &[],
        source: "reduced-backlash small planetary gearheads 0.15–0.5°, up to twice that for a standard one (no data sheet of the gearhead used)",
    },
    Prior {
        key: "unit.homing_repeatability_mm",
        lo: 0.002,
        hi: 0.1,
        log: true,
        choices: &[],
        source: "an index pulse (a few µm) up to a mechanical microswitch alone (0.01–0.1 mm)",
    },
    Prior {
        key: "unit.ball_play_mm",
        lo: 0.0,
        hi: 0.02,
        log: false,
        choices: &[],
        source: "taken up by the transverse links (docs/references.md §2), up to half the smallest catalogued radial clearance class's top (C2: 40 µm)",
    },
    Prior {
        key: "unit.swivel_range_deg",
        lo: 15.0,
        hi: 18.0,
        log: false,
        choices: &[],
        source: "DIN 71802 angle joints: about 15° with the safety clip, 18° without",
    },
    Prior {
        key: "unit.tool_stiffness_n_per_mm",
        lo: 100.0,
        hi: 2000.0,
        log: true,
        choices: &[],
        source: "the shank cantilever (520 N/mm) with softer or stiffer handpiece bearings",
    },
    Prior {
        key: "tracker.bias_rms_m",
        lo: 5e-5,
        hi: 2.5e-4,
        log: true,
        choices: &[],
        source: "Vega 0.12 mm RMS (noise removed: 0.11) up to the Vicra's 0.25 mm acceptance",
    },
    Prior {
        key: "tracker.rotation_noise_sd_rad",
        lo: 1e-4,
        hi: 5e-4,
        log: true,
        choices: &[],
        source: "no figure: \"a few 1e-4 rad\" per axis (the default's reading)",
    },
    Prior {
        key: "tracker.dropout_probability",
        lo: 0.001,
        hi: 0.05,
        log: true,
        choices: &[],
        source: "no figure: a marker hidden from one frame in a thousand to one in twenty",
    },
    Prior {
        key: "tracker.dropout_burst_mean",
        lo: 1.0,
        hi: 10.0,
        log: true,
        choices: &[],
        source: "no figure: a hand or instrument across the line of sight for 0.05–0.5 s at 20 Hz",
    },
    Prior {
        key: "bone.contact_stiffness_n_per_mm",
        lo: 200.0,
        hi: 500.0,
        log: true,
        choices: &[],
        source: "Hertz contact of the 3 mm burr on 50 PCF foam at 1–10 N (the key's reading)",
    },
    Prior {
        key: "tracker.bias_length_m",
        lo: 0.2,
        hi: 1.5,
        log: true,
        choices: &[],
        source: "no figure: a camera-calibration error varies over the 1–2 m volume",
    },
    Prior {
        key: "registration.pivot_sd_mm",
        lo: 0.03,
        hi: 0.15,
        log: true,
        choices: &[],
        source: "Yaniv 2015: FRE 0.15 mm, precision 0.25 mm (3-D), per axis",
    },
    Prior {
        key: "registration.probe_sd_mm",
        lo: 0.05,
        hi: 0.5,
        log: true,
        choices: &[],
        source: "a flat block's line end; a skull landmark is 1.69 mm (Perwög 2018)",
    },
    Prior {
        key: "unit.seed",
        lo: 1.0,
        hi: 1e6,
        log: false,
        choices: &[],
        source: "which unit of the tolerance class was built",
    },
    Prior {
        key: "tracker.unit_seed",
        lo: 1.0,
        hi: 1e6,
        log: false,
        choices: &[],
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

    /// The choice at quantile `u` ∈ [0, 1) of a choice prior (None for a number).
    pub fn choice_at(&self, u: f64) -> Option<&'static str> {
        let mut acc = 0.0;
        for (name, w) in self.choices {
            acc += w;
            if u < acc {
                return Some(name);
            }
        }
        self.choices.last().map(|(n, _)| *n)
    }

    /// The quantile a value of the prior stands for: the inverse of [`Prior::at`], and for a
    /// choice the middle of its share of [0, 1). None for a value the prior cannot take.
    pub fn quantile_of(&self, v: &serde_json::Value) -> Option<f64> {
        if !self.choices.is_empty() {
            let name = v.as_str()?;
            let mut acc = 0.0;
            for (n, w) in self.choices {
                if *n == name {
                    return Some(acc + 0.5 * w);
                }
                acc += w;
            }
            return None;
        }
        let v = v.as_f64()?;
        Some(if self.log && self.lo > 0.0 {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        })
    }

    /// Whether the prior picks a seed (a unit) rather than a value.
    pub fn is_seed(&self) -> bool {
        self.key.ends_with("seed")
    }
}
