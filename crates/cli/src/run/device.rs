//! `hapbrake run --device FILE`: the real-time loop on a described device (docs/devices.md,
//! "Running a described device"): a knob, a linear brake, the spatial arm, PTER — any
//! `[kinematics] type` with its `[[brake]]` tables.
//!
//! The device description gives the controller its kinematics, brakes and encoders, and
//! its environment: the scenario of the device's class (`hapbrake evaluate --device`'s
//! and `hapbrake emulate --device`'s: a knob's end stop 0.1 rad ahead, the slider's wall
//! 10 mm ahead, PTER's and the spatial arm's walls), with ΔE_nd and the velocity
//! deadbands derived from the brakes and encoders (`DeviceSim::controller_config`). The
//! configuration (`--config`, the built-in default) gives the rest: `controller.kind` (or
//! `--controller`), the VE rate, the `[loop]` table (rate, priorities, the passivity
//! guard's mode and thresholds, the jump, speed and deadline bounds) and
//! the serial link's settings. The configuration's `[kinematics]`, `[brakes]`,
//! `[encoders]` and `[environment]` are the planar device's and are not used, nor is
//! `loop.workspace_min/max`: the description's optional `[workspace]` bounds the handle
//! (without it no workspace is checked).
//!
//! The loop, its safety checks, the log and the summary are `hapbrake run`'s, generic over
//! the device's shape ([`hapbrake_rt::Runner`]): the log has `x`/`y` for the first two task
//! axes and the columns numbered 1, 2 for the first two brakes, and a device of a third
//! axis or more brakes appends the axis columns (`z`, `q3`, …: docs/log.md).
//!
//! Backends: `sim` (the described device's simulated plant, `hapbrake_sim::plant_device`),
//! `serial:PATH` (a board of the description's brake count, protocol 2.0) and
//! `can:IFACE` / `slcan:PATH`: one CiA 402 drive per brake, `canopen.nodes` their node
//! ids in the brakes' order (its length must be the description's `[[brake]]` count:
//! one line and exit 2 before the bus is opened), `[canopen.driveN]` drive N's options.
//! The master of that many drives (`CanopenDevice<B, N>`, whose `Device` impl is of the
//! concrete shape of N brakes: 1 `Knob`, 2 `Planar`, 3 `Spatial`, 4 `Planar4`) is seen as
//! a device of the description's shape through [`crate::reshape::Reshape`], which checks
//! the brake and axis counts agree (a described device of 2 brakes that is not planar, or
//! of more than 4, is refused with a line). A linear brake's drive (the spatial arm's
//! third, the slider's only one) reports m and m/s: its resolution (0x608F or
//! `increments_per_rev`) is increments per m ([`CanopenDevice::set_linear_brakes`]).

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hapbrake_config::schema::DeviceFile;
use hapbrake_config::Setup;
use hapbrake_core::guard::GuardConfig;
use hapbrake_core::kinematics::TaskOf;
use hapbrake_core::shape::{Knob, Planar, Planar4, Shape, Spatial};
use hapbrake_core::{Controller, Device, Environment, Kinematics, Vector};
use hapbrake_hw::can::canopen::{CanopenDevice, CanopenDeviceError};
use hapbrake_hw::can::slcan::SlcanBus;
use hapbrake_hw::can::socketcan::SocketCanBus;
use hapbrake_hw::can::CanBus;
use hapbrake_rt::{no_truth, DeviceExpectation, LoopParams, RunConfig, SafetyLimits};
use hapbrake_sim::device_population::{rig, Rig, RigVisitor};
use hapbrake_sim::plant_device::PlantDevice;

use crate::backend::Backend;
use crate::hints::Link;
use crate::reshape::Reshape;
use crate::run::{RunArgs, RunResult};
use crate::{CliError, ExitCode};

/// The default duration on the simulated device, s: the scenario's approach, press and
/// slide (`hapbrake evaluate --device`'s runs are as long).
pub const SIM_DURATION_S: f64 = hapbrake_sim::device_population::DURATION_S;

/// Run the loop on the device `path` describes (`file`), with `setup`'s controller kind,
/// VE rate and `[loop]`. `stop` ends the loop; `waits` cuts the driver's waits short.
pub fn execute(
    args: &RunArgs,
    setup: &Setup,
    path: &str,
    file: &DeviceFile,
    stop: &AtomicBool,
    waits: Arc<AtomicBool>,
    tap: Option<hapbrake_rt::Tap>,
) -> Result<RunResult, CliError> {
    if matches!(args.backend, Backend::Can(_) | Backend::Slcan(_)) {
        nodes_for(setup, path, file.brake.len())?;
    }
    if setup.rate_hz() != 1000.0 {
        return Err(CliError::new(
            ExitCode::Usage,
            format!(
                "--device {path}: a described device's controller runs at 1000 Hz (its ΔE_nd and deadbands are derived for that period), the configuration's controller.rate_hz is {}: drop it or set it to 1000",
                setup.rate_hz()
            ),
        ));
    }
    let kind = setup.controller.kind;
    // the simulated plant's hand follows a scenario as long as the run (its retreat in
    // the last 0.5 s, as `evaluate --device`'s); a board's plant is not this one
    let duration = match args.backend {
        Backend::Sim => args.duration.unwrap_or(SIM_DURATION_S),
        _ => f64::INFINITY,
    };
    rig(
        file,
        kind,
        setup.ve_rate_hz(),
        duration,
        DriveRig {
            args,
            setup,
            path,
            file,
            stop,
            waits,
            tap,
        },
    )
}

struct DriveRig<'a> {
    args: &'a RunArgs,
    setup: &'a Setup,
    path: &'a str,
    file: &'a DeviceFile,
    stop: &'a AtomicBool,
    waits: Arc<AtomicBool>,
    tap: Option<hapbrake_rt::Tap>,
}

impl RigVisitor for DriveRig<'_> {
    type Out = Result<RunResult, CliError>;

    fn visit<K, E>(mut self, rig: Rig<K, E>) -> Self::Out
    where
        K: Kinematics + Copy,
        E: Environment<Task = TaskOf<K>> + Copy,
    {
        let path = self.path;
        let tap = self.tap.take();
        let Rig {
            kinematics,
            env,
            config,
            delta_e_nd,
            plant,
            ..
        } = rig;
        let deadband = config.velocity_deadband;
        let ctrl = Controller::new(kinematics, env, config).map_err(|e| {
            CliError::new(
                ExitCode::Usage,
                format!("--device {path}: the controller: {e}"),
            )
        })?;
        let counts: Vec<u32> = self.file.brake.iter().map(|b| b.counts_per_unit).collect();
        match &self.args.backend {
            Backend::Sim => {
                let dev = PlantDevice::<K::Shape>::new(plant, counts)
                    .map_err(|e| CliError::new(ExitCode::Usage, format!("--device {path}: {e}")))?;
                let duration = self.args.duration.or(Some(SIM_DURATION_S));
                drive(dev, ctrl, deadband, delta_e_nd, duration, None, tap, &self)
            }
            Backend::Serial(port) => {
                let mut dev = hapbrake_hw::serial::SerialDevice::<K::Shape>::open(
                    port,
                    self.setup.serial.clone(),
                )
                .map_err(|e| crate::backend::open_error("serial", port, &e))?;
                for d in dev.diagnostics() {
                    eprintln!("hapbrake: warning: serial:{port}: {d}");
                }
                dev.set_interrupt(Some(self.waits.clone()));
                dev.set_linear_brakes(&self.file.kinematics.linear_brakes());
                let waits = Some(self.waits.clone());
                drive(
                    &mut dev,
                    ctrl,
                    deadband,
                    delta_e_nd,
                    self.args.duration,
                    waits,
                    tap,
                    &self,
                )
            }
            Backend::Can(_) | Backend::Slcan(_) => {
                let args = (ctrl, deadband, delta_e_nd, tap);
                match <K::Shape as Shape>::BRAKES {
                    1 => self.canopen::<1, Knob, _, _>(args),
                    2 => self.canopen::<2, Planar, _, _>(args),
                    3 => self.canopen::<3, Spatial, _, _>(args),
                    4 => self.canopen::<4, Planar4, _, _>(args),
                    n => Err(CliError::new(
                        ExitCode::Usage,
                        format!(
                            "--device {path}: {n} brakes on CANopen drives: `hapbrake run` drives 1 to 4 (the shapes of 1, 2, 3 and 4 brakes); use --backend serial:PATH or sim"
                        ),
                    )),
                }
            }
        }
    }

    fn failed(self, why: &str) -> Self::Out {
        Err(CliError::new(
            ExitCode::Usage,
            format!("--device {}: {why}", self.path),
        ))
    }
}

/// What a CANopen run of a described device takes: the controller, the velocity
/// deadbands, ΔE_nd (J) and the live view's tap.
type CanopenArgs<K, E> = (
    Controller<K, E>,
    <<K as Kinematics>::Shape as Shape>::Joint,
    f64,
    Option<hapbrake_rt::Tap>,
);

impl DriveRig<'_> {
    /// The loop on the `N` CiA 402 drives of `canopen.nodes` (the master's `Device` is of
    /// shape `S1`, the description's of `K::Shape`: [`Reshape`] checks they agree before
    /// the bus is opened), on the backend of the arguments.
    fn canopen<const N: usize, S1, K, E>(
        &self,
        (ctrl, deadband, delta_e_nd, tap): CanopenArgs<K, E>,
    ) -> Result<RunResult, CliError>
    where
        S1: Shape,
        K: Kinematics,
        E: Environment<Task = TaskOf<K>>,
        CanopenDevice<SlcanBus, N>: Device<S1, Error = CanopenDeviceError>,
        CanopenDevice<SocketCanBus, N>: Device<S1, Error = CanopenDeviceError>,
    {
        let path = self.path;
        Reshape::<(), S1, K::Shape>::compatible().map_err(|why| {
            CliError::new(
                ExitCode::Usage,
                format!(
                    "--device {path}: {why}: the CANopen master of {N} drives drives a device of {} task axes; use --backend serial:PATH or sim",
                    S1::DOF
                ),
            )
        })?;
        let ids = nodes_for(self.setup, path, N)?;
        let ids: [u8; N] = core::array::from_fn(|i| ids.get(i).copied().unwrap_or(0));
        let cfg = &self.setup.canopen;
        bus_fits(self.setup, N)?;
        match &self.args.backend {
            Backend::Slcan(port) => {
                let bus = crate::backend::open_slcan(
                    port,
                    cfg.bitrate,
                    Some(cfg.adapter_timeout),
                    Some(self.waits.clone()),
                )?;
                self.canopen_on::<N, S1, _, K, E>(bus, ids, ctrl, deadband, delta_e_nd, tap)
            }
            Backend::Can(iface) => {
                let bus = crate::backend::open_socketcan(iface)?;
                self.canopen_on::<N, S1, _, K, E>(bus, ids, ctrl, deadband, delta_e_nd, tap)
            }
            Backend::Sim | Backend::Serial(_) => Err(CliError::new(
                ExitCode::Usage,
                format!("--device {path}: not a CANopen backend"),
            )),
        }
    }

    /// [`Self::canopen`] on an open bus.
    #[allow(clippy::too_many_arguments)]
    fn canopen_on<const N: usize, S1, B, K, E>(
        &self,
        bus: B,
        ids: [u8; N],
        ctrl: Controller<K, E>,
        deadband: <K::Shape as Shape>::Joint,
        delta_e_nd: f64,
        tap: Option<hapbrake_rt::Tap>,
    ) -> Result<RunResult, CliError>
    where
        S1: Shape,
        B: CanBus,
        K: Kinematics,
        E: Environment<Task = TaskOf<K>>,
        CanopenDevice<B, N>: Device<S1, Error = CanopenDeviceError>,
    {
        let cfg = self.setup.canopen.clone();
        let drives = cfg.drive_options::<N>();
        let mut dev = CanopenDevice::<B, N>::with_nodes(bus, cfg, ids, drives);
        dev.set_linear_brakes(&self.file.kinematics.linear_brakes());
        let mut dev = Reshape::<_, S1, K::Shape>::new(dev).map_err(|why| {
            CliError::new(ExitCode::Usage, format!("--device {}: {why}", self.path))
        })?;
        // the slcan bus checks the flag in its waits; SocketCAN's waits are short
        let waits = match self.args.backend {
            Backend::Slcan(_) => Some(self.waits.clone()),
            _ => None,
        };
        let r = drive(
            &mut dev,
            ctrl,
            deadband,
            delta_e_nd,
            self.args.duration,
            waits,
            tap,
            self,
        );
        crate::run::canopen_warnings(dev.inner_mut(), r)
    }
}

/// The cycle of `drives` drives fits the bus at the loop rate (`bus_load` ≤ 100 %:
/// `hapbrake_hw::wire::can::canopen_cycle_load`, worst-case bits), or the line that says
/// how much it needs and what lowers it (exit 2, before the bus is opened): a cycle that
/// cannot fit would only end in PDO timeouts. The planar run (2 drives) is not checked
/// here (its behaviour is unchanged: docs/canopen.md gives its loads).
fn bus_fits(setup: &Setup, drives: usize) -> Result<(), CliError> {
    let c = &setup.canopen;
    let rate = 1.0 / setup.period_s();
    let load = |velocity_pdo| {
        hapbrake_hw::wire::can::canopen_cycle_load(drives as u32, c.bitrate, rate, velocity_pdo)
    };
    let l = load(c.velocity_pdo);
    if l.load <= 1.0 {
        return Ok(());
    }
    let without = if c.velocity_pdo {
        let w = load(false);
        format!(
            "set canopen.velocity_pdo = false (the velocity differenced: {:.1} %), ",
            w.load * 100.0
        )
    } else {
        String::new()
    };
    Err(CliError::new(
        ExitCode::Usage,
        format!(
            "canopen: a cycle of {drives} drives ({} frames, {} bits worst case) takes {:.1} % of the bus at canopen.bitrate = {} bit/s and {rate} Hz: {without}raise canopen.bitrate, or use fewer drives (docs/canopen.md, \"Bus load\")",
            l.frames,
            l.bits,
            l.load * 100.0,
            c.bitrate
        ),
    ))
}

/// `canopen.nodes` for a described device of `brakes` brakes: its ids, or the line that
/// names the key (where it was set), both counts and what to do (exit 2).
fn nodes_for(setup: &Setup, path: &str, brakes: usize) -> Result<Vec<u8>, CliError> {
    let nodes = &setup.canopen.nodes;
    if nodes.len() == brakes {
        return Ok(nodes.clone());
    }
    let ids: Vec<String> = nodes.iter().map(u8::to_string).collect();
    let example: Vec<String> = (1..=brakes).map(|i| i.to_string()).collect();
    Err(CliError::new(
        ExitCode::Usage,
        format!(
            "{}: canopen.nodes = [{}] has {} node id(s), {path} describes {brakes} brake(s) ([[brake]] tables): give one drive's node id per brake, in the brakes' order, e.g. --set canopen.nodes=[{}] (docs/canopen.md, \"How many nodes\")",
            setup.layers.locate("canopen.nodes"),
            ids.join(", "),
            nodes.len(),
            example.join(", ")
        ),
    ))
}

/// The planar run configuration's loop for a device of shape `S`: the same period,
/// ticks, schedule, stall policy and log settings; the guard's mode and thresholds with
/// the device's deadbands; the jump, speed and deadline bounds; the description's
/// `[workspace]` (none: unbounded; the configuration's is planar).
fn shaped<S: Shape>(
    c: hapbrake_rt::RunConfig,
    deadband: S::Joint,
    workspace: Option<&hapbrake_config::schema::WorkspaceTable>,
    expect: DeviceExpectation,
) -> RunConfig<S> {
    let corner = |v: Option<&Vec<f64>>, unbounded: f32| {
        S::Task::from_fn(|i| v.and_then(|v| v.get(i)).map_or(unbounded, |&x| x as f32))
    };
    let p = c.params;
    let l = p.limits;
    RunConfig {
        params: LoopParams {
            period_ns: p.period_ns,
            max_ticks: p.max_ticks,
            schedule: p.schedule,
            limits: SafetyLimits {
                workspace_min: corner(workspace.map(|w| &w.min), f32::NEG_INFINITY),
                workspace_max: corner(workspace.map(|w| &w.max), f32::INFINITY),
                max_q_jump_rad: l.max_q_jump_rad,
                max_qdot_rad_s: l.max_qdot_rad_s,
                max_consecutive_misses: l.max_consecutive_misses,
            },
            guard: p.guard.map(|g| GuardConfig {
                power_tolerance: g.power_tolerance,
                energy_n_floor: g.energy_n_floor,
                deadband,
                action: g.action,
            }),
            stall: p.stall,
            on_log_error: p.on_log_error,
            declared: p.declared,
            lockstep_device: p.lockstep_device,
        },
        clock: c.clock,
        rt: c.rt,
        log_buffer: c.log_buffer,
        log: c.log,
        wait_interrupt: c.wait_interrupt,
        expect,
        tap: c.tap,
        scene_log: false,
    }
}

/// [`crate::run::drive_with`] for a described device: the log, the runner of shape `S`,
/// the session, the summary.
#[allow(clippy::too_many_arguments)]
fn drive<S, D, K, E>(
    mut dev: D,
    mut ctrl: Controller<K, E>,
    deadband: S::Joint,
    delta_e_nd: f64,
    duration_s: Option<f64>,
    wait_interrupt: Option<Arc<AtomicBool>>,
    tap: Option<hapbrake_rt::Tap>,
    ctx: &DriveRig<'_>,
) -> Result<RunResult, CliError>
where
    S: Shape,
    D: Device<S> + Link,
    D::Error: std::fmt::Display,
    K: Kinematics<Shape = S>,
    E: Environment<Task = S::Task>,
{
    let (args, setup) = (ctx.args, ctx.setup);
    let rt = setup.realtime("hapbrake run")?;
    let log = crate::run::create_log(args)?;
    let planar = setup.run_config(
        "hapbrake run",
        crate::run::loop_flags(args),
        duration_s,
        log,
        wait_interrupt,
    )?;
    let expect = DeviceExpectation {
        torque_limit: ctx.file.brake.iter().map(|b| b.torque_limit).collect(),
        counts_per_rev: ctx.file.brake.iter().map(|b| b.counts_per_unit).collect(),
        description: Some(ctx.path.to_string()),
    };
    let mut config = shaped::<S>(planar, deadband, ctx.file.workspace.as_ref(), expect);
    config.tap = tap;
    let runner = crate::run::start_runner(config, setup)?;
    let report = runner.run(&mut dev, &mut ctrl, ctx.stop, no_truth);
    Ok(crate::run::finish(
        &report,
        args,
        setup,
        dev.link_facts(),
        rt.on_log_error,
        crate::run::Reported {
            delta_e_nd: f64::from(delta_e_nd as f32),
            duration_s,
            ve: None,
            device_file: Some(ctx.path.to_string()),
        },
    ))
}
