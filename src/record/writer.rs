//! The recorder: an observer of one run that writes its `.rrd` file (see [`super`] for what it
//! records).

use super::layout::*;
use super::live::{Live, LiveFailure, LiveSink};
use crate::compile::LoadedScenario;
use crate::output::{temp_path, UserError};
use crate::run::{Frame, MasterFrame, Observer, RunResult, INTERRUPTED_CODE};
use nalgebra::{Isometry3, Vector3};
use re_chunk::TimeColumn;
use rerun::{
    blueprint::{
        Blueprint, BlueprintActivation, BlueprintPanel, Horizontal, SelectionPanel, Spatial3DView,
        Tabs, TextDocumentView, TimePanel, TimeSeriesView, Vertical,
    },
    RecordingStream,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Where and how to record.
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// The `.rrd` file to write (none: the run is only streamed, [`Self::live`]).
    pub path: Option<PathBuf>,
    /// Rate of the decimated content (transforms, 3-D points, most scalars), Hz.
    pub rate_hz: f64,
    /// A viewer or server to stream to as well, as the run happens.
    pub live: Option<Live>,
}

impl RecordOptions {
    /// A recording to the file `path` at `rate_hz`, not streamed.
    pub fn file(path: impl Into<PathBuf>, rate_hz: f64) -> RecordOptions {
        RecordOptions {
            path: Some(path.into()),
            rate_hz,
            live: None,
        }
    }
}

/// A buffered scalar series of fixed width, sent with `send_columns`.
struct Series {
    entity: &'static str,
    width: usize,
    steps: Vec<i64>,
    times: Vec<f64>,
    values: Vec<f64>,
}

impl Series {
    fn new(entity: &'static str, width: usize) -> Self {
        Series {
            entity,
            width,
            steps: Vec::with_capacity(BATCH_ROWS),
            times: Vec::with_capacity(BATCH_ROWS),
            values: Vec::with_capacity(BATCH_ROWS * width),
        }
    }

    fn push(
        &mut self,
        rec: &RecordingStream,
        step: usize,
        t: f64,
        v: &[f64],
    ) -> Result<(), String> {
        debug_assert_eq!(v.len(), self.width);
        self.steps.push(step as i64);
        self.times.push(t);
        self.values.extend_from_slice(v);
        if self.steps.len() >= BATCH_ROWS {
            self.flush(rec)?;
        }
        Ok(())
    }

    fn flush(&mut self, rec: &RecordingStream) -> Result<(), String> {
        let n = self.steps.len();
        if n == 0 {
            return Ok(());
        }
        let indexes = [
            TimeColumn::new_sequence("step", self.steps.drain(..)),
            TimeColumn::new_duration_secs("sim_time", self.times.drain(..)),
        ];
        let cols = rerun::Scalars::new(self.values.drain(..))
            .columns(std::iter::repeat_n(self.width, n))
            .map_err(|e| e.to_string())?;
        rec.send_columns(self.entity, indexes, cols)
            .map_err(|e| e.to_string())
    }
}

/// The fault kinds recorded, one line each (offset by 1.5 so they stack in one plot).
const FAULT_KINDS: usize = crate::safety::faults::kind::NAMES.len();

/// Poses of one entity, buffered and sent in column batches.
struct Poses {
    entity: String,
    steps: Vec<i64>,
    times: Vec<f64>,
    translations: Vec<[f32; 3]>,
    quaternions: Vec<rerun::Quaternion>,
}

/// Decimated frames buffered before the poses are sent.
const POSE_BATCH: usize = 250;

impl Poses {
    fn new(entity: String) -> Self {
        Poses {
            entity,
            steps: Vec::with_capacity(POSE_BATCH),
            times: Vec::with_capacity(POSE_BATCH),
            translations: Vec::with_capacity(POSE_BATCH),
            quaternions: Vec::with_capacity(POSE_BATCH),
        }
    }

    fn push(
        &mut self,
        rec: &RecordingStream,
        step: usize,
        t: f64,
        pose: &Isometry3<f64>,
    ) -> Result<(), String> {
        let q = pose.rotation.coords;
        self.steps.push(step as i64);
        self.times.push(t);
        self.translations.push(f32x3(&pose.translation.vector));
        self.quaternions.push(rerun::Quaternion::from_xyzw([
            q.x as f32, q.y as f32, q.z as f32, q.w as f32,
        ]));
        if self.steps.len() >= POSE_BATCH {
            self.flush(rec)?;
        }
        Ok(())
    }

    fn flush(&mut self, rec: &RecordingStream) -> Result<(), String> {
        if self.steps.is_empty() {
            return Ok(());
        }
        let indexes = [
            TimeColumn::new_sequence("step", self.steps.drain(..)),
            TimeColumn::new_duration_secs("sim_time", self.times.drain(..)),
        ];
        let cols = rerun::Transform3D::new()
            .with_many_translation(self.translations.drain(..))
            .with_many_quaternion(self.quaternions.drain(..))
            .columns_of_unit_batches()
            .map_err(|e| e.to_string())?;
        rec.send_columns(self.entity.as_str(), indexes, cols)
            .map_err(|e| e.to_string())
    }
}

/// What a windowed collector draws.
#[derive(Clone, Copy)]
enum Kind {
    Strip,
    Points,
}

/// Points collected in windows of [`WINDOW_S`]: each window is its own entity, re-logged with
/// its points so far every [`WINDOW_UPDATE_S`], so the data grows linearly with the run.
struct Windowed {
    prefix: &'static str,
    kind: Kind,
    radius: f32,
    color: [u8; 4],
    window: usize,
    points: Vec<[f32; 3]>,
    dirty: bool,
}

impl Windowed {
    fn new(prefix: &'static str, kind: Kind, radius: f32, color: [u8; 4]) -> Self {
        Windowed {
            prefix,
            kind,
            radius,
            color,
            window: 0,
            points: Vec::new(),
            dirty: false,
        }
    }

    fn push(&mut self, p: [f32; 3]) {
        self.points.push(p);
        self.dirty = true;
    }

    fn log(&mut self, rec: &RecordingStream) -> Result<(), String> {
        if !self.dirty || self.points.is_empty() {
            return Ok(());
        }
        self.dirty = false;
        let path = format!("{}/{:04}", self.prefix, self.window);
        let r = match self.kind {
            Kind::Strip => rec.log(
                path,
                &rerun::LineStrips3D::new([self.points.iter().copied()])
                    .with_radii([self.radius])
                    .with_colors([self.color]),
            ),
            Kind::Points => rec.log(
                path,
                &rerun::Points3D::new(self.points.iter().copied())
                    .with_radii([self.radius])
                    .with_colors([self.color]),
            ),
        };
        r.map_err(|e| e.to_string())
    }

    /// Logs the window and starts the next (a strip keeps its last point, to stay connected).
    fn next_window(&mut self, rec: &RecordingStream) -> Result<(), String> {
        self.log(rec)?;
        let last = self.points.last().copied();
        self.points.clear();
        if let (Kind::Strip, Some(p)) = (self.kind, last) {
            self.points.push(p);
        }
        self.window += 1;
        Ok(())
    }
}

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A link's colour from its name and its visual's URDF colour (RGBA, 0–1), if any.
type LinkColor = dyn Fn(&str, Option<[f64; 4]>) -> [u8; 4];

/// Logs `mesh` (metres, the entity's frame) at `entity`, static, in `rgba`.
fn log_mesh(
    rec: &RecordingStream,
    entity: &str,
    mesh: &crate::mesh::TriMesh,
    rgba: [u8; 4],
) -> Result<(), String> {
    let pts: Vec<[f32; 3]> = mesh
        .vertices
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    rec.log_static(
        entity,
        &rerun::Mesh3D::new(pts)
            .with_triangle_indices(mesh.indices.iter().copied())
            .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(
                rgba[0], rgba[1], rgba[2], rgba[3],
            )),
    )
    .map_err(|e| e.to_string())
}

/// Logs (static) the visual mesh of every link of `urdf_path` that has one, as
/// `PREFIX/<link>` in the link's frame (metres; a visual's origin, if not the identity, is
/// applied to the vertices), coloured by `color(link, the visual's URDF colour)`. Returns the
/// links in file order (a link with several meshes once per mesh).
fn log_link_meshes(
    rec: &RecordingStream,
    urdf_path: &Path,
    prefix: &str,
    color: &LinkColor,
) -> Result<Vec<String>, String> {
    let robot = urdf_rs::read_file(urdf_path).map_err(|x| x.to_string())?;
    let dir = urdf_path.parent().unwrap_or(Path::new("."));
    let mut links = Vec::new();
    for link in &robot.links {
        for v in &link.visual {
            if let urdf_rs::Geometry::Mesh { filename, scale } = &v.geometry {
                let mesh = crate::mesh::read_stl(&dir.join(filename)).map_err(|x| x.message)?;
                let sc = scale.map(|s| [s[0], s[1], s[2]]).unwrap_or([1.0; 3]);
                let (xyz, rpy) = (v.origin.xyz.0, v.origin.rpy.0);
                let origin = (xyz != [0.0; 3] || rpy != [0.0; 3]).then(|| {
                    Isometry3::from_parts(
                        Vector3::from(xyz).into(),
                        nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
                    )
                });
                let mut mesh = mesh;
                for p in &mut mesh.vertices {
                    let q = nalgebra::Point3::new(p.x * sc[0], p.y * sc[1], p.z * sc[2]);
                    *p = origin.map_or(q, |o| o * q).coords;
                }
                let urdf_color = v
                    .material
                    .as_ref()
                    .and_then(|m| {
                        m.color.clone().or_else(|| {
                            robot
                                .materials
                                .iter()
                                .find(|g| g.name == m.name)
                                .and_then(|g| g.color.clone())
                        })
                    })
                    .map(|c| c.rgba.0);
                let c = color(&link.name, urdf_color);
                log_mesh(rec, &format!("{prefix}/{}", link.name), &mesh, c)?;
                links.push(link.name.clone());
            }
        }
    }
    Ok(links)
}

/// What a teleoperated run's recorder adds: the master arm.
struct MasterRec {
    links: Vec<String>,
    poses: Vec<Poses>,
    torque: Series,
    torque_limit: Series,
    haptic: Series,
    trace_handle: Windowed,
    limit_nm: f64,
}

/// The recorder: an observer of one run.
pub struct Recorder {
    rec: RecordingStream,
    /// The file and its temporary name while it is written (none: streamed only).
    file: Option<(PathBuf, PathBuf)>,
    /// The stream's URL and the first failure of its sink.
    live: Option<(String, LiveFailure)>,
    every: usize,
    window_every: usize,
    update_every: usize,
    path_length_m: f64,
    links: Vec<String>,
    poses: Vec<Poses>,
    burr_task: Series,
    depth: Series,
    horizontal: Series,
    q: Series,
    q_cmd: Series,
    force: Series,
    hand: Series,
    penetration: Series,
    loop_error: Series,
    tracker_base: Series,
    tracker_visible: Series,
    /// The law's estimate of the base against the truth, its sd and innovation (laws with an
    /// estimator); the guard's state, the spindle and the faults active (every step).
    estimate_error: Series,
    estimate_sd: Series,
    innovation: Series,
    guard: Series,
    /// The guard's clearances in its views (tracker, IMU, law's; mm).
    clearance: Series,
    spindle: Series,
    /// The burr's surface's distance to the critical anatomy (mm, every step), and the margin
    /// (m) the safety surface keeps off it; an anatomy's run only.
    dura: Option<(Series, f64)>,
    faults: Series,
    groove: Windowed,
    trace_burr: Windowed,
    trace_pn: Windowed,
    burr_r: f32,
    first: bool,
    error: Option<String>,
    /// Teleoperated runs only.
    master: Option<MasterRec>,
}

impl Recorder {
    /// Opens the recording of a run of `s` (the file under its temporary name) and logs the
    /// static content: coordinates, robot meshes, bone block, boundary, path, scenario text and
    /// the default layout.
    pub fn new(s: &LoadedScenario, opts: &RecordOptions) -> Result<Recorder, UserError> {
        if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0) {
            return Err(UserError::input(format!(
                "--record-rate-hz: must be a positive number (got {})",
                opts.rate_hz
            )));
        }
        let target = describe_target(opts);
        let fail = |e: String| UserError::failure(format!("cannot record to {target}: {e}"));
        // The viewer first: nobody listening is an error before anything is written.
        let url = match &opts.live {
            Some(Live::Connect(url)) => {
                super::live::check_listening(url)?;
                Some(url.clone())
            }
            Some(Live::Spawn) => Some(super::live::spawn_viewer()?),
            None => None,
        };
        let file = match &opts.path {
            Some(path) => {
                crate::output::ensure_parent(path)?;
                // What a killed run (kill -9: no Ctrl-C handler ran) left behind.
                for stale in crate::output::remove_stale_temps(path) {
                    eprintln!(
                        "note: removed {}, the unfinished recording of a run that was killed",
                        stale.display()
                    );
                }
                Some((path.clone(), temp_path(path)))
            }
            None => None,
        };
        let builder =
            rerun::RecordingStreamBuilder::new(APP_ID).recording_name(s.scenario.name.clone());
        let (rec, live) = match (&file, url) {
            (Some((_, tmp)), None) => (builder.save(tmp).map_err(|e| fail(e.to_string()))?, None),
            (file, Some(url)) => {
                let (sink, failed) = LiveSink::new(&url)?;
                let mut sinks: Vec<Box<dyn rerun::sink::LogSink>> = vec![Box::new(sink)];
                if let Some((_, tmp)) = file {
                    let f =
                        rerun::sink::FileSink::new(tmp.clone()).map_err(|e| fail(e.to_string()))?;
                    sinks.push(Box::new(f));
                }
                let rec = builder.set_sinks(sinks).map_err(|e| fail(e.to_string()))?;
                (rec, Some((url, failed)))
            }
            (None, None) => {
                return Err(UserError::input(
                    "a recording needs a file (--record) or a viewer (--connect, --spawn)",
                ))
            }
        };
        let rate = s.scenario.physics.rate_hz;
        let steps_of = |sec: f64| ((sec * rate).round() as usize).max(1);
        let sc = &s.scenario;
        let path = crate::run::planned_path(s);
        let burr_r = (0.5 * s.scenario.robot.burr_diameter_mm * 1e-3) as f32;
        let teleop = is_teleop(s);
        let mut r = Recorder {
            rec,
            file,
            live,
            every: ((rate / opts.rate_hz).round() as usize).max(1),
            window_every: steps_of(WINDOW_S),
            update_every: steps_of(WINDOW_UPDATE_S),
            path_length_m: path.length(),
            links: Vec::new(),
            poses: Vec::new(),
            burr_task: Series::new(BURR_TASK_ENTITY, 3),
            depth: Series::new("plots/error/depth_mm", 1),
            horizontal: Series::new("plots/error/horizontal_mm", 1),
            q: Series::new("plots/slider/q_mm", 3),
            q_cmd: Series::new("plots/slider/q_cmd_mm", 3),
            force: Series::new("plots/force/cutting_n", 1),
            hand: Series::new("plots/force/hand_n", 1),
            penetration: Series::new("plots/safety/penetration_mm", 1),
            loop_error: Series::new("plots/loop_error_um", 1),
            tracker_base: Series::new("plots/tracker/base_mm", 3),
            tracker_visible: Series::new("plots/tracker/visible", 1),
            estimate_error: Series::new("plots/estimator/base_error_mm", 3),
            estimate_sd: Series::new("plots/estimator/base_sd_mm", 3),
            innovation: Series::new("plots/estimator/innovation_nis", 1),
            guard: Series::new("plots/safety/guard_state", 1),
            clearance: Series::new("plots/safety/clearance_mm", 3),
            spindle: Series::new("plots/safety/spindle_on", 1),
            dura: sc.anatomy.as_ref().map(|_| {
                (
                    Series::new("plots/safety/distance_to_dura_mm", 1),
                    sc.bone.safety_margin_mm * 1e-3,
                )
            }),
            faults: Series::new("plots/faults/active", FAULT_KINDS),
            groove: Windowed::new(
                "world/bone/groove",
                Kind::Points,
                (0.5 * sc.bone.voxel_mm * 1e-3) as f32,
                [230, 120, 40, 255],
            ),
            trace_burr: Windowed::new(
                "world/trace/burr",
                Kind::Strip,
                0.05e-3,
                [40, 200, 255, 255],
            ),
            // In a teleoperated run `Frame::p_n` is the slave's burr command.
            trace_pn: Windowed::new(
                if teleop {
                    "world/trace/slave_target"
                } else {
                    "world/trace/p_n"
                },
                Kind::Strip,
                0.05e-3,
                [255, 220, 0, 255],
            ),
            burr_r,
            first: true,
            error: None,
            master: None,
        };
        let statics = r.log_statics(s, &path);
        if let Err(e) = statics {
            r.abort();
            return Err(fail(e));
        }
        Ok(r)
    }

    fn log_statics(
        &mut self,
        s: &LoadedScenario,
        path: &controller::fixture::PlannedPath,
    ) -> Result<(), String> {
        let rec = &self.rec;
        let e = |e: rerun::RecordingStreamError| e.to_string();
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(e)?;
        // Robot meshes, one per link with a visual mesh (link frame, metres).
        self.links = log_link_meshes(rec, &s.urdf_path, "world/robot", &|name, _| match name {
            "burr" => [230, 60, 60, 255],
            "base" => [150, 150, 160, 120],
            n if n.starts_with("link") => [90, 140, 220, 255],
            _ => [200, 200, 210, 255],
        })?;
        self.links.dedup();
        self.poses = self
            .links
            .iter()
            .map(|l| Poses::new(format!("world/robot/{l}")))
            .chain([Poses::new("world/bone".into())])
            .collect();
        // Bone block (its bounds), safety boundary, path: bone frame.
        let b = &s.scenario.bone;
        let mesh = crate::mesh::read_mesh(&s.bone_mesh_path).map_err(|x| x.message)?;
        let (lo, hi) = mesh.bounds();
        if s.anatomy.is_some() {
            // An anatomy: the bone's surface and the critical structures' (the safety surface
            // lies bone.safety_margin_mm off them), as meshes.
            log_mesh(rec, "world/bone/anatomy/bone", &mesh, [235, 225, 200, 140])?;
            if let Some(m) = s.anatomy.as_ref().and_then(|a| a.critical_mesh.as_ref()) {
                log_mesh(rec, "world/bone/anatomy/critical", m, [220, 40, 40, 200])?;
            }
        } else {
            let centre = [0, 1, 2].map(|k| (0.5 * (lo[k] + hi[k])) as f32);
            let half = [0, 1, 2].map(|k| (0.5 * (hi[k] - lo[k])) as f32);
            rec.log_static(
                "world/bone/block",
                &rerun::Boxes3D::from_centers_and_half_sizes([centre], [half])
                    .with_colors([[235, 225, 200, 255]]),
            )
            .map_err(e)?;
            let zb = -((b.lamina_thickness_mm - b.safety_margin_mm) * 1e-3) as f32;
            let (x0, x1, y0, y1) = (lo[0] as f32, hi[0] as f32, lo[1] as f32, hi[1] as f32);
            rec.log_static(
                "world/bone/safety_boundary",
                &rerun::LineStrips3D::new([[
                    [x0, y0, zb],
                    [x1, y0, zb],
                    [x1, y1, zb],
                    [x0, y1, zb],
                    [x0, y0, zb],
                ]])
                .with_colors([[255, 40, 40, 255]])
                .with_radii([0.1e-3])
                .with_labels(["safety boundary"]),
            )
            .map_err(e)?;
        }
        rec.log_static(
            "world/bone/path",
            &rerun::LineStrips3D::new([path
                .points()
                .map(|p| f32x3(&p.coords))
                .collect::<Vec<_>>()])
            .with_colors([[40, 220, 40, 255]])
            .with_radii([0.08e-3])
            .with_labels([if path.via.is_empty() {
                "planned path Q1Q2"
            } else {
                "planned path (plan)"
            }]),
        )
        .map_err(e)?;
        rec.log_static(
            "docs/scenario",
            &rerun::TextDocument::from_markdown(format!(
                "# Scenario `{}`\n\nFile `{}`\n\n```toml\n{}\n```\n",
                s.scenario.name,
                s.file.display(),
                s.text
            )),
        )
        .map_err(e)?;
        rec.log_static(
            "plots/slider/q_mm",
            &rerun::SeriesLines::new().with_names(["q1", "q2", "q3"]),
        )
        .map_err(e)?;
        rec.log_static(
            "plots/slider/q_cmd_mm",
            &rerun::SeriesLines::new().with_names(["q1 cmd", "q2 cmd", "q3 cmd"]),
        )
        .map_err(e)?;
        rec.log_static(
            BURR_TASK_ENTITY,
            &rerun::SeriesLines::new().with_names(["x_s", "y_s", "z_s"]),
        )
        .map_err(e)?;
        let teleop = self.log_master_statics(s, hi[2])?;
        let rec = &self.rec;
        if !teleop {
            rec.log_static(
                "plots/tracker/base_mm",
                &rerun::SeriesPoints::new().with_names(["x", "y", "z"]),
            )
            .map_err(e)?;
            rec.log_static("plots/tracker/visible", &rerun::SeriesPoints::new())
                .map_err(e)?;
        }
        // Default layout: the robot and a close-up of the groove, beside the plots; documents
        // in tabs. Opens on `sim_time` at the end of the run (scrub back to replay). A
        // teleoperated run adds a view of the master arm and its torques, and its notes.
        use rerun::blueprint::components::{PanelState, PlayState};
        use rerun::blueprint::ContainerLike;
        let close_up = Spatial3DView::new("groove close-up")
            .with_origin("/world/bone")
            .with_contents([
                "$origin/**",
                "/world/burr",
                if teleop {
                    "/world/slave_target"
                } else {
                    "/world/p_n"
                },
                "/world/trace/**",
                "/world/robot/burr",
            ]);
        let views: Vec<ContainerLike> = if teleop {
            vec![
                Spatial3DView::new("master and slave")
                    .with_origin("/world")
                    .into(),
                Vertical::new([
                    close_up.into(),
                    Spatial3DView::new("master arm")
                        .with_origin("/world/master")
                        .into(),
                ])
                .into(),
            ]
        } else {
            vec![
                Spatial3DView::new("robot").with_origin("/world").into(),
                close_up.into(),
            ]
        };
        let mut docs: Vec<ContainerLike> = vec![
            TextDocumentView::new("metrics")
                .with_origin("/docs/metrics")
                .into(),
            TextDocumentView::new("scenario")
                .with_origin("/docs/scenario")
                .into(),
        ];
        if teleop {
            docs.push(
                TextDocumentView::new("teleoperation")
                    .with_origin("/docs/teleop")
                    .into(),
            );
        }
        let last_plot = if teleop {
            TimeSeriesView::new("master motor torques (N·m; ±limit)").with_origin("/plots/master")
        } else {
            TimeSeriesView::new("tracker samples (mm; visible 1/0)").with_origin("/plots/tracker")
        };
        let bp = Blueprint::new(
            Horizontal::new([
                Vertical::new([Horizontal::new(views).into(), Tabs::new(docs).into()])
                    .with_row_shares([3.0, 1.0])
                    .into(),
                Vertical::new([
                    TimeSeriesView::new("path errors (mm)")
                        .with_origin("/plots/error")
                        .into(),
                    TimeSeriesView::new("sliders (mm)")
                        .with_origin("/plots/slider")
                        .into(),
                    TimeSeriesView::new("forces (N)")
                        .with_origin("/plots/force")
                        .into(),
                    last_plot.into(),
                ])
                .into(),
            ])
            .with_column_shares([3.0, 2.0]),
        )
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline("sim_time")
                .with_play_state(PlayState::Following),
        );
        bp.send(&self.rec, BlueprintActivation::default())
            .map_err(e)?;
        Ok(())
    }

    /// A teleoperated run: logs the master arm's static content (its place in the view, link
    /// meshes, series styles, notes) and sets up its per-frame content. `bone_top` is the
    /// height of the bone's top face in the bone frame (m). Returns whether the run is
    /// teleoperated.
    fn log_master_statics(&mut self, s: &LoadedScenario, bone_top: f64) -> Result<bool, String> {
        let (Some(msec), Some(urdf)) = (&s.scenario.master, &s.master_urdf_path) else {
            return Ok(false);
        };
        if !is_teleop(s) {
            return Ok(false);
        }
        let rec = &self.rec;
        let e = |e: rerun::RecordingStreamError| e.to_string();
        // The master's world is its base frame (z up, axes parallel to the bone scene's): the
        // handle at the reference configuration is drawn MASTER_BESIDE_M along y from the
        // bone frame's origin, at the height of the bone's top face.
        let geom = crate::models::master_geometry_of(urdf).map_err(|x| x.to_string())?;
        let r = msec.reference_deg.map(f64::to_radians);
        let p_ref = controller::master::fk_position(&geom, r[0], r[1], r[2]);
        let offset = Vector3::new(-p_ref.x, MASTER_BESIDE_M - p_ref.y, bone_top - p_ref.z);
        rec.log_static(
            MASTER_ENTITY,
            &rerun::Transform3D::from_translation(f32x3(&offset)),
        )
        .map_err(e)?;
        let mut links = log_link_meshes(rec, urdf, MASTER_ENTITY, &|_, c| match c {
            Some(c) => c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8),
            None => [180, 180, 190, 255],
        })?;
        links.dedup();
        if let Some(l) = links.iter().find(|l| MASTER_MARKERS.contains(&l.as_str())) {
            return Err(format!(
                "{}: link '{l}' collides with the recording's entity {MASTER_ENTITY}/{l}",
                urdf.display()
            ));
        }
        let limit = msec.capstan.joint_torque_limit_nm();
        rec.log_static(
            TORQUE_ENTITY,
            &rerun::SeriesLines::new().with_names(["τ1 (J1)", "τ2 (J2)", "τ3 (J3)"]),
        )
        .map_err(e)?;
        rec.log_static(
            TORQUE_LIMIT_ENTITY,
            &rerun::SeriesLines::new()
                .with_names(["+limit", "−limit"])
                .with_colors([[150, 150, 150], [150, 150, 150]]),
        )
        .map_err(e)?;
        let scale = s.scenario.teleop.clone().unwrap_or_default().scale;
        let mm_per_n = FORCE_ARROW_M_PER_N * 1e3;
        rec.log_static(
            "docs/teleop",
            &rerun::TextDocument::from_markdown(format!(
                "# Teleoperated run\n\n\
                 The operator's hand moves the master arm's handle; its wrist point P drives the \
                 slave (`world/robot`, the handheld mechanism on a fixed mount) with motion \
                 scaling {scale}:1 (master : slave).\n\n\
                 **Where the master is drawn.** The master arm lives in its own world (its base \
                 frame, z up, metres; axes parallel to the bone scene's). `{MASTER_ENTITY}` places \
                 that world in the view by a static translation of \
                 ({:.4}, {:.4}, {:.4}) m: the handle at the reference configuration \
                 θ1..θ3 = ({}, {}, {})° lands {:.2} m along y from the bone frame's origin, at the \
                 height of the bone's top face. Everything under `{MASTER_ENTITY}` \
                 is in master coordinates.\n\n\
                 | entity | what |\n|---|---|\n\
                 | `{MASTER_ENTITY}/<link>` | the master's link meshes and poses |\n\
                 | `{MASTER_ENTITY}/handle` | the wrist point P (the handle) |\n\
                 | `{MASTER_ENTITY}/hand_target` | the hand's target for P |\n\
                 | `{MASTER_ENTITY}/hand_force` | force of the hand on the handle, arrow at P, {mm_per_n} mm per N |\n\
                 | `{MASTER_ENTITY}/haptic_force` | haptic force requested at P, arrow at P, {mm_per_n} mm per N |\n\
                 | `{MASTER_ENTITY}/trace/handle/NNNN` | the trace of P |\n\
                 | `world/slave_target`, `world/trace/slave_target/NNNN` | the slave's burr command (bone scene) and its trace |\n\
                 | `{TORQUE_ENTITY}` | motor torques of J1–J3 (N·m) |\n\
                 | `{TORQUE_LIMIT_ENTITY}` | ± the joint torque limit, {limit:.3} N·m |\n\
                 | `{HAPTIC_ENTITY}`, `plots/force/hand_n` | magnitudes of the haptic force and of the hand force on the handle (N) |\n\n\
                 `plots/force/cutting_n` is the cutting force at the slave's burr. There is no \
                 tracker in a teleoperated run.\n",
                offset.x,
                offset.y,
                offset.z,
                msec.reference_deg[0],
                msec.reference_deg[1],
                msec.reference_deg[2],
                MASTER_BESIDE_M.abs(),
            )),
        )
        .map_err(e)?;
        let poses = links
            .iter()
            .map(|l| Poses::new(format!("{MASTER_ENTITY}/{l}")))
            .collect();
        self.master = Some(MasterRec {
            links,
            poses,
            torque: Series::new(TORQUE_ENTITY, 3),
            torque_limit: Series::new(TORQUE_LIMIT_ENTITY, 2),
            haptic: Series::new(HAPTIC_ENTITY, 1),
            trace_handle: Windowed::new(
                "world/master/trace/handle",
                Kind::Strip,
                0.3e-3,
                [255, 150, 40, 255],
            ),
            limit_nm: limit,
        });
        Ok(true)
    }

    fn note(&mut self, r: Result<(), String>) {
        if let Err(e) = r {
            if self.error.is_none() {
                self.error = Some(e);
            }
        }
    }

    /// Records one physics step.
    pub fn observe(&mut self, f: &Frame<'_>) {
        if self.error.is_some() {
            return;
        }
        let r = self.observe_inner(f);
        self.note(r);
    }

    fn observe_inner(&mut self, f: &Frame<'_>) -> Result<(), String> {
        let rec = &self.rec;
        let (k, t) = (f.step, f.t);
        let e = f.burr_task;
        // Every step: the metrics' input and the errors.
        self.burr_task.push(rec, k, t, &[e.x, e.y, e.z])?;
        self.depth.push(rec, k, t, &[e.z.abs() * 1e3])?;
        self.horizontal.push(rec, k, t, &[e.y.abs() * 1e3])?;
        // The sliders and the cutting force too, so that `export` has them on every row.
        self.q.push(rec, k, t, (f.q * 1e3).as_slice())?;
        self.q_cmd.push(rec, k, t, (f.q_cmd * 1e3).as_slice())?;
        self.force.push(rec, k, t, &[f.cutting_force.norm()])?;
        // The groove: changed voxels only.
        let bone_inv = f.bone.inverse();
        if self.first {
            self.first = false;
            // The entry hole cut before the first step.
            let c = (bone_inv * f.burr).coords;
            let h = f.bone_model.voxel_m();
            let reach = self.burr_r as f64 + 2.0 * h;
            let lo = (c.add_scalar(-reach) / h).map(|x| x.floor() as i32);
            let hi = (c.add_scalar(reach) / h).map(|x| x.ceil() as i32);
            let [kmin, kmax] = f.bone_model.key_range();
            for i in lo.x.max(kmin[0])..hi.x.min(kmax[0]) {
                for j in lo.y.max(kmin[1])..hi.y.min(kmax[1]) {
                    for l in lo.z.max(kmin[2])..hi.z.min(kmax[2]) {
                        if !f.bone_model.is_filled([i, j, l]) {
                            self.groove
                                .push(f32x3(&f.bone_model.voxel_center([i, j, l])));
                        }
                    }
                }
            }
        }
        for key in &f.cut.changed_keys {
            self.groove.push(f32x3(&f.bone_model.voxel_center(*key)));
        }
        // Tracker samples as delivered (a dropout: `base` is None).
        if let Some(s) = &f.tracker {
            match &s.base {
                Some(b) => {
                    let p = b.translation.vector * 1e3;
                    self.tracker_base.push(rec, k, t, &[p.x, p.y, p.z])?;
                    self.tracker_visible.push(rec, k, t, &[1.0])?;
                    rec.set_time_sequence("step", k as i64);
                    rec.set_duration_secs("sim_time", t);
                    rec.log(
                        "world/tracker/base",
                        &rerun::Points3D::new([f32x3(&b.translation.vector)])
                            .with_radii([0.4e-3])
                            .with_colors([[255, 0, 255, 255]]),
                    )
                    .map_err(|e| e.to_string())?;
                }
                None => self.tracker_visible.push(rec, k, t, &[0.0])?,
            }
        }
        // The guard, the spindle and the faults at every step (a lost servo cycle is one).
        if f.master.is_none() {
            let g = f.control.guard.map_or(-1.0, |g| g.level());
            self.guard.push(rec, k, t, &[g])?;
            if let Some(c) = f.control.guard_clearance {
                self.clearance.push(rec, k, t, &c.map(|x| x * 1e3))?;
            }
            self.spindle
                .push(rec, k, t, &[if f.spindle_on { 1.0 } else { 0.0 }])?;
            if let Some((series, margin)) = &mut self.dura {
                series.push(rec, k, t, &[(*margin - f.penetration) * 1e3])?;
            }
            let bits: [f64; FAULT_KINDS] =
                std::array::from_fn(|i| ((f.faults >> i) & 1) as f64 + i as f64 * 1.5);
            self.faults.push(rec, k, t, &bits)?;
        }
        // Decimated content.
        if k % self.every == 0 {
            if let Some(e) = &f.control.estimate {
                let d = (e.base.translation.vector - f.base.translation.vector) * 1e3;
                self.estimate_error.push(rec, k, t, d.as_slice())?;
                if let Some(sd) = e.base_sd {
                    self.estimate_sd.push(rec, k, t, (sd * 1e3).as_slice())?;
                }
                if let Some(n) = e.innovation {
                    self.innovation.push(rec, k, t, &[n])?;
                }
            }
            self.trace_burr.push(f32x3(&f.burr.coords));
            self.trace_pn.push(f32x3(&f.p_n.coords));
            self.hand.push(rec, k, t, &[f.hand_force.norm()])?;
            self.penetration.push(rec, k, t, &[f.penetration * 1e3])?;
            self.loop_error.push(rec, k, t, &[f.loop_error * 1e6])?;
            rec.set_time_sequence("step", k as i64);
            rec.set_duration_secs("sim_time", t);
            let err = |e: rerun::RecordingStreamError| e.to_string();
            let w = f.world;
            let n = self.links.len();
            for (name, poses) in self.links.iter().zip(&mut self.poses[..n]) {
                if let Some(pose) = w.link_pose(name) {
                    poses.push(rec, k, t, &pose)?;
                }
            }
            self.poses[n].push(rec, k, t, &f.bone)?;
            rec.log(
                "world/burr",
                &rerun::Points3D::new([f32x3(&f.burr.coords)])
                    .with_radii([0.3e-3])
                    .with_colors([[40, 200, 255, 255]]),
            )
            .map_err(err)?;
            match (&f.master, &mut self.master) {
                (Some(m), Some(mr)) => {
                    // The slave's burr command is `Frame::p_n` (and `MasterFrame::slave_target`).
                    rec.log(
                        "world/slave_target",
                        &rerun::Points3D::new([f32x3(&m.slave_target.coords)])
                            .with_radii([0.3e-3])
                            .with_colors([[255, 220, 0, 255]])
                            .with_labels(["burr command"]),
                    )
                    .map_err(err)?;
                    log_master_frame(rec, mr, m, k, t)?;
                }
                _ => rec
                    .log(
                        "world/p_n",
                        &rerun::Points3D::new([f32x3(&f.p_n.coords)])
                            .with_radii([0.3e-3])
                            .with_colors([[255, 220, 0, 255]])
                            .with_labels(["P_N"]),
                    )
                    .map_err(err)?,
            }
        }
        if (k + 1) % self.window_every == 0 {
            self.set_time(k, t);
            self.groove.next_window(&self.rec)?;
            self.trace_burr.next_window(&self.rec)?;
            self.trace_pn.next_window(&self.rec)?;
            if let Some(m) = &mut self.master {
                m.trace_handle.next_window(&self.rec)?;
            }
        } else if (k + 1) % self.update_every == 0 {
            self.set_time(k, t);
            self.groove.log(&self.rec)?;
            self.trace_burr.log(&self.rec)?;
            self.trace_pn.log(&self.rec)?;
            if let Some(m) = &mut self.master {
                m.trace_handle.log(&self.rec)?;
            }
        }
        Ok(())
    }

    fn set_time(&self, k: usize, t: f64) {
        self.rec.set_time_sequence("step", k as i64);
        self.rec.set_duration_secs("sim_time", t);
    }

    fn flush_all(&mut self) -> Result<(), String> {
        let rec = &self.rec;
        for s in [
            &mut self.burr_task,
            &mut self.depth,
            &mut self.horizontal,
            &mut self.q,
            &mut self.q_cmd,
            &mut self.force,
            &mut self.hand,
            &mut self.penetration,
            &mut self.loop_error,
            &mut self.tracker_base,
            &mut self.tracker_visible,
            &mut self.estimate_error,
            &mut self.estimate_sd,
            &mut self.innovation,
            &mut self.guard,
            &mut self.clearance,
            &mut self.spindle,
            &mut self.faults,
        ] {
            s.flush(rec)?;
        }
        if let Some((s, _)) = &mut self.dura {
            s.flush(rec)?;
        }
        for p in &mut self.poses {
            p.flush(rec)?;
        }
        if let Some(m) = &mut self.master {
            for s in [&mut m.torque, &mut m.torque_limit, &mut m.haptic] {
                s.flush(rec)?;
            }
            for p in &mut m.poses {
                p.flush(rec)?;
            }
            m.trace_handle.log(rec)?;
        }
        self.groove.log(rec)?;
        self.trace_burr.log(rec)?;
        self.trace_pn.log(rec)
    }

    /// Closes the stream (footer written) and removes the temporary file.
    fn abort(&mut self) {
        let _ = self.rec.flush_blocking();
        self.rec.finalize_deferred_sinks();
        self.remove_tmp();
    }

    fn remove_tmp(&self) {
        if let Some((_, tmp)) = &self.file {
            let _ = std::fs::remove_file(tmp);
        }
    }

    /// Where the run is recorded, for messages: the file, or the viewer it is streamed to.
    pub fn target(&self) -> String {
        match (&self.file, &self.live) {
            (Some((out, _)), _) => out.display().to_string(),
            (None, Some((url, _))) => url.clone(),
            (None, None) => String::new(),
        }
    }

    /// The stream's URL, and its failure if the viewer did not take all of it (known once the
    /// run is finished).
    pub fn live_status(&self) -> Option<(String, Option<String>)> {
        self.live.as_ref().map(|(url, failed)| {
            let f = failed.lock().unwrap_or_else(|p| p.into_inner()).clone();
            (url.clone(), f)
        })
    }

    /// Ends the recording of a run: on success logs the metrics, flushes and closes the stream
    /// (the footer is written) and renames the file into place; on an error removes the
    /// temporary file. Returns the run's result, or the first error.
    pub fn finish(&mut self, result: Result<RunResult, UserError>) -> Result<RunResult, UserError> {
        let run = match result {
            Ok(r) => r,
            Err(e) if e.code == INTERRUPTED_CODE => {
                // Keep what was recorded, complete, under a name that says so.
                let _ = self.flush_all();
                let _ = self.rec.flush_blocking();
                self.rec.finalize_deferred_sinks();
                let message = match &self.file {
                    Some((out, tmp)) => {
                        let kept = interrupted_path(out);
                        match std::fs::rename(tmp, &kept) {
                            Ok(()) => format!(
                                "interrupted; the recording so far is in {}",
                                kept.display()
                            ),
                            Err(_) => {
                                let _ = std::fs::remove_file(tmp);
                                "interrupted".into()
                            }
                        }
                    }
                    None => "interrupted".into(),
                };
                return Err(UserError {
                    code: e.code,
                    message,
                });
            }
            Err(e) => {
                self.abort();
                return Err(e);
            }
        };
        let target = self.target();
        let fail = |e: String| UserError::failure(format!("cannot record to {target}: {e}"));
        let doc = MetricsDoc {
            path_length_m: self.path_length_m,
            run: run.clone(),
        };
        let json = serde_json::to_string_pretty(&doc).map_err(|e| fail(e.to_string()));
        let r = json.and_then(|json| {
            let e = &run.errors;
            let md = format!(
                "# Metrics (seed {})\n\n| metric | value |\n|---|---|\n| depth error | {:.3} mm |\n| horizontal error | {:.3} mm |\n| combined error | {:.3} mm |\n| removed bone | {:.1} mm³ |\n| safety crossings | {} |\n| max penetration | {:.3} mm |\n| max loop error | {:.1} µm |\n| max cutting force | {:.2} N |\n| steps | {} |\n",
                run.seed,
                e.depth_mm,
                e.horizontal_mm,
                e.combined_mm,
                run.removed_volume_mm3,
                run.safety_crossings,
                run.max_penetration_mm,
                run.max_loop_error_mm * 1e3,
                run.max_cutting_force_n,
                run.steps
            );
            let rec = &self.rec;
            (|| -> Result<(), String> {
                let err = |e: rerun::RecordingStreamError| e.to_string();
                rec.log_static("docs/metrics", &rerun::TextDocument::from_markdown(md))
                    .map_err(err)?;
                rec.log_static(METRICS_JSON_ENTITY, &rerun::TextDocument::new(json))
                    .map_err(err)?;
                Ok(())
            })()
            .map_err(fail)
        });
        let r = r.and_then(|_| self.flush_all().map_err(fail));
        let r = r.and_then(|_| match self.error.take() {
            Some(e) => Err(fail(e)),
            None => Ok(()),
        });
        if let Err(e) = r {
            self.abort();
            return Err(e);
        }
        let flushed = self.rec.flush_blocking();
        self.rec.finalize_deferred_sinks();
        if let Err(e) = flushed {
            self.remove_tmp();
            return Err(fail(e.to_string()));
        }
        if let Some((out, tmp)) = &self.file {
            std::fs::rename(tmp, out).map_err(|e| {
                let _ = std::fs::remove_file(tmp);
                fail(e.to_string())
            })?;
        }
        Ok(run)
    }
}

/// What a recording goes to, for messages: the file, the stream, or both.
fn describe_target(opts: &RecordOptions) -> String {
    let live = match &opts.live {
        Some(Live::Connect(url)) => Some(url.clone()),
        Some(Live::Spawn) => Some("a spawned viewer".to_string()),
        None => None,
    };
    match (&opts.path, live) {
        (Some(p), Some(l)) => format!("{} and {l}", p.display()),
        (Some(p), None) => p.display().to_string(),
        (None, Some(l)) => l,
        (None, None) => "nothing".into(),
    }
}

/// The metrics document stored in a recording (`docs/metrics_json`).
#[derive(Serialize)]
struct MetricsDoc {
    path_length_m: f64,
    run: RunResult,
}

/// Where an interrupted recording of `out` is kept: `NAME.interrupted.rrd`.
pub fn interrupted_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!("{stem}.interrupted.rrd"))
}

/// Logs the master's part of one decimated frame (the time is set).
fn log_master_frame(
    rec: &RecordingStream,
    mr: &mut MasterRec,
    m: &MasterFrame,
    k: usize,
    t: f64,
) -> Result<(), String> {
    let err = |e: rerun::RecordingStreamError| e.to_string();
    let w = m.world;
    for (name, poses) in mr.links.iter().zip(&mut mr.poses) {
        if let Some(pose) = crate::world::Mechanism::link_pose(w, name) {
            poses.push(rec, k, t, &pose)?;
        }
    }
    mr.torque.push(rec, k, t, &m.torque)?;
    mr.torque_limit
        .push(rec, k, t, &[mr.limit_nm, -mr.limit_nm])?;
    mr.haptic.push(rec, k, t, &[m.haptic_force.norm()])?;
    let p = f32x3(&m.handle.coords);
    mr.trace_handle.push(p);
    rec.log(
        format!("{MASTER_ENTITY}/handle"),
        &rerun::Points3D::new([p])
            .with_radii([2.0e-3])
            .with_colors([[40, 200, 255, 255]])
            .with_labels(["P (handle)"]),
    )
    .map_err(err)?;
    rec.log(
        format!("{MASTER_ENTITY}/hand_target"),
        &rerun::Points3D::new([f32x3(&m.hand_target.coords)])
            .with_radii([1.5e-3])
            .with_colors([[255, 220, 0, 255]])
            .with_labels(["hand target"]),
    )
    .map_err(err)?;
    for (name, force, color) in [
        ("hand_force", &m.hand_force, [255, 140, 0, 255]),
        ("haptic_force", &m.haptic_force, [220, 40, 220, 255]),
    ] {
        rec.log(
            format!("{MASTER_ENTITY}/{name}"),
            &rerun::Arrows3D::from_vectors([f32x3(&(force * FORCE_ARROW_M_PER_N))])
                .with_origins([p])
                .with_radii([0.8e-3])
                .with_colors([color]),
        )
        .map_err(err)?;
    }
    Ok(())
}

/// Whether `s` is a teleoperated run (`Frame::master` is set).
fn is_teleop(s: &LoadedScenario) -> bool {
    s.scenario.controller.kind == crate::scenario::ControllerKind::Teleoperation
}

impl Observer for Recorder {
    fn observe(&mut self, frame: &Frame<'_>) {
        Recorder::observe(self, frame);
    }

    fn finish(&mut self, result: Result<RunResult, UserError>) -> Result<RunResult, UserError> {
        Recorder::finish(self, result)
    }
}
