"""hapbrake: haptic devices that use electric brakes, from Python.

The simulator, the population evaluation, the controller, the passive-FME analysis and
the 1 kHz real-time loop of the ``hapbrake`` command line, on the same Rust code
(docs/python.md is the guide; every function's docstring gives its units):

- ``Config.load(path=None, set={...})``: a configuration (``--config``, ``--set``);
  ``.to_toml()`` is ``hapbrake run --print-config``.
- ``simulate(config, scenario=..., controller=..., ve_rate=..., duration=...)``:
  ``hapbrake sim``; ``.summary`` (the ``--json`` dict) and ``.log`` (one numpy array per
  log column).
- ``evaluate(members=..., seed=..., ...)``: ``hapbrake evaluate``; ``.runs`` (the
  population table, a dict of numpy arrays for ``pandas.DataFrame``), ``.summary``.
- ``evaluate_devices(device="all", ...)``: ``hapbrake evaluate --device``, the populations
  of the other device classes (a knob, a linear brake, PTER, the spatial arm).
- ``Controller(config).step(sensors)``: core's controller for your own loop.
- ``analyze(inputs, config)``: ``hapbrake analyze``.
- ``run(config, backend="sim", duration=..., device=None)``: ``hapbrake run``, the
  real-time loop (on a described device with ``device=``); Ctrl-C stops it with the
  brakes released.
- ``read_log(path)``: a CSV log as the same dict of numpy arrays.

Not here yet: ``hapbrake.ve``, the client of the virtual-environment protocol (issue 20):
that protocol does not exist yet, so there is no module for it (docs/python.md).
"""

import signal as _signal
import threading as _threading

from ._native import (
    COLUMNS,
    Config,
    ConfigError,
    Controller,
    DeviceEvaluation,
    Evaluation,
    EvaluationError,
    RunError,
    RunResult,
    Simulation,
    Tick,
    __version__,
    analyze,
    evaluate,
    evaluate_devices,
    read_log,
    simulate,
)
from ._native import run as _run

__all__ = [
    "COLUMNS",
    "Config",
    "ConfigError",
    "Controller",
    "DeviceEvaluation",
    "Evaluation",
    "EvaluationError",
    "RunError",
    "RunResult",
    "Simulation",
    "Tick",
    "__version__",
    "analyze",
    "evaluate",
    "evaluate_devices",
    "read_log",
    "run",
    "simulate",
]


def _terminated(signum, frame):
    raise SystemExit(5)


def run(
    config=None,
    backend="sim",
    duration=None,
    controller=None,
    log=None,
    force=False,
    no_rt=False,
    no_spin=False,
    naive_sleep=False,
    lockstep=False,
    device=None,
):
    """Run the real-time control loop (``hapbrake run``) and return its RunResult.

    config: a Config (None: the built-in default). backend: "sim" (the simulated arm,
    with the simulated device's presets), "serial:PATH", "can:IFACE" or "slcan:PATH".
    duration: seconds (default: the simulated hand's whole path on "sim", until Ctrl-C
    on hardware). controller: basic, indirect, direct or bounded (default: the
    configuration's). log: a new CSV file for the per-tick log (an existing one only with
    force=True). no_rt, no_spin, naive_sleep: the command line's --no-rt (no SCHED_FIFO,
    mlockall, CPU pinning: note that mlockall, when granted, stays in force for the
    process), --no-spin and --naive-sleep. lockstep: the command line's --lockstep ("sim"
    only): the loop on virtual time, as fast as it computes, the same numbers as on the
    wall clock without a missed deadline. device: a device description (TOML path, the
    command line's --device: a knob, a linear brake, the spatial arm, PTER;
    docs/devices.md) driven instead of the configuration's planar device, on "sim" or
    "serial:PATH"; its log names the axes and brakes it has (docs/log.md).

    The loop runs on a thread of its own with the GIL released. Ctrl-C (SIGINT) raises
    KeyboardInterrupt once the loop has stopped with the brakes released and its log
    flushed; the exception's ``result`` is the RunResult. SIGTERM, unless the program
    has a handler of its own, does the same and raises SystemExit(5) (the command line's
    exit code for an interrupted run). A run that does not complete raises RunError (its
    ``exit_code`` and ``result``); a configuration error raises ConfigError.
    """
    restore = None
    if _threading.current_thread() is _threading.main_thread():
        if _signal.getsignal(_signal.SIGTERM) in (_signal.SIG_DFL, None):
            restore = _signal.signal(_signal.SIGTERM, _terminated)
    try:
        return _run(
            config,
            backend,
            duration,
            controller,
            log,
            force,
            no_rt,
            no_spin,
            naive_sleep,
            lockstep,
            device,
        )
    finally:
        if restore is not None:
            _signal.signal(_signal.SIGTERM, restore)
