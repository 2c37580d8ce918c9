//! What a recording holds and where: entity paths, rates, the drawing scales, and the viewer's
//! default layout (blueprint).

/// Application id of the recordings.
pub const APP_ID: &str = "surgbench";
/// Default rate of the decimated 3-D content (Hz).
pub const DEFAULT_RATE_HZ: f64 = 100.0;
/// Entity of the task-frame burr trace recorded at every physics step.
pub const BURR_TASK_ENTITY: &str = "task/burr_m";
/// Entity of the robot base's pose (one row per decimated frame).
pub const FRAME_ENTITY: &str = "world/robot/base";
/// Entity of the final metrics as JSON.
pub const METRICS_JSON_ENTITY: &str = "docs/metrics_json";
/// Teleoperated runs: the master arm's world in the view (a static transform; its links are
/// `world/master/<link>`).
pub const MASTER_ENTITY: &str = "world/master";
/// Teleoperated runs: the master base's pose (one row per decimated frame).
pub const MASTER_FRAME_ENTITY: &str = "world/master/base";
/// Teleoperated runs: motor torques of J1–J3 (N·m), one row per decimated frame.
pub const TORQUE_ENTITY: &str = "plots/master/torque_nm";
/// Teleoperated runs: the torque limit as a reference series (+limit, −limit; N·m).
pub const TORQUE_LIMIT_ENTITY: &str = "plots/master/torque_limit_nm";
/// Teleoperated runs: magnitude of the haptic force requested at the handle (N).
pub const HAPTIC_ENTITY: &str = "plots/force/haptic_n";
/// Teleoperated runs: where the handle at the master's reference configuration is drawn,
/// relative to the bone frame's origin, at the height of the bone's top face (m).
pub const MASTER_BESIDE_M: f64 = -0.45;
/// Length of the force arrows at the master's handle (m per N): 10 mm per newton.
pub const FORCE_ARROW_M_PER_N: f64 = 0.01;
/// Entities under `world/master` that are not links.
pub(crate) const MASTER_MARKERS: [&str; 5] = [
    "handle",
    "hand_target",
    "hand_force",
    "haptic_force",
    "trace",
];

pub(crate) const WINDOW_S: f64 = 1.0;
pub(crate) const WINDOW_UPDATE_S: f64 = 0.1;
/// Scalar rows buffered before a column batch is sent.
pub(crate) const BATCH_ROWS: usize = 2000;
