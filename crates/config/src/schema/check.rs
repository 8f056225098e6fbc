//! The range checks the sections use on their own keys, all answering with
//! [`Invalid`]. Bounds are inclusive and the value must be finite; a bound whose f32 form
//! matters (a value the control math takes as `f32`) is chosen so that every allowed value
//! is a normal f32, never rounded to 0 or ∞.

use hapbrake_core::{Invalid, Value};

/// `lo ≤ x ≤ hi`, finite.
pub(crate) fn within(
    field: &'static str,
    x: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), Invalid> {
    Invalid::check_within(field, x, lo, hi, allowed)
}

/// [`within`] for each element of a pair (the error names the element).
pub(crate) fn pair(
    field: &'static str,
    x: [f64; 2],
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), Invalid> {
    for (i, v) in [(0u8, x[0]), (1, x[1])] {
        within(field, v, lo, hi, allowed).map_err(|e| e.at(i))?;
    }
    Ok(())
}

/// A finite, non-zero vector.
pub(crate) fn direction(
    field: &'static str,
    x: [f64; 2],
    allowed: &'static str,
) -> Result<(), Invalid> {
    let len = x[0].hypot(x[1]);
    if len.is_finite() && len > 1e-9 {
        Ok(())
    } else {
        Err(Invalid::new(field, Value::Pair(x[0], x[1]), allowed))
    }
}
