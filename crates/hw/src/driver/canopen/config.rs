//! [`CanopenConfig`]: every setting of the CANopen master, its defaults and its
//! validation — the runtime types only. How a configuration file writes them (the
//! `[canopen]` table and `[canopen.drive1]` … `[canopen.drive8]`: keys, durations as `_ms`
//! keys in milliseconds, unknown keys denied, every key optional with the default of
//! [`CanopenConfig::default`]) is hapbrake-config's schema; this crate knows no file
//! format. [`CanopenConfig::validate`] owns the ranges, which the master checks again at
//! `configure` whoever built the settings, and names any bad value by its configuration
//! key (`canopen.drive2.encoder`: what a user edits), with the shared [`Invalid`] error
//! of hapbrake-core.
//!
//! Default timeouts are grounded on real links, not on the emulator (docs/canopen.md,
//! "Why these timeouts"): a USB full-speed SLCAN adapter moves a frame in one 1 ms USB
//! frame each way, a CiA 402 drive answers a SYNC within a few hundred µs and an SDO
//! within ~1–5 ms (EPOS4: < 1 ms at 1 Mbit/s), and a cycle of two drives needs 0.67 ms
//! of bus time at 1 Mbit/s: so `pdo_timeout_ms = 4`, counted from the SYNC's sending (1 ms
//! USB out + 0.25 ms RPDOs and SYNC + 0.3 ms drive + 0.42 ms TPDOs + 1 ms USB in = 3.0 ms,
//! rounded up; the host's own stalls do not count, [`crate::driver::wait`]). The bus part
//! grows with the drives (0.095 ms of RPDO1 and 0.21 ms of TPDOs per drive at 1 Mbit/s):
//! 3.3 ms for 3 drives, 3.6 ms for 4, 3.9 ms for 5, so the one default of 4 ms holds for
//! 1 to 5 drives; 6 to 8 drives need 4.2 / 4.5 / 4.8 ms (and more than one 1 kHz period of
//! bus time: a lower rate or `velocity_pdo = false`), which docs/canopen.md says. `sdo_timeout_ms =
//! 50` (10× a slow drive's SDO answer, short enough that a wrong node id is named within
//! a fraction of a second), `host_heartbeat_ms = 20` with the drives' consumer timeout
//! `host_heartbeat_timeout_ms = 60` (3 periods: a host that dies is noticed within 60 ms
//! plus the drive's reaction, target ≤ 100 ms; one lost or 40 ms-late heartbeat is
//! tolerated).

use crate::wire::canopen::emcy::{CodePattern, Severity};
use crate::wire::canopen::Emcy;
use hapbrake_core::{Invalid, Value};
use std::path::PathBuf;
use std::time::Duration;

/// Where a drive's encoder increments per revolution come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EncoderResolution {
    /// 0x608F (CiA 402) if the drive has it, else CiA 406 0x6001, else an error naming
    /// both and `increments_per_rev`.
    #[default]
    Auto,
    /// CiA 402 0x608F: sub 1 increments / sub 2 motor revolutions (required).
    Cia402,
    /// CiA 406 0x6001: measuring units per revolution (encoder profile; required).
    Cia406,
    /// Given by `increments_per_rev`; nothing is read.
    Fixed,
}

/// How the drive's position (0x6064) and velocity (0x606C) values become rad and rad/s.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Units {
    /// Position in encoder increments, velocity in increments/s (a drive with the factor
    /// group at its identity, the CiA 402 default).
    #[default]
    Increments,
    /// Read 0x60A8 (SI unit position) and 0x60A9 (SI unit velocity) from the drive:
    /// `prefix, unit, time unit` as in CiA 303-2 (e.g. 0x00B44700 = rpm).
    Si,
    /// Read the factor group: position factor = 0x608F × 0x6091 / 0x6092
    /// (increments per position unit), velocity factor 0x6096 (increments/s per
    /// velocity unit; the position factor if the drive has no 0x6096).
    FactorGroup,
    /// Given: `position_unit_rad` and `velocity_unit_rad_s`.
    Given,
}

/// Settings of one drive (`[canopen.drive1]` … `[canopen.drive8]`).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct DriveOptions {
    /// Source of the encoder resolution.
    pub encoder: EncoderResolution,
    /// Encoder increments per motor (brake shaft) revolution; only with `encoder =
    /// "fixed"` (and required there), 1..=2³¹.
    pub increments_per_rev: Option<u32>,
    /// Units of 0x6064 and 0x606C.
    pub units: Units,
    /// rad per position unit; only with `units = "given"` (required there).
    pub position_unit_rad: Option<f64>,
    /// rad/s per velocity unit; only with `units = "given"` (required there).
    pub velocity_unit_rad_s: Option<f64>,
    /// EDS or DCF file of the drive: before activating, every object the master reads
    /// or writes must exist there with a fitting data type and access.
    pub eds: Option<PathBuf>,
}

/// What an EMCY does to the run (see [`crate::wire::canopen::emcy`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EmcyMode {
    /// Error register bit 0 set → error, else warning ([`Severity::by_register`]).
    #[default]
    Register,
    /// Every EMCY (but `0x00xx` resets) is an error.
    AllErrors,
}

/// The EMCY policy: a mode plus codes that are always warnings or always errors
/// (errors win when a code matches both lists).
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct EmcyPolicy {
    /// The rule for codes in neither list.
    pub mode: EmcyMode,
    /// Always warnings.
    pub warnings: Vec<CodePattern>,
    /// Always errors.
    pub errors: Vec<CodePattern>,
}

impl EmcyPolicy {
    /// The severity of `e` under this policy.
    pub fn classify(&self, e: &Emcy) -> Severity {
        let base = Severity::by_register(e);
        if base == Severity::Reset {
            return base;
        }
        if self.errors.iter().any(|p| p.matches(e.code)) {
            Severity::Error
        } else if self.warnings.iter().any(|p| p.matches(e.code)) {
            Severity::Warning
        } else if self.mode == EmcyMode::AllErrors {
            Severity::Error
        } else {
            base
        }
    }
}

/// The most drives one master drives: `canopen.nodes` takes 1 to 8 ids.
pub const MAX_NODES: usize = 8;

/// Settings of a [`super::CanopenDevice`] (the `[canopen]` section). See the module
/// docs for the defaults' grounds, docs/canopen.md for every key.
#[derive(Clone, Debug, PartialEq)]
pub struct CanopenConfig {
    /// Node ids of the drives of brake 1, brake 2, … : 1 to [`MAX_NODES`] ids,
    /// each 1..=127, all different. Their count must be the device's brakes: 2 for
    /// [`super::CanopenDevice::new`] (the planar run), a described device's `[[brake]]`
    /// count for `hapbrake run --device`.
    pub nodes: Vec<u8>,
    /// Bus bit rate, bit/s (the SLCAN `Sn` code, and the load report).
    pub bitrate: u32,
    /// Timeout of one SDO request/answer.
    pub sdo_timeout: Duration,
    /// How long `read()` waits for the PDOs of one SYNC, counted from the SYNC's sending
    /// (the host's own stalls do not count: [`crate::driver::wait`]).
    pub pdo_timeout: Duration,
    /// How long the SLCAN adapter may take to answer one of its commands (`C`, `Sn`, `O`
    /// at open): [`crate::driver::can::slcan::COMMAND_TIMEOUT`] by default. Only `slcan:`
    /// backends use it; it never bounds anything in the loop.
    pub adapter_timeout: Duration,
    /// How many times `read()` repeats the cycle (RPDOs + SYNC) when the PDOs of a SYNC
    /// did not all come in time, before it reports a timeout.
    pub sync_retries: u32,
    /// Heartbeat producer time written to the drives (0x1017), ms; 0 = off (then the
    /// host cannot see a drive that goes silent between PDOs).
    pub heartbeat_producer_ms: u16,
    /// Heartbeat consumer timeout of the host: a drive silent for longer is an error.
    /// Also the start window: the time after the NMT start within which a drive must
    /// report Operational, and its pre-operational heartbeats are taken as sent before
    /// the start (`super::master`).
    pub heartbeat_timeout: Duration,
    /// Node id of the host's own heartbeat (COB-ID 0x700 + id), 1..=127, not a drive's.
    pub master_node_id: u8,
    /// Period of the host's heartbeat, ms; 0 = no heartbeat, and then neither 0x1016
    /// nor 0x6007 is written: **a host that dies leaves the brakes as they are**.
    pub host_heartbeat_ms: u16,
    /// Consumer heartbeat time written to each drive for the host (0x1016:1), ms: the
    /// drive reacts (0x6007) when the host is silent for longer.
    pub host_heartbeat_timeout_ms: u16,
    /// Abort connection option code written to 0x6007 (CiA 402): 1 fault (the drive's
    /// fault reaction 0x605E), 2 disable voltage (power stage off at once), 3 quick stop
    /// (with `quick_stop_option`).
    pub abort_connection_option: i16,
    /// Quick stop option code written to 0x605A when `abort_connection_option = 3`
    /// (0 = disable the drive function at once); not written otherwise.
    pub quick_stop_option: Option<i16>,
    /// Mode of operation written to 0x6060: 10 (cyclic synchronous torque) or 4
    /// (profile torque).
    pub mode: i8,
    /// How long 0x6061 (mode display) is polled after writing 0x6060.
    pub mode_timeout: Duration,
    /// Write the PDO mapping at configure (off for drives with a fixed mapping, which
    /// must then already be the one of docs/canopen.md).
    pub map_pdos: bool,
    /// Use TPDO2 (velocity actual value 0x606C). Off: TPDO2 is disabled at configure and
    /// the velocity is the position difference over the time between SYNCs, which cuts
    /// the bus load of two drives at 1 Mbit/s, 1 kHz from 66.5 % to 47.5 % (and loses
    /// the frozen-encoder check, which compares position with velocity).
    pub velocity_pdo: bool,
    /// Disable the drives' other PDOs (RPDO2–4, TPDO3–4; bit 31 of 0x14xx:1 / 0x18xx:1)
    /// at configure, so that they do not load the bus.
    pub disable_other_pdos: bool,
    /// Time allowed for `activate()` to reach Operation enabled (NMT Operational after
    /// the start is bounded by `heartbeat_timeout`, the start window).
    pub activate_timeout: Duration,
    /// Ticks with a frozen position while the velocity says it moves before a `Sensor`
    /// error.
    pub max_stale_ticks: u32,
    /// EMCY rule: `"register"` (error register bit 0 → error, else warning) or
    /// `"all-errors"`.
    pub emcy_mode: EmcyMode,
    /// EMCY codes that are always warnings, e.g. `["0x42xx"]`.
    pub emcy_warnings: Vec<CodePattern>,
    /// EMCY codes that are always errors (win over `emcy_warnings`).
    pub emcy_errors: Vec<CodePattern>,
    /// Settings of the drive of brake 1.
    pub drive1: DriveOptions,
    /// Settings of the drive of brake 2.
    pub drive2: DriveOptions,
    /// Settings of the drive of brake 3 (a device of 3 or more brakes).
    pub drive3: DriveOptions,
    /// Settings of the drive of brake 4.
    pub drive4: DriveOptions,
    /// Settings of the drive of brake 5.
    pub drive5: DriveOptions,
    /// Settings of the drive of brake 6.
    pub drive6: DriveOptions,
    /// Settings of the drive of brake 7.
    pub drive7: DriveOptions,
    /// Settings of the drive of brake 8.
    pub drive8: DriveOptions,
}

impl Default for CanopenConfig {
    fn default() -> Self {
        CanopenConfig {
            nodes: vec![1, 2],
            bitrate: 1_000_000,
            sdo_timeout: Duration::from_millis(50),
            pdo_timeout: Duration::from_millis(4),
            adapter_timeout: crate::driver::can::slcan::COMMAND_TIMEOUT,
            sync_retries: 1,
            heartbeat_producer_ms: 50,
            heartbeat_timeout: Duration::from_millis(200),
            master_node_id: 127,
            host_heartbeat_ms: 20,
            host_heartbeat_timeout_ms: 60,
            abort_connection_option: 2,
            quick_stop_option: None,
            mode: crate::wire::canopen::MODE_CST,
            mode_timeout: Duration::from_millis(100),
            map_pdos: true,
            velocity_pdo: true,
            disable_other_pdos: true,
            activate_timeout: Duration::from_millis(500),
            max_stale_ticks: 3,
            emcy_mode: EmcyMode::Register,
            emcy_warnings: Vec::new(),
            emcy_errors: Vec::new(),
            drive1: DriveOptions::default(),
            drive2: DriveOptions::default(),
            drive3: DriveOptions::default(),
            drive4: DriveOptions::default(),
            drive5: DriveOptions::default(),
            drive6: DriveOptions::default(),
            drive7: DriveOptions::default(),
            drive8: DriveOptions::default(),
        }
    }
}

/// A bad value in a [`CanopenConfig`]: the shared shape of hapbrake-core, with the dotted
/// key from the top of the configuration (`canopen.drive2.encoder`), the value found and
/// what is allowed.
pub type ConfigError = Invalid;

impl CanopenConfig {
    /// The timeouts' keys (`sdo_timeout_ms`, … under `[canopen]`), their largest allowed
    /// value (ms; all must be > 0) and the rule [`CanopenConfig::validate`] states; a
    /// configuration's schema (hapbrake-config) refuses a value no `Duration` holds with
    /// the same rule.
    pub const TIMEOUT_LIMITS_MS: [(&'static str, f64, &'static str); 6] = [
        ("sdo_timeout_ms", 10_000.0, "0 < sdo_timeout_ms ≤ 10000 ms"),
        ("pdo_timeout_ms", 1_000.0, "0 < pdo_timeout_ms ≤ 1000 ms"),
        (
            "adapter_timeout_ms",
            10_000.0,
            "0 < adapter_timeout_ms ≤ 10000 ms",
        ),
        (
            "heartbeat_timeout_ms",
            100_000.0,
            "0 < heartbeat_timeout_ms ≤ 100000 ms",
        ),
        (
            "mode_timeout_ms",
            10_000.0,
            "0 < mode_timeout_ms ≤ 10000 ms",
        ),
        (
            "activate_timeout_ms",
            100_000.0,
            "0 < activate_timeout_ms ≤ 100000 ms",
        ),
    ];
}

/// The dotted keys of the timeouts, in [`CanopenConfig::TIMEOUT_LIMITS_MS`]'s order.
const TIMEOUT_KEYS: [&str; 6] = [
    "canopen.sdo_timeout_ms",
    "canopen.pdo_timeout_ms",
    "canopen.adapter_timeout_ms",
    "canopen.heartbeat_timeout_ms",
    "canopen.mode_timeout_ms",
    "canopen.activate_timeout_ms",
];

/// The per-drive keys that are checked, per drive: increments_per_rev,
/// position_unit_rad, velocity_unit_rad_s.
const DRIVE_KEYS: [[&str; 3]; MAX_NODES] = {
    macro_rules! keys {
        ($($n:literal),*) => {[$([
            concat!("canopen.drive", $n, ".increments_per_rev"),
            concat!("canopen.drive", $n, ".position_unit_rad"),
            concat!("canopen.drive", $n, ".velocity_unit_rad_s"),
        ]),*]};
    }
    keys!(1, 2, 3, 4, 5, 6, 7, 8)
};

fn bad(field: &'static str, value: impl Into<Value>, allowed: &'static str) -> Invalid {
    Invalid::new(field, value.into(), allowed)
}

impl CanopenConfig {
    /// The options of drive `i` (0 … 7: `canopen.drive1` … `canopen.drive8`; anything
    /// above is drive 8's).
    pub fn drive(&self, i: usize) -> &DriveOptions {
        match i {
            0 => &self.drive1,
            1 => &self.drive2,
            2 => &self.drive3,
            3 => &self.drive4,
            4 => &self.drive5,
            5 => &self.drive6,
            6 => &self.drive7,
            _ => &self.drive8,
        }
    }

    /// Every drive's options, drive 1 first.
    pub fn drives(&self) -> [&DriveOptions; MAX_NODES] {
        core::array::from_fn(|i| self.drive(i))
    }

    /// The options of the first `N` drives (`canopen.drive1` … `canopen.driveN`), for
    /// [`super::CanopenDevice::with_nodes`].
    pub fn drive_options<const N: usize>(&self) -> [DriveOptions; N] {
        core::array::from_fn(|i| self.drive(i).clone())
    }

    /// `nodes` as the ids of a master of `N` drives, or the line that says the count
    /// differs: `brakes` names what has `N` brakes (e.g. "the configuration's `[brakes]` describe").
    pub fn node_ids<const N: usize>(&self, brakes: &str) -> Result<[u8; N], String> {
        <[u8; N]>::try_from(self.nodes.as_slice()).map_err(|_| {
            let ids: Vec<String> = self.nodes.iter().map(u8::to_string).collect();
            let example: Vec<String> = (1..=N).map(|i| i.to_string()).collect();
            format!(
                "canopen.nodes = [{}] has {} node id(s), {brakes} {N} brake(s): give one node id per brake, in the brakes' order, e.g. canopen.nodes = [{}] (docs/canopen.md, \"How many nodes\")",
                ids.join(", "),
                self.nodes.len(),
                example.join(", ")
            )
        })
    }

    /// The EMCY policy of the `emcy_*` keys.
    pub fn emcy_policy(&self) -> EmcyPolicy {
        EmcyPolicy {
            mode: self.emcy_mode,
            warnings: self.emcy_warnings.clone(),
            errors: self.emcy_errors.clone(),
        }
    }

    /// Every bad value, in key order (empty: valid).
    pub fn errors(&self) -> Vec<Invalid> {
        let mut e = Vec::new();
        if !(1..=MAX_NODES).contains(&self.nodes.len()) {
            e.push(bad(
                "canopen.nodes",
                self.nodes.len() as u64,
                "1 to 8 node ids (the list's length), one per brake",
            ));
        }
        for (i, &id) in (0u8..).zip(&self.nodes) {
            if !(1..=127).contains(&id) {
                e.push(bad("canopen.nodes", id, "1 ≤ node id ≤ 127").at(i));
            }
        }
        if let [a, b] = self.nodes[..] {
            if a == b {
                e.push(bad(
                    "canopen.nodes",
                    Value::Pair(a.into(), b.into()),
                    "two different node ids",
                ));
            }
        } else if let Some((i, &id)) = (0u8..).zip(&self.nodes).find(|(i, id)| {
            self.nodes
                .get(..usize::from(*i))
                .is_some_and(|before| before.contains(id))
        }) {
            e.push(
                bad(
                    "canopen.nodes",
                    id,
                    "different node ids, one drive per brake",
                )
                .at(i),
            );
        }
        if !crate::wire::slcan::BITRATES.contains(&self.bitrate) {
            e.push(bad(
                "canopen.bitrate",
                self.bitrate,
                "one of 10000, 20000, 50000, 100000, 125000, 250000, 500000, 800000, 1000000 bit/s",
            ));
        }
        for (((_, hi, allowed), key), d) in
            Self::TIMEOUT_LIMITS_MS.into_iter().zip(TIMEOUT_KEYS).zip([
                self.sdo_timeout,
                self.pdo_timeout,
                self.adapter_timeout,
                self.heartbeat_timeout,
                self.mode_timeout,
                self.activate_timeout,
            ])
        {
            let v = d.as_secs_f64() * 1e3;
            if !(v > 0.0 && v <= hi) {
                e.push(bad(key, v, allowed));
            }
        }
        if self.sync_retries > 10 {
            e.push(bad(
                "canopen.sync_retries",
                self.sync_retries,
                "0 ≤ sync_retries ≤ 10",
            ));
        }
        if self.heartbeat_producer_ms > 0
            && self.heartbeat_timeout.as_secs_f64() * 1e3 <= f64::from(self.heartbeat_producer_ms)
        {
            e.push(
                bad(
                    "canopen.heartbeat_timeout_ms",
                    self.heartbeat_timeout.as_secs_f64() * 1e3,
                    "more than heartbeat_producer_ms (≥ 2× is usual)",
                )
                .with(
                    "canopen.heartbeat_producer_ms",
                    self.heartbeat_producer_ms.into(),
                ),
            );
        }
        if !(1..=127).contains(&self.master_node_id) || self.nodes.contains(&self.master_node_id) {
            e.push(bad(
                "canopen.master_node_id",
                self.master_node_id,
                "1 ≤ id ≤ 127, not one of canopen.nodes",
            ));
        }
        if self.host_heartbeat_ms > 1000 {
            e.push(bad(
                "canopen.host_heartbeat_ms",
                self.host_heartbeat_ms,
                "0 (off) or 1 ≤ host_heartbeat_ms ≤ 1000 ms",
            ));
        }
        if self.host_heartbeat_ms > 0
            && u32::from(self.host_heartbeat_timeout_ms) < 2 * u32::from(self.host_heartbeat_ms)
        {
            e.push(
                bad(
                    "canopen.host_heartbeat_timeout_ms",
                    self.host_heartbeat_timeout_ms,
                    "at least 2 × host_heartbeat_ms (3 × is the default)",
                )
                .with("canopen.host_heartbeat_ms", self.host_heartbeat_ms.into()),
            );
        }
        if !(1..=3).contains(&self.abort_connection_option) {
            e.push(bad(
                "canopen.abort_connection_option",
                self.abort_connection_option,
                "1 (fault), 2 (disable voltage) or 3 (quick stop)",
            ));
        }
        if let Some(q) = self.quick_stop_option {
            if self.abort_connection_option != 3 {
                e.push(bad(
                    "canopen.quick_stop_option",
                    q,
                    "only with abort_connection_option = 3",
                ));
            } else if !(0..=8).contains(&q) {
                e.push(bad(
                    "canopen.quick_stop_option",
                    q,
                    "0 ≤ quick_stop_option ≤ 8 (CiA 402)",
                ));
            }
        }
        if self.mode != crate::wire::canopen::MODE_CST
            && self.mode != crate::wire::canopen::MODE_PROFILE_TORQUE
        {
            e.push(bad(
                "canopen.mode",
                self.mode,
                "10 (cyclic synchronous torque) or 4 (profile torque)",
            ));
        }
        if self.max_stale_ticks == 0 {
            e.push(bad("canopen.max_stale_ticks", 0u32, "≥ 1"));
        }
        for (d, [inc_key, pos_key, vel_key]) in self.drives().into_iter().zip(DRIVE_KEYS) {
            match (d.encoder, d.increments_per_rev) {
                (EncoderResolution::Fixed, None) => e.push(bad(
                    inc_key,
                    Value::Missing,
                    "required with encoder = \"fixed\": 1 ≤ increments_per_rev ≤ 2147483648",
                )),
                (EncoderResolution::Fixed, Some(n)) if !(1..=1 << 31).contains(&n) => {
                    e.push(bad(inc_key, n, "1 ≤ increments_per_rev ≤ 2147483648"))
                }
                (EncoderResolution::Fixed, Some(_)) | (_, None) => {}
                (_, Some(n)) => e.push(bad(inc_key, n, "only with encoder = \"fixed\"")),
            }
            let given = d.units == Units::Given;
            for (key, v) in [
                (pos_key, d.position_unit_rad),
                (vel_key, d.velocity_unit_rad_s),
            ] {
                match v {
                    None if given => e.push(bad(
                        key,
                        Value::Missing,
                        "required with units = \"given\": a finite number ≠ 0",
                    )),
                    Some(x) if !given => e.push(bad(key, x, "only with units = \"given\"")),
                    Some(x) if !(x.is_finite() && x != 0.0) => {
                        e.push(bad(key, x, "a finite number ≠ 0"))
                    }
                    _ => {}
                }
            }
        }
        e
    }

    /// `Ok` or the first bad value.
    pub fn validate(&self) -> Result<(), Invalid> {
        match self.errors().into_iter().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn defaults_are_valid_and_bad_values_name_their_key() {
        assert_eq!(CanopenConfig::default().errors(), vec![]);
        let c = CanopenConfig {
            master_node_id: 2,
            ..CanopenConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "canopen.master_node_id");
        let mut c = CanopenConfig::default();
        c.drive2.encoder = EncoderResolution::Fixed;
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "canopen.drive2.increments_per_rev");
        assert!(e.to_string().contains("required with encoder"), "{e}");
        c.drive2.increments_per_rev = Some(4096);
        c.validate().unwrap();
        c.host_heartbeat_timeout_ms = 30;
        assert_eq!(
            c.validate().unwrap_err().field,
            "canopen.host_heartbeat_timeout_ms"
        );
        let c = CanopenConfig {
            quick_stop_option: Some(0),
            ..CanopenConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "canopen.quick_stop_option");
        let mut c = CanopenConfig::default();
        c.drive1.units = Units::Given;
        c.drive1.position_unit_rad = Some(1e-3);
        assert_eq!(
            c.validate().unwrap_err().field,
            "canopen.drive1.velocity_unit_rad_s"
        );
    }

    #[test]
    fn emcy_policy_lists_override_the_register_rule() {
        let e = |code, register| Emcy {
            code,
            register,
            vendor: [0; 5],
        };
        let mut p = EmcyPolicy::default();
        assert_eq!(p.classify(&e(0x4210, 0x09)), Severity::Error);
        p.warnings.push(CodePattern::parse("0x42xx").unwrap());
        assert_eq!(p.classify(&e(0x4210, 0x09)), Severity::Warning);
        p.errors.push(CodePattern::exact(0x4210));
        assert_eq!(p.classify(&e(0x4210, 0x00)), Severity::Error);
        p.mode = EmcyMode::AllErrors;
        assert_eq!(p.classify(&e(0x3210, 0x00)), Severity::Error);
        assert_eq!(p.classify(&e(0x0000, 0x00)), Severity::Reset);
    }

    proptest! {
        #[test]
        fn validate_never_panics(nodes in proptest::collection::vec(any::<u8>(), 0..10), master in any::<u8>(),
                                 hb in any::<u16>(), hbt in any::<u16>(), abort in any::<i16>(),
                                 mode in any::<i8>(), inc in proptest::option::of(any::<u32>()),
                                 pos in proptest::option::of(any::<f64>())) {
            let mut c = CanopenConfig {
                nodes, master_node_id: master, host_heartbeat_ms: hb,
                host_heartbeat_timeout_ms: hbt, abort_connection_option: abort, mode,
                ..CanopenConfig::default()
            };
            c.drive1.increments_per_rev = inc;
            c.drive2.position_unit_rad = pos;
            let errs = c.errors();
            prop_assert_eq!(errs.is_empty(), c.validate().is_ok());
            for e in errs {
                prop_assert!(e.field.starts_with("canopen."));
            }
        }
    }
}
