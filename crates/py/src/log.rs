//! `hapbrake.read_log`: a CSV log (`hapbrake run --log`, `hapbrake sim --log`) as the same
//! dict of numpy arrays `simulate` gives, read by the record crate's reader.

use hapbrake_record::{AxisRecord, Columns, RecordReader};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::columns::log_dict;

/// Read a hapbrake CSV log: one numpy array per column of the record (docs/log.md), the
/// columns a log lacks as unknown (NaN), whatever their order in the file.
#[pyfunction]
pub fn read_log<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let shown = path.display().to_string();
    // Err(true, …): the file could not be opened (OSError); Err(false, …): not a log
    type Read = (Columns, Option<Vec<AxisRecord>>);
    let table = py.detach(|| -> Result<Read, (bool, String)> {
        let file = std::fs::File::open(&path).map_err(|e| (true, format!("{shown}: {e}")))?;
        let bad = |e: &dyn std::fmt::Display| (false, format!("{shown}: {e}"));
        let mut r = RecordReader::new(std::io::BufReader::new(file)).map_err(|e| bad(&e))?;
        let mut t = Columns::default();
        let mut axes: Option<Vec<AxisRecord>> = r.has_axes().then(Vec::new);
        for rec in r.axis_records() {
            let (rec, a) = rec.map_err(|e| bad(&e))?;
            t.push(&rec);
            if let (Some(v), Some(a)) = (axes.as_mut(), a) {
                v.push(a);
            }
        }
        Ok((t, axes))
    });
    let table = table.map_err(|(io, e)| {
        if io {
            PyOSError::new_err(e)
        } else {
            PyValueError::new_err(e)
        }
    })?;
    let (table, axes) = table;
    let out = log_dict(py, table)?;
    if let Some(axes) = axes {
        axis_columns(py, &out, &axes)?;
    }
    Ok(out)
}

/// The axis columns (docs/log.md, "Other devices") into `out`: `float32` for the
/// controller's values, `float64` for the torques written and the hand force.
fn axis_columns(py: Python<'_>, out: &Bound<'_, PyDict>, a: &[AxisRecord]) -> PyResult<()> {
    use numpy::PyArray1;
    type Of<T> = (&'static str, fn(&AxisRecord) -> T);
    let f32s: [Of<f32>; 14] = [
        ("z", |r| r.z),
        ("vz", |r| r.vz),
        ("fve_z", |r| r.fve_z),
        ("fvec_z", |r| r.fvec_z),
        ("q3", |r| r.q3),
        ("q4", |r| r.q4),
        ("qdot3", |r| r.qdot3),
        ("qdot4", |r| r.qdot4),
        ("tau_vec3", |r| r.tau_vec3),
        ("tau_vec4", |r| r.tau_vec4),
        ("tau_alpha3", |r| r.tau_alpha3),
        ("tau_alpha4", |r| r.tau_alpha4),
        ("tau_cmd3", |r| r.tau_cmd3),
        ("tau_cmd4", |r| r.tau_cmd4),
    ];
    for (name, f) in f32s {
        out.set_item(
            name,
            PyArray1::from_vec(py, a.iter().map(f).collect::<Vec<f32>>()),
        )?;
    }
    let f64s: [Of<f64>; 3] = [
        ("fh_z", |r| r.fh_z),
        ("tau3", |r| r.tau3),
        ("tau4", |r| r.tau4),
    ];
    for (name, f) in f64s {
        out.set_item(
            name,
            PyArray1::from_vec(py, a.iter().map(f).collect::<Vec<f64>>()),
        )?;
    }
    Ok(())
}
