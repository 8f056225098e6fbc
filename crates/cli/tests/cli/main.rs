//! The `hapbrake` binary's tests, one test binary (ripgrep's layout): `cargo test -p
//! hapbrake --test cli [FILTER]`, e.g. `cargo test -p hapbrake --test cli fault_matrix::`.
//!
//! Index (each module's doc lists its tests):
//! - [`fault_matrix`]: every fault a user's device can meet, against the real binary and
//!   the device emulator on a pty: the release on the wire, one error line, the exit
//!   code, detection within bounded ticks, a complete log;
//! - [`attack`]: issue 13's attack on `hapbrake run` beyond the fault matrix (a blind
//!   host, signals in driver waits, sensor degradation, an unconfirmed release, the log vs
//!   its summary, a stalled log reader, the rate vs the watchdog, the log buffer, `--log`
//!   over an input, a pause of the machine, a reserved status bit), each row printing the
//!   bound it measured;
//! - [`errors`]: the error messages a user meets (wrong port, typos in the
//!   configuration, a board of another protocol version, …);
//! - [`run_cli`]: `hapbrake run` end to end on the sim backend;
//! - [`parity`]: `hapbrake run` on the simulated device is `hapbrake sim`'s experiment,
//!   bit for bit (every controller at 100 and 20 Hz; the main job in real time);
//! - [`messages`]: the messages that misled (issue 13 item 11) and the command-line
//!   findings of issue 14 (one `--config`/`--set`, the typed `--controller`, clap's errors,
//!   `--print-config` and every key it prints documented, the JSON without f32 noise, the
//!   serial hints);
//! - [`subcommands`]: sweep's grid, sim's scenario on the overlay;
//! - [`analyze`]: `hapbrake analyze`, JSON lines in and out, its exit status;
//! - [`plot`]: `hapbrake plot` on the logs of `run` and `sim`;
//! - [`sweep`]: `hapbrake sweep`'s ranges (a scale per range, one step refused);
//! - [`hints`]: what to do about each device error;
//! - [`emulate`]: `hapbrake emulate`'s arguments into the emulator's options (the flags,
//!   bad node ids and periods named);
//! - [`emulate_config`]: `hapbrake emulate --config FILE` (device descriptions: the two
//!   shipped ones, units, a missing 0x608F, a board of another protocol) with the host;
//! - [`emulate_device`]: `hapbrake emulate --device FILE`, a described device as a board
//!   of its m brakes (the knob's 1, the spatial arm's 3) against a client of the protocol,
//!   and `hapbrake run` refusing it (exit 2, the count line);
//! - [`parsers_never_panic`]: the configuration and analyze parsers under proptest;
//! - [`probe`]: `hapbrake probe` against `hapbrake emulate` (the CANopen scan, the board's
//!   HelloAck) and its `--nodes` ranges;
//! - [`peer_canopen`]: the independent-peer tier, hapbrake against the Python `canopen`
//!   and `python-can` libraries (skips, saying why, without python3/venv/registry);
//! - [`ve`]: `hapbrake run --ve` with a VE on a Unix socket (the scene changed, a silent
//!   VE released or held, no VE, bad addresses, the socket's attack rows);
//! - [`view`]: the live view and the replay in headless Chromium (the page follows the
//!   run and agrees with the log, the slider), and the view under hostile clients;
//! - [`support`]: what they share (a bounded child, the emulator harness, one row at a
//!   time).

mod analyze;
mod attack;
mod devices;
mod emulate;
mod emulate_config;
mod emulate_device;
mod errors;
mod fault_matrix;
mod hints;
mod messages;
mod parity;
mod parsers_never_panic;
mod peer_canopen;
mod plot;
mod probe;
mod run_cli;
mod run_device;
mod subcommands;
mod support;
mod sweep;
mod ve;
mod view;
