//! `hapbrake run`: the real-time control loop on a device or on the simulated arm.
//!
//! The backend is chosen here, once, and the loop is monomorphised for it
//! ([`drive`] is generic over `D: Device`; no `dyn` in the loop). The runtime itself is
//! `hapbrake-rt` ([`hapbrake_rt::Runner`]); this module is the command line around it:
//!
//! 1. load and resolve the configuration (`hapbrake-config`; on the sim backend with the
//!    simulated device's overlay; exit 2 on any invalid value). The backend's timeouts
//!    are checked against the loop period ([`crate::backend::check`]: the blind bound, the
//!    rate against the board's watchdog or the drives' heartbeat consumer), and the log
//!    path against the run's inputs ([`check_log_path`]: never the configuration or the
//!    device; an existing file only with `--force`);
//! 2. install the SIGINT/SIGTERM flags ([`hapbrake_rt::signal`]; a second Ctrl-C kills at
//!    once): one for the loop, one that the driver checks inside its waits ([`StopFlags`];
//!    [`execute_with`] takes the caller's instead, as the Python package does);
//! 3. open the backend ([`crate::backend`]; exit 3 when it cannot be opened, with a hint);
//! 4. open the log and hand the run's configuration ([`Setup::run_config`], with the
//!    flags as [`LoopFlags`]) to [`hapbrake_rt::Runner::start`] (telemetry — its size
//!    checked against the machine, exit 2 naming `loop.log_buffer` — the logger thread,
//!    then SCHED_FIFO, mlockall, CPU pinning), printing its warnings;
//! 5. [`hapbrake_rt::Runner::run`]: configure → check → activate → loop → release +
//!    deactivate, the log complete and flushed;
//! 6. print the summary (`--json`: one JSON object on stdout, its keys in docs/cli.md),
//!    exit with the code of the reason (docs/cli.md, "Exit codes").

pub mod device;

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hapbrake_config::{effective_toml, LoopFlags, Overlay, Setup};
use hapbrake_core::{
    AnyEnvironment, AnyKinematics, Controller, ControllerKind, Device, Environment,
};
use hapbrake_rt::{no_truth, RunReport, Runner, StartError};
use hapbrake_ve::VeSummary;

use crate::args::{controller_flag, controller_kind, ConfigArgs};
use crate::hints::{Link, LinkFacts};
use crate::ve::Attachment;
use crate::{CliError, ExitCode};

/// The backend names (`sim`, `serial:PATH`, `can:IFACE`, `slcan:PATH`) are
/// [`crate::backend`]'s; re-exported here so that `hapbrake_cli::run::Backend` keeps
/// resolving (transitional).
pub use crate::backend::Backend;

/// Parse `--backend` ([`crate::backend::parse`]; transitional, as [`Backend`]).
pub fn parse_backend(s: &str) -> Result<Backend, String> {
    crate::backend::parse(s)
}

/// Arguments of `hapbrake run` (docs/cli.md).
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Device backend: sim, serial:PATH, can:IFACE (SocketCAN) or slcan:PATH.
    #[arg(long, default_value = "sim", value_parser = crate::backend::parse)]
    pub backend: Backend,
    /// Drive this described device (TOML, docs/devices.md: a knob, a linear brake, the
    /// spatial arm, PTER) instead of the configuration's planar one: its kinematics,
    /// brakes, encoders and its class's environment (sim or serial:PATH).
    #[arg(long, value_name = "FILE")]
    pub device: Option<PathBuf>,
    /// The configuration.
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Controller (default: the configuration's controller.kind).
    #[arg(long, value_name = "KIND", value_parser = controller_kind())]
    pub controller: Option<ControllerKind>,
    /// Run for this many seconds. Default: the simulated hand's whole path on the sim
    /// backend, until Ctrl-C on hardware.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Write the per-tick CSV log here (a new file: an existing one only with --force;
    /// never a file the run reads).
    #[arg(long, value_name = "FILE.csv")]
    pub log: Option<PathBuf>,
    /// Let --log overwrite an existing file (never the configuration or the device).
    #[arg(long)]
    pub force: bool,
    /// Print one JSON summary object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Do not ask for SCHED_FIFO, mlockall, CPU pinning or /dev/cpu_dma_latency.
    #[arg(long)]
    pub no_rt: bool,
    /// Do not busy-wait before deadlines (sleep only).
    #[arg(long)]
    pub no_spin: bool,
    /// For comparison: the naive loop, `std::thread::sleep(T)` after each tick (relative
    /// sleeps, drifts; lateness is then measured against wake + T).
    #[arg(long)]
    pub naive_sleep: bool,
    /// The simulated device in virtual time: each tick as soon as the last one ended, no
    /// real-time setup, no timing measured; the same numbers as in real time without a
    /// stall, in a fraction of the duration (--backend sim only).
    #[arg(long, conflicts_with = "naive_sleep")]
    pub lockstep: bool,
    /// Print the effective configuration (the file or the default, the overlays of the
    /// backend and the --set overrides applied, every default filled in, a comment on each
    /// value naming where it came from) as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// The live view (`--view [ADDR]`, `--view-linger S`; docs/view.md).
    #[command(flatten)]
    pub live: crate::view::LiveViewArgs,
    /// Take the scene from a VE process at ADDR: udp:HOST:PORT (127.0.0.1:7400 by
    /// default), unix:PATH, or HOST:PORT (docs/ve.md; stands for ve.enabled, ve.transport
    /// and ve.address).
    #[arg(long, value_name = "ADDR", value_parser = crate::ve::parse_address)]
    pub ve: Option<hapbrake_ve::Address>,
}

impl RunArgs {
    /// The configuration of this run: on the sim backend with the simulated device's
    /// overlay (its ΔE_nd and deadband where the user did not choose them).
    pub fn setup(&self) -> Result<Setup, CliError> {
        let overlays: &[Overlay] = if self.backend == Backend::Sim {
            &[Overlay::SIM_DEVICE]
        } else {
            &[]
        };
        let mut flags = controller_flag(self.controller);
        flags.extend(crate::ve::ve_flag(self.ve.as_ref()));
        Ok(self.cfg.load(flags, overlays)?)
    }
}

/// What a run did: its exit code, the summary (the `--json` object) and, when it did not
/// complete, the one-line reason.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The process exit code.
    pub code: ExitCode,
    /// The summary object (`ticks`, `jitter_us`, `exit_reason`, …).
    pub summary: RunJson,
    /// The same in one line, for a terminal.
    pub line: String,
    /// Why the run did not complete (printed as `hapbrake: error: …`).
    pub message: Option<String>,
}

/// `hapbrake run`: run the loop, print the summary (JSON on stdout with `--json`, one
/// line on stderr otherwise); the exit code says how it ended.
pub fn run(args: RunArgs) -> Result<ExitCode, CliError> {
    if args.print_config {
        print!("{}", effective_toml(&args.setup()?)?);
        return Ok(ExitCode::Success);
    }
    if let (Some(_), Some(device)) = (&args.live.view, &args.device) {
        return Err(CliError::new(
            ExitCode::Usage,
            format!(
                "--view with --device {}: the live view draws the configuration's planar arm, not a described device: drop --view and replay the run's --log with `hapbrake plot` (docs/log.md, \"Other devices\")",
                device.display()
            ),
        ));
    }
    let mut live = match &args.live.view {
        Some(_) => Some(crate::view::Live::run(
            &args.live,
            &args.setup()?,
            &args.backend.to_string(),
        )?),
        None => None,
    };
    let r = execute_with(&args, StopFlags::signals, live.as_mut())?;
    if args.json {
        println!("{}", r.summary);
    } else {
        eprintln!("hapbrake run: {}", r.line);
    }
    if let Some(view) = live {
        view.finish(crate::json_value(&r.summary)?);
    }
    match r.message {
        Some(m) if r.code != ExitCode::Success => Err(CliError::new(r.code, m)),
        _ => Ok(r.code),
    }
}

/// Run the loop and return its result without printing it. Errors before the loop
/// (configuration, opening the device, the log file) are `Err`. SIGINT and SIGTERM end
/// the run ([`StopFlags::signals`]).
pub fn execute(args: &RunArgs) -> Result<RunResult, CliError> {
    execute_with(args, StopFlags::signals, None)
}

/// The flags that end a run early, with the brakes released: `stop` is read by the loop
/// once per tick, `waits` cuts a driver's waits short (see [`hapbrake_rt::signal`]).
#[derive(Clone, Debug, Default)]
pub struct StopFlags {
    /// Ends the loop.
    pub stop: Arc<AtomicBool>,
    /// Ends a driver's wait for the device; lowered again before the final deactivate.
    pub waits: Arc<AtomicBool>,
}

impl StopFlags {
    /// Flags that SIGINT and SIGTERM raise (a second signal ends the process at once):
    /// `hapbrake run`'s.
    pub fn signals() -> Result<StopFlags, CliError> {
        let stop = install_signal_flag()?;
        let waits = hapbrake_rt::signal::wait_interrupt().map_err(|e| {
            CliError::new(
                ExitCode::Failure,
                format!("cannot install the signal handler: {e}"),
            )
        })?;
        Ok(StopFlags { stop, waits })
    }

    /// Raise both: the run ends at its next tick (or wait), the brakes released.
    pub fn raise(&self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.waits.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// [`execute`] with the caller's stop flags, made by `flags` once the configuration, the
/// backend's timing and the log path are checked (where `execute` installs its signal
/// handlers). The Python package's `hapbrake.run` gives flags that no signal handler
/// touches and raises them itself on `KeyboardInterrupt`: the interpreter keeps its own
/// SIGINT handling. `live`: the run's records also handed to a live view (`--view`).
pub fn execute_with(
    args: &RunArgs,
    flags: impl FnOnce() -> Result<StopFlags, CliError>,
    mut live: Option<&mut crate::view::Live>,
) -> Result<RunResult, CliError> {
    let setup = args.setup()?;
    setup.realtime("hapbrake run")?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0 && d <= 1e7) {
            return Err(CliError::new(
                ExitCode::Usage,
                format!(
                    "--duration {} is invalid: allowed 0 < S ≤ 1e7 s",
                    hapbrake_core::number::Shortest(d)
                ),
            ));
        }
    }
    if args.lockstep && args.backend != Backend::Sim {
        return Err(CliError::new(
            ExitCode::Usage,
            format!(
                "--lockstep runs the loop in virtual time, which only the simulated device follows: drop it for --backend {}",
                args.backend
            ),
        ));
    }
    if setup.ve.enabled && args.lockstep {
        return Err(CliError::new(
            ExitCode::Usage,
            "--lockstep runs the loop in virtual time and a VE process runs in real time: drop one of them (docs/ve.md)",
        ));
    }
    // a described device (`--device FILE`) or the configuration's planar one
    let target = match &args.device {
        Some(path) => {
            if setup.ve.enabled || setup.environment.scene().is_some() {
                return Err(CliError::new(
                    ExitCode::Usage,
                    format!(
                        "--device {}: a described device renders its class's environment; scenes and the VE process are planar: drop --ve / the [scene]",
                        path.display()
                    ),
                ));
            }
            Target::Described(
                path.display().to_string(),
                Box::new(hapbrake_config::load_device(path)?),
            )
        }
        None => Target::Planar(setup.build_controller()?),
    };
    crate::backend::check(&setup, &args.backend)?;
    check_log_path(args, &setup)?;
    let StopFlags { stop, waits } = flags()?;
    if let Some(l) = live.as_deref_mut() {
        l.set_stop(stop.clone());
    }
    let tap = live.and_then(crate::view::Live::take_tap);
    let ctrl = match target {
        Target::Planar(ctrl) => ctrl,
        Target::Described(path, file) => {
            return device::execute(args, &setup, &path, &file, &stop, waits, tap)
        }
    };
    match crate::ve::start(&setup, &stop)? {
        None => open_and_drive(
            args,
            &setup,
            ctrl,
            &stop,
            waits,
            tap,
            &mut hapbrake_rt::NoInput,
        ),
        Some(mut link) => {
            let scene =
                hapbrake_ve::VeScene::from_environment(&setup.environment).map_err(|e| {
                    CliError::new(
                        ExitCode::Usage,
                        format!("environment: cannot be the VE's starting scene: {e}"),
                    )
                })?;
            let cfg = *ctrl.config();
            let ctrl = Controller::new(*ctrl.kinematics(), scene, cfg)
                .map_err(|e| CliError::new(ExitCode::Usage, format!("the VE's controller: {e}")))?;
            open_and_drive(args, &setup, ctrl, &stop, waits, tap, &mut link)
        }
    }
}

/// What a run drives: the configuration's planar device (its controller), or a described
/// one (`--device FILE`: its path as given and its description).
#[allow(
    clippy::large_enum_variant,
    reason = "one per run, moved into the loop at once: the controller lives on the stack there anyway"
)]
enum Target {
    Planar(Controller<AnyKinematics, AnyEnvironment>),
    Described(String, Box<hapbrake_config::schema::DeviceFile>),
}

/// Open `args`' backend and [`drive_with`] it, the run carrying `attached` (the VE's
/// link, or nothing) and `tap` (the live view's, or none).
fn open_and_drive<E, A>(
    args: &RunArgs,
    setup: &Setup,
    ctrl: Controller<AnyKinematics, E>,
    stop: &AtomicBool,
    waits: Arc<AtomicBool>,
    tap: Option<hapbrake_rt::Tap>,
    attached: &mut A,
) -> Result<RunResult, CliError>
where
    E: Environment<Task = hapbrake_core::Vec2>,
    A: Attachment<E>,
{
    match &args.backend {
        Backend::Sim => {
            let (dev, default_duration) = crate::backend::open_sim(setup)?;
            let duration = args.duration.or(Some(default_duration));
            let truth = |d: &hapbrake_sim::SimDevice| d.tick_columns();
            drive_with(
                dev, setup, ctrl, args, duration, stop, None, truth, tap, attached,
            )
        }
        Backend::Serial(path) => {
            let mut dev = crate::backend::open_serial(path, setup.serial.clone())?;
            dev.set_interrupt(Some(waits.clone()));
            drive_with(
                &mut dev,
                setup,
                ctrl,
                args,
                args.duration,
                stop,
                Some(waits),
                no_truth,
                tap,
                attached,
            )
        }
        Backend::Can(iface) => {
            planar_nodes(setup)?;
            let bus = crate::backend::open_socketcan(iface)?;
            let mut dev = hapbrake_hw::can::canopen::CanopenDevice::new(bus, setup.canopen.clone());
            let r = drive_with(
                &mut dev,
                setup,
                ctrl,
                args,
                args.duration,
                stop,
                None,
                no_truth,
                tap,
                attached,
            );
            canopen_warnings(&mut dev, r)
        }
        Backend::Slcan(path) => {
            planar_nodes(setup)?;
            let c = setup.canopen.clone();
            let bus = crate::backend::open_slcan(
                path,
                c.bitrate,
                Some(c.adapter_timeout),
                Some(waits.clone()),
            )?;
            let mut dev = hapbrake_hw::can::canopen::CanopenDevice::new(bus, c);
            let r = drive_with(
                &mut dev,
                setup,
                ctrl,
                args,
                args.duration,
                stop,
                Some(waits),
                no_truth,
                tap,
                attached,
            );
            canopen_warnings(&mut dev, r)
        }
    }
}

/// The planar configuration's drives: `canopen.nodes` must hold its 2 brakes' ids (a list
/// of another length is valid for a `--device` description of that many brakes); the
/// line names the key, where it was set and both counts (exit 2, before the bus is opened).
fn planar_nodes(setup: &Setup) -> Result<(), CliError> {
    setup
        .canopen
        .node_ids::<2>("the configuration's [brakes] describe")
        .map(drop)
        .map_err(|line| {
            CliError::new(
                ExitCode::Usage,
                format!(
                    "{}: {line}; or drive a device of that many brakes with --device FILE (docs/devices.md)",
                    setup.layers.locate("canopen.nodes")
                ),
            )
        })
}

/// Refuse a `--log` path that is an input of the run — the configuration file, the
/// device (`serial:PATH`, `slcan:PATH`), an EDS of `[canopen.driveN]` — whatever
/// `--force` says, and one that exists unless `--force` (exit 2). Files are compared by
/// device and inode, so a link or another spelling of an input is caught too.
pub fn check_log_path(args: &RunArgs, setup: &Setup) -> Result<(), CliError> {
    use std::os::unix::fs::MetadataExt;
    let Some(log) = &args.log else {
        return Ok(());
    };
    let Ok(meta) = std::fs::metadata(log) else {
        return Ok(());
    };
    let mut inputs: Vec<(&Path, String)> = Vec::new();
    if let Some(c) = &args.cfg.config {
        inputs.push((c.as_path(), "the configuration file (--config)".into()));
    }
    match &args.backend {
        Backend::Serial(p) | Backend::Slcan(p) => inputs.push((
            Path::new(p),
            format!("the device (--backend {})", args.backend),
        )),
        Backend::Sim | Backend::Can(_) => {}
    }
    for (i, d) in setup.canopen.drives().into_iter().enumerate() {
        if let Some(e) = &d.eds {
            inputs.push((e.as_path(), format!("the EDS of canopen.drive{}", i + 1)));
        }
    }
    for (path, what) in inputs {
        if let Ok(m) = std::fs::metadata(path) {
            if m.dev() == meta.dev() && m.ino() == meta.ino() {
                return Err(CliError::new(
                    ExitCode::Usage,
                    format!(
                        "--log {} is {what} of this run: refusing to overwrite an input; give the log another path",
                        log.display()
                    ),
                ));
            }
        }
    }
    if !args.force {
        return Err(CliError::new(
            ExitCode::Usage,
            format!(
                "--log {} exists: refusing to overwrite it; give a new path, or add --force to overwrite it",
                log.display()
            ),
        ));
    }
    Ok(())
}

/// SIGINT and SIGTERM raise the returned flag (see [`hapbrake_rt::signal`]).
fn install_signal_flag() -> Result<Arc<AtomicBool>, CliError> {
    hapbrake_rt::signal::stop_flag().map_err(|e| {
        CliError::new(
            ExitCode::Failure,
            format!("cannot install the signal handler: {e}"),
        )
    })
}

/// After a CANopen run: each EMCY warning the drives sent (the last 64) as one
/// `hapbrake: warning:` line on stderr, and their count per drive in the summary
/// (`emcy_warnings`). Warnings do not stop a run (docs/canopen.md, "EMCY").
pub(crate) fn canopen_warnings<B: hapbrake_hw::can::CanBus, const N: usize>(
    dev: &mut hapbrake_hw::can::canopen::CanopenDevice<B, N>,
    r: Result<RunResult, CliError>,
) -> Result<RunResult, CliError> {
    let counts = dev.warning_count();
    let kept = dev.take_warnings();
    for w in &kept {
        eprintln!(
            "hapbrake: warning: {w} at {:.3} s (an EMCY warning: the run went on)",
            w.t_us as f64 * 1e-6
        );
    }
    let total: u64 = counts.iter().sum();
    if total > kept.len() as u64 {
        eprintln!(
            "hapbrake: warning: {} more EMCY warnings not shown",
            total - kept.len() as u64
        );
    }
    r.map(|mut r| {
        r.summary.emcy_warnings = Some(counts.to_vec());
        r
    })
}

/// Everything after the backend is open: telemetry, real-time setup, the session, the
/// summary. `setup` must have a `[loop]` ([`Setup::realtime`]). `wait_interrupt` is the
/// flag the driver's waits check (given to it already), lowered before the final
/// deactivate. `truth` is what the device knows of each tick beyond its sensors (the
/// simulated device's columns; [`no_truth`] for hardware: [`hapbrake_rt::Runner::run`]).
#[allow(clippy::too_many_arguments)]
pub fn drive<D, T>(
    dev: D,
    setup: &Setup,
    ctrl: Controller<AnyKinematics, AnyEnvironment>,
    args: &RunArgs,
    duration_s: Option<f64>,
    stop: &AtomicBool,
    wait_interrupt: Option<Arc<AtomicBool>>,
    truth: T,
) -> Result<RunResult, CliError>
where
    D: Device + Link,
    D::Error: Display,
    T: FnMut(&D) -> Option<hapbrake_record::SimColumns>,
{
    drive_with(
        dev,
        setup,
        ctrl,
        args,
        duration_s,
        stop,
        wait_interrupt,
        truth,
        None,
        &mut hapbrake_rt::NoInput,
    )
}

/// [`drive`] with what the run carries besides its device: `tap` gets every logged
/// record on the logger's thread (the live view; `None`: no view), and `attached` is the
/// VE's link ([`crate::ve::VeRun`], whose inbox the loop takes at each tick, whose state
/// publisher shares the tap, and whose counts become the summary's `ve`;
/// [`hapbrake_rt::NoInput`] for none).
#[allow(clippy::too_many_arguments)]
pub fn drive_with<D, E, T, A>(
    mut dev: D,
    setup: &Setup,
    mut ctrl: Controller<AnyKinematics, E>,
    args: &RunArgs,
    duration_s: Option<f64>,
    stop: &AtomicBool,
    wait_interrupt: Option<Arc<AtomicBool>>,
    truth: T,
    tap: Option<hapbrake_rt::Tap>,
    attached: &mut A,
) -> Result<RunResult, CliError>
where
    D: Device + Link,
    D::Error: Display,
    E: Environment<Task = hapbrake_core::Vec2>,
    T: FnMut(&D) -> Option<hapbrake_record::SimColumns>,
    A: Attachment<E>,
{
    let rt = setup.realtime("hapbrake run")?;
    let log = create_log(args)?;
    let mut config = setup.run_config(
        "hapbrake run",
        loop_flags(args),
        duration_s,
        log,
        wait_interrupt,
    )?;
    let ve_tap = attached.tap();
    if ve_tap.is_some() {
        // the VE's scene: the log gets the scene columns
        config.scene_log = true;
    }
    config.tap = hapbrake_rt::telemetry::join_taps(tap, ve_tap);
    let runner = start_runner(config, setup)?;
    let report = runner.run_with(&mut dev, &mut ctrl, stop, truth, attached);
    let ve = attached.summary();
    if let Some(w) = ve.as_ref().and_then(VeSummary::warning) {
        eprintln!("hapbrake: warning: {w}");
    }
    Ok(finish(
        &report,
        args,
        setup,
        dev.link_facts(),
        rt.on_log_error,
        Reported {
            delta_e_nd: setup.delta_e_nd_j,
            duration_s,
            ve,
            device_file: None,
        },
    ))
}

/// The loop's flags from the command line.
pub(crate) fn loop_flags(args: &RunArgs) -> LoopFlags {
    LoopFlags {
        no_rt: args.no_rt,
        no_spin: args.no_spin,
        naive_sleep: args.naive_sleep,
        lockstep: args.lockstep,
        lockstep_device: args.backend == Backend::Sim,
    }
}

/// The runner of `config`: its ring buffer (one too large for the machine is
/// `setup`'s error, exit 2), the logger, the real-time requests — one warning line for
/// each the system refused.
pub(crate) fn start_runner<S: hapbrake_core::shape::Shape>(
    config: hapbrake_rt::RunConfig<S>,
    setup: &Setup,
) -> Result<Runner<S>, CliError> {
    let runner = Runner::start(config).map_err(|e| match e {
        StartError::Buffer(b) => {
            CliError::new(ExitCode::Usage, format!("{}: {b}", setup.layers.base()))
        }
        StartError::Logger(_) => CliError::new(ExitCode::Failure, e),
    })?;
    for w in runner.warnings() {
        eprintln!("hapbrake: warning: {w}");
    }
    Ok(runner)
}

/// What a run's summary says beside the runtime's report and the configuration.
pub(crate) struct Reported {
    /// ΔE_nd the controller used, J.
    pub delta_e_nd: f64,
    /// The requested duration, s.
    pub duration_s: Option<f64>,
    /// `--ve`: the VE link's counts.
    pub ve: Option<VeSummary>,
    /// `--device FILE`: the description's path.
    pub device_file: Option<String>,
}

/// A finished run's result: its exit code and one-line reason (a failed log turns a
/// completed run into a failure), the `--json` object and the summary line.
pub(crate) fn finish<E: Display, S: hapbrake_core::shape::Shape>(
    report: &RunReport<E, S>,
    args: &RunArgs,
    setup: &Setup,
    link: LinkFacts,
    on_log_error: hapbrake_rt::OnLogError,
    r: Reported,
) -> RunResult {
    let (mut exit, mut message) = outcome_message(report, args, link);
    let log_path = args.log.as_ref().map(|p| p.display().to_string());
    if let Some(m) = report.log_message(log_path.as_deref().unwrap_or_default(), on_log_error) {
        if exit == ExitCode::Success {
            exit = ExitCode::Failure;
        }
        message = Some(match message {
            Some(prev) => format!("{prev}; {m}"),
            None => m,
        });
    }
    let layers = &setup.layers;
    let summary = RunJson {
        backend: args.backend.to_string(),
        config: layers.base().to_string(),
        overlays: layers.overlays().iter().map(ToString::to_string).collect(),
        sets: layers.overrides().iter().map(ToString::to_string).collect(),
        controller: setup.controller.kind.as_str(),
        rate_hz: setup.rate_hz(),
        delta_e_nd: r.delta_e_nd,
        ve_rate_hz: setup.ve_rate_hz(),
        duration_s: r.duration_s,
        run: report.summary(),
        log: log_path,
        exit_code: exit.code(),
        error: message.clone(),
        emcy_warnings: None,
        ve: r.ve,
        device_file: r.device_file,
    };
    RunResult {
        code: exit,
        line: report.summary().to_string(),
        summary,
        message,
    }
}

/// The `--log` file, created (`None` without `--log`).
pub(crate) fn create_log(
    args: &RunArgs,
) -> Result<Option<Box<dyn hapbrake_rt::LogSink>>, CliError> {
    Ok(match &args.log {
        Some(p) => Some(Box::new(std::fs::File::create(p).map_err(|e| {
            CliError::new(
                ExitCode::Failure,
                format!("cannot create the log {}: {e}", p.display()),
            )
        })?)),
        None => None,
    })
}

/// The exit code and the one-line reason of a run that did not complete.
pub(crate) fn outcome_message<E: Display, S: hapbrake_core::shape::Shape>(
    run: &RunReport<E, S>,
    args: &RunArgs,
    link: LinkFacts,
) -> (ExitCode, Option<String>) {
    let b = &args.backend;
    let hint =
        |kind, what: &str| crate::hints::device_fault(b.kind(), b.target(), kind, what, link);
    (ExitCode::from(&run.session.reason), run.message(b, hint))
}

/// The `--json` object of `hapbrake run` (docs/cli.md lists every key): what the command
/// line knows around the runtime's own [`hapbrake_rt::RunSummary`] (flattened into it).
/// Typed and serialised once: its `Display` is the JSON line.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunJson {
    /// The backend (`sim`, `serial:PATH`, …).
    pub backend: String,
    /// The base configuration: the `--config` file, or the built-in default.
    pub config: String,
    /// The overlays that gave a value (`configs/sim-device.toml (built in)`).
    pub overlays: Vec<String>,
    /// The user's overrides as given (`--set …`, `--controller …`).
    pub sets: Vec<String>,
    /// The controller kind ([`ControllerKind::as_str`](hapbrake_core::ControllerKind::as_str)).
    pub controller: &'static str,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// ΔE_nd actually used, J (after `"auto"` is resolved; shortest f32 form).
    pub delta_e_nd: f64,
    /// VE update rate, Hz.
    pub ve_rate_hz: f64,
    /// The requested duration, s (`null`: until interrupted).
    pub duration_s: Option<f64>,
    /// What the runtime reports.
    #[serde(flatten)]
    pub run: hapbrake_rt::RunSummary,
    /// The CSV log's path.
    pub log: Option<String>,
    /// The process exit code.
    pub exit_code: u8,
    /// Why the run did not complete.
    pub error: Option<String>,
    /// CANopen backends: the EMCY warnings each drive sent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emcy_warnings: Option<Vec<u64>>,
    /// `--ve`: what the VE's link did (docs/ve.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ve: Option<VeSummary>,
    /// `--device FILE`: the described device's file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_file: Option<String>,
}

impl std::fmt::Display for RunJson {
    /// The JSON object on one line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = serde_json::to_string(self).map_err(|_| std::fmt::Error)?;
        f.write_str(&text)
    }
}
