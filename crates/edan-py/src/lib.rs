//! The `edan_wbc` Python module's native part (`edan_wbc._edan`): the EDAN model, recordings decoded
//! in Rust into numpy columns, and scenario runs (with the GIL released). Every input is
//! checked: wrong shapes, dtypes, unknown frames or keys raise `ValueError` with what and
//! where, never a crash.

use edan_hw::GroundTruth;
use edan_model::platform::{Odometry, PlatformParams};
use edan_model::{Data, FrameIndex, Model as RModel, ReferenceFrame, edan};
use edan_runtime::cdr::{self, Fields, Visitor};
use edan_runtime::{EventFrame, LoopStats, RobotState};
use edan_scenario::scenario::{self, LoadedScenario};
use nalgebra::Matrix6xX;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn verr(msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(msg.to_string())
}

/// The EDAN model (or any URDF): arm model with its root at the chair frame C by default.
#[pyclass(module = "edan_wbc")]
struct Model {
    model: RModel,
    data: Data,
    path: String,
}

fn vec_arg(a: &PyReadonlyArray1<f64>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let s = a.as_slice().map_err(|_| verr(format!("{what}: expected a contiguous float64 array")))?;
    if s.len() != n {
        return Err(verr(format!("{what}: expected {n} values, got {}", s.len())));
    }
    if let Some(i) = s.iter().position(|x| !x.is_finite()) {
        return Err(verr(format!("{what}[{i}] = {} is not finite", s[i])));
    }
    Ok(s.to_vec())
}

fn batch_arg<'a>(a: &'a PyReadonlyArray2<f64>, n: usize, what: &str) -> PyResult<(&'a [f64], usize)> {
    let sh = a.shape();
    if sh[1] != n {
        return Err(verr(format!("{what}: expected shape (N, {n}), got ({}, {})", sh[0], sh[1])));
    }
    let s = a.as_slice().map_err(|_| verr(format!("{what}: expected a C-contiguous float64 array")))?;
    if let Some(i) = s.iter().position(|x| !x.is_finite()) {
        return Err(verr(format!("{what}[{}, {}] = {} is not finite", i / n, i % n, s[i])));
    }
    Ok((s, sh[0]))
}

fn reference(s: &str) -> PyResult<ReferenceFrame> {
    match s {
        "local" => Ok(ReferenceFrame::Local),
        "world" => Ok(ReferenceFrame::World),
        "local_world_aligned" => Ok(ReferenceFrame::LocalWorldAligned),
        _ => Err(verr(format!("reference {s:?}: expected 'local', 'world' or 'local_world_aligned'"))),
    }
}

impl Model {
    fn frame(&self, name: &str) -> PyResult<FrameIndex> {
        self.model.frame_id(name).map_err(|_| {
            verr(format!(
                "unknown frame {name:?}; frames: {}",
                self.model.frames.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", ")
            ))
        })
    }
}

fn se3_array(x: &edan_model::Se3) -> Array2<f64> {
    let h = x.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(r, c)| h[r][c])
}

#[pymethods]
impl Model {
    /// Load a URDF (default: the packaged EDAN). `root`: "fixed" (the arm with wheels and
    /// casters locked, root at C — EDAN's control model) or "planar" (the whole body on a
    /// planar root x, y, θ with wheels and casters free).
    #[staticmethod]
    #[pyo3(signature = (path=None, root="fixed"))]
    fn from_urdf(path: Option<PathBuf>, root: &str) -> PyResult<Model> {
        let p = match path {
            Some(p) => p,
            None => edan::default_urdf_path().map_err(|e| PyFileNotFoundError::new_err(e.to_string()))?,
        };
        if !p.exists() {
            return Err(PyFileNotFoundError::new_err(format!("{}: no such file", p.display())));
        }
        let opts = match root {
            "fixed" => edan::arm_options(),
            "planar" => edan::whole_body_options(),
            _ => return Err(verr(format!("root {root:?}: expected 'fixed' or 'planar'"))),
        };
        let model = RModel::from_urdf_file_with(&p, &opts).map_err(|e| verr(format!("{}: {e}", p.display())))?;
        let data = Data::new(&model);
        Ok(Model { model, data, path: p.display().to_string() })
    }

    /// Number of velocity coordinates.
    #[getter]
    fn nv(&self) -> usize {
        self.model.nv()
    }

    /// Joint names (in coordinate order).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints.iter().skip(1).map(|j| j.name.clone()).collect()
    }

    /// Frame names.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frames.iter().map(|f| f.name.clone()).collect()
    }

    /// Joint lower and upper limits, shape (nv, 2).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let j: Vec<_> = self.model.joints.iter().skip(1).collect();
        Array2::from_shape_fn((j.len(), 2), |(r, c)| if c == 0 { j[r].lower } else { j[r].upper }).into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        format!("edan_wbc.Model({:?}, nv={})", self.path, self.model.nv())
    }

    /// Placement of `frame` at `q` in the root frame, a 4×4 homogeneous matrix.
    fn frame_placement<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<f64>, frame: &str) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let q = vec_arg(&q, self.model.nv(), "q")?;
        edan_model::forward_kinematics(&self.model, &mut self.data, &q);
        Ok(se3_array(&edan_model::update_frame_placement(&self.model, &mut self.data, f)).into_pyarray(py))
    }

    /// Placements of `frame` for every row of `Q` (N, nv): shape (N, 4, 4).
    fn frame_placement_batch<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray2<f64>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let f = self.frame(frame)?;
        let n = self.model.nv();
        let (s, rows) = batch_arg(&q, n, "Q")?;
        let mut out = Array3::zeros((rows, 4, 4));
        for r in 0..rows {
            edan_model::forward_kinematics(&self.model, &mut self.data, &s[r * n..(r + 1) * n]);
            let h = edan_model::update_frame_placement(&self.model, &mut self.data, f).to_homogeneous();
            for a in 0..4 {
                for b in 0..4 {
                    out[(r, a, b)] = h[a][b];
                }
            }
        }
        Ok(out.into_pyarray(py))
    }

    /// Jacobian of `frame` at `q`, rows [linear; angular], shape (6, nv).
    #[pyo3(signature = (q, frame, reference="local_world_aligned"))]
    fn frame_jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<f64>,
        frame: &str,
        reference: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let rf = self::reference(reference)?;
        let q = vec_arg(&q, self.model.nv(), "q")?;
        let n = self.model.nv();
        let mut j = Matrix6xX::zeros(n);
        edan_model::forward_kinematics(&self.model, &mut self.data, &q);
        edan_model::compute_frame_jacobian(&self.model, &mut self.data, f, rf, &mut j);
        Ok(Array2::from_shape_fn((6, n), |(r, c)| j[(r, c)]).into_pyarray(py))
    }

    /// Joint-space inertia M(q), shape (nv, nv).
    fn mass_matrix<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = vec_arg(&q, self.model.nv(), "q")?;
        let n = self.model.nv();
        let m = edan_model::crba(&self.model, &mut self.data, &q);
        Ok(Array2::from_shape_fn((n, n), |(r, c)| m[(r, c)]).into_pyarray(py))
    }

    /// M(q) for every row of `Q` (N, nv): shape (N, nv, nv).
    fn mass_matrix_batch<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray2<f64>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.model.nv();
        let (s, rows) = batch_arg(&q, n, "Q")?;
        let mut out = Array3::zeros((rows, n, n));
        for r in 0..rows {
            let m = edan_model::crba(&self.model, &mut self.data, &s[r * n..(r + 1) * n]);
            for a in 0..n {
                for b in 0..n {
                    out[(r, a, b)] = m[(a, b)];
                }
            }
        }
        Ok(out.into_pyarray(py))
    }

    /// Coriolis matrix C(q, v) (Christoffel-consistent: Ṁ = C + Cᵀ), shape (nv, nv).
    fn coriolis<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<f64>,
        v: PyReadonlyArray1<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nv();
        let (q, v) = (vec_arg(&q, n, "q")?, vec_arg(&v, n, "v")?);
        let c = edan_model::coriolis_matrix(&self.model, &mut self.data, &q, &v);
        Ok(Array2::from_shape_fn((n, n), |(r, k)| c[(r, k)]).into_pyarray(py))
    }

    /// Gravity torques g(q), shape (nv,).
    fn gravity<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vec_arg(&q, self.model.nv(), "q")?;
        Ok(Array1::from_iter(edan_model::gravity(&self.model, &mut self.data, &q).iter().copied()).into_pyarray(py))
    }

    /// g(q) for every row of `Q` (N, nv): shape (N, nv).
    fn gravity_batch<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray2<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nv();
        let (s, rows) = batch_arg(&q, n, "Q")?;
        let mut out = Array2::zeros((rows, n));
        for r in 0..rows {
            let g = edan_model::gravity(&self.model, &mut self.data, &s[r * n..(r + 1) * n]);
            for k in 0..n {
                out[(r, k)] = g[k];
            }
        }
        Ok(out.into_pyarray(py))
    }

    /// Inverse dynamics τ = M a + C v + g (RNEA), shape (nv,).
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<f64>,
        v: PyReadonlyArray1<f64>,
        a: PyReadonlyArray1<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nv();
        let (q, v, a) = (vec_arg(&q, n, "q")?, vec_arg(&v, n, "v")?, vec_arg(&a, n, "a")?);
        Ok(Array1::from_iter(edan_model::rnea(&self.model, &mut self.data, &q, &v, &a).iter().copied()).into_pyarray(py))
    }

    /// Platform parameters of Eq. (6): {"wheel_radius", "track"} (m).
    fn platform<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = PlatformParams::from_model(&self.model).map_err(|e| verr(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("wheel_radius", p.wheel_radius)?;
        d.set_item("track", p.track)?;
        Ok(d)
    }

    /// Odometry (Eq. (6), exact arcs) from wheel angle sequences φ1 (right), φ2 (left) in rad
    /// sampled every `dt` s: the pose (x, y, θ) at every sample, shape (N, 3).
    fn odometry<'py>(
        &self,
        py: Python<'py>,
        phi1: PyReadonlyArray1<f64>,
        phi2: PyReadonlyArray1<f64>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = PlatformParams::from_model(&self.model).map_err(|e| verr(e.to_string()))?;
        let (a, b) = (
            phi1.as_slice().map_err(|_| verr("phi1: expected a contiguous float64 array"))?,
            phi2.as_slice().map_err(|_| verr("phi2: expected a contiguous float64 array"))?,
        );
        if a.len() != b.len() {
            return Err(verr(format!("phi1 has {} samples, phi2 {}", a.len(), b.len())));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(verr(format!("dt = {dt}: expected a positive step")));
        }
        let mut odo = Odometry::new(p, [0.0; 3], [0.0; 2]);
        let mut out = Array2::zeros((a.len(), 3));
        for i in 0..a.len() {
            odo.update(a[i], b[i], dt);
            let xi = odo.xi();
            for k in 0..3 {
                out[(i, k)] = xi[k];
            }
        }
        Ok(out.into_pyarray(py))
    }
}

/// Columns of one channel while decoding.
#[derive(Default)]
struct Columns {
    names: Vec<(String, usize, bool)>, // name, width, float
    f: Vec<Vec<f64>>,
    u: Vec<Vec<u64>>,
}

struct Push<'a>(&'a mut Columns, usize);
impl Push<'_> {
    fn f(&mut self, xs: &[f64]) {
        self.0.f[self.1].extend_from_slice(xs);
        self.1 += 1;
    }
    fn u(&mut self, xs: impl Iterator<Item = u64>) {
        self.0.u[self.1].extend(xs);
        self.1 += 1;
    }
}
impl Visitor for Push<'_> {
    fn u8(&mut self, _: &str, x: &mut u8) {
        self.u(std::iter::once(*x as u64))
    }
    fn u32(&mut self, _: &str, x: &mut u32) {
        self.u(std::iter::once(*x as u64))
    }
    fn u64(&mut self, _: &str, x: &mut u64) {
        self.u(std::iter::once(*x))
    }
    fn f64(&mut self, _: &str, x: &mut f64) {
        self.f(&[*x])
    }
    fn f64s(&mut self, _: &str, x: &mut [f64]) {
        self.f(x)
    }
    fn u32s(&mut self, _: &str, x: &mut [u32]) {
        self.u(x.iter().map(|v| *v as u64))
    }
    fn u8s(&mut self, _: &str, x: &mut [u8]) {
        self.u(x.iter().map(|v| *v as u64))
    }
}

fn columns_of<T: Fields>(msgs: &[T]) -> Columns {
    let names = cdr::columns::<T>();
    let mut c = Columns { f: vec![Vec::new(); names.len()], u: vec![Vec::new(); names.len()], names };
    for m in msgs {
        let mut m = *m;
        m.visit(&mut Push(&mut c, 0));
    }
    c
}

fn columns_dict<'py>(py: Python<'py>, mut c: Columns, rows: usize) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (i, (name, w, float)) in c.names.iter().enumerate() {
        if *float {
            let v = std::mem::take(&mut c.f[i]);
            if *w == 1 {
                d.set_item(name, Array1::from(v).into_pyarray(py))?;
            } else {
                d.set_item(name, Array2::from_shape_vec((rows, *w), v).map_err(|e| verr(e.to_string()))?.into_pyarray(py))?;
            }
        } else {
            let v: Vec<i64> = c.u[i].iter().map(|x| *x as i64).collect();
            if *w == 1 {
                d.set_item(name, Array1::from(v).into_pyarray(py))?;
            } else {
                d.set_item(name, Array2::from_shape_vec((rows, *w), v).map_err(|e| verr(e.to_string()))?.into_pyarray(py))?;
            }
        }
    }
    Ok(d)
}

/// Decode a recording: returns (channels, metadata, truncated) where channels maps each
/// topic to a dict of numpy columns (one row per message; array fields as 2-D columns).
#[pyfunction]
fn _read_log<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Option<String>)> {
    if !path.exists() {
        return Err(PyFileNotFoundError::new_err(format!("{}: no such file", path.display())));
    }
    let rec = py.detach(|| edan_runtime::replay::read(&path)).map_err(verr)?;
    let ch = PyDict::new(py);
    macro_rules! put {
        ($topic:expr, $v:expr) => {
            if !$v.is_empty() {
                let n = $v.len();
                ch.set_item($topic, columns_dict(py, columns_of(&$v), n)?)?;
            }
        };
    }
    put!("/sensor", rec.sensor);
    put!("/input", rec.input);
    put!("/command", rec.command);
    put!("/state", rec.state);
    put!("/ground_truth", rec.truth);
    put!("/loop", rec.stats);
    let ev: Vec<EventFrame> = rec.events.values().copied().collect();
    put!("/events", ev);
    let meta = PyDict::new(py);
    let i = &rec.info;
    for (k, v) in [
        ("clock", &i.clock),
        ("config_toml", &i.config_toml),
        ("scene_toml", &i.scene_toml),
        ("scene_path", &i.scene_path),
        ("scenario_toml", &i.scenario_toml),
        ("backend", &i.backend),
    ] {
        meta.set_item(k, v)?;
    }
    meta.set_item("seed", i.seed)?;
    meta.set_item("finished", rec.finished)?;
    Ok((ch, meta, rec.truncated))
}

/// The recorded channels' field names and widths: {topic: [(field, width), ...]}.
#[pyfunction]
fn channel_fields(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    fn pairs(c: Vec<(String, usize, bool)>) -> Vec<(String, usize)> {
        c.into_iter().map(|(n, w, _)| (n, w)).collect()
    }
    let d = PyDict::new(py);
    d.set_item("/sensor", pairs(cdr::columns::<edan_hw::SensorFrame>()))?;
    d.set_item("/input", pairs(cdr::columns::<edan_hw::InputFrame>()))?;
    d.set_item("/command", pairs(cdr::columns::<edan_hw::CommandFrame>()))?;
    d.set_item("/state", pairs(cdr::columns::<RobotState>()))?;
    d.set_item("/ground_truth", pairs(cdr::columns::<GroundTruth>()))?;
    d.set_item("/loop", pairs(cdr::columns::<LoopStats>()))?;
    d.set_item("/events", pairs(cdr::columns::<EventFrame>()))?;
    Ok(d)
}

/// Set a dotted key in TOML text; the key must exist.
fn set_key(text: &str, key: &str, value: toml::Value, file: &str) -> PyResult<String> {
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| verr(format!("{file}: {e}")))?;
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = &mut doc;
    for (i, p) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            let old = t.get(*p).ok_or_else(|| verr(format!("override {key:?}: no key `{p}` in {file}")))?;
            if old.is_table() {
                return Err(verr(format!("override {key:?}: `{p}` is a table, not a value")));
            }
            t.insert(p.to_string(), value);
            break;
        }
        t = t
            .get_mut(*p)
            .and_then(|v| v.as_table_mut())
            .ok_or_else(|| verr(format!("override {key:?}: no table `{}` in {file}", parts[..=i].join("."))))?;
    }
    toml::to_string(&doc).map_err(verr)
}

fn py_to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if let Ok(b) = v.extract::<bool>() {
        return Ok(toml::Value::Boolean(b));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(l) = v.extract::<Vec<f64>>() {
        return Ok(toml::Value::Array(l.into_iter().map(toml::Value::Float).collect()));
    }
    Err(verr(format!("override {key:?}: value must be a bool, number, string or list of numbers")))
}

/// Run a scenario (a file, or a packaged scenario's name: `"door"`) in this process (the GIL released): returns a dict with `metrics`,
/// `checks`, `passed`, `seed`, `ticks`, `record` (path or None), `wall_secs`, `variation`.
/// `overrides` sets keys by dotted name: configuration keys (`control.boundaries.k_wb`,
/// `daemon.deadman_ms`), `scenario.duration`, or the scene's (`scene.door.closer_torque`,
/// `scene.tyres.friction`, `scene.user.stature_m`: the world and the plant; a key the scene
/// may have and the file omits is added); an unknown key raises ValueError. `variation`
/// `(index, sweep_seed)` runs variation `index` of `edan sweep --seed sweep_seed` (with
/// `closer_share`), the same run as `edan sweep --only index` (its seed unless `seed` is
/// given); it applies after the scene's overrides (and sets what it varies). `ros2=True`
/// writes the recording in ROS 2 form (`edan sim run --ros2`: rosbag2's MCAP profile, every
/// channel CDR).
#[pyfunction]
#[pyo3(signature = (path, seed=None, overrides=None, record=None, variation=None, closer_share=0.5, ros2=false))]
fn run_scenario<'py>(
    py: Python<'py>,
    path: PathBuf,
    seed: Option<u64>,
    overrides: Option<&Bound<'py, PyDict>>,
    record: Option<PathBuf>,
    variation: Option<(u32, u64)>,
    closer_share: f64,
    ros2: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let path =
        edan_model::assets::find(edan_model::assets::Kind::Scenario, &path).map_err(|e| PyFileNotFoundError::new_err(e.to_string()))?;
    let mut sc = LoadedScenario::load(&path).map_err(verr)?;
    let mut scene_over = Vec::new();
    if let Some(o) = overrides {
        let mut cfg_text = sc.config.text.clone();
        let mut sc_text = sc.text.clone();
        for (k, v) in o.iter() {
            let key: String = k.extract().map_err(|_| verr("override keys must be strings"))?;
            let val = py_to_toml(&v, &key)?;
            if let Some(rest) = key.strip_prefix("scenario.") {
                sc_text = set_key(&sc_text, rest, val, &path.display().to_string())?;
            } else if key.starts_with("control.") || key.starts_with("daemon.") || key.starts_with("hardware.") {
                cfg_text = set_key(&cfg_text, &key, val, "the configuration")?;
            } else if let Some(rest) = key.strip_prefix("scene.") {
                scene_over.push((key.clone(), rest.to_string(), val));
            } else {
                return Err(verr(format!("override {key:?}: keys start with control., daemon., hardware., scene. or scenario.")));
            }
        }
        let (dir, cfg_path, tasks) = (sc.config.dir.clone(), sc.config.path.clone(), sc.config.task_texts.clone());
        sc = LoadedScenario::parse(&sc_text, &path).map_err(verr)?;
        sc.config = edan_runtime::EdanConfig::parse(&cfg_text, "the configuration with overrides").map_err(verr)?;
        sc.config.dir = dir;
        sc.config.path = cfg_path;
        sc.config.set_tasks(tasks, "the configuration with overrides").map_err(verr)?;
    }
    // The scene's own overrides (on its text: a key no scene has is refused by its parser),
    // then a sweep's variation (the rigid move of the door and walls, noise, friction, closer).
    if !scene_over.is_empty() {
        let name = sc.scene_path.display().to_string();
        let mut table: toml::Table = toml::from_str(&sc.scene_text).map_err(|e| verr(format!("{name}: {e}")))?;
        for (key, rest, val) in scene_over {
            set_scene_key(&mut table, &rest, val).map_err(|what| verr(format!("override {key:?}: {what}")))?;
        }
        let text = toml::to_string(&table).map_err(verr)?;
        let dir = sc.scene.dir.clone();
        sc.scene = edan_sim::scene::Scene::parse(&text, &format!("{name} with overrides")).map_err(verr)?;
        sc.scene.dir = dir;
        sc.scene_text = text;
    }
    let mut run_seed = seed;
    let drawn = match variation {
        Some((index, sweep_seed)) => {
            if !(0.0..=1.0).contains(&closer_share) {
                return Err(verr(format!("closer_share = {closer_share}: expected a share from 0 to 1")));
            }
            let ranges = edan_scenario::sweep::Ranges { closer_share, ..Default::default() };
            let v = edan_scenario::sweep::Variation::draw(index, sweep_seed, &ranges);
            v.apply(&mut sc.scene).map_err(verr)?;
            run_seed = run_seed.or(Some(v.seed));
            Some(v)
        }
        None => None,
    };
    let format = if ros2 { edan_runtime::record::Format::Ros2 } else { edan_runtime::record::Format::Edan };
    let output = scenario::RunOutput { record: record.clone(), format, ..Default::default() };
    let out = py
        .detach(|| scenario::run_observed(&sc, run_seed, output, &scenario::SimLocation::InProcess, &mut |_| {}, &mut |_, _| {}))
        .map_err(verr)?;
    let d = PyDict::new(py);
    let metrics = PyDict::new(py);
    for (k, v) in &out.metrics {
        metrics.set_item(k, *v)?;
    }
    d.set_item("metrics", metrics)?;
    let checks: Vec<BTreeMap<&str, Py<PyAny>>> = out
        .checks
        .iter()
        .map(|c| {
            let mut m = BTreeMap::new();
            m.insert("metric", c.metric.clone().into_pyobject(py).unwrap().into_any().unbind());
            m.insert("value", c.value.into_pyobject(py).unwrap().into_any().unbind());
            m.insert("min", c.min.into_pyobject(py).unwrap().into_any().unbind());
            m.insert("max", c.max.into_pyobject(py).unwrap().into_any().unbind());
            m.insert("passed", pyo3::types::PyBool::new(py, c.passed).to_owned().into_any().unbind());
            m
        })
        .collect();
    d.set_item("checks", checks)?;
    d.set_item("passed", out.passed)?;
    d.set_item("seed", out.seed)?;
    d.set_item("ticks", out.ticks)?;
    d.set_item("scenario", out.name)?;
    d.set_item("record", out.record.map(|r| r.path.display().to_string()))?;
    d.set_item("wall_secs", out.wall_secs)?;
    match drawn {
        Some(v) => {
            let vd = PyDict::new(py);
            vd.set_item("index", v.index)?;
            vd.set_item("seed", v.seed)?;
            vd.set_item("shift", v.shift.to_vec())?;
            vd.set_item("yaw_rad", v.yaw)?;
            vd.set_item("noise_at_1m", v.noise_at_1m)?;
            vd.set_item("hinge_friction", v.hinge_friction)?;
            vd.set_item("closer_torque", v.closer_torque)?;
            vd.set_item("width", v.width)?;
            vd.set_item("handle_height", v.handle_height)?;
            d.set_item("variation", vd)?;
        }
        None => d.set_item("variation", py.None())?,
    }
    Ok(d)
}

/// Set `key` (dotted) in a scene table, creating the tables on its way: the scene's parser
/// then refuses a key no scene has, naming it.
fn set_scene_key(t: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = t;
    for (i, p) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            if t.get(*p).is_some_and(|v| v.is_table()) {
                return Err(format!("`{p}` is a table, not a value"));
            }
            t.insert(p.to_string(), value);
            return Ok(());
        }
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{}` is a value, not a table", parts[..=i].join(".")))?;
    }
    Ok(())
}

/// The native module.
#[pymodule]
fn _edan(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(_read_log, m)?)?;
    m.add_function(wrap_pyfunction!(channel_fields, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    // The packaged assets travel in the module (edan_model::assets): the model and the packaged
    // scenarios load with no checkout present.
    edan_model::assets::embed(edan_assets::tree());
    // None when the packaged assets cannot be unpacked; Model.from_urdf() then says why.
    m.add("default_urdf", edan::default_urdf_path().ok().map(|p| p.display().to_string()))?;
    Ok(())
}
