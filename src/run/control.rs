//! The controller of one repetition, from the controller crate: the handheld robot's fixture
//! laws or the teleoperation law. It receives [`Measurements`] (sensor readings only) and
//! returns [`Commands`], at the controller's declared rate.

use super::observe::Tick;
use crate::compile::{Mode, Model};
use crate::output::UserError;
use crate::scenario::ControllerKind;
use controller::estimator::EstimatorParams;
use controller::estimator::ImuSample;
use controller::fixture::{
    CommandLimits, Controller, Estimate, Estimator, Inputs, Locked, PlannedPath, ToolModel,
    TrackerMeasurement, VirtualFixture,
};
use controller::gravity::GravityModel;
use controller::guard::{GuardParams, GuardState, Guarded};
use controller::handheld::HandheldGeometry;
use controller::master::MasterGeometry;
use controller::teleop::{TeleopInputs, TeleopMapping, TeleopOutputs, TeleopParams, Teleoperation};
use nalgebra::{Isometry3, Vector3};

/// What the controller receives at a tick.
#[derive(Clone, Copy, Debug)]
pub struct Measurements {
    /// Controller clock (s).
    pub t: f64,
    /// A tracker sample delivered since the last tick (handheld runs).
    pub tracker: Option<TrackerMeasurement>,
    /// The slider encoders (m).
    pub sliders: Vector3<f64>,
    /// The handle's IMU sample since the last tick (`imu_fusion`).
    pub imu: Option<ImuSample>,
    /// The master's encoders and the slave's tool force sensor (teleoperated runs).
    pub master: Option<MasterMeasurements>,
}

/// The master's measurements.
#[derive(Clone, Copy, Debug)]
pub struct MasterMeasurements {
    /// θ1–θ3 from the capstan motors' encoders (rad).
    pub theta: [f64; 3],
    /// θ5–θ7 from the wrist's encoders (rad).
    pub wrist: [f64; 3],
    /// Force on the slave's burr as its grinder's force sensor reads it (the sensor's frame,
    /// N: `sensors::force`).
    pub tool_force: Vector3<f64>,
}

/// What the controller commands at a tick.
#[derive(Clone, Copy, Debug)]
pub struct Commands {
    /// Slider commands (m).
    pub q_cmd: Vector3<f64>,
    /// The deviation display shown to the operator (world, m), if the law has one.
    pub display: Option<Vector3<f64>>,
    /// For the observers.
    pub tick: Tick,
    /// The teleoperation law's whole output (motor torques, haptic force, …).
    pub teleop: Option<TeleopOutputs>,
    /// The spindle may run.
    pub spindle_on: bool,
    /// The poses the handheld law acted on.
    pub estimate: Option<Estimate>,
    /// The guard's state, when guarded.
    pub guard: Option<GuardState>,
    /// The guard's clearances in its views (m; tracker, IMU, law's), when guarded.
    pub guard_clearance: Option<[f64; 3]>,
    /// The drives' velocity offsets, if the law sends them.
    pub velocity_offset: Option<Vector3<f64>>,
}

/// Everything a law is built from: the plan (the scenario's design values: the nominal
/// mechanism, the limits, the laws' own settings, the planned depth of the safety boundary) and
/// what the system measured before the trial (the probe's registration of the path, the pivot
/// calibration of the tool, the registration of a fixed slave's base). Never the plant's truth:
/// [`Plan::handheld`] and [`Plan::teleop`] are the one place it is assembled, and [`Control`]
/// is built from it alone (`tests/truth.rs`: perturbing the truth leaves it and the commands
/// unchanged, bit for bit).
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The law.
    pub kind: ControllerKind,
    /// The handheld mechanism's nominal geometry (the slave's, when teleoperated).
    pub geometry: HandheldGeometry,
    /// Workspace and rate limits of every command.
    pub limits: CommandLimits,
    /// The path as the probe registered it (bone-marker frame; slave world when teleoperated).
    pub path: PlannedPath,
    /// The handheld laws' part.
    pub handheld: Option<HandheldPlan>,
    /// The teleoperated law's part.
    pub teleop: Option<TeleopPlan>,
    /// The scenario file, named in the errors.
    pub file: std::path::PathBuf,
}

/// The handheld laws' part of a [`Plan`].
#[derive(Clone, Debug, PartialEq)]
pub struct HandheldPlan {
    /// The tool as the pivot calibration measured it.
    pub tool: ToolModel,
    /// What the estimators assume of their sensors.
    pub estimator: EstimatorParams,
    /// The estimator laws' tremor cut-off (Hz; 0 = none).
    pub tremor_cutoff_hz: f64,
    /// The guard's settings, its boundary from the plan and the registration (`None`:
    /// unguarded), and whether it fuses the IMU.
    pub guard: Option<(GuardParams, bool)>,
}

/// The teleoperated law's part of a [`Plan`].
#[derive(Clone, Debug, PartialEq)]
pub struct TeleopPlan {
    /// The law's parameters.
    pub params: TeleopParams,
    /// The master's nominal geometry.
    pub master: MasterGeometry,
    /// Master base frame to slave world.
    pub mapping: TeleopMapping,
    /// Fixture and force feedback on.
    pub haptic: bool,
    /// The fixed slave's base as registered before the trial.
    pub slave_base: Isometry3<f64>,
    /// The master's mass model from nominal parameters.
    pub gravity: GravityModel,
}

impl Plan {
    /// The plan of a handheld trial of `model` whose path was registered as `registered` and
    /// whose tool was calibrated as `tool`.
    pub fn handheld(model: &Model, registered: PlannedPath, tool: ToolModel) -> Plan {
        let gs = &model.parts.guard;
        let guard = gs.enabled.then(|| {
            (
                GuardParams {
                    margin_m: gs.margin_mm * 1e-3,
                    tracking_loss_s: gs.tracking_loss_s,
                    burr_radius_m: model.burr_radius_m,
                    boundary: match model.bone.safety_surface() {
                        None => controller::guard::Boundary::Plane {
                            point: registered_boundary(model, &registered),
                            normal: Vector3::z(),
                        },
                        // The anatomy as planned, where the probe's registration put it: the
                        // picks' mean error moves it with the path.
                        Some(s) => controller::guard::Boundary::Surface {
                            surface: s.clone(),
                            offset: (registered.q1 - model.path.q1
                                + (registered.q2 - model.path.q2))
                                * 0.5,
                        },
                    },
                    lookahead_s: gs.lookahead_s,
                    following_error_m: gs.following_error_mm * 1e-3,
                    following_time_s: gs.following_time_s,
                    max_slider_speed_m_s: model.drive.max_speed_m_s,
                    restart_dwell_s: gs.restart_dwell_s,
                    disagreement_sigmas: gs.disagreement_sigmas,
                },
                gs.imu,
            )
        });
        Plan {
            kind: model.controller_kind(),
            geometry: model.geometry,
            limits: model.limits,
            path: registered,
            handheld: Some(HandheldPlan {
                tool,
                estimator: model.parts.estimator,
                tremor_cutoff_hz: model.parts.tremor_cutoff_hz,
                guard,
            }),
            teleop: None,
            file: model.file().to_path_buf(),
        }
    }

    /// The plan of a teleoperated trial of `model` (a teleoperated model) whose path was
    /// registered as `registered` and the slave's base as `slave_base`, with the master's
    /// nominal mass model `gravity`.
    pub fn teleop(
        model: &Model,
        registered: PlannedPath,
        slave_base: Isometry3<f64>,
        gravity: GravityModel,
    ) -> Plan {
        let Mode::Teleop(tm) = &model.mode else {
            unreachable!("a teleoperation plan for a teleoperated model")
        };
        Plan {
            kind: ControllerKind::Teleoperation,
            geometry: model.geometry,
            limits: model.limits,
            path: registered,
            handheld: None,
            teleop: Some(TeleopPlan {
                params: tm.params,
                master: tm.geometry,
                mapping: tm.mapping,
                haptic: tm.haptic,
                slave_base,
                gravity,
            }),
            file: model.file().to_path_buf(),
        }
    }
}

/// The law in the loop.
#[derive(Clone)]
pub enum Control {
    /// One of the handheld robot's laws.
    Handheld(Box<dyn Controller + Send>),
    /// The teleoperation law.
    Teleop(Box<Teleoperation>),
}

impl Control {
    /// The law of `plan`: the handheld robot's fixture laws (guarded when the plan says so)
    /// or the teleoperation law.
    pub fn new(plan: &Plan) -> Result<Control, UserError> {
        match (&plan.handheld, &plan.teleop) {
            (Some(h), None) => Ok(Control::handheld(plan, h)),
            (None, Some(t)) => Control::teleop(plan, t),
            _ => unreachable!("a plan has one law's part"),
        }
    }

    fn handheld(plan: &Plan, h: &HandheldPlan) -> Control {
        let (g, limits, path, tool) = (&plan.geometry, plan.limits, &plan.path, h.tool);
        let est = h.estimator;
        let horizon = est.max_horizon_s;
        let cutoff = h.tremor_cutoff_hz;
        let law: Box<dyn Controller + Send> = match plan.kind {
            ControllerKind::Locked => Box::new(Locked::new(g)),
            ControllerKind::VirtualFixture => {
                Box::new(VirtualFixture::new(g, path.clone(), limits, false).with_tool(tool))
            }
            ControllerKind::VirtualFixtureFeedForward => {
                Box::new(VirtualFixture::new(g, path.clone(), limits, true).with_tool(tool))
            }
            ControllerKind::PredictiveFixture => Box::new(
                VirtualFixture::new(g, path.clone(), limits, false)
                    .with_tool(tool)
                    .with_estimator(Estimator::predictive(est), horizon)
                    .with_tremor_cutoff(cutoff),
            ),
            ControllerKind::ImuFusion => Box::new(
                VirtualFixture::new(g, path.clone(), limits, false)
                    .with_tool(tool)
                    .with_estimator(Estimator::imu_fusion(est), horizon)
                    .with_tremor_cutoff(cutoff),
            ),
            ControllerKind::Teleoperation => unreachable!("a teleoperated plan has its own part"),
        };
        Control::Handheld(match &h.guard {
            // The tracker alone always (a view an IMU fault cannot mislead), and the IMU
            // fused with it when the guard has the IMU (a view the hand's motion between
            // frames cannot outrun).
            Some((params, imu)) => Box::new(Guarded::new(
                law,
                params.clone(),
                g,
                limits,
                tool,
                est,
                *imu,
            )),
            None => law,
        })
    }

    fn teleop(plan: &Plan, t: &TeleopPlan) -> Result<Control, UserError> {
        let law = Teleoperation::new(
            t.params,
            t.master,
            plan.geometry,
            t.slave_base,
            t.mapping,
            plan.path.clone(),
            plan.limits,
            t.haptic,
        )
        .map_err(|e| UserError::input(format!("{}: teleop: {e}", plan.file.display())))?
        .with_gravity_model(t.gravity.clone());
        Ok(Control::Teleop(Box::new(law)))
    }

    /// One tick.
    pub fn update(&mut self, m: &Measurements) -> Commands {
        match self {
            Control::Handheld(law) => {
                let out = law.update(&Inputs {
                    t: m.t,
                    tracker: m.tracker,
                    encoders: m.sliders,
                    imu: m.imu,
                });
                Commands {
                    q_cmd: out.q_cmd,
                    display: out.deviation_display,
                    tick: Tick {
                        saturated: out.saturated,
                        haptic_fraction: 1.0,
                    },
                    teleop: None,
                    spindle_on: out.spindle_on,
                    estimate: out.estimate,
                    guard: out.guard,
                    guard_clearance: out.guard_clearance,
                    velocity_offset: out.velocity_offset,
                }
            }
            Control::Teleop(law) => {
                let mm = m
                    .master
                    .expect("a teleoperated run measures the master every tick");
                let out = law.update(&TeleopInputs {
                    t: m.t,
                    master_theta: mm.theta,
                    slave_encoders: m.sliders,
                    slave_force: mm.tool_force,
                    wrist_theta: mm.wrist,
                });
                Commands {
                    q_cmd: out.q_cmd,
                    display: None,
                    tick: Tick {
                        saturated: out.workspace_saturated,
                        haptic_fraction: out.haptic_fraction,
                    },
                    teleop: Some(out),
                    spindle_on: true,
                    estimate: None,
                    guard: None,
                    guard_clearance: None,
                    velocity_offset: None,
                }
            }
        }
    }
}

/// A point of the safety boundary's plane as the system knows it (bone-marker frame; its normal
/// is the block face's, the marker's z). The plan puts the plane a known distance below the
/// path (`Model::planned_boundary_below_path_m`); the system knows where the path is only
/// through the probe's picks. So the plane lies that far below the registered path's midpoint:
/// a pick's depth error moves the boundary the guard keeps with the path the fixture follows,
/// as on the device.
fn registered_boundary(model: &Model, registered: &PlannedPath) -> nalgebra::Point3<f64> {
    let m = nalgebra::center(&registered.q1, &registered.q2);
    nalgebra::Point3::new(m.x, m.y, m.z - model.planned_boundary_below_path_m)
}
