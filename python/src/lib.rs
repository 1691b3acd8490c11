//! `risc._native`: the Python package's compiled core (PyO3, abi3).
//!
//! The tasks as steppable objects ([`PyContinuousTask`], [`PyFourRooms`]), their scenes
//! rasterised to RGB ([`render`]), the report and figures of run directories ([`report`]),
//! sweeps on threads ([`sweep`]), and the trainer ([`train`]): the same
//! [`risc::metrics::RunDir`] that `risc train` drives, run without the GIL. The Gymnasium
//! and EARL interfaces are Python (`python/risc/`) over these.

mod render;
mod report;
mod sweep;

use pyo3::exceptions::{PyFloatingPointError, PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use risc::config::{ConfigSources, EnvName, ExperimentConfig, Method};
use risc::env::{Cell, ContinuousTask, FourRooms, FourRoomsLayout, RewardType, TaskKind};
use risc::error::Error;
use risc::metrics::{Outcome, RunDir};
use risc::seed::{Rng, SeedStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A library error as the Python exception that fits it (never a panic across the
/// boundary): I/O as `OSError`, a diverged run (NaN or infinite losses) as
/// `FloatingPointError`, everything else (config, data, checkpoints) as `ValueError`.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        Error::Diverged { .. } => PyFloatingPointError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn parse<T: std::str::FromStr<Err = String>>(what: &str, s: &str) -> PyResult<T> {
    s.parse()
        .map_err(|e: String| PyValueError::new_err(format!("{what}: {e}")))
}

fn reward_type(s: &str) -> PyResult<RewardType> {
    match s {
        "sparse" => Ok(RewardType::Sparse),
        "dense" => Ok(RewardType::Dense),
        other => Err(PyValueError::new_err(format!(
            "reward_type: `{other}`: expected \"sparse\" or \"dense\""
        ))),
    }
}

fn check_len(what: &str, v: &[f32], want: usize) -> PyResult<()> {
    if v.len() != want {
        return Err(PyValueError::new_err(format!(
            "{what}: expected {want} numbers, got {}",
            v.len()
        )));
    }
    check_finite(what, v)
}

/// A continuous task (tabletop, tabletop-physics, point-mass, door, peg, minitaur): state,
/// goal and action vectors of floats.
#[pyclass(name = "ContinuousTask", module = "risc._native")]
struct PyContinuousTask {
    task: ContinuousTask,
    rng: Rng,
    name: EnvName,
}

#[pymethods]
impl PyContinuousTask {
    /// `ContinuousTask(task, reward_type="sparse", seed=0)`.
    #[new]
    #[pyo3(signature = (task, reward_type = "sparse", seed = 0))]
    fn new(task: &str, reward_type: &str, seed: u64) -> PyResult<Self> {
        let name: EnvName = parse("task", task)?;
        let Some(kind) = name.task_kind() else {
            return Err(PyValueError::new_err(format!(
                "task: `{task}` is not continuous (use FourRoomsTask)"
            )));
        };
        let reward = self::reward_type(reward_type)?;
        if kind == TaskKind::Minitaur && reward == RewardType::Sparse {
            return Err(PyValueError::new_err(
                "reward_type: minitaur's reward is \"dense\" only",
            ));
        }
        let seeds = SeedStream::new(seed);
        Ok(Self {
            task: ContinuousTask::with_seeds(kind, reward, &seeds),
            rng: seeds.rng("python/reset"),
            name,
        })
    }

    /// The task's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.name.as_str()
    }

    /// `(state, goal, action)` widths.
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        let d = self.task.dims();
        (d.obs, d.goal, d.action)
    }

    /// Back to the initial-state distribution (drawn from this task's stream, reseeded by
    /// `seed`); the state.
    #[pyo3(signature = (seed = None))]
    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(s) = seed {
            self.rng = SeedStream::new(s).rng("python/reset");
        }
        self.task.reset_with(&mut self.rng)
    }

    /// The current state.
    fn state(&self) -> Vec<f32> {
        self.task.state()
    }

    /// Places the task at `state`.
    fn set_state(&mut self, state: Vec<f32>) -> PyResult<()> {
        check_len("state", &state, self.task.dims().obs)?;
        self.task.set_state(&state);
        Ok(())
    }

    /// Applies `action` (each in `[−1, 1]`); the next state.
    fn step(&mut self, action: Vec<f32>) -> PyResult<Vec<f32>> {
        check_len("action", &action, self.task.dims().action)?;
        Ok(self.task.step(&action))
    }

    /// `success(state, goal)`.
    fn success(&self, state: Vec<f32>, goal: Vec<f32>) -> PyResult<bool> {
        check_len("state", &state, self.task.dims().obs)?;
        check_len("goal", &goal, self.task.dims().goal)?;
        Ok(self.task.success(&state, &goal))
    }

    /// `reward(state, goal)`.
    fn reward(&self, state: Vec<f32>, goal: Vec<f32>) -> PyResult<f32> {
        check_len("state", &state, self.task.dims().obs)?;
        check_len("goal", &goal, self.task.dims().goal)?;
        Ok(self.task.reward(&state, &goal))
    }

    /// The forward goals.
    fn goal_states(&self) -> Vec<Vec<f32>> {
        self.task.goal_states()
    }

    /// The initial states (backward goals).
    fn initial_states(&self) -> Vec<Vec<f32>> {
        self.task.initial_states()
    }

    /// The demonstrations as `(forward, backward)` lists of
    /// `(obs, action, reward, terminal, next_obs)`, observations `state ⊕ goal`; `None`
    /// for the tasks without demos.
    #[allow(clippy::type_complexity)]
    fn demonstrations(
        &self,
    ) -> PyResult<
        Option<(
            Vec<(Vec<f32>, Vec<f32>, f32, bool, Vec<f32>)>,
            Vec<(Vec<f32>, Vec<f32>, f32, bool, Vec<f32>)>,
        )>,
    > {
        let Some(d) = self.task.demos().map_err(py_err)? else {
            return Ok(None);
        };
        let rows = |v: &risc::env::demos::Demos| {
            v.transitions
                .iter()
                .map(|t| {
                    (
                        t.obs.clone(),
                        t.action.clone(),
                        t.reward,
                        t.terminal,
                        t.next_obs.clone(),
                    )
                })
                .collect()
        };
        Ok(Some((rows(&d.forward), rows(&d.backward))))
    }

    /// The scene now (with `goal` as a ghost) as `height × width × 3` RGB bytes.
    #[pyo3(signature = (goal = None, width = 480, height = 360))]
    fn render(&self, goal: Option<Vec<f32>>, width: u32, height: u32) -> PyResult<Vec<u8>> {
        if let Some(g) = &goal {
            check_len("goal", g, self.task.dims().goal)?;
        }
        let scene = risc::env::scene::Scene::of(&self.task, goal.as_deref());
        render::scene(&scene, width, height).map_err(PyValueError::new_err)
    }
}

/// Little-endian `f32`s from a byte buffer (`numpy.ndarray.tobytes()` of `float32`).
fn floats(what: &str, bytes: &[u8], want: usize) -> PyResult<Vec<f32>> {
    if bytes.len() != 4 * want {
        return Err(PyValueError::new_err(format!(
            "{what}: expected {want} float32 values ({} bytes), got {} bytes",
            4 * want,
            bytes.len()
        )));
    }
    let v: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    check_finite(what, &v)?;
    Ok(v)
}

fn check_finite(what: &str, v: &[f32]) -> PyResult<()> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(bad) => Err(PyValueError::new_err(format!(
            "{what}: {bad} is not finite"
        ))),
        None => Ok(()),
    }
}

/// `n` copies of a continuous task stepped in one call (`risc.vector` drives it): each copy
/// is what `ContinuousTask(task, reward_type)` is, so copy `i` reset with seed `s` and
/// given the same actions follows the single task exactly.
#[pyclass(name = "VectorTask", module = "risc._native")]
struct PyVectorTask {
    copies: Vec<PyContinuousTask>,
}

#[pymethods]
impl PyVectorTask {
    /// `VectorTask(task, reward_type, n)`.
    #[new]
    fn new(task: &str, reward_type: &str, n: usize) -> PyResult<Self> {
        if n == 0 {
            return Err(PyValueError::new_err("num_envs: 0: expected at least 1"));
        }
        let copies = (0..n)
            .map(|_| PyContinuousTask::new(task, reward_type, 0))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self { copies })
    }

    /// `(state, goal, action)` widths.
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        self.copies[0].dims()
    }

    /// The forward goals.
    fn goal_states(&self) -> Vec<Vec<f32>> {
        self.copies[0].goal_states()
    }

    /// Resets copy `i` with `seed` (as `ContinuousTask.reset(seed)`); its state.
    fn reset_one(&mut self, i: usize, seed: u64) -> PyResult<Vec<f32>> {
        let n = self.copies.len();
        let copy = self
            .copies
            .get_mut(i)
            .ok_or_else(|| PyValueError::new_err(format!("i: {i}: expected 0..{}", n - 1)))?;
        Ok(copy.reset(Some(seed)))
    }

    /// Steps the copies whose `active` byte is non-zero with their row of `actions` (`n ×
    /// action` float32, each clipped to `[−1, 1]` by the caller) and judges every copy's
    /// state against its row of `goals` (`n × goal`). Returns the states (`n × state`
    /// float32), rewards (`n` float32) and successes (`n` bytes, 0 or 1) as bytes.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &[u8],
        goals: &[u8],
        active: &[u8],
    ) -> PyResult<(
        Bound<'py, pyo3::types::PyBytes>,
        Bound<'py, pyo3::types::PyBytes>,
        Bound<'py, pyo3::types::PyBytes>,
    )> {
        let n = self.copies.len();
        let d = self.copies[0].task.dims();
        let actions = floats("actions", actions, n * d.action)?;
        let goals = floats("goals", goals, n * d.goal)?;
        if active.len() != n {
            return Err(PyValueError::new_err(format!(
                "active: expected {n} bytes, got {}",
                active.len()
            )));
        }
        let mut states = Vec::with_capacity(4 * n * d.obs);
        let mut rewards = Vec::with_capacity(4 * n);
        let mut success = Vec::with_capacity(n);
        for (i, copy) in self.copies.iter_mut().enumerate() {
            let state = if active[i] != 0 {
                copy.task.step(&actions[i * d.action..(i + 1) * d.action])
            } else {
                copy.task.state()
            };
            let goal = &goals[i * d.goal..(i + 1) * d.goal];
            rewards.extend_from_slice(&copy.task.reward(&state, goal).to_le_bytes());
            success.push(u8::from(copy.task.success(&state, goal)));
            for x in state {
                states.extend_from_slice(&x.to_le_bytes());
            }
        }
        Ok((
            pyo3::types::PyBytes::new(py, &states),
            pyo3::types::PyBytes::new(py, &rewards),
            pyo3::types::PyBytes::new(py, &success),
        ))
    }
}

/// The 4rooms gridworld: cells are indices `row · 19 + column`, actions 0–3.
#[pyclass(name = "FourRoomsTask", module = "risc._native")]
struct PyFourRooms {
    env: FourRooms,
}

fn cell(env: &FourRooms, i: usize) -> PyResult<Cell> {
    let n = env.layout().cell_count();
    if i >= n {
        return Err(PyValueError::new_err(format!("cell: {i} is not below {n}")));
    }
    Ok(Cell::from_index(i))
}

#[pymethods]
impl PyFourRooms {
    /// `FourRoomsTask()`: the paper's layout.
    #[new]
    fn new() -> Self {
        Self {
            env: FourRooms::new(FourRoomsLayout::paper()),
        }
    }

    /// Cells in the grid (free or wall).
    #[getter]
    fn cell_count(&self) -> usize {
        self.env.layout().cell_count()
    }

    /// Back to the start cell; its index.
    fn reset(&mut self) -> usize {
        self.env.reset().index()
    }

    /// Places the agent at cell `i`.
    fn set_cell(&mut self, i: usize) -> PyResult<()> {
        let c = cell(&self.env, i)?;
        if self.env.layout().is_wall(c) {
            return Err(PyValueError::new_err(format!("cell: {i} is a wall")));
        }
        self.env.reset_to(c);
        Ok(())
    }

    /// The agent's cell.
    fn agent(&self) -> usize {
        self.env.agent().index()
    }

    /// Applies action `a` (0 right, 1 down, 2 left, 3 up; walls block); the next cell.
    fn step(&mut self, a: usize) -> PyResult<usize> {
        if a >= 4 {
            return Err(PyValueError::new_err(format!(
                "action: {a} is not one of 0, 1, 2, 3"
            )));
        }
        Ok(self.env.step(a).0.index())
    }

    /// `success(cell, goal)`.
    fn success(&self, c: usize, goal: usize) -> PyResult<bool> {
        Ok(FourRooms::success(
            cell(&self.env, c)?,
            cell(&self.env, goal)?,
        ))
    }

    /// `reward(cell, goal)`.
    fn reward(&self, c: usize, goal: usize) -> PyResult<f32> {
        Ok(FourRooms::reward(
            cell(&self.env, c)?,
            cell(&self.env, goal)?,
        ))
    }

    /// The forward goals (cell indices).
    fn goal_states(&self) -> Vec<usize> {
        self.env.goal_states().iter().map(|c| c.index()).collect()
    }

    /// The initial states (cell indices).
    fn initial_states(&self) -> Vec<usize> {
        self.env
            .initial_states()
            .iter()
            .map(|c| c.index())
            .collect()
    }

    /// Free cells (indices).
    fn free_cells(&self) -> Vec<usize> {
        self.env
            .layout()
            .free_cells()
            .iter()
            .map(|c| c.index())
            .collect()
    }

    /// The grid with the agent and `goal` as `height × width × 3` RGB bytes.
    #[pyo3(signature = (goal = None, width = 380, height = 380))]
    fn render(&self, goal: Option<usize>, width: u32, height: u32) -> PyResult<Vec<u8>> {
        let goal = goal.map(|g| cell(&self.env, g)).transpose()?;
        render::grid(&self.env, goal, width, height).map_err(PyValueError::new_err)
    }
}

/// `train(env=None, method=None, seed=None, steps=None, out=None, config=None,
/// preset="paper", sets=(), resume=None, threads=1)`: runs what `risc train` runs (on a
/// thread of its own, without the GIL) and returns the summary as JSON text; on Ctrl-C the
/// run writes a checkpoint and `KeyboardInterrupt` is raised.
#[pyfunction]
#[pyo3(signature = (env = None, method = None, seed = None, steps = None, out = None, config = None, preset = "paper", sets = Vec::new(), resume = None, threads = 1))]
#[allow(clippy::too_many_arguments)]
fn train(
    py: Python<'_>,
    env: Option<&str>,
    method: Option<&str>,
    seed: Option<u64>,
    steps: Option<u64>,
    out: Option<PathBuf>,
    config: Option<PathBuf>,
    preset: &str,
    sets: Vec<String>,
    resume: Option<PathBuf>,
    threads: usize,
) -> PyResult<String> {
    let job = match resume {
        Some(dir) => {
            if env.is_some() || method.is_some() || config.is_some() || !sets.is_empty() {
                return Err(PyValueError::new_err(
                    "resume: a resumed run keeps its own config (no env, method, config or sets)",
                ));
            }
            Job::Resume(dir)
        }
        None => {
            let cfg = resolve(env, method, seed, steps, config, preset, sets)?;
            let dir = out.unwrap_or_else(|| {
                PathBuf::from("runs").join(format!(
                    "{}-{}-s{}",
                    cfg.env.as_str(),
                    cfg.method.as_str(),
                    cfg.seed
                ))
            });
            Job::New(Box::new(cfg), dir)
        }
    };
    let (result, interrupted) = interruptible(py, "trainer", move |stop| job.run(threads, stop))?;
    let (outcome, dir) = result.map_err(py_err)?;
    match outcome {
        Outcome::Finished(s) => {
            serde_json::to_string(&*s).map_err(|e| PyValueError::new_err(format!("summary: {e}")))
        }
        Outcome::Interrupted(step) => Err(interrupted.unwrap_or_else(|| {
            PyKeyboardInterrupt::new_err(format!(
                "interrupted at step {step}; continue with risc.train(resume={:?})",
                dir.display().to_string()
            ))
        })),
    }
}

/// Runs `work` on its own thread while this one, without the GIL, watches for Ctrl-C, which
/// raises the stop flag `work` is given (it then checkpoints and returns): `work`'s result,
/// and the `KeyboardInterrupt` when there was one.
pub(crate) fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    what: &str,
    work: impl FnOnce(&AtomicBool) -> T + Send + 'static,
) -> PyResult<(T, Option<PyErr>)> {
    let stop = Arc::new(AtomicBool::new(false));
    let worker_stop = Arc::clone(&stop);
    let worker = std::thread::spawn(move || work(&worker_stop));
    let mut interrupted = None;
    while !worker.is_finished() {
        py.detach(|| std::thread::sleep(Duration::from_millis(50)));
        if let Err(e) = py.check_signals() {
            stop.store(true, Ordering::SeqCst);
            interrupted = Some(e);
        }
    }
    let result = worker
        .join()
        .map_err(|_| PyValueError::new_err(format!("the {what} thread panicked")))?;
    Ok((result, interrupted))
}

/// What [`train`] hands its worker thread.
enum Job {
    New(Box<ExperimentConfig>, PathBuf),
    Resume(PathBuf),
}

impl Job {
    /// Drives the run to its end or to a stop request, in this thread.
    fn run(self, threads: usize, stop: &AtomicBool) -> risc::Result<(Outcome, PathBuf)> {
        let mut run_dir = match self {
            Job::New(cfg, dir) => RunDir::create(*cfg, &dir)?,
            Job::Resume(dir) => RunDir::open(&dir)?,
        };
        run_dir.run_mut().set_threads(threads.clamp(1, 2));
        let outcome = run_dir.drive(stop, &mut |_, _| {})?;
        Ok((outcome, run_dir.dir().to_path_buf()))
    }
}

fn resolve(
    env: Option<&str>,
    method: Option<&str>,
    seed: Option<u64>,
    steps: Option<u64>,
    config: Option<PathBuf>,
    preset: &str,
    sets: Vec<String>,
) -> PyResult<ExperimentConfig> {
    let file = match config {
        Some(p) => Some((
            std::fs::read_to_string(&p)
                .map_err(|e| PyOSError::new_err(format!("config {}: {e}", p.display())))?,
            p.display().to_string(),
        )),
        None => None,
    };
    let src = ConfigSources {
        env: env.map(|e| parse::<EnvName>("env", e)).transpose()?,
        preset: Some(preset.to_string()),
        file,
        sets,
        method: method.map(|m| parse::<Method>("method", m)).transpose()?,
        seed,
        train_steps: steps,
    };
    ExperimentConfig::resolve(&src).map_err(py_err)
}

/// `check_config(...)`: the effective config as TOML (what `risc train --check` prints),
/// after building the run once.
#[pyfunction]
#[pyo3(signature = (env = None, method = None, seed = None, steps = None, config = None, preset = "paper", sets = Vec::new()))]
fn check_config(
    env: Option<&str>,
    method: Option<&str>,
    seed: Option<u64>,
    steps: Option<u64>,
    config: Option<PathBuf>,
    preset: &str,
    sets: Vec<String>,
) -> PyResult<String> {
    let cfg = resolve(env, method, seed, steps, config, preset, sets)?;
    risc::run::Run::new(cfg.clone()).map_err(py_err)?;
    Ok(cfg.to_toml())
}

/// `run_config(dir)`: a run directory's `config.toml` as JSON text.
#[pyfunction]
fn run_config(dir: PathBuf) -> PyResult<String> {
    let cfg = ExperimentConfig::from_run_dir(&dir).map_err(py_err)?;
    serde_json::to_string(&cfg).map_err(|e| PyValueError::new_err(format!("config: {e}")))
}

/// `horizons(task)`: `(train_horizon, eval_horizon)` of the task's paper preset (EARL's
/// intervention horizon and evaluation horizon).
#[pyfunction]
fn horizons(task: &str) -> PyResult<(u64, usize)> {
    let cfg = ExperimentConfig::resolve(&ConfigSources {
        env: Some(parse("task", task)?),
        ..Default::default()
    })
    .map_err(py_err)?;
    Ok((cfg.train_horizon, cfg.test_max_steps))
}

/// Every task and method name.
#[pyfunction]
fn names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        EnvName::ALL.iter().map(|e| e.as_str()).collect(),
        Method::ALL.iter().map(|m| m.as_str()).collect(),
    )
}

/// `register_method(name, colour, base, parts)`: adds a method made of `base`'s parts with
/// `parts` (JSON of [`risc::config::PartOverrides`]) in place of its own, for this process;
/// returns its name.
#[pyfunction]
fn register_method(name: String, colour: [u8; 3], base: &str, parts: &str) -> PyResult<String> {
    let base = parse::<Method>("base", base)?;
    let with: risc::config::PartOverrides =
        serde_json::from_str(parts).map_err(|e| PyValueError::new_err(format!("parts: {e}")))?;
    let method = Method::register(risc::config::NewMethod {
        name,
        colour,
        parts: risc::config::Parts::Based { base, with },
    })
    .map_err(py_err)?;
    Ok(method.as_str().to_string())
}

/// The build (`risc 0.1.0 (<commit>)`) that checkpoints and configs name.
#[pyfunction]
fn build() -> &'static str {
    risc::run::BUILD
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyContinuousTask>()?;
    m.add_class::<PyFourRooms>()?;
    m.add_class::<PyVectorTask>()?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(check_config, m)?)?;
    m.add_function(wrap_pyfunction!(run_config, m)?)?;
    m.add_function(wrap_pyfunction!(horizons, m)?)?;
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add_function(wrap_pyfunction!(build, m)?)?;
    m.add_function(wrap_pyfunction!(register_method, m)?)?;
    m.add_function(wrap_pyfunction!(report::report, m)?)?;
    m.add_function(wrap_pyfunction!(report::plot, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    Ok(())
}
