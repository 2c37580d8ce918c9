//! Every key of the scenario's own sections (the top level, `[robot]`, `[controller]`,
//! `[servo]`, `[physics]`, `[bone]`, `[path]`, `[master]`, `[teleop]`) with its unit, default,
//! range and why that range; the other sections' keys live beside their components
//! ([`super::all_keys`] gathers them all).

use crate::actuators::servo::{SERVO_COUNTS, SERVO_KD, SERVO_KP, SERVO_RATE, SERVO_VELOCITY_GAIN};
use crate::validate::{closed, open, Key, Kind};

/// Largest scenario file read (bytes): a scenario is a page of TOML; the bound keeps
/// `surgbench run /dev/zero` or a mistyped huge file from filling the memory.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Largest solver work of one repetition, in solver iterations (steps × substeps × PGS
/// iterations): 1500 times the paper's run (10 s at 1 kHz, 16 × 4), about an hour of CPU.
pub const MAX_SOLVER_ITERATIONS: f64 = 1e9;

/// Choices of `controller.kind`, as the file writes them.
const KINDS: &[&str] = &[
    "locked",
    "virtual_fixture",
    "virtual_fixture_feed_forward",
    "predictive_fixture",
    "imu_fusion",
    "teleoperation",
];

/// The keys of the top level and of `[robot]`, `[controller]`, `[servo]`, `[physics]`,
/// `[bone]` and `[path]`, with the range of each (see [`crate::validate`]).
pub const KEYS: &[Key] = &[
    NAME,
    DESCRIPTION,
    SEED,
    REPEATS,
    DURATION,
    RECORD,
    HAND_REPLAY,
    ROBOT_URDF,
    ROBOT_R,
    ROBOT_BIG_R,
    ROBOT_L,
    BURR,
    ROBOT_CALIBRATION,
    KIND,
    WORKSPACE,
    MAX_RATE,
    ACCEL_PSD,
    ANGULAR_PSD,
    BONE_ACCEL_PSD,
    BONE_ANGULAR_PSD,
    HORIZON,
    TREMOR_CUTOFF,
    SERVO_RATE,
    SERVO_KP,
    SERVO_KD,
    SERVO_VELOCITY_GAIN,
    SERVO_COUNTS,
    PHYSICS_RATE,
    SUBSTEPS,
    PGS,
    SOLVER,
    BONE_MESH,
    VOXEL,
    LAMINA,
    MARGIN,
    SPECIFIC_ENERGY,
    FRICTION,
    SPINDLE,
    CONTACT_STIFFNESS,
    Q1,
    Q2,
    PATH_PLAN,
];

pub const NAME: Key = Key::other(
    "name",
    "—",
    Kind::Text { nonempty: true },
    "names the scenario's row in the reports",
)
.required();
pub const DESCRIPTION: Key = Key::other(
    "description",
    "\"\"",
    Kind::Text { nonempty: false },
    "free text (the file holds at most 1 MiB)",
);
pub const SEED: Key = Key::integer(
    "seed",
    "",
    "1",
    0,
    i64::MAX as i128,
    "any seed (TOML integers end at 2⁶³ − 1); repetition k runs seed + k",
)
.rule("with --seed, seed + repeats − 1 ≤ 2⁶⁴ − 1");
pub const REPEATS: Key = Key::integer(
    "repeats",
    "",
    "5",
    1,
    10_000,
    "the paper runs 5; 10 000 puts the standard error of a mean at 1 % of its sd, about 7 CPU-hours of the paper's run (2.5 s each)",
);
pub const DURATION: Key = Key::number(
    "duration_s",
    "s",
    "10",
    closed(0.001),
    closed(600.0),
    "the paper's pass takes 10 s; a lamina is ground in minutes; 600 s of simulation costs about 2.5 CPU-minutes at the defaults",
)
.rule("duration_s × physics.rate_hz × physics.substeps × physics.pgs_iterations ≤ 1e9 solver iterations");
pub const RECORD: Key = Key::other(
    "record",
    "(none)",
    Kind::OutputFile,
    "a rerun recording of the first repetition",
);
pub const HAND_REPLAY: Key = Key::other(
    "hand_replay",
    "(none)",
    Kind::File,
    "a CSV `t_s,x_mm,y_mm,z_mm` of at most 64 MiB; every row is checked at load",
)
.rule("not with teleoperation");
pub const ROBOT_CALIBRATION: Key = Key::other(
    "robot.calibration",
    "(none)",
    Kind::File,
    "a unit's identified kinematics (`surgbench experiment calibration --out FILE`), checked at load",
)
.rule("its nominal geometry equals the robot's");
pub const ROBOT_URDF: Key = Key::other(
    "robot.urdf",
    "(none)",
    Kind::File,
    "the handheld robot's URDF (`surgbench model handheld`), checked at load",
)
.rule("either robot.urdf or all of robot.r_mm, robot.R_mm, robot.L_mm");
/// The robot by geometry: twice the paper's design box (docs/references.md §2, eq. 22–23: 20 ≤ r ≤ 30,
/// 30 ≤ R ≤ 50, 40 ≤ L ≤ 60 mm) on either side.
pub const ROBOT_R: Key = Key::number(
    "robot.r_mm",
    "mm",
    "(none)",
    closed(10.0),
    closed(60.0),
    "the paper optimises 20 ≤ r ≤ 30 mm (docs/references.md §2); half and twice that box; the model is generated and cached per geometry",
);
pub const ROBOT_BIG_R: Key = Key::number(
    "robot.R_mm",
    "mm",
    "(none)",
    closed(15.0),
    closed(100.0),
    "the paper optimises 30 ≤ R ≤ 50 mm; the prototype's base is 100 mm across (docs/references.md §2)",
)
.rule("R − r < L (the links reach the platform)");
pub const ROBOT_L: Key = Key::number(
    "robot.L_mm",
    "mm",
    "(none)",
    closed(20.0),
    closed(120.0),
    "the paper optimises 40 ≤ L ≤ 60 mm; half and twice that range",
);
pub const BURR: Key = Key::number(
    "robot.burr_diameter_mm",
    "mm",
    "3",
    closed(0.5),
    closed(10.0),
    "laminectomy burrs are 2–6 mm; each cut scans the voxels of the burr's cube, (d / voxel)³ of them",
);
pub const KIND: Key = Key::other(
    "controller.kind",
    "—",
    Kind::Choice(KINDS),
    "the control laws the bench has",
)
.required()
.rule("\"teleoperation\" needs [master]; [master] and [teleop] only with it");
pub const WORKSPACE: Key = Key::number(
    "controller.workspace_radius_mm",
    "mm",
    "10",
    closed(0.1),
    closed(50.0),
    "docs/references.md §1: 10 mm; the mechanism's strokes end well before 50 mm, and below 0.1 mm the fixture has no room to act",
);
pub const MAX_RATE: Key = Key::number(
    "controller.max_rate_mm_s",
    "mm/s",
    "50",
    closed(0.1),
    closed(1000.0),
    "above the shipped drives' 23.7 mm/s; keep it above faster drives' top speed (50 throttles the 71 mm/s of handheld_geared_6.urdf: docs/scenarios.md); beyond 1 m/s the limit never acts, below 0.1 mm/s the sliders cannot follow a 2 mm/s hand",
);
pub const ACCEL_PSD: Key = Key::number(
    "controller.accel_psd",
    "(m/s²)²/Hz",
    "0.004",
    open(0.0),
    closed(100.0),
    "a prior 4e-4–0.04 (the tremor's acceleration over a frame); 100 trusts no model at all",
);
pub const ANGULAR_PSD: Key = Key::number(
    "controller.angular_accel_psd",
    "(rad/s²)²/Hz",
    "0.1",
    open(0.0),
    closed(1e4),
    "a prior 0.01–1; 1e4 trusts no model at all",
);
pub const BONE_ACCEL_PSD: Key = Key::number(
    "controller.bone_accel_psd",
    "(m/s²)²/Hz",
    "1e-5",
    open(0.0),
    closed(100.0),
    "a prior 1e-6–1e-3 (respiration's acceleration over a frame, docs/references.md §6); 100 trusts no model at all",
);
pub const BONE_ANGULAR_PSD: Key = Key::number(
    "controller.bone_angular_accel_psd",
    "(rad/s²)²/Hz",
    "0.004",
    open(0.0),
    closed(1e4),
    "a prior 4e-4–0.04; 1e4 trusts no model at all",
);
pub const HORIZON: Key = Key::number(
    "controller.horizon_s",
    "s",
    "0.2",
    closed(0.0),
    closed(5.0),
    "four frames at 20 Hz; a hand extrapolated for seconds is anywhere",
);
pub const TREMOR_CUTOFF: Key = Key::number(
    "controller.tremor_cutoff_hz",
    "Hz",
    "0",
    closed(0.0),
    closed(6.0),
    "0 = eq. 24 along the path; at 6 Hz and above the filter passes the tremor band",
);
pub const PHYSICS_RATE: Key = Key::number(
    "physics.rate_hz",
    "Hz",
    "1000",
    closed(1000.0),
    closed(100_000.0),
    "the servo runs at 1 kHz; every step costs solver time, 100 kHz is 100× the default's",
);
pub const SUBSTEPS: Key = Key::integer(
    "physics.substeps",
    "",
    "8 (rapier), 2 (reduced)",
    1,
    256,
    "rapier: 8 × 4 PGS keeps every joint within 10 µm; reduced: its joints are exact, and 2 keeps the burr's path within 4.4 µm of 64 sub-steps' (BENCHMARKS.md); time grows linearly",
);
pub const PGS: Key = Key::integer(
    "physics.pgs_iterations",
    "",
    "4",
    1,
    64,
    "rapier's, 4 per substep (BENCHMARKS.md); time grows linearly; the reduced chain does not iterate",
);
pub const SOLVER: Key = Key::other(
    "physics.solver",
    "\"reduced\"",
    Kind::Choice(&["rapier", "reduced"]),
    "rapier: the mechanism's 15 impulse joints, iterated substeps × pgs_iterations times a step; reduced: its six coordinates (base and sliders), every joint exact, substeps sub-steps (BENCHMARKS.md, issue 13)",
);
pub const BONE_MESH: Key = Key::other(
    "bone.mesh",
    "—",
    Kind::File,
    "the block's STL (`surgbench model bone`), checked at load",
)
.required()
.rule("its bounding box holds at most 2e8 voxels of bone.voxel_mm");
pub const VOXEL: Key = Key::number(
    "bone.voxel_mm",
    "mm",
    "0.2",
    closed(0.1),
    closed(0.2),
    "the bench's resolution requirement is 0.2 mm; memory and time grow as 1/voxel³: at 0.1 mm the 40 × 20 × 15 mm block is 12 M voxels, 180 MB per repetition in flight (0.05 mm: 1.3 GB, 15 s to voxelize)",
)
.rule("≤ the block's smallest dimension");
pub const LAMINA: Key = Key::number(
    "bone.lamina_thickness_mm",
    "mm",
    "5",
    closed(0.5),
    closed(20.0),
    "docs/references.md §1: 2–6 mm; no lamina is thicker than 20 mm or thinner than 0.5 mm",
)
.rule("≤ the block's depth (the mesh's z extent)");
pub const MARGIN: Key = Key::number(
    "bone.safety_margin_mm",
    "mm",
    "1",
    closed(0.0),
    closed(20.0),
    "docs/references.md §1: about 1 mm of bone is left above the dura",
)
.rule("< bone.lamina_thickness_mm");
pub const SPECIFIC_ENERGY: Key = Key::number(
    "bone.specific_energy_j_per_mm3",
    "J/mm³",
    "0.00025",
    closed(0.0),
    closed(0.01),
    "0.25 N/mm² gives the reported 1–1.7 N; at 40× the force sits at its 10 N clamp anyway",
);
pub const FRICTION: Key = Key::number(
    "bone.friction_coefficient",
    "",
    "0.3",
    closed(0.0),
    closed(2.0),
    "the burr's walking force per feed force; above 2 no dry contact behaves so",
);
pub const SPINDLE: Key = Key::number(
    "bone.spindle_rpm",
    "rpm",
    "15000",
    closed(0.0),
    closed(100_000.0),
    "the paper: 15 000 rpm; high-speed surgical drills stop near 100 000 rpm (0 = stopped)",
);
pub const CONTACT_STIFFNESS: Key = Key::number(
    "bone.contact_stiffness_n_per_mm",
    "N/mm",
    "300",
    closed(100.0),
    closed(10_000.0),
    "a stopped burr's contact with the bone (a prior, 200–500 N/mm: Hertz of the 3 mm burr on bone foam at 1–10 N); softer settles too slowly (40 N / (k · 3 mm/s): 0.13 s at 100)",
);
pub const PATH_PLAN: Key = Key::other(
    "path.plan",
    "—",
    Kind::File,
    "a laminectomy plan: a TOML file whose `via_mm` lists the points between Q1 and Q2 (bone frame, mm), in order; the path is the polyline Q1 → via… → Q2 (passes joined by depth steps), each segment at least 1 mm long and 1 mm across in x, y",
)
.rule("not with controller.kind = \"teleoperation\"");
pub const Q1: Key = Key::number(
    "path.q1_mm",
    "mm",
    "—",
    closed(-100.0),
    closed(100.0),
    "bone frame; a vertebra-sized block lies within 100 mm of its top face's centre",
)
.array(3)
.required();
pub const Q2: Key = Key::number(
    "path.q2_mm",
    "mm",
    "—",
    closed(-100.0),
    closed(100.0),
    "bone frame, as Q1",
)
.array(3)
.required()
.rule("at least 1 mm from Q1 in x, y (without path.plan)");

/// The `[anatomy]` keys.
pub const ANATOMY_KEYS: &[Key] = &[
    ANATOMY_VOLUME,
    ANATOMY_SLICES,
    ANATOMY_SLICES_SIZE,
    ANATOMY_CRITICAL_MESH,
    ANATOMY_CORTICAL_LABEL,
    ANATOMY_CANCELLOUS_LABEL,
    ANATOMY_CRITICAL_LABELS,
    ANATOMY_SHELL,
    ANATOMY_ENERGY_RATIO,
];
pub const ANATOMY_VOLUME: Key = Key::other(
    "anatomy.volume",
    "—",
    Kind::File,
    "a labelled NIfTI volume (.nii, .nii.gz; `surgbench model vertebra`): the bone's voxels, resampled onto bone.voxel_mm; the affine and voxel size from its header",
)
.rule("not with anatomy.slices");
pub const ANATOMY_SLICES: Key = Key::other(
    "anatomy.slices",
    "—",
    Kind::Text { nonempty: true },
    "a folder of 8-bit grey PNG slices (AMBF's stack; grey value = label), in the order of the numbers in their names",
)
.rule("with anatomy.slices_size_mm");
pub const ANATOMY_SLICES_SIZE: Key = Key::number(
    "anatomy.slices_size_mm",
    "mm",
    "—",
    open(0.0),
    closed(1000.0),
    "a PNG has no voxel size: the stack's whole extent along columns, rows and slices, centred on the bone frame's origin",
)
.array(3);
pub const ANATOMY_CRITICAL_MESH: Key = Key::other(
    "anatomy.critical_mesh",
    "—",
    Kind::File,
    "the critical structures' closed, outward-facing surface (STL or OBJ, m, bone frame): the safety boundary is bone.safety_margin_mm off it (parry's distance); without it, the volume's critical labels' voxel faces",
)
.rule("or a volume with a critical label");
pub const ANATOMY_CORTICAL_LABEL: Key = Key::integer(
    "anatomy.cortical_label",
    "",
    "1",
    0,
    255,
    "the phantom's label of cortical bone; a label volume holds 0…255",
);
pub const ANATOMY_CANCELLOUS_LABEL: Key = Key::integer(
    "anatomy.cancellous_label",
    "",
    "2",
    0,
    255,
    "the phantom's label of cancellous bone",
);
pub const ANATOMY_CRITICAL_LABELS: Key = Key::integer(
    "anatomy.critical_labels",
    "",
    "[3, 4]",
    0,
    255,
    "the phantom's dura (3) and nerve roots (4); 0 = none",
)
.array(2)
.rule("none of them a bone label");
pub const ANATOMY_SHELL: Key = Key::number(
    "anatomy.cortical_shell_mm",
    "mm",
    "0.4",
    closed(0.0),
    closed(3.0),
    "the cortical shell over bone.mesh's voxels (no volume): the lumbar shell is 0.35 mm mean (0.09–0.86; docs/references.md §11), a prior 0.2–1.0",
);
pub const ANATOMY_ENERGY_RATIO: Key = Key::number(
    "anatomy.cortical_energy_ratio",
    "",
    "1.87",
    closed(1.0),
    closed(20.0),
    "cortical over cancellous specific cutting energy: a prior from the density ratio of vertebral cortical bone (1.49 g/cm³) to the 50 PCF foam bone.specific_energy_j_per_mm3 was set on (0.80 g/cm³); vertebral cancellous bone is 4–17 times lighter than cortical (docs/references.md §11)",
);

/// The `[master]` keys (teleoperation).
pub const MASTER_KEYS: &[Key] = &[
    MASTER_URDF,
    MASTER_REFERENCE,
    MASTER_SOLVER,
    MASTER_SUBSTEPS,
];

pub const MASTER_SOLVER: Key = Key::other(
    "master.solver",
    "\"reduced\"",
    Kind::Choice(&["rapier", "reduced"]),
    "reduced: its six active joints, the couplings exact; rapier: the multibody, its double parallelogram closed by impulse joints (2 substeps × 32 PGS); the two agree within 0.2 % of a 55 mm move at equal sub-steps (tests/reduced_master.rs; BENCHMARKS.md, issue 13)",
);
pub const MASTER_SUBSTEPS: Key = Key::integer(
    "master.substeps",
    "",
    "8 (reduced), 2 (rapier)",
    1,
    256,
    "the motors' and cables' implicit response converges with it (first order): at 8 teleop_haptic's path errors keep within 0.006 mm of 64 sub-steps' per seed; from 32 on, in either solver, teleop_no_haptic's runs degrade (BENCHMARKS.md); time grows linearly",
);

pub const MASTER_URDF: Key = Key::other(
    "master.urdf",
    "—",
    Kind::File,
    "the master arm's URDF (`surgbench model master`), checked at load",
)
.required();
pub const MASTER_REFERENCE: Key = Key::number(
    "master.reference_deg",
    "°",
    "[0, -75, 90]",
    closed(-180.0),
    closed(180.0),
    "joint angles; Table 1 bounds each joint",
)
.array(3)
.rule("θ1 −80…80°, θ2 −120…−30°, θ3 45…135° (Table 1); the path's start must map inside the master's reach and ranges for every seed");

/// The `[teleop]` keys (teleoperation).
pub const TELEOP_KEYS: &[Key] = &[
    TELEOP_SCALE,
    TELEOP_TREMOR_FILTER,
    TELEOP_HAPTIC,
    TELEOP_STIFFNESS,
    TELEOP_DAMPING,
    TELEOP_FORCE_SCALE,
];

pub const TELEOP_SCALE: Key = Key::number(
    "teleop.scale",
    "",
    "3",
    closed(0.2),
    closed(10.0),
    "1:3 by default; at 1:10 the 20 mm path spans 200 mm of the master's reach",
);
pub const TELEOP_TREMOR_FILTER: Key = Key::number(
    "teleop.tremor_filter_hz",
    "Hz",
    "0",
    closed(0.0),
    closed(100.0),
    "0 = off; 3 Hz filters 6–12 Hz tremor; a cutoff above the tremor band filters nothing",
)
.rule("0 or 0.1 ≤ x < servo.rate_hz / 2");
pub const TELEOP_HAPTIC: Key = Key::other(
    "teleop.haptic",
    "true",
    Kind::Bool,
    "renders the fixture and the force feedback",
);
pub const TELEOP_STIFFNESS: Key = Key::number(
    "teleop.fixture_stiffness_n_m",
    "N/m",
    "1000",
    closed(0.0),
    closed(20_000.0),
    "stable up to 1000 N/m; the sweep of docs/teleoperation.md goes to 20 000 N/m, where every seed is unstable",
);
pub const TELEOP_DAMPING: Key = Key::number(
    "teleop.fixture_damping_n_s_m",
    "N·s/m",
    "5",
    closed(0.0),
    closed(100.0),
    "5 N·s/m against the hand's 6 (docs/teleoperation.md: passivity); 100 is 20 times the rendered default",
);
pub const TELEOP_FORCE_SCALE: Key = Key::number(
    "teleop.force_feedback_scale",
    "",
    "1 / teleop.scale",
    closed(0.0),
    closed(10.0),
    "power-consistent at 1 / scale; 10 turns a 1 N cut into 10 N at the hand, past the motors",
);
