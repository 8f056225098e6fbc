//! `[canopen]`, `[canopen.drive1]` … `[canopen.drive8]`: the CANopen master's settings
//! (`--backend can:IFACE`, `slcan:PATH`).
//!
//! **The schema is here; the settings are hapbrake-hw's**, as for `[serial]`
//! ([`super::serial`], whose module docs give the reasons): the runtime types
//! ([`CanopenConfig`], [`DriveOptions`] and their enums) hold the master's values, its
//! defaults and its checks ([`CanopenConfig::validate`], which the master runs again at
//! `configure`, and `check_timing` against the loop period); this module says how a file
//! writes them — the keys, durations as `_ms` keys in milliseconds, the enums' names in
//! kebab-case, EMCY code patterns as strings (`"0x42xx"`), unknown keys denied, every
//! key optional with the master's default. serde's remote derive reads a file straight
//! into the runtime types ([`CanopenKeys`], [`DriveKeys`] and the enums' mirrors).

use std::path::PathBuf;
use std::time::Duration;

use hapbrake_hw::driver::canopen::{
    CanopenConfig, DriveOptions, EmcyMode, EncoderResolution, Units,
};
use hapbrake_hw::wire::canopen::emcy::CodePattern;
use serde::{Deserialize, Serialize};

/// `canopen.driveN.encoder`: [`EncoderResolution`]'s names.
#[derive(Serialize, Deserialize)]
#[serde(remote = "EncoderResolution", rename_all = "kebab-case")]
pub enum EncoderKeys {
    /// `"auto"`.
    Auto,
    /// `"cia402"`.
    Cia402,
    /// `"cia406"`.
    Cia406,
    /// `"fixed"`.
    Fixed,
}

/// `canopen.driveN.units`: [`Units`]' names.
#[derive(Serialize, Deserialize)]
#[serde(remote = "Units", rename_all = "kebab-case")]
pub enum UnitsKeys {
    /// `"increments"`.
    Increments,
    /// `"si"`.
    Si,
    /// `"factor-group"`.
    FactorGroup,
    /// `"given"`.
    Given,
}

/// `canopen.emcy_mode`: [`EmcyMode`]'s names.
#[derive(Serialize, Deserialize)]
#[serde(remote = "EmcyMode", rename_all = "kebab-case")]
pub enum EmcyModeKeys {
    /// `"register"`.
    Register,
    /// `"all-errors"`.
    AllErrors,
}

/// The keys of `[canopen.drive1]` … `[canopen.drive8]`: serde's remote derive of
/// [`DriveOptions`].
#[derive(Serialize, Deserialize)]
#[serde(
    remote = "DriveOptions",
    deny_unknown_fields,
    default = "DriveOptions::default"
)]
pub struct DriveKeys {
    /// `encoder`.
    #[serde(with = "EncoderKeys")]
    pub encoder: EncoderResolution,
    /// `increments_per_rev`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub increments_per_rev: Option<u32>,
    /// `units`.
    #[serde(with = "UnitsKeys")]
    pub units: Units,
    /// `position_unit_rad`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_unit_rad: Option<f64>,
    /// `velocity_unit_rad_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_unit_rad_s: Option<f64>,
    /// `eds`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eds: Option<PathBuf>,
}

/// The keys of `[canopen]`: serde's remote derive of [`CanopenConfig`] (see the module
/// docs; every field is the runtime type's, under its configuration key).
#[derive(Serialize, Deserialize)]
#[serde(
    remote = "CanopenConfig",
    deny_unknown_fields,
    default = "CanopenConfig::default"
)]
pub struct CanopenKeys {
    /// `nodes`: 1 … 8 node ids, one per brake (docs/canopen.md, "How many nodes"); the
    /// count is checked against the device's brakes where the run builds its master (2
    /// for the planar configuration, the `[[brake]]` count of a `--device` description).
    #[serde(deserialize_with = "nodes::deserialize")]
    pub nodes: Vec<u8>,
    /// `bitrate`, bit/s.
    pub bitrate: u32,
    /// `sdo_timeout_ms`.
    #[serde(
        rename = "sdo_timeout_ms",
        serialize_with = "ms::serialize",
        deserialize_with = "ms::sdo_timeout_ms"
    )]
    pub sdo_timeout: Duration,
    /// `pdo_timeout_ms`.
    #[serde(
        rename = "pdo_timeout_ms",
        serialize_with = "ms::serialize",
        deserialize_with = "ms::pdo_timeout_ms"
    )]
    pub pdo_timeout: Duration,
    /// `adapter_timeout_ms`.
    #[serde(
        rename = "adapter_timeout_ms",
        serialize_with = "ms::serialize",
        deserialize_with = "ms::adapter_timeout_ms"
    )]
    pub adapter_timeout: Duration,
    /// `sync_retries`.
    pub sync_retries: u32,
    /// `heartbeat_producer_ms`.
    pub heartbeat_producer_ms: u16,
    /// `heartbeat_timeout_ms`.
    #[serde(
        rename = "heartbeat_timeout_ms",
        serialize_with = "ms::serialize",
        deserialize_with = "ms::heartbeat_timeout_ms"
    )]
    pub heartbeat_timeout: Duration,
    /// `master_node_id`.
    pub master_node_id: u8,
    /// `host_heartbeat_ms`.
    pub host_heartbeat_ms: u16,
    /// `host_heartbeat_timeout_ms`.
    pub host_heartbeat_timeout_ms: u16,
    /// `abort_connection_option`.
    pub abort_connection_option: i16,
    /// `quick_stop_option`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quick_stop_option: Option<i16>,
    /// `mode`.
    pub mode: i8,
    /// `mode_timeout_ms`.
    #[serde(
        rename = "mode_timeout_ms",
        serialize_with = "ms::serialize",
        deserialize_with = "ms::mode_timeout_ms"
    )]
    pub mode_timeout: Duration,
    /// `map_pdos`.
    pub map_pdos: bool,
    /// `velocity_pdo`.
    pub velocity_pdo: bool,
    /// `disable_other_pdos`.
    pub disable_other_pdos: bool,
    /// `activate_timeout_ms`.
    #[serde(
        rename = "activate_timeout_ms",
        serialize_with = "ms::serialize",
        deserialize_with = "ms::activate_timeout_ms"
    )]
    pub activate_timeout: Duration,
    /// `max_stale_ticks`.
    pub max_stale_ticks: u32,
    /// `emcy_mode`.
    #[serde(with = "EmcyModeKeys")]
    pub emcy_mode: EmcyMode,
    /// `emcy_warnings`.
    #[serde(with = "patterns")]
    pub emcy_warnings: Vec<CodePattern>,
    /// `emcy_errors`.
    #[serde(with = "patterns")]
    pub emcy_errors: Vec<CodePattern>,
    /// `[canopen.drive1]`.
    #[serde(with = "DriveKeys")]
    pub drive1: DriveOptions,
    /// `[canopen.drive2]`.
    #[serde(with = "DriveKeys")]
    pub drive2: DriveOptions,
    /// `[canopen.drive3]` (brake 3 of a described device).
    #[serde(with = "DriveKeys")]
    pub drive3: DriveOptions,
    /// `[canopen.drive4]`.
    #[serde(with = "DriveKeys")]
    pub drive4: DriveOptions,
    /// `[canopen.drive5]`.
    #[serde(with = "DriveKeys")]
    pub drive5: DriveOptions,
    /// `[canopen.drive6]`.
    #[serde(with = "DriveKeys")]
    pub drive6: DriveOptions,
    /// `[canopen.drive7]`.
    #[serde(with = "DriveKeys")]
    pub drive7: DriveOptions,
    /// `[canopen.drive8]`.
    #[serde(with = "DriveKeys")]
    pub drive8: DriveOptions,
}

/// `canopen.nodes`: a list of 1 … 8 node ids (one per brake), 1 … 127, all different.
/// Each way to get it wrong is one line naming the key. A list of two is left to
/// [`CanopenConfig::validate`] for its range and distinctness (its messages). The count
/// against the device's brakes is the run's ([`CanopenConfig::node_ids`]).
mod nodes {
    use serde::{Deserialize, Deserializer};

    fn list(v: &[i64]) -> String {
        let items: Vec<String> = v.iter().map(i64::to_string).collect();
        format!("[{}]", items.join(", "))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        use serde::de::Error;
        let v = Vec::<i64>::deserialize(d)?;
        if !(1..=8).contains(&v.len()) {
            return Err(D::Error::custom(format!(
                "canopen.nodes = {} is invalid: allowed 1 to 8 node ids, one per brake (it has {})",
                list(&v),
                v.len()
            )));
        }
        let pair = v.len() == 2;
        if let Some((i, &id)) = v
            .iter()
            .enumerate()
            .find(|(_, &id)| !(0..=255).contains(&id) || (!pair && !(1..=127).contains(&id)))
        {
            return Err(D::Error::custom(format!(
                "canopen.nodes = {} is invalid: allowed 1 ≤ node id ≤ 127 (canopen.nodes[{i}] = {id})",
                list(&v)
            )));
        }
        if !pair {
            if let Some((i, &id)) = v
                .iter()
                .enumerate()
                .find(|(i, id)| v.get(..*i).is_some_and(|before| before.contains(id)))
            {
                return Err(D::Error::custom(format!(
                    "canopen.nodes = {} is invalid: allowed different node ids (node {id} again at [{i}]), one drive per brake",
                    list(&v)
                )));
            }
        }
        // every id is in 0 ..= 255 (checked above)
        Ok(v.iter().map(|&id| id as u8).collect())
    }
}

/// Durations as milliseconds (f64) in the file. A value no `Duration` can hold
/// (negative, not finite) is refused here, with the key, the value and the range as
/// [`CanopenConfig::validate`] would say them ([`CanopenConfig::TIMEOUT_LIMITS_MS`]); the
/// rest is left to `validate`.
mod ms {
    use serde::{Deserialize, Deserializer, Serializer};
    use std::time::Duration;

    use hapbrake_hw::driver::canopen::CanopenConfig;

    pub fn serialize<S: Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(d.as_secs_f64() * 1e3)
    }

    fn de<'de, D: Deserializer<'de>>(d: D, key: &str) -> Result<Duration, D::Error> {
        let v = f64::deserialize(d)?;
        let allowed = CanopenConfig::TIMEOUT_LIMITS_MS
            .iter()
            .find(|(k, _, _)| *k == key)
            .map_or("a duration in ms", |(_, _, a)| *a);
        if !(v.is_finite() && (0.0..=1e9).contains(&v)) {
            return Err(serde::de::Error::custom(format!(
                "canopen.{key} = {} is invalid: allowed {allowed}",
                hapbrake_core::number::Shortest(v)
            )));
        }
        Ok(Duration::from_secs_f64(v * 1e-3))
    }

    macro_rules! field {
        ($($name:ident),*) => {$(
            pub fn $name<'de, D: Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
                de(d, stringify!($name))
            }
        )*};
    }
    field!(
        sdo_timeout_ms,
        pdo_timeout_ms,
        adapter_timeout_ms,
        heartbeat_timeout_ms,
        mode_timeout_ms,
        activate_timeout_ms
    );
}

/// EMCY code patterns as strings (`"0x42xx"`, [`CodePattern::parse`]).
mod patterns {
    use hapbrake_hw::wire::canopen::emcy::CodePattern;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(p: &[CodePattern], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(p.iter().map(|p| p.to_string()))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<CodePattern>, D::Error> {
        let v = Vec::<String>::deserialize(d)?;
        v.iter()
            .map(|s| {
                CodePattern::parse(s).map_err(|e| serde::de::Error::custom(format!("`{s}`: {e}")))
            })
            .collect()
    }
}
