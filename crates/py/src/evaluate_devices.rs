//! `hapbrake.evaluate_devices`: `hapbrake evaluate --device FILE|CLASS|all` as a function
//! — the same classes (`hapbrake_cli::evaluate::device_classes`), populations and table
//! (`hapbrake_sim::device_population::evaluate`), on rayon's pool on a thread of its own
//! while the caller waits with the GIL released.

use hapbrake_core::ControllerKind;
use hapbrake_sim::device_population::{evaluate, DeviceReport};
use hapbrake_sim::device_sim::DeviceVerdict;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;

use crate::columns::{to_dict, Table};
use crate::convert::json;
use crate::errors::{config_message, EvaluationError};
use crate::wait::{wait, Waited};

/// The result of `evaluate_devices`.
#[pyclass(module = "hapbrake", name = "DeviceEvaluation", frozen)]
pub struct DeviceEvaluation {
    /// The report: a dict equal to `hapbrake evaluate --device … --json`'s object
    /// (members, seed, duration_s, rows: one per class × controller × VE rate with
    /// passive_pct, smooth_pct, the penetration's median and p95, …; skipped).
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// One row per run (class × member × controller × VE rate), one numpy array per
    /// column: `class`, `member` and the run's verdict (`controller`, `ve_rate_hz`,
    /// `min_energy_n`, `passive`, `smooth`, `max_penetration`, …: `evaluate --runs`).
    #[pyo3(get)]
    runs: Py<PyDict>,
    /// The table `hapbrake evaluate --device` prints.
    #[pyo3(get)]
    table: String,
}

#[pymethods]
impl DeviceEvaluation {
    fn __str__(&self) -> String {
        self.table.clone()
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let s = self.summary.bind(py);
        Ok(format!(
            "<DeviceEvaluation of {} members per class, seed {}>",
            s.get_item("members")?,
            s.get_item("seed")?
        ))
    }
}

/// One row of the runs table.
#[derive(Serialize)]
struct Run<'a> {
    class: &'static str,
    member: u32,
    #[serde(flatten)]
    verdict: &'a DeviceVerdict,
}

/// Every controller on a seeded population of each device class (`hapbrake evaluate
/// --device`; docs/devices.md) and return a DeviceEvaluation.
///
/// device: a description file, a model's name (`rotary-1dof`, `linear-1dof`,
/// `redundant-planar`, `spatial-rrp`: its shipped description) or `all`. members: per
/// class, 1-100000. seed: the populations' seed. ve_rates: Hz (10-100, dividing 1000).
/// controllers: names (default all four). duration: simulated seconds per run,
/// 0 < duration <= 600.
///
/// Runs that ended in a fault raise EvaluationError (its `evaluation` is the result); a
/// bad description raises ConfigError, a bad argument ValueError.
#[pyfunction]
#[pyo3(signature = (device="all", members=200, seed=1, ve_rates=vec![100.0, 20.0], controllers=None, duration=10.0))]
pub fn evaluate_devices(
    py: Python<'_>,
    device: &str,
    members: u32,
    seed: u64,
    ve_rates: Vec<f64>,
    controllers: Option<Vec<String>>,
    duration: f64,
) -> PyResult<DeviceEvaluation> {
    let kinds = match controllers {
        None => ControllerKind::ALL.to_vec(),
        Some(names) => names
            .iter()
            .map(|n| {
                n.parse::<ControllerKind>()
                    .map_err(|e| PyValueError::new_err(format!("controllers: {e}")))
            })
            .collect::<PyResult<Vec<_>>>()?,
    };
    if let Some(m) = hapbrake_cli::evaluate::device_plan_error(members, duration, &ve_rates) {
        // the command line's line, without its flag's dashes
        return Err(PyValueError::new_err(
            m.trim_start_matches("--").to_string(),
        ));
    }
    let (classes, skipped) = hapbrake_cli::evaluate::device_classes(device)
        .map_err(|e| config_message(py, e.message))?;
    let work = move || -> Result<(DeviceReport, Table), String> {
        let report = evaluate(&classes, members, seed, &kinds, &ve_rates, duration);
        let mut runs = Table::with_capacity(report.runs.len());
        for (class, member, verdict) in &report.runs {
            runs.push(&Run {
                class,
                member: *member,
                verdict,
            })
            .map_err(|e| format!("the runs table: {e}"))?;
        }
        Ok((report, runs))
    };
    let (report, runs) = match wait(py, "evaluate_devices", work, |_| Ok(()), || {})? {
        Waited::Done(r) => r.map_err(PyRuntimeError::new_err)?,
        Waited::Stopped(e, _) => return Err(e),
    };
    let mut v =
        serde_json::to_value(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(o) = v.as_object_mut() {
        o.insert("skipped".into(), serde_json::json!(skipped));
    }
    let out = DeviceEvaluation {
        summary: json(py, &v.to_string())?.unbind(),
        runs: to_dict(py, runs.into_columns())?.unbind(),
        table: report.table(),
    };
    let faults: usize = report.rows.iter().map(|r| r.errors).sum();
    if faults > 0 {
        let err = EvaluationError::new_err(format!(
            "{faults} runs ended with a fault (the runs table's `error` column has each)"
        ));
        err.value(py).setattr("evaluation", out)?;
        return Err(err);
    }
    Ok(out)
}
