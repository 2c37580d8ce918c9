//! `surgbench._native`: the bench's engine for Python (the package `python/surgbench` wraps it).
//!
//! - [`load`]: a scenario file or built-in name with overrides of its keys ([`Scenario`]).
//! - [`Scenario::run`]: the metrics of `surgbench run --json`, as its JSON text.
//! - [`Scenario::trace`]: one repetition's per-step arrays and tracker frames, as raw `f64`
//!   buffers the package turns into numpy arrays.
//! - [`Env`]: one repetition stepped at the controller's rate, paused between the two halves
//!   of a tick ([`RunState::sense`], [`RunState::act`]) for a policy's command; the Gymnasium
//!   environment (`surgbench.gym`) is built on it.
//!
//! Errors: bad input (exit code 2 on the command line) raises `ValueError` with the command
//! line's message; a diverged run raises `surgbench.DivergedError`; anything else
//! `RuntimeError`.

use controller::estimator::ImuSample;
use controller::fixture::TrackerMeasurement;
use controller::handheld::{fk, ik};
use nalgebra::{Isometry3, Vector3};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{
    PyBool, PyByteArray, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple,
};
use std::path::PathBuf;
use std::sync::Arc;
use surgbench::compile::LoadedScenario;
use surgbench::output::UserError;
use surgbench::run::control::{Commands, Measurements};
use surgbench::run::{Frame, Model, Observer, RunOptions, RunState, DIVERGED_CODE};

pyo3::create_exception!(
    _native,
    DivergedError,
    PyRuntimeError,
    "The simulation diverged (exit code 3 on the command line); the run has no result."
);

/// A [`UserError`] as the Python exception of its kind.
fn py_err(e: UserError) -> PyErr {
    match e.code {
        2 => PyValueError::new_err(e.message),
        DIVERGED_CODE => DivergedError::new_err(e.message),
        _ => PyRuntimeError::new_err(e.message),
    }
}

/// A Python value of an override as a TOML value: bool, int, float, str, path, list or tuple,
/// dict (a table).
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract().map_err(|_| {
            PyValueError::new_err(format!("overrides[{key:?}]: an integer within ±2⁶³"))
        })?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        return items
            .iter()
            .enumerate()
            .map(|(i, x)| toml_value(&format!("{key}[{i}]"), x))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract()?;
            let value = toml_value(&format!("{key}.{k}"), &x)?;
            t.insert(k, value);
        }
        return Ok(toml::Value::Table(t));
    }
    // numpy scalars and paths.
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    if let Ok(p) = v.extract::<PathBuf>() {
        return Ok(toml::Value::String(p.display().to_string()));
    }
    Err(PyValueError::new_err(format!(
        "overrides[{key:?}]: a bool, number, string, list or dict, not {}",
        v.get_type().name()?
    )))
}

/// A loaded and compiled scenario.
#[pyclass(module = "surgbench._native", frozen)]
struct Scenario {
    loaded: LoadedScenario,
    model: Arc<Model>,
}

/// Loads scenario `scenario` (a file, or a built-in scenario's name) with `overrides`: a dict
/// of dotted scenario keys (`"tracker.rate_hz"`) and their values, checked as the file's own
/// keys are (`surgbench run --set`).
#[pyfunction]
#[pyo3(signature = (scenario, overrides=None))]
fn load(
    py: Python<'_>,
    scenario: PathBuf,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Scenario> {
    let mut set = Vec::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyValueError::new_err("overrides: the keys are scenario keys (str)")
            })?;
            let value = toml_value(&k, &v)?;
            set.push((k, value));
        }
    }
    py.detach(|| {
        let loaded = surgbench::compile::load_with(&scenario, &set)?;
        let model = Model::compile(&loaded)?;
        Ok(Scenario {
            loaded,
            model: Arc::new(model),
        })
    })
    .map_err(py_err)
}

/// The names of the built-in scenarios.
#[pyfunction]
fn builtin_scenarios() -> Vec<String> {
    surgbench::builtin::scenarios()
        .into_iter()
        .map(|(n, _)| n.to_string())
        .collect()
}

/// `values` as a native-endian `f64` buffer.
fn f64_bytes<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_ne_bytes()).collect();
    PyBytes::new(py, &bytes)
}

/// Every measured step of one repetition, as [`Scenario::trace`] returns it.
#[derive(Default)]
struct Trace {
    path_len_m: f64,
    columns: Vec<(&'static str, usize, Vec<f64>)>,
    tracker: Vec<(&'static str, usize, Vec<f64>)>,
}

/// The per-step columns (name, width) of a trace, in the order [`Trace::observe`] fills them.
const TRACE_COLUMNS: [(&str, usize); 10] = [
    ("t_s", 1),
    ("burr_task_mm", 3),
    ("on_path", 1),
    ("combined_mm", 1),
    ("slider_mm", 3),
    ("slider_cmd_mm", 3),
    ("cutting_force_n", 3),
    ("penetration_mm", 1),
    ("spindle_on", 1),
    ("loop_error_mm", 1),
];

/// The tracker frames' columns.
const TRACKER_COLUMNS: [(&str, usize); 5] = [
    ("step", 1),
    ("t_measured_s", 1),
    ("t_delivered_s", 1),
    ("base", 7),
    ("bone", 7),
];

/// A pose as x, y, z (mm), qw, qx, qy, qz; NaN when the marker was not seen.
fn pose7(p: Option<&Isometry3<f64>>) -> [f64; 7] {
    match p {
        Some(p) => {
            let t = p.translation.vector * 1e3;
            let q = p.rotation.quaternion();
            [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
        }
        None => [f64::NAN; 7],
    }
}

impl Trace {
    fn new(path_len_m: f64) -> Trace {
        let col =
            |c: &[(&'static str, usize)]| c.iter().map(|&(n, w)| (n, w, Vec::new())).collect();
        Trace {
            path_len_m,
            columns: col(&TRACE_COLUMNS),
            tracker: col(&TRACKER_COLUMNS),
        }
    }
}

impl Observer for Trace {
    fn observe(&mut self, f: &Frame<'_>) {
        let b = f.burr_task.coords * 1e3;
        let on_path = surgbench::metrics::on_path(f.burr_task.x, self.path_len_m);
        let (q, q_cmd) = (f.q * 1e3, f.q_cmd * 1e3);
        let row: [&[f64]; 10] = [
            &[f.t],
            &[b.x, b.y, b.z],
            &[if on_path { 1.0 } else { 0.0 }],
            &[(b.y * b.y + b.z * b.z).sqrt()],
            q.as_slice(),
            q_cmd.as_slice(),
            f.cutting_force.as_slice(),
            &[f.penetration * 1e3],
            &[if f.spindle_on { 1.0 } else { 0.0 }],
            &[f.loop_error * 1e3],
        ];
        for ((_, _, col), v) in self.columns.iter_mut().zip(row) {
            col.extend_from_slice(v);
        }
        if let Some(s) = &f.tracker {
            let row: [&[f64]; 5] = [
                &[f.step as f64],
                &[s.t_measured],
                &[s.t_delivered],
                &pose7(s.base.as_ref()),
                &pose7(s.bone.as_ref()),
            ];
            for ((_, _, col), v) in self.tracker.iter_mut().zip(row) {
                col.extend_from_slice(v);
            }
        }
    }
}

/// Columns as a dict of name → (buffer, width).
fn columns_dict<'py>(
    py: Python<'py>,
    cols: &[(&'static str, usize, Vec<f64>)],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, width, v) in cols {
        d.set_item(*name, (f64_bytes(py, v), *width))?;
    }
    Ok(d)
}

#[pymethods]
impl Scenario {
    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.loaded.scenario.name.clone()
    }

    /// The scenario file (a built-in scenario's extracted copy).
    #[getter]
    fn file(&self) -> PathBuf {
        self.loaded.file.clone()
    }

    /// The planned path's points (Q₁, the plan's points between, Q₂).
    #[getter]
    fn path_points(&self) -> usize {
        self.model.path.points().count()
    }

    /// The scenario's own first seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.loaded.scenario.seed
    }

    /// The scenario's own number of repetitions.
    #[getter]
    fn repeats(&self) -> u32 {
        self.loaded.scenario.repeats
    }

    /// The scenario as validated (TOML, the overrides in it).
    #[getter]
    fn text(&self) -> String {
        self.loaded.text.clone()
    }

    /// Runs `repeats` repetitions from `seed` (the scenario's by default) in parallel and
    /// returns `surgbench run --json`'s object for them as JSON text.
    #[pyo3(signature = (seed=None, repeats=None))]
    fn run_json(
        &self,
        py: Python<'_>,
        seed: Option<u64>,
        repeats: Option<u32>,
    ) -> PyResult<String> {
        surgbench::compile::check_overrides(&self.loaded, seed, repeats).map_err(py_err)?;
        let seed = seed.unwrap_or(self.loaded.scenario.seed);
        let repeats = repeats.unwrap_or(self.loaded.scenario.repeats);
        let model = &self.model;
        py.detach(|| {
            let r =
                surgbench::run::run_scenario(model, seed, repeats, &RunOptions::default(), None)?;
            serde_json::to_string(&r).map_err(|e| UserError::failure(e.to_string()))
        })
        .map_err(py_err)
    }

    /// One repetition with `seed`: (its result as JSON text, the per-step columns, the
    /// tracker frames' columns), each column a dict entry name → (f64 buffer, width).
    #[pyo3(signature = (seed=None))]
    fn trace_raw<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(String, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        surgbench::compile::check_overrides(&self.loaded, seed, Some(1)).map_err(py_err)?;
        let seed = seed.unwrap_or(self.loaded.scenario.seed);
        let model = &self.model;
        let (json, trace) = py
            .detach(|| {
                let mut trace = Trace::new(model.path_len_m);
                let r =
                    surgbench::run::run_observed(model, seed, &RunOptions::default(), &mut trace)?;
                let json =
                    serde_json::to_string(&r).map_err(|e| UserError::failure(e.to_string()))?;
                Ok((json, trace))
            })
            .map_err(py_err)?;
        Ok((
            json,
            columns_dict(py, &trace.columns)?,
            columns_dict(py, &trace.tracker)?,
        ))
    }
}

/// What a policy commands.
#[derive(Clone, Copy, Debug, PartialEq)]
enum ActionMode {
    /// An offset of the law's burr command (the robot base's frame, mm).
    Offset,
    /// The slider commands (mm).
    Slider,
}

/// What the measured steps of one environment step add up to.
#[derive(Default)]
struct StepSum {
    /// Measured physics steps.
    n: usize,
    /// Sum of the combined path error (mm).
    error_mm: f64,
    /// Sum of the boundary penalty's shape, 0 … 1 (and more once beyond).
    near: f64,
    /// Closest clearance to the safety boundary (mm; negative beyond it).
    clearance_mm: f64,
    /// A step beyond the safety boundary.
    crossed: bool,
    /// The penalty's margin (m).
    margin_m: f64,
}

impl StepSum {
    /// Nothing summed yet, with the penalty's margin `margin_m`.
    fn new(margin_m: f64) -> StepSum {
        StepSum {
            margin_m,
            clearance_mm: f64::INFINITY,
            ..Default::default()
        }
    }

    /// The means over the steps: path error (mm), the penalty's shape, and the closest
    /// clearance (mm); `None` when no step was measured (the positioning phase).
    fn means(&self) -> Option<(f64, f64, f64)> {
        let n = self.n as f64;
        (self.n > 0).then(|| (self.error_mm / n, self.near / n, self.clearance_mm))
    }
}

impl Observer for StepSum {
    fn observe(&mut self, f: &Frame<'_>) {
        let b = f.burr_task.coords;
        self.n += 1;
        self.error_mm += (b.y * b.y + b.z * b.z).sqrt() * 1e3;
        let clearance = -f.penetration;
        self.clearance_mm = self.clearance_mm.min(clearance * 1e3);
        if self.margin_m > 0.0 {
            self.near += (1.0 - clearance / self.margin_m).max(0.0);
        }
        // As the metrics count a crossing (`bone::safety`): beyond, or NaN.
        if f.penetration > 0.0 || f.penetration.is_nan() {
            self.crossed = true;
        }
    }
}

/// One repetition stepped at the controller's rate by an external policy.
///
/// Each step: the commands for the measurements of the paused tick (the built-in law's, with
/// the policy's action in them) go to the drives, and the repetition runs on to the next tick
/// at which the controller is due, where it pauses again with that tick's measurements and
/// the built-in law's commands for them (the reference action).
#[pyclass(module = "surgbench._native", unsendable)]
struct Env {
    model: Arc<Model>,
    mode: ActionMode,
    max_offset_m: f64,
    margin_m: f64,
    weight: f64,
    terminate_on_crossing: bool,
    /// For the test of a divergence: a non-finite force on the tool at this physics step.
    inject_nan_at_step: Option<usize>,
    state: Option<RunState>,
    /// The measurements of the paused tick and the law's commands for them.
    paused: Option<(Measurements, Commands)>,
    /// The last tracker sample and IMU sample delivered (held between deliveries).
    tracker: Option<TrackerMeasurement>,
    imu: Option<ImuSample>,
    /// The registered path's points (bone-marker frame, mm), for the observation.
    path_mm: Vec<f64>,
    /// The observation, filled at each tick and copied into `obs` (no allocation a step).
    values: Vec<f64>,
    /// The repetition's result (JSON), once it has ended; the divergence, if it diverged.
    result: Option<String>,
    diverged: Option<String>,
    obs: Py<PyByteArray>,
    reference: Py<PyByteArray>,
}

/// The observation's fixed part (before the path's points).
const OBS_NAMES: [&str; 29] = [
    "t_s",
    "tracker_new",
    "tracker_age_s",
    "tracker_base_valid",
    "tracker_base_x_mm",
    "tracker_base_y_mm",
    "tracker_base_z_mm",
    "tracker_base_qw",
    "tracker_base_qx",
    "tracker_base_qy",
    "tracker_base_qz",
    "tracker_bone_valid",
    "tracker_bone_x_mm",
    "tracker_bone_y_mm",
    "tracker_bone_z_mm",
    "tracker_bone_qw",
    "tracker_bone_qx",
    "tracker_bone_qy",
    "tracker_bone_qz",
    "slider_1_mm",
    "slider_2_mm",
    "slider_3_mm",
    "imu_new",
    "imu_gyro_x_rad_s",
    "imu_gyro_y_rad_s",
    "imu_gyro_z_rad_s",
    "imu_accel_x_m_s2",
    "imu_accel_y_m_s2",
    "imu_accel_z_m_s2",
];

/// Writes `values` into bytearray `buf` (native-endian f64s; a numpy array views it).
fn write_f64s(py: Python<'_>, buf: &Py<PyByteArray>, values: &[f64]) -> PyResult<()> {
    let b = buf.bind(py);
    if b.len() != values.len() * 8 {
        return Err(PyRuntimeError::new_err(
            "the observation buffer has the wrong size",
        ));
    }
    // SAFETY: the buffer is the environment's own, nothing else borrows it during the copy
    // (the GIL is held and no Python code runs while the slice lives).
    let bytes = unsafe { b.as_bytes_mut() };
    for (chunk, x) in bytes.chunks_exact_mut(8).zip(values) {
        chunk.copy_from_slice(&x.to_ne_bytes());
    }
    Ok(())
}

impl Env {
    fn n_obs(&self) -> usize {
        OBS_NAMES.len() + self.path_mm.len()
    }

    /// The run's options (the divergence test's injected NaN, if any).
    fn options(&self) -> RunOptions<'static> {
        RunOptions {
            inject_nan_at_step: self.inject_nan_at_step,
            ..RunOptions::default()
        }
    }

    /// Runs on to the next tick at which the controller is due and pauses there (or to the
    /// repetition's end).
    fn advance(&mut self, sum: &mut StepSum) -> Result<(), UserError> {
        let opts = self.options();
        let model = &*self.model;
        let Some(state) = self.state.as_mut() else {
            return Ok(());
        };
        while !state.is_done(model) {
            match state.sense(model, &opts)? {
                Some(m) => {
                    let cmd = state.law(&m);
                    if m.tracker.is_some() {
                        self.tracker = m.tracker;
                    }
                    if m.imu.is_some() {
                        self.imu = m.imu;
                    }
                    self.paused = Some((m, cmd));
                    return Ok(());
                }
                None => state.act(model, &opts, sum, None)?,
            }
        }
        Ok(())
    }

    /// Fills `values` with the observation of the paused tick (zeros but the path once the
    /// repetition has ended).
    fn observe_into(&mut self) {
        let n = self.n_obs();
        let o = &mut self.values;
        o.clear();
        o.resize(n, 0.0);
        if let Some((m, _)) = &self.paused {
            o[0] = m.t;
            if let Some(tr) = &self.tracker {
                o[1] = if m.tracker.is_some() { 1.0 } else { 0.0 };
                o[2] = m.t - tr.t_measured;
                for (at, pose) in [(3, tr.base), (11, tr.bone)] {
                    if let Some(p) = pose {
                        o[at] = 1.0;
                        o[at + 1..at + 8].copy_from_slice(&pose7(Some(&p)));
                    }
                }
            }
            o[19..22].copy_from_slice((m.sliders * 1e3).as_slice());
            if let Some(imu) = &self.imu {
                o[22] = if m.imu.is_some() { 1.0 } else { 0.0 };
                o[23..26].copy_from_slice(imu.gyro.as_slice());
                o[26..29].copy_from_slice(imu.accel.as_slice());
            }
        }
        o[OBS_NAMES.len()..].copy_from_slice(&self.path_mm);
    }

    /// The law's command as an action (zero offsets; its slider commands in mm).
    fn reference_action(&self) -> [f64; 3] {
        match (&self.paused, self.mode) {
            (Some((_, c)), ActionMode::Slider) => {
                [c.q_cmd.x * 1e3, c.q_cmd.y * 1e3, c.q_cmd.z * 1e3]
            }
            _ => [0.0; 3],
        }
    }

    /// The bounds of an action.
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match self.mode {
            ActionMode::Offset => {
                let m = self.max_offset_m * 1e3;
                ([-m; 3], [m; 3])
            }
            ActionMode::Slider => ([0.0; 3], [self.model.geometry.stroke_m * 1e3; 3]),
        }
    }

    /// The paused tick's commands with action `a` in them.
    fn commands(&self, law: &Commands, a: [f64; 3]) -> Commands {
        let (lo, hi) = self.bounds();
        let a: [f64; 3] = std::array::from_fn(|i| a[i].clamp(lo[i], hi[i]));
        let g = &self.model.geometry;
        let q_law = law.q_cmd;
        let q_cmd = match self.mode {
            ActionMode::Slider => Vector3::new(a[0], a[1], a[2]) * 1e-3,
            ActionMode::Offset => {
                // The law's burr command moved by the offset, through the nominal kinematics:
                // q_law + IK(FK(q_law) + offset) − IK(FK(q_law)), exactly q_law at offset 0.
                let offset = Vector3::new(a[0], a[1], a[2]) * 1e-3;
                let moved = fk(g, &q_law).and_then(|p| Ok((ik(g, &(p + offset))?, ik(g, &p)?)));
                match moved {
                    Ok((q1, q0)) => q_law + (q1 - q0),
                    Err(_) => q_law,
                }
                .map(|q| q.clamp(0.0, g.stroke_m))
            }
        };
        Commands { q_cmd, ..*law }
    }

    /// Ends the repetition: its result as JSON.
    fn finish(&mut self) -> Result<(), UserError> {
        if let Some(state) = self.state.take() {
            let r = state.finish(&self.model, &RunOptions::default());
            self.result =
                Some(serde_json::to_string(&r).map_err(|e| UserError::failure(e.to_string()))?);
        }
        self.paused = None;
        Ok(())
    }

    fn publish(&mut self, py: Python<'_>) -> PyResult<()> {
        self.observe_into();
        write_f64s(py, &self.obs, &self.values)?;
        write_f64s(py, &self.reference, &self.reference_action())
    }
}

#[pymethods]
impl Env {
    /// The observation's values before the path's points.
    #[classattr]
    const FIXED_OBS: usize = OBS_NAMES.len();

    /// An environment on `scenario`. `action`: "offset" (the law's burr command moved by up to
    /// `max_offset_mm` along each axis of the robot base) or "slider" (the slider commands,
    /// 0 … stroke mm). The reward's boundary penalty grows from 0 at `penalty_margin_mm` above
    /// the safety boundary to `penalty_weight` on it. `obs` and `reference` are the buffers
    /// the observation and the law's action are written into.
    #[new]
    #[pyo3(signature = (scenario, obs, reference, action="offset", max_offset_mm=1.0, penalty_margin_mm=1.0, penalty_weight=1.0, terminate_on_crossing=true, inject_nan_at_step=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: &Scenario,
        obs: Py<PyByteArray>,
        reference: Py<PyByteArray>,
        action: &str,
        max_offset_mm: f64,
        penalty_margin_mm: f64,
        penalty_weight: f64,
        terminate_on_crossing: bool,
        inject_nan_at_step: Option<usize>,
    ) -> PyResult<Env> {
        let mode = match action {
            "offset" => ActionMode::Offset,
            "slider" => ActionMode::Slider,
            other => {
                return Err(PyValueError::new_err(format!(
                    "action = {other:?}: must be \"offset\" (a burr-command offset) or \"slider\" (slider commands)"
                )))
            }
        };
        if scenario.model.teleop().is_some() {
            return Err(PyValueError::new_err(format!(
                "{}: controller.kind = \"teleoperation\": the environment drives the handheld robot; a teleoperated scenario has no handheld law to replace",
                scenario.loaded.file.display()
            )));
        }
        for (name, v, hi) in [
            ("max_offset_mm", max_offset_mm, 10.0),
            ("penalty_margin_mm", penalty_margin_mm, 10.0),
            ("penalty_weight", penalty_weight, 1e6),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(PyValueError::new_err(format!(
                    "{name} = {v}: must be 0 ≤ x ≤ {hi}"
                )));
            }
        }
        let mut env = Env {
            model: scenario.model.clone(),
            mode,
            max_offset_m: max_offset_mm * 1e-3,
            margin_m: penalty_margin_mm * 1e-3,
            weight: penalty_weight,
            terminate_on_crossing,
            inject_nan_at_step,
            state: None,
            paused: None,
            tracker: None,
            imu: None,
            path_mm: Vec::new(),
            values: Vec::new(),
            result: None,
            diverged: None,
            obs,
            reference,
        };
        // The path's points, for the observation's size (the registered ones come with reset).
        env.path_mm = vec![0.0; 3 * scenario.model.path.points().count()];
        Ok(env)
    }

    /// The observation's names, in order.
    #[getter]
    fn obs_names(&self) -> Vec<String> {
        let n = self.path_mm.len() / 3;
        let mut names: Vec<String> = OBS_NAMES.iter().map(|s| s.to_string()).collect();
        for i in 0..n {
            let p = match i {
                0 => "path_q1".to_string(),
                i if i == n - 1 => "path_q2".to_string(),
                i => format!("path_via{}", i - 1),
            };
            for ax in ["x", "y", "z"] {
                names.push(format!("{p}_{ax}_mm"));
            }
        }
        names
    }

    /// The action's bounds (low, high).
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.bounds();
        (lo.to_vec(), hi.to_vec())
    }

    /// Controller ticks per simulated second.
    #[getter]
    fn control_hz(&self) -> f64 {
        self.model.rates.physics_hz / self.model.rates.servo.0 as f64
    }

    /// Starts the repetition with `seed` and pauses at its first controller tick.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let model = self.model.clone();
        let state = RunState::start(&model, seed).map_err(py_err)?;
        self.path_mm = state
            .plan()
            .path
            .points()
            .flat_map(|p| [p.x * 1e3, p.y * 1e3, p.z * 1e3])
            .collect();
        self.state = Some(state);
        self.paused = None;
        self.tracker = None;
        self.imu = None;
        self.result = None;
        self.diverged = None;
        self.advance(&mut StepSum::new(self.margin_m))
            .map_err(py_err)?;
        self.publish(py)
    }

    /// Sends action `a0, a1, a2` at the paused tick and runs to the next: (reward,
    /// terminated, truncated, mean path error (mm) and closest clearance (mm) of the steps).
    fn step(
        &mut self,
        py: Python<'_>,
        a0: f64,
        a1: f64,
        a2: f64,
    ) -> PyResult<(f64, bool, bool, f64, f64)> {
        if ![a0, a1, a2].iter().all(|x| x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "action = [{a0}, {a1}, {a2}]: must be finite numbers (mm)"
            )));
        }
        let Some((_, law)) = self.paused.take() else {
            return Err(PyRuntimeError::new_err(
                "step() after the episode ended: call reset() first",
            ));
        };
        let cmd = self.commands(&law, [a0, a1, a2]);
        let mut sum = StepSum::new(self.margin_m);
        let model = self.model.clone();
        let opts = self.options();
        let mut acted = match self.state.as_mut() {
            Some(state) => state.act(&model, &opts, &mut sum, Some(cmd)),
            None => Ok(()),
        };
        if acted.is_ok() {
            acted = self.advance(&mut sum);
        }
        let mut terminated = false;
        match acted {
            Ok(()) => {}
            Err(e) if e.code == DIVERGED_CODE => {
                self.diverged = Some(e.message);
                self.state = None;
                self.paused = None;
                terminated = true;
            }
            Err(e) => return Err(py_err(e)),
        }
        let means = sum.means();
        let reward = means.map_or(0.0, |(error, near, _)| -error - self.weight * near);
        terminated |= sum.crossed && self.terminate_on_crossing;
        let done = self.state.as_ref().is_none_or(|s| s.is_done(&model));
        let truncated = !terminated && done;
        if terminated || truncated {
            self.finish().map_err(py_err)?;
        }
        self.publish(py)?;
        let (error, _, clearance) = means.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        Ok((reward, terminated, truncated, error, clearance))
    }

    /// The repetition's result as JSON (`run --json`'s per-repetition object), once the
    /// episode has ended; `None` before, or when it diverged.
    fn result_json(&self) -> Option<String> {
        self.result.clone()
    }

    /// Why the repetition diverged, if it did.
    fn diverged(&self) -> Option<String> {
        self.diverged.clone()
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_class::<Scenario>()?;
    m.add_class::<Env>()?;
    m.add("DivergedError", m.py().get_type::<DivergedError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
