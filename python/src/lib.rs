//! `murk._murk`: the Rust half of the Python package (`python/murk/`).
//! Loading, rendering, `info` and `convert` call the functions the CLI
//! calls (`murk::load`, `murk::render::frame`, `murk::app::info::collect`,
//! `murk::app::convert::convert`), so a script and `murk render` give the
//! same pixels and the same file bytes. The Python wrapper adds what is
//! Python's own: stages in memory, paths, warnings, JSON.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use numpy::ndarray::Array3;
use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use murk::app::frame::{CacheSummary, FrameOptions};
use murk::error::Error;
use murk::film::{aov_values, Aov, Film, LIT_AOVS};
use murk::output::exr::flat::ExrMetadata;
use murk::render::{RenderSettings, RenderStats};

create_exception!(
    _murk,
    MurkError,
    PyException,
    "An error murk reports: the one-line message the CLI prints after `murk: error:`."
);

/// How often the calling thread wakes during a render to report progress
/// and look for signals (Ctrl-C).
const POLL: Duration = Duration::from_millis(100);

fn murk_err(e: Error) -> PyErr {
    MurkError::new_err(murk::error::one_line(&e.to_string()))
}

fn panic_err(p: String) -> PyErr {
    MurkError::new_err(format!(
        "internal error (a bug; please report it with the input): {}",
        murk::error::one_line(&p)
    ))
}

/// `f` with a panic (a bug, or a dependency's) turned into `MurkError`.
fn guarded<T>(f: impl FnOnce() -> murk::error::Result<T>) -> PyResult<T> {
    match murk::error::catch_panic(f) {
        Ok(r) => r.map_err(murk_err),
        Err(p) => Err(panic_err(p)),
    }
}

/// A loaded scene: the IR `murk render` would draw.
#[pyclass(module = "murk._murk", name = "Scene", frozen)]
struct PyScene {
    scene: murk::scene::Scene,
    path: PathBuf,
}

#[pymethods]
impl PyScene {
    /// The file the scene was loaded from.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }
    #[getter]
    fn width(&self) -> u32 {
        self.scene.film.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.scene.film.height
    }
    /// The scene's samples per pixel (`film.spp`).
    #[getter]
    fn spp(&self) -> u32 {
        self.scene.film.spp
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.scene.film.seed
    }
    /// What the importer warned about (the lines `murk render` prints).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.scene.warnings.clone()
    }
    /// What the importer chose on the user's behalf.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.scene.notes.clone()
    }
    fn __repr__(&self) -> String {
        format!(
            "murk.Scene({:?}, {}x{}, {} spp)",
            self.path.display().to_string(),
            self.scene.film.width,
            self.scene.film.height,
            self.scene.film.spp
        )
    }
}

#[pyfunction]
#[pyo3(signature = (path, frame=None, camera=None, asset_roots=Vec::new(), shutter=None))]
fn load(
    py: Python<'_>,
    path: PathBuf,
    frame: Option<f64>,
    camera: Option<String>,
    asset_roots: Vec<PathBuf>,
    shutter: Option<[f32; 2]>,
) -> PyResult<PyScene> {
    let o = murk::app::load::LoadOptions {
        frame,
        camera,
        asset_roots,
        shutter,
        ..Default::default()
    };
    let scene = py.detach(|| {
        guarded(|| {
            let mut scene = murk::app::load::load(&path, &o)?;
            // As `--shutter`: the stage's samples are read over it (above)
            // and the camera opens for it.
            if let Some(sh) = shutter {
                murk::scene::motion::validate_shutter(sh, scene.camera.fps).map_err(
                    |e| match e {
                        Error::Setting { message, .. } => Error::setting("shutter", message),
                        other => other,
                    },
                )?;
                scene.camera.shutter = sh;
            }
            Ok(scene)
        })
    })?;
    Ok(PyScene { scene, path })
}

/// A rendered frame: its AOVs as arrays, its counters, and its EXR.
#[pyclass(module = "murk._murk", name = "Result")]
struct PyRender {
    film: Film,
    meta: ExrMetadata,
    stats: RenderStats,
    seconds: f64,
    cache: Option<CacheSummary>,
    /// `--stats`' per volume and light line: cached, or why exact shadows.
    shadow_lines: Vec<String>,
    /// Arrays already handed out, so `res["beauty"]` twice is one array.
    arrays: HashMap<String, Py<PyAny>>,
}

/// The name an AOV goes by in `Result` (`beauty`, `Z`, the EXR's layers).
fn aov_key(a: Aov) -> &'static str {
    a.display_name()
}

/// A lit AOV's value, per pixel (for the light-group layers).
fn aov_index(a: Aov) -> Option<usize> {
    LIT_AOVS.iter().position(|&l| l == a)
}

impl PyRender {
    fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.film.aovs.iter().map(|&a| aov_key(a).into()).collect();
        if self.film.aovs.contains(&Aov::Beauty) && self.film.group_value(0, 0, 0).is_some() {
            for g in &self.film.light_groups {
                v.push(format!("{}.{g}", aov_key(Aov::Beauty)));
            }
        }
        for &a in &self.film.aovs {
            if aov_index(a).is_some() {
                for g in &self.film.light_groups {
                    v.push(format!("{}.{g}", a.layer_name()));
                }
            }
        }
        v
    }

    /// The plane of `name`, row-major (H, W, C) over the data window.
    fn plane(&self, name: &str) -> Option<Array3<f32>> {
        let f = &self.film;
        let (h, w) = (f.height() as usize, f.width() as usize);
        let aov = f.aovs.iter().copied().find(|&a| aov_key(a) == name);
        let (c, data): (usize, Vec<f32>) = match aov {
            Some(a) => {
                let c = a.lanes();
                let data = f
                    .pixels
                    .iter()
                    .flat_map(|p| aov_values(p, a).into_iter().take(c))
                    .collect();
                (c, data)
            }
            None => {
                // `beauty.<group>` (RGBA) or `<aov>.<group>` (RGB): a light
                // group's share, as the EXR's group layers hold it.
                let (layer, group) = name.split_once('.')?;
                let g = f.light_groups.iter().position(|x| x == group)?;
                let n = f.pixels.len();
                if layer == aov_key(Aov::Beauty) && f.aovs.contains(&Aov::Beauty) {
                    let data = (0..n)
                        .map(|i| Some((f.group_beauty(i, g)?, f.pixels[i].alpha)))
                        .collect::<Option<Vec<_>>>()?
                        .into_iter()
                        .flat_map(|(c, a)| [c.x, c.y, c.z, a])
                        .collect();
                    (4, data)
                } else {
                    let a = f
                        .aovs
                        .iter()
                        .copied()
                        .find(|a| a.layer_name() == layer && aov_index(*a).is_some())?;
                    let l = aov_index(a)?;
                    let data = (0..n)
                        .map(|i| f.group_value(i, g, l))
                        .collect::<Option<Vec<_>>>()?
                        .into_iter()
                        .flat_map(|c| [c.x, c.y, c.z])
                        .collect();
                    (3, data)
                }
            }
        };
        Array3::from_shape_vec((h, w, c), data).ok()
    }
}

#[pymethods]
impl PyRender {
    fn __getitem__(&mut self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        if let Some(a) = self.arrays.get(name) {
            return Ok(a.clone_ref(py));
        }
        let Some(plane) = self.plane(name) else {
            return Err(pyo3::exceptions::PyKeyError::new_err(format!(
                "{name:?}: this render has {}",
                self.names().join(", ")
            )));
        };
        // The Vec becomes the array's buffer: no copy.
        let arr: Py<PyAny> = plane.into_pyarray(py).into_any().unbind();
        self.arrays.insert(name.to_string(), arr.clone_ref(py));
        Ok(arr)
    }

    fn __contains__(&self, name: &str) -> bool {
        self.names().iter().any(|n| n == name)
    }

    fn keys(&self) -> Vec<String> {
        self.names()
    }

    /// The AOVs of the render, in the EXR's order.
    #[getter]
    fn aovs(&self) -> Vec<String> {
        self.names()
    }

    /// The counters `murk render --stats` prints, and the render time.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("camera_samples", self.stats.samples)?;
        d.set_item("march_steps", self.stats.steps)?;
        d.set_item("shadow_rays", self.stats.shadow_rays)?;
        d.set_item("seconds", self.seconds)?;
        d.set_item("spp", self.meta.spp)?;
        d.set_item("seed", self.meta.seed)?;
        d.set_item("width", self.film.full_width)?;
        d.set_item("height", self.film.full_height)?;
        d.set_item(
            "data_window",
            (self.film.x0, self.film.x1, self.film.y0, self.film.y1),
        )?;
        if let Some(c) = &self.cache {
            let s = PyDict::new(py);
            s.set_item("points_per_light", c.points)?;
            s.set_item("memory_bytes", c.memory_bytes)?;
            s.set_item("levels", c.levels.clone())?;
            d.set_item("shadow_cache", s)?;
        }
        d.set_item("shadow_lights", self.shadow_lines.clone())?;
        Ok(d)
    }

    /// Write the EXR `murk render` writes for the same scene and settings
    /// (byte for byte, without `--provenance`); `half` as `--half`.
    #[pyo3(signature = (path, half=false))]
    fn write_exr(&self, py: Python<'_>, path: PathBuf, half: bool) -> PyResult<()> {
        py.detach(|| {
            guarded(|| {
                murk::fs::check_output_dir(&path)?;
                murk::fs::check_extension(&path, &["exr"], "write_exr")?;
                murk::output::exr::flat::write_exr(&path, &self.film, &self.meta, half)
            })
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "murk.Result({}x{}, {} spp, aovs=[{}])",
            self.film.width(),
            self.film.height(),
            self.meta.spp,
            self.names().join(", ")
        )
    }
}

/// The render finished (or gave up), for the thread that waits on it.
struct Done {
    flag: Mutex<bool>,
    cv: Condvar,
}

#[pyfunction]
#[pyo3(signature = (scene, spp=None, seed=None, crop=None, aovs=None, threads=None, progress=None, motion=true, motion_vectors=None))]
#[allow(clippy::too_many_arguments)]
fn render(
    py: Python<'_>,
    scene: &Bound<'_, PyScene>,
    spp: Option<u32>,
    seed: Option<u64>,
    crop: Option<[f32; 4]>,
    aovs: Option<Vec<String>>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
    motion: bool,
    motion_vectors: Option<bool>,
) -> PyResult<PyRender> {
    let s = scene.get();
    let mut changed: Option<murk::scene::Scene> = None;
    // `motion=False` is `--no-motion`: the shutter closes on the frame.
    if !motion && s.scene.camera.shutter != [0.0; 2] {
        changed
            .get_or_insert_with(|| s.scene.clone())
            .camera
            .shutter = [0.0; 2];
    }
    // `motion_vectors` is `--motion-vectors` (False also turns the scene's off).
    if let Some(mv) = motion_vectors.filter(|&mv| mv != s.scene.film.motion_vectors) {
        changed
            .get_or_insert_with(|| s.scene.clone())
            .film
            .motion_vectors = mv;
    }
    let sc = changed.as_ref().unwrap_or(&s.scene);
    let rs = RenderSettings {
        spp: spp.unwrap_or(sc.film.spp),
        seed: seed.unwrap_or(sc.film.seed),
        crop,
        window: None,
    };
    guarded(|| {
        rs.validate_frame(sc.film.width, sc.film.height)?;
        murk::render::work::estimate(sc, &rs).check(&s.path)
    })?;
    let opts = FrameOptions {
        threads,
        ..Default::default()
    };
    let (done, total) = (AtomicU64::new(0), AtomicU64::new(0));
    let cancel = AtomicBool::new(false);
    let fin = Done {
        flag: Mutex::new(false),
        cv: Condvar::new(),
    };
    let mut py_err: Option<PyErr> = None;
    let mut declined = false;
    let start = std::time::Instant::now();
    let result = std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let r = murk::error::catch_panic(|| {
                murk::app::frame::render_frame(
                    sc,
                    &rs,
                    &opts,
                    &|d, t| {
                        done.store(d, Ordering::Relaxed);
                        total.store(t, Ordering::Relaxed);
                    },
                    &cancel,
                )
            });
            *fin.flag.lock().unwrap_or_else(|e| e.into_inner()) = true;
            fin.cv.notify_all();
            r
        });
        // The calling thread keeps the callback and signals; the GIL is
        // released between its wake-ups, so other Python threads run.
        loop {
            let finished = py.detach(|| {
                let g = fin.flag.lock().unwrap_or_else(|e| e.into_inner());
                let (g, _) = fin
                    .cv
                    .wait_timeout_while(g, POLL, |f| !*f)
                    .unwrap_or_else(|e| e.into_inner());
                *g
            });
            if finished {
                break;
            }
            if cancel.load(Ordering::Relaxed) {
                continue;
            }
            if let Err(e) = py.check_signals() {
                py_err = Some(e);
                cancel.store(true, Ordering::Relaxed);
                continue;
            }
            if let Some(cb) = &progress {
                let args = (done.load(Ordering::Relaxed), total.load(Ordering::Relaxed));
                match cb.call1(py, args) {
                    Ok(v) => {
                        let v = v.bind(py);
                        if v.is_instance_of::<PyBool>() && !v.is_truthy().unwrap_or(true) {
                            declined = true;
                            cancel.store(true, Ordering::Relaxed);
                        }
                    }
                    Err(e) => {
                        py_err = Some(e);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
        }
        worker.join()
    });
    if let Some(e) = py_err {
        return Err(e);
    }
    let frame = match result {
        Ok(Ok(Ok(f))) => f,
        Ok(Ok(Err(Error::Cancelled))) if declined => {
            return Err(MurkError::new_err(
                "render cancelled: the progress callback returned False",
            ))
        }
        Ok(Ok(Err(e))) => return Err(murk_err(e)),
        Ok(Err(p)) => return Err(panic_err(p)),
        Err(_) => return Err(panic_err("the render thread panicked".into())),
    };
    let mut film = frame.film;
    if let Some(want) = aovs {
        let have: Vec<&str> = film.aovs.iter().map(|&a| aov_key(a)).collect();
        if let Some(w) = want.iter().find(|w| !have.contains(&w.as_str())) {
            return Err(MurkError::new_err(format!(
                "aovs: {w:?} is not an AOV of this render (it has {})",
                have.join(", ")
            )));
        }
        film.aovs.retain(|&a| want.iter().any(|w| w == aov_key(a)));
    }
    if let Some(cb) = &progress {
        let t = total.load(Ordering::Relaxed);
        cb.call1(py, (t, t))?;
    }
    Ok(PyRender {
        film,
        meta: frame.meta,
        stats: frame.stats,
        seconds: start.elapsed().as_secs_f64(),
        cache: frame.shadow_cache,
        shadow_lines: murk::integrator::shadow_cache::budget::describe(&frame.cache_outcomes),
        arrays: HashMap::new(),
    })
}

/// `murk info --json`'s text for `path`.
#[pyfunction]
#[pyo3(signature = (path, stats=false, frame=None, asset_roots=Vec::new()))]
fn info_json(
    py: Python<'_>,
    path: PathBuf,
    stats: bool,
    frame: Option<f64>,
    asset_roots: Vec<PathBuf>,
) -> PyResult<String> {
    let usd = murk::app::usd::UsdArgs {
        frame,
        ..Default::default()
    };
    py.detach(|| {
        guarded(|| {
            murk::app::info::collect(&path, stats, &usd, &asset_roots)
                .map(|i| murk::app::info::json(&i))
        })
    })
}

/// `murk convert SRC DST [--frames F]`: the files written, and the warnings.
#[pyfunction]
#[pyo3(signature = (src, dst, frames=None, asset_roots=Vec::new()))]
fn convert(
    py: Python<'_>,
    src: PathBuf,
    dst: PathBuf,
    frames: Option<String>,
    asset_roots: Vec<PathBuf>,
) -> PyResult<(Vec<String>, Vec<String>)> {
    let a = murk::app::convert::ConvertArgs {
        input: src,
        output: dst.clone(),
        frames,
        asset_root: asset_roots,
        ..Default::default()
    };
    let (_, warnings) = py.detach(|| guarded(|| murk::app::convert::convert(&a)))?;
    let mut written = vec![dst.display().to_string()];
    if murk::fs::FileKind::of(&dst) == murk::fs::FileKind::Raw {
        written.push(murk::import::raw::sidecar_path(&dst).display().to_string());
    }
    Ok((written, warnings))
}

#[pymodule]
fn _murk(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MurkError", m.py().get_type::<MurkError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyScene>()?;
    m.add_class::<PyRender>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(info_json, m)?)?;
    m.add_function(wrap_pyfunction!(convert, m)?)?;
    Ok(())
}
