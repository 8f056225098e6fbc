//! [`Invalid`]: the one shape of "this value is not allowed" in hapbrake.
//!
//! Every type that constrains its values checks them itself and answers with an
//! [`Invalid`] naming the field, the rejected value and what is allowed:
//!
//! - core: [`ControllerConfig::validate`](crate::ControllerConfig::validate) and its
//!   builder (fields as the Rust struct names them: `delta_e_nd`, `torque_limit[1]`);
//! - hapbrake-sim: `SimParams::validate` (`sim.hand.stiffness_n_m`);
//! - hapbrake-hw: `CanopenConfig::validate` (`canopen.nodes[0]`), and the serial
//!   settings;
//! - hapbrake-rt: the `[loop]` settings;
//! - hapbrake-config: every section of a configuration file (`kinematics.l1`).
//!
//! A type that is a section of a configuration names its fields by their dotted key from
//! the top of the file, so that the message is what the user must edit; hapbrake-config
//! adds *where* the value came from (file and line, or the `--set` that gave it).
//!
//! It is `no_std` and allocation-free: the field and the allowed text are `&'static str`,
//! the value a [`Value`] that formats without f32 noise or 300-digit expansions
//! ([`crate::number`]). Its `Display` is one line:
//! `kinematics.l1 = -0.15 is invalid: allowed 0.001 ≤ l1 ≤ 10 m`.
//!
//! ```
//! use hapbrake_core::{Invalid, Value};
//! let e = Invalid::new("controller.rate_hz", Value::F64(1e308), "1 ≤ rate_hz ≤ 100000 Hz");
//! assert_eq!(e.to_string(), "controller.rate_hz = 1e308 is invalid: allowed 1 ≤ rate_hz ≤ 100000 Hz");
//! let e = Invalid::new("brakes.torque_limit", Value::F32(-0.565), "torque_limit ≥ 0 N·m").at(1);
//! assert_eq!(e.to_string(), "brakes.torque_limit[1] = -0.565 is invalid: allowed torque_limit ≥ 0 N·m");
//! ```

use core::fmt;

use crate::number::Shortest;

/// A rejected value: which field, the value, and what is allowed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Invalid {
    /// The field: a dotted configuration key (`kinematics.l1`) for a section of a
    /// configuration, else the Rust field (`delta_e_nd`).
    pub field: &'static str,
    /// The element of an array field (`torque_limit[1]`), if the value is one.
    pub index: Option<u8>,
    /// The rejected value.
    pub value: Value,
    /// What is allowed (a range with its unit, or a rule).
    pub allowed: &'static str,
    /// Another value the rule depends on, shown after the rule:
    /// `… allowed a divisor of controller.rate_hz (controller.rate_hz = 1000)`.
    pub context: Option<(&'static str, Value)>,
}

impl Invalid {
    /// `field = value` is not `allowed`.
    pub const fn new(field: &'static str, value: Value, allowed: &'static str) -> Self {
        Invalid {
            field,
            index: None,
            value,
            allowed,
            context: None,
        }
    }

    /// `Ok` when `x` is finite and `lo ≤ x ≤ hi` (inclusive), else `field = x` is not
    /// `allowed`: the one range check that the configuration sections share (hapbrake-rt's
    /// `[loop]`, hapbrake-config's schema).
    ///
    /// ```
    /// use hapbrake_core::Invalid;
    /// assert!(Invalid::check_within("loop.max_qdot_rad_s", 500.0, 1e-3, 1e5, "0.001–100000 rad/s").is_ok());
    /// let e = Invalid::check_within("loop.max_qdot_rad_s", f64::NAN, 1e-3, 1e5, "0.001–100000 rad/s");
    /// assert_eq!(e.unwrap_err().field, "loop.max_qdot_rad_s");
    /// ```
    pub fn check_within(
        field: &'static str,
        x: f64,
        lo: f64,
        hi: f64,
        allowed: &'static str,
    ) -> Result<(), Invalid> {
        if x.is_finite() && lo <= x && x <= hi {
            Ok(())
        } else {
            Err(Invalid::new(field, Value::F64(x), allowed))
        }
    }

    /// The same, for element `index` of the array `field`.
    #[must_use]
    pub const fn at(mut self, index: u8) -> Self {
        self.index = Some(index);
        self
    }

    /// The same, naming another value `name = value` that the rule depends on.
    #[must_use]
    pub const fn with(mut self, name: &'static str, value: Value) -> Self {
        self.context = Some((name, value));
        self
    }
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.field)?;
        if let Some(i) = self.index {
            write!(f, "[{i}]")?;
        }
        write!(f, " = {} is invalid: allowed {}", self.value, self.allowed)?;
        if let Some((name, v)) = self.context {
            write!(f, " ({name} = {v})")?;
        }
        Ok(())
    }
}

impl core::error::Error for Invalid {}

/// A rejected value, as the user wrote it (or as close as a number gets).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A single-precision number (shown in its shortest f32 form: `0.565`).
    F32(f32),
    /// A double-precision number (shortest form, with an exponent when long: `1e308`).
    F64(f64),
    /// A pair, e.g. a 2-D point or vector.
    Pair(f64, f64),
    /// A signed integer.
    Int(i64),
    /// An unsigned integer.
    Uint(u64),
    /// A boolean.
    Bool(bool),
    /// A fixed word, shown quoted: `"auto"`.
    Word(&'static str),
    /// The value is absent (shown as `(missing)`).
    Missing,
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Value::F32(x) => write!(f, "{}", Shortest(x)),
            Value::F64(x) => write!(f, "{}", Shortest(x)),
            Value::Pair(a, b) => write!(f, "[{}, {}]", Shortest(a), Shortest(b)),
            Value::Int(i) => write!(f, "{i}"),
            Value::Uint(u) => write!(f, "{u}"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Word(w) => write!(f, "\"{w}\""),
            Value::Missing => f.write_str("(missing)"),
        }
    }
}

impl From<f32> for Value {
    fn from(x: f32) -> Self {
        Value::F32(x)
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Self {
        Value::F64(x)
    }
}

impl From<bool> for Value {
    fn from(b: bool) -> Self {
        Value::Bool(b)
    }
}

macro_rules! from_int {
    ($($t:ty => $v:ident),*) => {$(
        impl From<$t> for Value {
            fn from(x: $t) -> Self {
                Value::$v(x.into())
            }
        }
    )*};
}
from_int!(u8 => Uint, u16 => Uint, u32 => Uint, u64 => Uint, i8 => Int, i16 => Int, i32 => Int, i64 => Int);

impl From<usize> for Value {
    fn from(x: usize) -> Self {
        Value::Uint(u64::try_from(x).unwrap_or(u64::MAX))
    }
}
