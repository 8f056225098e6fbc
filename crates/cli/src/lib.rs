//! Library half of the `hapbrake` binary: one module per subcommand, the arguments they
//! share ([`args`]), what to do about device errors ([`hints`]) and the exit codes
//! ([`ExitCode`]). The configuration pipeline is `hapbrake-config` (re-exported as
//! [`config`]), the real-time runtime `hapbrake-rt`, the device emulator `hapbrake-emu`;
//! this crate is their command line. The contract it keeps — subcommands, flags, JSON
//! keys, CSV columns, exit codes — is docs/cli.md.
//!
//! Every subcommand module exposes `#[derive(clap::Args)] pub struct XArgs` and
//! `pub fn run(args: XArgs) -> Result<T, E>` where `T: Into<ExitCode>` (`()` means
//! [`ExitCode::Success`]) and `E: Into<CliError>` (any `std::error::Error + 'static`, or
//! a [`CliError`] carrying its own exit code; for a plain message use
//! [`CliError::new`]). The binary turns that result into the process's exit code with
//! [`finish`], printing one `hapbrake: error: …` line on stderr.

use std::fmt;

pub mod analyze;
pub mod args;
pub mod backend;
pub mod emulate;
pub mod evaluate;
pub mod hints;
pub mod plot;
pub mod probe;
pub mod reshape;
pub mod run;
pub mod sim_cmd;
pub mod sweep;
pub mod ve;
pub mod view;

/// The configuration pipeline (`hapbrake-config`).
pub use hapbrake_config as config;

/// The process exit codes of `hapbrake`; distinct per cause, listed in `hapbrake --help`
/// and docs/cli.md.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ExitCode {
    /// 0: the command completed.
    Success = 0,
    /// 1: any other error (I/O on a log or output file, an internal error).
    Failure = 1,
    /// 2: bad command line or configuration (clap's usage errors use 2 as well), or a
    /// device that is not the configured one (its brake count, torque limit, counts per
    /// revolution), found before any braking.
    Usage = 2,
    /// 3: the device failed (configure, activate, read or write); brakes were released.
    Device = 3,
    /// 4: a safety fault released the brakes: a NaN or jumping sensor, a declared sensor
    /// missing, the device's clock running backwards, leaving the workspace, a singular
    /// configuration, too many consecutive missed deadlines, a stall of the host with
    /// `loop.on_stall = "stop"`, the passivity guard.
    Fault = 4,
    /// 5: interrupted by SIGINT (Ctrl-C) or SIGTERM; brakes were released.
    Interrupted = 5,
}

impl ExitCode {
    /// The numeric code.
    pub fn code(self) -> u8 {
        self as u8
    }
}

impl From<&hapbrake_rt::ExitReason> for ExitCode {
    /// The process exit code of a run that ended for `reason`.
    fn from(reason: &hapbrake_rt::ExitReason) -> Self {
        use hapbrake_rt::{ExitReason, Fault};
        match reason {
            ExitReason::Completed => ExitCode::Success,
            ExitReason::Interrupted => ExitCode::Interrupted,
            ExitReason::LogFailed => ExitCode::Failure,
            ExitReason::Fault(Fault::Device { .. }) => ExitCode::Device,
            // the device is not the configured one (a count, a limit, counts per
            // revolution): the configuration's error, found before any braking
            ExitReason::Incompatible => ExitCode::Usage,
            ExitReason::Fault(_) => ExitCode::Fault,
        }
    }
}

impl From<()> for ExitCode {
    fn from(_: ()) -> Self {
        ExitCode::Success
    }
}

impl From<ExitCode> for std::process::ExitCode {
    fn from(c: ExitCode) -> Self {
        std::process::ExitCode::from(c.code())
    }
}

/// The exit-code table shown after `hapbrake --help`.
pub const EXIT_CODES_HELP: &str = "\
Exit codes:
  0  completed
  1  other error (I/O, internal): the log could not be written or stalled (with
     loop.on_log_error = \"stop\" the brakes were released at once)
  2  usage or configuration error, or a device that does not match the
     configuration (brake count, limits; found before any braking)
  3  device error (brakes released), or the device did not confirm the release
     (the brake may still be engaged)
  4  safety fault released the brakes (sensor NaN/jump/speed, a declared sensor
     missing, the device clock running backwards, left workspace, singular
     configuration, consecutive missed deadlines, a stall with loop.on_stall =
     \"stop\", passivity guard)
  5  interrupted by SIGINT/SIGTERM (brakes released)";

/// An error with the exit code it should end the process with.
///
/// Deliberately not a `std::error::Error`, so that every `std::error::Error` converts into
/// it (with [`ExitCode::Failure`], or [`ExitCode::Usage`] for a
/// [`config::ConfigError`]).
#[derive(Debug)]
pub struct CliError {
    /// The exit code.
    pub code: ExitCode,
    /// The one-line message printed after `hapbrake: error: `.
    pub message: String,
}

impl CliError {
    /// An error with an explicit exit code.
    pub fn new(code: ExitCode, message: impl fmt::Display) -> Self {
        CliError {
            code,
            message: message.to_string(),
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl<E: std::error::Error + 'static> From<E> for CliError {
    fn from(e: E) -> Self {
        let any: &dyn std::any::Any = &e;
        let code = if any.is::<config::ConfigError>() {
            ExitCode::Usage
        } else {
            ExitCode::Failure
        };
        // Include the source chain so that the one line says everything.
        let mut message = e.to_string();
        let mut src = e.source();
        while let Some(s) = src {
            let s_msg = s.to_string();
            if !message.contains(&s_msg) {
                message.push_str(": ");
                message.push_str(&s_msg);
            }
            src = s.source();
        }
        CliError { code, message }
    }
}

/// `t` as a JSON value, its numbers as serde_json writes them: an `f32` in its shortest
/// form (`0.565`), not widened with noise (`0.5649999976158142`) as `serde_json::to_value`
/// does.
pub fn json_value<T: serde::Serialize>(t: &T) -> Result<serde_json::Value, CliError> {
    let text = serde_json::to_string(t)
        .map_err(|e| CliError::new(ExitCode::Failure, format!("cannot write JSON: {e}")))?;
    serde_json::from_str(&text)
        .map_err(|e| CliError::new(ExitCode::Failure, format!("cannot write JSON: {e}")))
}

/// A command-line error from clap as one `hapbrake: error: …` line on stderr (exit 2),
/// like every other error; `--help` and `--version` print as clap prints them (exit 0).
pub fn clap_error(e: clap::Error) -> std::process::ExitCode {
    use clap::error::ErrorKind as K;
    match e.kind() {
        K::DisplayHelp | K::DisplayVersion | K::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            if e.kind() == K::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::Usage.into()
            } else {
                ExitCode::Success.into()
            }
        }
        _ => {
            // clap's message, its tips and the usage, on one line
            let text = e.render().to_string();
            let mut line = String::new();
            let mut usage = None;
            for l in text.lines().map(str::trim) {
                if l.is_empty() || l.starts_with("For more information") {
                    continue;
                }
                if let Some(u) = l.strip_prefix("Usage: ") {
                    usage = Some(u.to_string());
                    continue;
                }
                let l = l.trim_start_matches("error: ");
                if !line.is_empty() {
                    let continued = l.starts_with('[') || l.starts_with('-') || line.ends_with(':');
                    line.push_str(if continued { " " } else { "; " });
                }
                line.push_str(l);
            }
            if let Some(u) = usage {
                line.push_str(&format!("; usage: {u}"));
            }
            eprintln!("hapbrake: error: {line}; see --help");
            ExitCode::Usage.into()
        }
    }
}

/// Turn a subcommand's result into the process exit code, printing one
/// `hapbrake: error: …` line on stderr for an error.
pub fn finish<T: Into<ExitCode>, E: Into<CliError>>(r: Result<T, E>) -> std::process::ExitCode {
    match r {
        Ok(t) => t.into().into(),
        Err(e) => {
            let e: CliError = e.into();
            eprintln!("hapbrake: error: {}", e.message);
            e.code.into()
        }
    }
}
