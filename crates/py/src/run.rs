//! `hapbrake.run`: `hapbrake run` as a function — the command line's own code path
//! (`hapbrake_cli::run::execute_with`: the configuration with the backend's overlays,
//! the checks, the backend opened, `hapbrake-rt`'s runner, the summary) on a thread of
//! its own, while the calling thread waits with the GIL released.
//!
//! Ctrl-C: the package installs no signal handler. Python's own SIGINT handler raises
//! `KeyboardInterrupt` in the waiting thread (`Python::check_signals` between slices of
//! 20 ms); the wait then raises the run's stop flags ([`StopFlags::raise`]: the loop ends
//! at its next tick, a driver's wait at once), waits for the run to end — brakes
//! released, the log whole and flushed — and re-raises the `KeyboardInterrupt` with the
//! run's result as its `result` attribute.

use hapbrake_cli::run::{execute_with, RunArgs, RunResult as Done, StopFlags};
use hapbrake_cli::ExitCode;
use pyo3::prelude::*;

use crate::config::{or_default, parse_backend};
use crate::convert::json;
use crate::errors::{config_message, RunError};
use crate::wait::{wait, Waited};

/// What a run did.
#[pyclass(module = "hapbrake", name = "RunResult", frozen)]
pub struct RunResult {
    /// The summary: a dict equal to `hapbrake run --json`'s object (docs/cli.md lists its
    /// keys: ticks, missed_deadlines, jitter_us, exit_reason, state, log_written, …).
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// The exit code `hapbrake run` would end with (0: completed; docs/cli.md).
    #[pyo3(get)]
    exit_code: u8,
    /// Why the run did not complete (None when it did).
    #[pyo3(get)]
    error: Option<String>,
    /// The summary in one line, as `hapbrake run` prints it on a terminal.
    #[pyo3(get)]
    line: String,
}

#[pymethods]
impl RunResult {
    fn __repr__(&self) -> String {
        format!("<RunResult exit_code={}: {}>", self.exit_code, self.line)
    }
}

fn result(py: Python<'_>, r: &Done) -> PyResult<Py<RunResult>> {
    Py::new(
        py,
        RunResult {
            summary: json(py, &r.summary.to_string())?.unbind(),
            exit_code: r.code.code(),
            error: r.message.clone(),
            line: r.line.clone(),
        },
    )
}

/// Run the real-time control loop (`hapbrake run`).
#[pyfunction]
#[pyo3(signature = (config=None, backend="sim", duration=None, controller=None, log=None, force=false, no_rt=false, no_spin=false, naive_sleep=false, lockstep=false, device=None))]
#[allow(clippy::too_many_arguments)]
pub fn run(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    backend: &str,
    duration: Option<f64>,
    controller: Option<&str>,
    log: Option<std::path::PathBuf>,
    force: bool,
    no_rt: bool,
    no_spin: bool,
    naive_sleep: bool,
    lockstep: bool,
    device: Option<std::path::PathBuf>,
) -> PyResult<Py<RunResult>> {
    let config = or_default(config)?;
    let controller = controller
        .map(|c| {
            c.parse::<hapbrake_core::ControllerKind>()
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("controller: {e}")))
        })
        .transpose()?;
    let args = RunArgs {
        backend: parse_backend(backend)?,
        device,
        cfg: config.args(),
        controller,
        duration,
        log,
        force,
        json: true,
        no_rt,
        no_spin,
        naive_sleep,
        lockstep,
        print_config: false,
        live: Default::default(),
        // no --ve flag: a config's `[ve] enabled = true` still attaches a VE (docs/ve.md)
        ve: None,
    };
    let flags = StopFlags::default();
    let given = flags.clone();
    let work = move || execute_with(&args, move || Ok(given), None);
    let (stopped, r) = match wait(py, "run", work, |_| Ok(()), || flags.raise())? {
        Waited::Done(r) => (None, r),
        Waited::Stopped(e, r) => (Some(e), r),
    };
    let r = match r {
        Ok(r) => r,
        Err(e) => {
            return Err(match stopped {
                Some(s) => s,
                None if e.code == ExitCode::Usage => config_message(py, e.message),
                None => {
                    let err = RunError::new_err(e.message);
                    err.value(py).setattr("exit_code", e.code.code())?;
                    err.value(py).setattr("result", py.None())?;
                    err
                }
            })
        }
    };
    let out = result(py, &r)?;
    if let Some(e) = stopped {
        e.value(py).setattr("result", out)?;
        return Err(e);
    }
    if r.code == ExitCode::Success {
        return Ok(out);
    }
    let err = RunError::new_err(r.message.clone().unwrap_or_else(|| r.line.clone()));
    err.value(py).setattr("exit_code", r.code.code())?;
    err.value(py).setattr("result", out)?;
    Err(err)
}
