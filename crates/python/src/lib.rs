//! `mesomix._mesomix`: the Rust side of the Python package `mesomix` (python/mesomix wraps it
//! into the documented API; see docs/python.md).
//!
//! Thin on purpose: a [`Simulation`] is a `mesomix_run::runner::Run` — the one step loop of the
//! CLI — with its thread pool, so a configuration gives the CLI's trajectory bit for bit. Arrays
//! leave as `bytearray`s of little-endian values in tag order (numpy wraps them without a copy,
//! writable), and enter as `bytes`. The GIL is released while stepping; Python steps in chunks and
//! sees Ctrl-C and its callback between them (python/mesomix/__init__.py).

use mesomix_config::{ConfigError as Problems, RunConfig};
use mesomix_engine::particles::{Kind, Particles};
use mesomix_run::checkpoint;
use mesomix_run::runner::{CheckpointPlan, Run, RunError, RunOptions, RunOutcome};
use mesomix_run::trajectory::TrajectoryWriter;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyList};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

create_exception!(
    _mesomix,
    ConfigError,
    PyValueError,
    "A configuration with problems: `problems` lists each (key, message, help, line, column)."
);
create_exception!(
    _mesomix,
    RunError_,
    PyRuntimeError,
    "A run that cannot go on: an unstable step, a failed write, a restart that does not fit."
);

/// The configuration error as the Python exception: the text `mesomix check` prints, and the
/// problems as dicts.
fn config_error(py: Python<'_>, e: &Problems, source: &str, text: &str) -> PyErr {
    let rendered: String = e
        .problems
        .iter()
        .map(|p| p.render(source, text))
        .collect::<Vec<_>>()
        .join("\n");
    let err = ConfigError::new_err(rendered);
    let list = PyList::empty(py);
    for p in &e.problems {
        let d = PyDict::new(py);
        let _ = d.set_item("key", &p.key);
        let _ = d.set_item("message", &p.message);
        let _ = d.set_item("help", p.help.as_deref());
        let _ = d.set_item("line", p.line_col.map(|l| l.0));
        let _ = d.set_item("column", p.line_col.map(|l| l.1));
        let _ = list.append(d);
    }
    let _ = err.value(py).setattr("problems", list);
    err
}

/// A run error as the Python exception.
fn run_error(e: &RunError) -> PyErr {
    RunError_::new_err(mesomix_run::session::chain(e))
}

/// A Python value (dict, list, str, int, float, bool) as a TOML value; `at` names it in errors.
fn to_toml(v: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if let Ok(b) = v.extract::<bool>() {
        return Ok(toml::Value::Boolean(b));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyValueError::new_err(format!("{at}: keys must be strings")))?;
            let here = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            t.insert(k, to_toml(&x, &here)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if let Ok(items) = v.extract::<Vec<Bound<'_, PyAny>>>() {
        let mut a = Vec::with_capacity(items.len());
        for (k, x) in items.iter().enumerate() {
            a.push(to_toml(x, &format!("{at}.{k}"))?);
        }
        return Ok(toml::Value::Array(a));
    }
    Err(PyValueError::new_err(format!(
        "{at}: {} is not a TOML value (use str, int, float, bool, list or dict)",
        v.get_type().name()?
    )))
}

/// A configuration dict as TOML text.
#[pyfunction]
fn dict_to_toml(d: &Bound<'_, PyDict>) -> PyResult<String> {
    let toml::Value::Table(t) = to_toml(d.as_any(), "")? else {
        unreachable!("a dict is a table")
    };
    toml::to_string(&t).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// A value as the right-hand side of a `--set KEY=VALUE` override.
#[pyfunction]
fn override_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<String> {
    Ok(to_toml(v, key)?.to_string())
}

/// Load a configuration from TOML `text` (named `source` in messages) with `--set` overrides.
fn load(py: Python<'_>, text: &str, source: &str, set: &[String]) -> PyResult<RunConfig> {
    let overrides =
        mesomix_config::parse_overrides(set).map_err(|e| config_error(py, &e, source, text))?;
    mesomix_config::load_str(text, &overrides).map_err(|e| config_error(py, &e, source, text))
}

/// Check a configuration as `mesomix check` does: the particle count, the steps and Δt.
#[pyfunction]
#[pyo3(signature = (text, source, set))]
fn check(
    py: Python<'_>,
    text: &str,
    source: &str,
    set: Vec<String>,
) -> PyResult<(usize, u64, u64, f64)> {
    let cfg = load(py, text, source, &set)?;
    let n = cfg.sim.lattices.iter().map(|l| l.count()).sum();
    Ok((
        n,
        cfg.plan.equilibration_steps,
        cfg.plan.steps,
        cfg.sim.run.dt,
    ))
}

/// The frame writer a Python simulation shares with its run.
#[derive(Debug)]
struct SharedWriter(Arc<Mutex<TrajectoryWriter>>);

impl mesomix_run::runner::FrameSink for SharedWriter {
    fn due(&self, step: u64, phase: mesomix_run::runner::Phase) -> bool {
        self.0.lock().is_ok_and(|w| w.due(step, phase))
    }
    fn write(
        &mut self,
        particles: &Particles,
        time: f64,
        step: u64,
    ) -> Result<(), mesomix_run::files::OutputError> {
        let mut w = self.0.lock().unwrap_or_else(|p| p.into_inner());
        w.write_frame(particles, time, step)
    }
}

/// A run in progress (`mesomix.Simulation` wraps it).
#[pyclass(module = "mesomix._mesomix")]
struct Simulation {
    /// The run (`None` once finished). Behind a mutex only to be `Sync` (a Python object may be
    /// seen from several threads): every method holds `&mut self`, so it is never contended.
    run: Mutex<Option<Run<'static>>>,
    /// The outcome, once finished.
    outcome: Option<RunOutcome>,
    /// The summary JSON, once finished.
    summary: Option<String>,
    pool: rayon::ThreadPool,
    threads: usize,
    /// The output directory (frames on their triggers, the outputs at the end).
    out: Option<PathBuf>,
    writer: Option<Arc<Mutex<TrajectoryWriter>>>,
    /// The store's indices in tag order, for (list builds, particles): the storage order of one
    /// process changes only at list builds (a split or merge is followed by one).
    order: Option<((u64, usize), Vec<usize>)>,
}

impl Simulation {
    /// The run, if not finished.
    fn slot(&mut self) -> Option<&mut Run<'static>> {
        self.run
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .as_mut()
    }

    fn run_mut(&mut self) -> PyResult<&mut Run<'static>> {
        self.slot()
            .ok_or_else(|| RunError_::new_err("the run is finished: read its summary"))
    }

    /// The simulation now (the finished run's final one after `finish`).
    fn sim(&mut self) -> PyResult<&mesomix_engine::sim::Simulation> {
        let run = self.run.get_mut().unwrap_or_else(|p| p.into_inner());
        match (run.as_ref(), &self.outcome) {
            (Some(r), _) => Ok(r.sim()),
            (None, Some(o)) => Ok(&o.sim),
            _ => Err(RunError_::new_err("no state")),
        }
    }

    /// The tag order (cached between list builds) and the particles.
    fn tag_order(&mut self) -> PyResult<(&[usize], &Particles)> {
        let sim = self.sim()?;
        let key = (sim.counters().list_builds, sim.particles().len());
        if self.order.as_ref().is_none_or(|(k, _)| *k != key) {
            let order = self.sim()?.particles().indices_by_tag();
            self.order = Some((key, order));
        }
        let run = self.run.get_mut().unwrap_or_else(|p| p.into_inner());
        let ps = match (run.as_ref(), &self.outcome) {
            (Some(r), _) => r.sim().particles(),
            (None, Some(o)) => o.sim.particles(),
            _ => return Err(RunError_::new_err("no state")),
        };
        let order = self
            .order
            .as_ref()
            .map(|(_, o)| o.as_slice())
            .unwrap_or_default();
        Ok((order, ps))
    }
}

/// `n` records of `width` bytes, each written by `put(k, record)`, into a new bytearray.
fn bytes_of(
    py: Python<'_>,
    n: usize,
    width: usize,
    put: impl Fn(usize, &mut [u8]),
) -> PyResult<Bound<'_, PyByteArray>> {
    PyByteArray::new_with(py, n * width, |buf| {
        for (k, chunk) in buf.chunks_exact_mut(width).enumerate() {
            put(k, chunk);
        }
        Ok(())
    })
}

/// f64 values from little-endian bytes.
fn f64s(b: &[u8]) -> PyResult<Vec<f64>> {
    if !b.len().is_multiple_of(8) {
        return Err(PyValueError::new_err(
            "not a whole number of float64 values",
        ));
    }
    Ok(b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

#[pymethods]
impl Simulation {
    /// A simulation of the TOML `text` (named `source` in messages) with `set` overrides, on
    /// `threads` threads (0: all cores), continuing `restart` (a checkpoint path) if given,
    /// writing frames and outputs under `out` if given. Refused before anything is allocated or
    /// written, as `mesomix run` refuses: a memory estimate over what the machine has (unless
    /// `force`), a restart that does not fit, an earlier run's outputs in `out` (unless
    /// `overwrite`). No step is taken.
    #[new]
    #[pyo3(signature = (text, source, set, threads, restart, out, overwrite, force))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        text: &str,
        source: &str,
        set: Vec<String>,
        threads: usize,
        restart: Option<PathBuf>,
        out: Option<PathBuf>,
        overwrite: bool,
        force: bool,
    ) -> PyResult<Self> {
        let cfg = load(py, text, source, &set)?;
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| RunError_::new_err(e.to_string()))?;
        let restart = match restart {
            Some(p) => Some((
                checkpoint::read(&p).map_err(|e| run_error(&RunError::from(e)))?,
                p,
            )),
            None => None,
        };
        let here = PathBuf::from(".");
        let warnings = mesomix_run::session::preflight(
            &cfg,
            restart.as_ref().map(|(c, p)| (p.as_path(), c)),
            mesomix_run::session::Preflight {
                out: out.as_deref().unwrap_or(&here),
                // Without an output directory nothing is written: nothing to protect.
                overwrite: overwrite || out.is_none(),
                force,
            },
        )
        .map_err(|e| RunError_::new_err(e.to_string()))?;
        // What the CLI prints as `warning: …` (a time step above its stability rules, memory
        // over the available with `force`) reaches Python as a `UserWarning`.
        for w in warnings {
            let text = std::ffi::CString::new(w).unwrap_or_default();
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &text,
                1,
            )?;
        }
        let restart = restart.map(|(c, _)| c);
        let writer = match &out {
            Some(dir) => {
                mesomix_run::session::prepare_dir(dir, &cfg)
                    .map_err(|e| RunError_::new_err(mesomix_run::session::chain(&e)))?;
                let w = TrajectoryWriter::new(dir, &cfg.output, &cfg.sim.sim_box)
                    .map_err(|e| RunError_::new_err(mesomix_run::session::chain(&e)))?;
                Some(Arc::new(Mutex::new(w)))
            }
            None => None,
        };
        let opts = RunOptions {
            reports: 1,
            // With an output directory, the CLI's checkpoints: every output.checkpoint_every
            // steps and at the end.
            checkpoint: out.as_ref().map(|dir| CheckpointPlan {
                path: dir.join(checkpoint::FILE_NAME),
                every: cfg.output.checkpoint_every,
            }),
            restart,
            frames: writer.as_ref().map(|w| {
                Box::new(SharedWriter(w.clone())) as Box<dyn mesomix_run::runner::FrameSink>
            }),
            ..RunOptions::default()
        };
        let run = py
            .detach(|| pool.install(|| Run::new(&cfg, |_| {}, opts)))
            .map_err(|e| run_error(&e))?;
        Ok(Self {
            run: Mutex::new(Some(run)),
            outcome: None,
            summary: None,
            pool,
            threads,
            out,
            writer,
            order: None,
        })
    }

    /// Take `steps` steps with the GIL released; the seconds they took.
    fn advance(&mut self, py: Python<'_>, steps: u64) -> PyResult<f64> {
        let Self { pool, run, .. } = self;
        let run = run
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .as_mut()
            .ok_or_else(|| RunError_::new_err("the run is finished: read its summary"))?;
        let t0 = Instant::now();
        py.detach(|| pool.install(|| run.advance(steps, &mut |_| {}, &mut |_, _, _| Ok(()))))
            .map_err(|e| run_error(&e))?;
        Ok(t0.elapsed().as_secs_f64())
    }

    /// End the run: the final checkpoint and outputs under `out` (if given); the summary JSON.
    fn finish(&mut self, py: Python<'_>) -> PyResult<String> {
        if let Some(s) = &self.summary {
            return Ok(s.clone());
        }
        if let Some(run) = self.slot()
            && run.remaining() > 0
        {
            return Err(run_error(&RunError::Unfinished {
                step: run.steps_done(),
                total: run.total_steps(),
            }));
        }
        let run = self
            .run
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .take()
            .ok_or_else(|| RunError_::new_err("the run is finished"))?;
        let pool = &self.pool;
        let outcome = match py.detach(|| pool.install(|| run.finish())) {
            Ok(o) => o,
            Err(e) => return Err(run_error(&e)),
        };
        let summary = mesomix_run::summary::Summary::new(&outcome, self.threads).to_json();
        if let Some(dir) = &self.out {
            if let Some(w) = self.writer.take() {
                let w = Arc::try_unwrap(w)
                    .map_err(|_| RunError_::new_err("the frame writer is still in use"))?
                    .into_inner()
                    .unwrap_or_else(|p| p.into_inner());
                w.finish()
                    .map_err(|e| RunError_::new_err(mesomix_run::session::chain(&e)))?;
            }
            mesomix_run::output::write_run_outputs(dir, &outcome, self.threads)
                .map_err(|e| RunError_::new_err(mesomix_run::session::chain(&e)))?;
        }
        self.outcome = Some(outcome);
        self.summary = Some(summary.clone());
        Ok(summary)
    }

    /// Write a checkpoint of the state now to `path`.
    fn save_checkpoint(&mut self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let run = self.run_mut()?;
        py.detach(move || run.write_checkpoint(&path))
            .map_err(|e| run_error(&e))
    }

    /// Steps done (a restarted run counts those before its checkpoint).
    fn steps_done(&mut self) -> PyResult<u64> {
        Ok(self.sim()?.counters().steps)
    }

    /// Steps left in the plan.
    fn remaining(&mut self) -> PyResult<u64> {
        Ok(self.slot().map_or(0, |r| r.remaining()))
    }

    /// Steps of the whole plan.
    fn total_steps(&mut self) -> PyResult<u64> {
        if let Some(o) = &self.outcome {
            return Ok(o.plan.total_steps());
        }
        Ok(self.slot().map_or(0, |r| r.total_steps()))
    }

    /// Simulated time.
    fn time(&mut self) -> PyResult<f64> {
        Ok(self.sim()?.time())
    }

    /// Threads stepping.
    fn threads(&self) -> usize {
        self.threads
    }

    /// `trajectory_hash` of the state now, as summary.json writes it (16 hex digits).
    fn trajectory_hash(&mut self) -> PyResult<String> {
        Ok(format!(
            "{:016x}",
            mesomix_engine::hash::trajectory_hash(self.sim()?.particles())
        ))
    }

    /// Particles (walls included).
    fn len(&mut self) -> PyResult<usize> {
        Ok(self.sim()?.particles().len())
    }

    /// A per-particle field in tag order as little-endian bytes: `pos`, `vel` (3 × f64),
    /// `phi`, `mass`, `h`, `rho` (f64), `tag` (u64), `kind` (u8: 0 fluid, 1 wall).
    fn field<'py>(&mut self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyByteArray>> {
        let (order, ps) = self.tag_order()?;
        let n = order.len();
        let scalar = |v: &Vec<f64>| {
            bytes_of(py, n, 8, |k, c| {
                c.copy_from_slice(&v[order[k]].to_le_bytes())
            })
        };
        let vector = |v: &Vec<[f64; 3]>| {
            bytes_of(py, n, 24, |k, c| {
                for (d, x) in v[order[k]].iter().enumerate() {
                    c[8 * d..8 * d + 8].copy_from_slice(&x.to_le_bytes());
                }
            })
        };
        match name {
            "pos" => vector(&ps.pos),
            "vel" => vector(&ps.vel),
            "phi" => scalar(&ps.phi),
            "mass" => scalar(&ps.mass),
            "h" => scalar(&ps.h),
            "rho" => scalar(&ps.rho),
            "tag" => bytes_of(py, n, 8, |k, c| {
                c.copy_from_slice(&ps.tag[order[k]].to_le_bytes())
            }),
            "kind" => bytes_of(py, n, 1, |k, c| {
                c[0] = u8::from(ps.kind[order[k]] != Kind::Fluid)
            }),
            other => Err(PyValueError::new_err(format!(
                "no particle field {other:?}"
            ))),
        }
    }

    /// Set the fluid particles' φ (f64 bytes, tag order, one per particle).
    fn set_phi(&mut self, values: &Bound<'_, PyBytes>) -> PyResult<()> {
        let phi = f64s(values.as_bytes())?;
        self.run_mut()?
            .set_fluid_phi(&phi)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Set the fluid particles' velocities (3 × f64 bytes per particle, tag order).
    fn set_velocities(&mut self, values: &Bound<'_, PyBytes>) -> PyResult<()> {
        let flat = f64s(values.as_bytes())?;
        if !flat.len().is_multiple_of(3) {
            return Err(PyValueError::new_err(
                "velocities need 3 components per particle",
            ));
        }
        let vel: Vec<[f64; 3]> = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        self.run_mut()?
            .set_fluid_velocities(&vel)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The thermo log so far as JSON rows.
    fn thermo_json(&mut self) -> PyResult<String> {
        let run = self.run.get_mut().unwrap_or_else(|p| p.into_inner());
        let rows = match (run.as_ref(), &self.outcome) {
            (Some(r), _) => &r.state().thermo,
            (None, Some(o)) => &o.thermo,
            _ => return Ok("[]".into()),
        };
        serde_json::to_string(rows).map_err(|e| RunError_::new_err(e.to_string()))
    }

    /// The profiles of the finished run as JSON (windows of bins).
    fn profiles_json(&self) -> PyResult<String> {
        let o = self.outcome.as_ref().ok_or_else(|| {
            RunError_::new_err("the profiles are the finished run's: call finish() first")
        })?;
        let list: Vec<serde_json::Value> = o
            .profiles
            .iter()
            .map(|p| {
                let axis = ["x", "y", "z"][p.spec.axis];
                serde_json::json!({
                    "name": p.name,
                    "axis": axis,
                    "windows": p.windows.iter().map(|w| serde_json::json!({
                        "index": w.index,
                        "start": w.start,
                        "end": w.end,
                        "samples": w.samples,
                        "partial": w.partial,
                        "x": w.bins.iter().map(|b| b.x).collect::<Vec<_>>(),
                        "count": w.bins.iter().map(|b| b.count).collect::<Vec<_>>(),
                        "density": w.bins.iter().map(|b| b.density).collect::<Vec<_>>(),
                        "phi": w.bins.iter().map(|b| b.phi).collect::<Vec<_>>(),
                        "phi_stderr": w.bins.iter().map(|b| b.phi_stderr).collect::<Vec<_>>(),
                        "vx": w.bins.iter().map(|b| b.velocity[0]).collect::<Vec<_>>(),
                        "vy": w.bins.iter().map(|b| b.velocity[1]).collect::<Vec<_>>(),
                        "vz": w.bins.iter().map(|b| b.velocity[2]).collect::<Vec<_>>(),
                        "h": w.bins.iter().map(|b| b.h).collect::<Vec<_>>(),
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        serde_json::to_string(&list).map_err(|e| RunError_::new_err(e.to_string()))
    }
}

/// The Fig. 1 validation (`mesomix validate fig1`): its rows as JSON; plots and tables in `out`.
/// `seed` ≠ 0: an independent sample of the table (`--seed`); `masses`: the rows to run (`--mass`;
/// empty: all).
#[pyfunction]
#[pyo3(signature = (quick, moving, threads, out, seed = 0, masses = Vec::new()))]
fn validate_fig1(
    py: Python<'_>,
    quick: bool,
    moving: bool,
    threads: usize,
    out: PathBuf,
    seed: u64,
    masses: Vec<f64>,
) -> PyResult<String> {
    use mesomix_validate::fig1::{Fig1Motion, run};
    let motion = if moving {
        Fig1Motion::Moving
    } else {
        Fig1Motion::Fixed
    };
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let report = py
        .detach(|| run(quick, motion, seed, &masses, threads, &out, &mut |_| {}))
        .map_err(|e| RunError_::new_err(mesomix_run::session::chain(&e)))?;
    serde_json::to_string(&report.rows).map_err(|e| RunError_::new_err(e.to_string()))
}

/// The extension module.
#[pymodule]
fn _mesomix(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Simulation>()?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(dict_to_toml, m)?)?;
    m.add_function(wrap_pyfunction!(override_value, m)?)?;
    m.add_function(wrap_pyfunction!(validate_fig1, m)?)?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("RunError", py.get_type::<RunError_>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
