//! # hapbrake-py
//!
//! The Python package `hapbrake` (its extension module `hapbrake._native`; the package
//! is `python/`, built by maturin: `pip install ./python`). Each function is a
//! command of the `hapbrake` binary on the same library code, so that Python and the
//! command line give the same numbers:
//!
//! | Python | command | code path |
//! |---|---|---|
//! | `Config.load`, `.to_toml` | `--config`, `--set`, `run --print-config` | `hapbrake_config::load`, `effective_toml` |
//! | `simulate` | `sim --json --log` | `Scenario::from_setup`, `Scenario::run_with` |
//! | `evaluate` | `evaluate --json --runs` | `hapbrake_sim::evaluation` |
//! | `evaluate_devices` | `evaluate --device … --json --runs` | `hapbrake_sim::device_population` |
//! | `Controller.step` | (the loop's step) | `hapbrake_core::Controller::step` |
//! | `analyze` | `analyze` | `hapbrake_cli::analyze::Analyzer` |
//! | `run` | `run --json` | `hapbrake_cli::run::execute_with` |
//! | `read_log` | (`plot` reads logs so) | `hapbrake_record::RecordReader` |
//!
//! Tables reach Python as dicts of numpy arrays built in Rust (`columns.rs`); long calls
//! release the GIL and take Ctrl-C (`wait.rs`); errors are Python exceptions (`errors.rs`),
//! never an abort. docs/python.md is the user's guide, python/tests the tests.

mod analyze;
mod columns;
mod config;
mod controller;
mod convert;
mod errors;
mod evaluate;
mod evaluate_devices;
mod log;
mod run;
mod simulate;
mod wait;

use pyo3::prelude::*;

/// hapbrake's simulator, population, controller, analysis and real-time loop (the Rust
/// extension module; import `hapbrake`).
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<config::Config>()?;
    m.add_class::<simulate::Simulation>()?;
    m.add_class::<evaluate::Evaluation>()?;
    m.add_class::<evaluate_devices::DeviceEvaluation>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<controller::Tick>()?;
    m.add_class::<run::RunResult>()?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_devices::evaluate_devices, m)?)?;
    m.add_function(wrap_pyfunction!(analyze::analyze, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(log::read_log, m)?)?;
    m.add("ConfigError", py.get_type::<errors::ConfigError>())?;
    m.add("RunError", py.get_type::<errors::RunError>())?;
    m.add("EvaluationError", py.get_type::<errors::EvaluationError>())?;
    m.add("COLUMNS", hapbrake_record::COLUMNS.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
