//! `rowpilot._rowpilot`: the native module behind the `rowpilot` Python package (pyo3, abi3).
//!
//! Python is for analysis, never in the control loop: every function here calls the same Rust code the
//! binaries run (the detector of `rowpilot detect`, the run configuration of `rowpilot sim`, the experiments of
//! `rowpilot experiment`, the MCAP reader of `rowpilot log info`), releases the GIL around the Rust work and
//! turns every failure into one exception hierarchy rooted at `rowpilot.RowpilotError`. The Python layer
//! (`python/rowpilot/`) adds pandas DataFrames, plotting helpers and the Ray sweep.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use rowpilot_cli::config::SystemConfig;
use rowpilot_cli::detect::Detector;
use rowpilot_cli::simrun::{SimArgs, run_config};
use rowpilot_config::Validate;
use rowpilot_core::{Line2, Pose2};
use rowpilot_vision::histogram::HsHistogram;
use rowpilot_vision::{Detection, GrayImage, GrayView, RgbView};
use std::path::PathBuf;

create_exception!(
    _rowpilot,
    RowpilotError,
    PyException,
    "Base class of every rowpilot error."
);
create_exception!(
    _rowpilot,
    ImageError,
    RowpilotError,
    "An image array of the wrong type, shape or layout."
);
create_exception!(
    _rowpilot,
    ConfigError,
    RowpilotError,
    "A configuration value or parameter that is not acceptable."
);
create_exception!(
    _rowpilot,
    SimError,
    RowpilotError,
    "A simulation that could not start."
);
create_exception!(
    _rowpilot,
    LogError,
    RowpilotError,
    "A recording that cannot be read."
);

/// Borrows an H×W×3 uint8 C-contiguous array.
fn rgb_array<'py>(image: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArray3<'py, u8>> {
    let arr: PyReadonlyArray3<'py, u8> = image.extract().map_err(|_| {
        ImageError::new_err(
            "expected a numpy array of shape (H, W, 3) and dtype uint8 (RGB); convert with \
             numpy.asarray(img, dtype=numpy.uint8)",
        )
    })?;
    let shape = arr.shape();
    if shape[2] != 3 {
        return Err(ImageError::new_err(format!(
            "expected 3 channels (RGB), got shape {shape:?}"
        )));
    }
    if !arr.is_c_contiguous() {
        return Err(ImageError::new_err(
            "the array is not C-contiguous (a slice or a transpose?); use numpy.ascontiguousarray(img)",
        ));
    }
    Ok(arr)
}

/// The detector of `rowpilot detect` for `method` with TOML `config` text.
fn detector(method: &str, config: Option<&str>) -> PyResult<Detector> {
    let origin = std::path::Path::new("<config argument>");
    Detector::new(method, config.map(|t| (t, origin))).map_err(|e| {
        if e.starts_with("method ") {
            ConfigError::new_err(format!("{e:?}"))
        } else {
            ConfigError::new_err(e)
        }
    })
}

/// The RGB view of a borrowed H×W×3 array.
fn rgb_view<'a>(arr: &'a PyReadonlyArray3<'_, u8>) -> PyResult<RgbView<'a>> {
    let shape = arr.shape();
    let data = arr
        .as_slice()
        .map_err(|e| ImageError::new_err(e.to_string()))?;
    RgbView::packed(data, shape[1], shape[0]).map_err(|e| ImageError::new_err(e.to_string()))
}

fn detection_dict<'py>(py: Python<'py>, d: &Detection, ms: f64) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let rows: Vec<[f64; 4]> = d.rows.iter().map(|s| s.to_array()).collect();
    out.set_item("rows", rows)?;
    out.set_item("center", d.center.map(|s| s.to_array()))?;
    out.set_item("quality", d.quality)?;
    out.set_item("vanishing_point", d.vanishing_point)?;
    out.set_item("evidence", d.evidence.map(|e| e.name()))?;
    out.set_item("comb", d.comb)?;
    out.set_item("cover", d.cover)?;
    out.set_item("structure", d.structure)?;
    out.set_item("time_ms", ms)?;
    Ok(out)
}

/// Detect crop rows in an RGB image: the result of `rowpilot detect` for the same pixels.
/// `rownet`: weight files of the learned evidence instead of the embedded nets (`rowpilot detect --rownet`).
#[pyfunction]
#[pyo3(signature = (image, method = "ours", config = None, rownet = None))]
fn detect<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    method: &str,
    config: Option<&str>,
    rownet: Option<Vec<std::path::PathBuf>>,
) -> PyResult<Bound<'py, PyDict>> {
    let arr = rgb_array(image)?;
    let img = rgb_view(&arr)?;
    let mut det = detector(method, config)?;
    if let Some(files) = rownet.filter(|f| !f.is_empty()) {
        det.set_rownet(&files).map_err(ConfigError::new_err)?;
    }
    let (d, ms) = py.detach(|| {
        let t0 = std::time::Instant::now();
        let d = det.detect(img);
        (d, t0.elapsed().as_secs_f64() * 1e3)
    });
    detection_dict(py, &d, ms)
}

/// A hue–saturation reference histogram (thesis 2.5, 5.4).
#[pyclass(module = "rowpilot._rowpilot", name = "Histogram")]
struct PyHistogram {
    inner: HsHistogram,
}

#[pymethods]
impl PyHistogram {
    /// Build from the pixels of `image` where `mask` (H×W uint8) is non-zero.
    #[staticmethod]
    #[pyo3(signature = (image, mask, h_bins = 30, s_bins = 32))]
    fn from_mask<'py>(
        image: &Bound<'py, PyAny>,
        mask: &Bound<'py, PyAny>,
        h_bins: usize,
        s_bins: usize,
    ) -> PyResult<Self> {
        let arr = rgb_array(image)?;
        let m: PyReadonlyArray2<'py, u8> = mask
            .extract()
            .map_err(|_| ImageError::new_err("mask: expected an (H, W) uint8 array"))?;
        let ms = m.shape().to_vec();
        let md = m.as_slice().map_err(|_| {
            ImageError::new_err("mask: not C-contiguous; use numpy.ascontiguousarray(mask)")
        })?;
        let mv = GrayView::new(md, ms[1], ms[0], ms[1])
            .map_err(|e| ImageError::new_err(e.to_string()))?;
        let inner = HsHistogram::from_masked(rgb_view(&arr)?, mv, h_bins, s_bins)
            .map_err(|e| ImageError::new_err(e.to_string()))?;
        Ok(PyHistogram { inner })
    }

    /// Parse the versioned text format (`rowpilot hist` output).
    #[staticmethod]
    fn from_text(text: &str) -> PyResult<Self> {
        let inner =
            HsHistogram::from_text(text).map_err(|e| ConfigError::new_err(e.to_string()))?;
        Ok(PyHistogram { inner })
    }

    /// The versioned text format.
    fn to_text(&self) -> String {
        self.inner.to_text()
    }

    /// (hue bins, saturation bins).
    #[getter]
    fn bins(&self) -> (usize, usize) {
        self.inner.bins()
    }

    /// The normalised value for an 8-bit hue (0–179) and saturation (0–255).
    fn value(&self, h: u8, s: u8) -> f32 {
        self.inner.value(h, s)
    }

    /// Backprojection of `image` (H×W uint8 probability image, 255 = most likely plant).
    fn backproject<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let arr = rgb_array(image)?;
        let (h, w) = (arr.shape()[0], arr.shape()[1]);
        let img = rgb_view(&arr)?;
        let mut out = GrayImage::default();
        py.detach(|| self.inner.backproject(img, &mut out));
        let a = PyArray1::from_vec(py, out.data).reshape([h, w])?;
        Ok(a.into_any())
    }

    fn __repr__(&self) -> String {
        let (h, s) = self.inner.bins();
        format!("Histogram(h_bins={h}, s_bins={s})")
    }
}

fn set_param(cfg: &mut SystemConfig, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    let f = || -> PyResult<f64> {
        v.extract::<f64>()
            .map_err(|_| ConfigError::new_err(format!("parameter {key}: expected a number")))
    };
    let diag = || -> PyResult<[f64; 4]> {
        v.extract::<[f64; 4]>()
            .map_err(|_| ConfigError::new_err(format!("parameter {key}: expected 4 numbers")))
    };
    match key {
        "k1" => cfg.nav.row.k1 = f()?,
        "k2" => cfg.nav.row.k2 = f()?,
        "k3" => cfg.nav.row.k3 = f()?,
        "speed_mps" => cfg.nav.speed_mps = f()?,
        "q_diag" => cfg.filter.q_diag = diag()?,
        "r_diag" => cfg.filter.r_diag = diag()?,
        "gate" => {
            cfg.filter.gate.enabled = v
                .extract::<bool>()
                .map_err(|_| ConfigError::new_err("parameter gate: expected a bool"))?
        }
        other => {
            return Err(ConfigError::new_err(format!(
                "unknown parameter {other:?} (known: k1, k2, k3, speed_mps, q_diag, r_diag, gate)"
            )));
        }
    }
    Ok(())
}

/// Run the whole system on a simulated field, exactly as `rowpilot sim` does. Returns the summary (the JSON
/// text of `summary.json`) and the 10 Hz trajectory as a dict of numpy arrays.
#[pyfunction]
#[pyo3(signature = (robot = "dogmatix".to_string(), field = "carrot".to_string(), seed = 1, speed = None,
    max_sim_s = 1800.0, rows_unknown = false, record = None, params = None))]
#[allow(clippy::too_many_arguments)]
fn run_sim<'py>(
    py: Python<'py>,
    robot: String,
    field: String,
    seed: u64,
    speed: Option<f64>,
    max_sim_s: f64,
    rows_unknown: bool,
    record: Option<PathBuf>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<(String, Bound<'py, PyDict>)> {
    let mut cfg = SystemConfig::load(None).map_err(|e| ConfigError::new_err(e.to_string()))?;
    if let Some(p) = params {
        for (k, v) in p.iter() {
            let key: String = k
                .extract()
                .map_err(|_| ConfigError::new_err("parameter names must be strings"))?;
            set_param(&mut cfg, &key, &v)?;
        }
        cfg.validate()
            .map_err(|(k, r)| ConfigError::new_err(format!("{k}: {r}")))?;
    }
    let args = SimArgs {
        robot,
        field,
        seed,
        speed,
        out: None,
        no_record: record.is_none(),
        rows_unknown,
        max_sim_s,
        quiet: true,
        record_all_images: false,
    };
    let mut config = run_config(&args, &cfg).map_err(|e| SimError::new_err(e.to_string()))?;
    config.record = record;
    let report = py
        .detach(|| rowpilot_nodes::run::run(&config, &mut |_, _| {}, &|| false))
        .map_err(|e| SimError::new_err(e.to_string()))?;
    let summary =
        serde_json::to_string_pretty(&report).map_err(|e| SimError::new_err(e.to_string()))?;
    let s = &report.samples;
    let traj = PyDict::new(py);
    let col =
        |f: &dyn Fn(&rowpilot_nodes::run::Sample) -> f64| s.iter().map(f).collect::<Vec<f64>>();
    traj.set_item("t_s", PyArray1::from_vec(py, col(&|x| x.t_s)))?;
    traj.set_item("x_m", PyArray1::from_vec(py, col(&|x| x.x_m)))?;
    traj.set_item("y_m", PyArray1::from_vec(py, col(&|x| x.y_m)))?;
    traj.set_item("yaw_rad", PyArray1::from_vec(py, col(&|x| x.yaw_rad)))?;
    traj.set_item(
        "state",
        PyArray1::from_vec(py, s.iter().map(|x| x.state).collect::<Vec<u32>>()),
    )?;
    traj.set_item("lateral_m", PyArray1::from_vec(py, col(&|x| x.lateral_m)))?;
    Ok((summary, traj))
}

/// Run one of the thesis's experiments (`rowpilot experiment NAME --out DIR [--quick]`).
#[pyfunction]
#[pyo3(signature = (name, out, quick = true))]
fn run_experiment(py: Python<'_>, name: String, out: PathBuf, quick: bool) -> PyResult<()> {
    let a = rowpilot_cli::experiment::ExperimentArgs { name, out, quick };
    py.detach(|| rowpilot_cli::experiment::run(&a))
        .map_err(SimError::new_err)
}

/// Every message of an MCAP recording (of `topic` only, when given): a list of
/// (topic, schema, encoding, log_time_ns, data bytes), and why reading stopped early (None if complete).
#[pyfunction]
#[pyo3(signature = (path, topic = None))]
fn read_mcap<'py>(
    py: Python<'py>,
    path: PathBuf,
    topic: Option<String>,
) -> PyResult<(Bound<'py, PyList>, Option<String>)> {
    let mut msgs = Vec::new();
    let truncated = py
        .detach(|| rowpilot_log::read_messages(&path, topic.as_deref(), |m| msgs.push(m)))
        .map_err(|e| LogError::new_err(e.to_string()))?;
    let list = PyList::empty(py);
    for m in msgs {
        list.append((
            m.topic,
            m.schema,
            m.encoding,
            m.log_time_ns,
            PyBytes::new(py, &m.data),
        ))?;
    }
    Ok((list, truncated))
}

/// What `rowpilot log info` shows, as a dict.
#[pyfunction]
fn mcap_info<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let info = py
        .detach(|| rowpilot_log::read_info(&path))
        .map_err(|e| LogError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("file", info.file.display().to_string())?;
    d.set_item("bytes", info.bytes)?;
    d.set_item("messages", info.messages)?;
    d.set_item("duration_s", info.duration_s())?;
    d.set_item("truncated", info.truncated.clone())?;
    let ch = PyList::empty(py);
    for c in &info.channels {
        let e = PyDict::new(py);
        e.set_item("topic", &c.topic)?;
        e.set_item("schema", &c.schema)?;
        e.set_item("encoding", &c.encoding)?;
        e.set_item("count", c.count)?;
        ch.append(e)?;
    }
    d.set_item("channels", ch)?;
    Ok(d)
}

/// The row Kalman filter (thesis 3.4) for offline experiments.
#[pyclass(module = "rowpilot._rowpilot", name = "RowFilter")]
struct PyRowFilter {
    inner: rowpilot_estimation::RowFilter,
}

#[pymethods]
impl PyRowFilter {
    /// A filter with the default Q, R (thesis 6.4) or the given diagonals; `gate` enables the χ² gate.
    #[new]
    #[pyo3(signature = (q_diag = None, r_diag = None, gate = true))]
    fn new(q_diag: Option<[f64; 4]>, r_diag: Option<[f64; 4]>, gate: bool) -> PyResult<Self> {
        let mut c = rowpilot_estimation::RowFilterConfig::default();
        if let Some(q) = q_diag {
            c.q_diag = q;
        }
        if let Some(r) = r_diag {
            c.r_diag = r;
        }
        c.gate.enabled = gate;
        c.validate().map_err(ConfigError::new_err)?;
        Ok(PyRowFilter {
            inner: rowpilot_estimation::RowFilter::new(c),
        })
    }

    /// Fold in a measured row (x, y, yaw) seen from the robot at `anchor` (x, y); returns the outcome name
    /// and the innovations.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        row: (f64, f64, f64),
        anchor: (f64, f64),
    ) -> PyResult<Bound<'py, PyDict>> {
        let u = self.inner.step(
            &Line2::new(row.0, row.1, row.2),
            nalgebra::Point2::new(anchor.0, anchor.1),
        );
        let d = PyDict::new(py);
        d.set_item("outcome", format!("{:?}", u.outcome).to_lowercase())?;
        d.set_item("accepted", u.outcome.accepted())?;
        d.set_item("lateral_innovation_m", u.lateral_innovation_m)?;
        d.set_item("angle_innovation_rad", u.angle_innovation_rad)?;
        d.set_item("nis", u.nis)?;
        Ok(d)
    }

    /// The filtered row (x, y, yaw), or None before the first measurement.
    #[getter]
    fn estimate(&self) -> Option<(f64, f64, f64)> {
        self.inner.estimate().map(|l| (l.point.x, l.point.y, l.yaw))
    }

    /// Forget the state.
    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// The tanh row controller (thesis eq. 3.11).
#[pyclass(module = "rowpilot._rowpilot", name = "RowController")]
struct PyRowController {
    inner: rowpilot_control::RowController,
}

#[pymethods]
impl PyRowController {
    /// Gains k1, k2, k3 (defaults: the thesis's 2.0, 0.26, 5.0).
    #[new]
    #[pyo3(signature = (k1 = 2.0, k2 = 0.26, k3 = 5.0))]
    fn new(k1: f64, k2: f64, k3: f64) -> PyResult<Self> {
        let inner = rowpilot_control::RowController {
            k1,
            k2,
            k3,
            ..Default::default()
        };
        inner.validate().map_err(ConfigError::new_err)?;
        Ok(PyRowController { inner })
    }

    /// ω_r (rad/s) for distance d (m), angle θ (rad) and forward speed u (m/s).
    fn omega(&self, d_m: f64, theta_rad: f64, u_mps: f64) -> f64 {
        self.inner.omega(d_m, theta_rad, u_mps)
    }

    /// The largest approach angle asin(k2) (rad).
    #[getter]
    fn approach_angle(&self) -> f64 {
        self.inner.approach_angle()
    }

    /// The controller on the kinematic model from `start` (x, y, yaw) to the row `row` (x, y, yaw): an
    /// (N, 5) array of x, y, yaw, d, θ.
    #[pyo3(signature = (start, row, u = 0.3, seconds = 60.0, dt = 0.01))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        start: (f64, f64, f64),
        row: (f64, f64, f64),
        u: f64,
        seconds: f64,
        dt: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        if !(dt > 0.0 && seconds >= 0.0 && seconds / dt < 1e8) {
            return Err(ConfigError::new_err(
                "need dt > 0 and 0 <= seconds/dt < 1e8",
            ));
        }
        let c = self.inner;
        let v = py.detach(|| {
            rowpilot_control::row::simulate_kinematic(
                &c,
                Pose2::new(start.0, start.1, start.2),
                &Line2::new(row.0, row.1, row.2),
                u,
                seconds,
                dt,
            )
        });
        let n = v.len();
        let flat: Vec<f64> = v
            .iter()
            .flat_map(|(p, d, t)| [p.x, p.y, p.yaw, *d, *t])
            .collect();
        Ok(PyArray1::from_vec(py, flat).reshape([n, 5])?.into_any())
    }
}

#[pymodule]
fn _rowpilot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RowpilotError", py.get_type::<RowpilotError>())?;
    m.add("ImageError", py.get_type::<ImageError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("SimError", py.get_type::<SimError>())?;
    m.add("LogError", py.get_type::<LogError>())?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(run_sim, m)?)?;
    m.add_function(wrap_pyfunction!(run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(read_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(mcap_info, m)?)?;
    m.add_class::<PyHistogram>()?;
    m.add_class::<PyRowFilter>()?;
    m.add_class::<PyRowController>()?;
    Ok(())
}
