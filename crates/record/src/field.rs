//! How the column types are written and read: an unknown float is an empty field (NaN in
//! memory), a boolean is `0`/`1`, the region is its contract label.
//!
//! Reading is lenient where the meaning is unambiguous (`true`/`false` for a boolean, a
//! region's numeric [`Region::code`]) and strict everywhere else: a field that is not what
//! its column says is an error that names it.

use std::fmt;

use hapbrake_core::fme::Region;
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serializer};

/// Every region, for reading a label back ([`Region::as_str`] is the one table of names).
const REGIONS: [Region; 4] = [
    Region::None,
    Region::Full,
    Region::Approximate,
    Region::Active,
];

/// `f64` columns: NaN ↔ empty field.
pub mod nan64 {
    use super::*;

    /// NaN (an unknown value), the default of a column missing from a log.
    pub fn nan64() -> f64 {
        f64::NAN
    }

    /// Write NaN as an empty field, any other value as the shortest text that reads back
    /// to the same bits.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_nan() {
            s.serialize_none()
        } else {
            s.serialize_f64(*v)
        }
    }

    /// Read an empty field as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}
pub use nan64::nan64;

/// `f32` columns: NaN ↔ empty field.
pub mod nan32 {
    use super::*;

    /// NaN (an unknown value), the default of a column missing from a log.
    pub fn nan32() -> f32 {
        f32::NAN
    }

    /// Write NaN as an empty field, any other value as the shortest text that reads back
    /// to the same `f32`.
    pub fn serialize<S: Serializer>(v: &f32, s: S) -> Result<S::Ok, S::Error> {
        if v.is_nan() {
            s.serialize_none()
        } else {
            s.serialize_f32(*v)
        }
    }

    /// Read an empty field as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN))
    }
}
pub use nan32::nan32;

struct BitVisitor;

impl<'de> Visitor<'de> for BitVisitor {
    type Value = Option<bool>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("0 or 1")
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Option<bool>, E> {
        Ok(Some(v))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Option<bool>, E> {
        match v {
            0 => Ok(Some(false)),
            1 => Ok(Some(true)),
            _ => Err(E::invalid_value(de::Unexpected::Unsigned(v), &self)),
        }
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Option<bool>, E> {
        Err(E::invalid_value(de::Unexpected::Signed(v), &self))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Option<bool>, E> {
        Err(E::invalid_value(de::Unexpected::Float(v), &self))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Option<bool>, E> {
        match v {
            "" => Ok(None),
            "0" | "false" => Ok(Some(false)),
            "1" | "true" => Ok(Some(true)),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }

    fn visit_none<E: de::Error>(self) -> Result<Option<bool>, E> {
        Ok(None)
    }

    fn visit_unit<E: de::Error>(self) -> Result<Option<bool>, E> {
        Ok(None)
    }
}

/// Boolean columns: `0`/`1`.
pub mod bit {
    use super::*;

    /// Write `0` or `1`.
    pub fn serialize<S: Serializer>(v: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(u8::from(*v))
    }

    /// Read `0`/`1` (or `false`/`true`); an empty field is an error.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        d.deserialize_any(BitVisitor)?
            .ok_or_else(|| de::Error::invalid_value(de::Unexpected::Str(""), &BitVisitor))
    }
}

/// Boolean columns a writer may not know: `0`/`1`, or empty.
pub mod opt_bit {
    use super::*;

    /// Write `0`, `1` or an empty field.
    pub fn serialize<S: Serializer>(v: &Option<bool>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(b) => s.serialize_u8(u8::from(*b)),
            None => s.serialize_none(),
        }
    }

    /// Read `0`/`1` (or `false`/`true`) or an empty field.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
        d.deserialize_any(BitVisitor)
    }
}

/// The `region` column: [`Region::as_str`].
pub mod region {
    use super::*;

    struct RegionVisitor;

    impl<'de> Visitor<'de> for RegionVisitor {
        type Value = Region;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("none, full, approximate or active")
        }

        fn visit_str<E: de::Error>(self, v: &str) -> Result<Region, E> {
            REGIONS
                .into_iter()
                .find(|r| r.as_str() == v)
                .ok_or_else(|| E::invalid_value(de::Unexpected::Str(v), &self))
        }

        fn visit_u64<E: de::Error>(self, v: u64) -> Result<Region, E> {
            REGIONS
                .into_iter()
                .find(|r| u64::from(r.code()) == v)
                .ok_or_else(|| E::invalid_value(de::Unexpected::Unsigned(v), &self))
        }
    }

    /// Write the region's label.
    pub fn serialize<S: Serializer>(r: &Region, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(r.as_str())
    }

    /// Read a label (or a [`Region::code`]).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Region, D::Error> {
        d.deserialize_any(RegionVisitor)
    }
}
