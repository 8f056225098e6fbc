//! The CANopen server: two CiA 402 torque drives ([`DriveSession`] from `hapbrake-hw`)
//! behind an emulated SLCAN (Lawicel) adapter ([`AdapterSession`] from `hapbrake-hw`),
//! with a [`Plant`] behind them.
//!
//! A byte pump over `hapbrake-hw`'s two `no_std` sessions, with nothing of either
//! protocol written here:
//!
//! - the host's bytes are split into lines ([`LineSplitter`]) and each line goes to the
//!   adapter session, which answers it exactly as the Lawicel CAN232 manual says (`\r`,
//!   BELL, `z\r` after a queued frame, `V`/`N`/`F`, `Zn` timestamps; the table is in
//!   [`hapbrake_hw::can::slcan::adapter`]); its answers are tagged [`Reply::Adapter`];
//! - a frame the adapter transmits goes to both drives; on a SYNC the plant steps with the
//!   drives' outputs, the drives sample the new feedback and their TPDOs are the
//!   [`Reply::Answer`] to that SYNC; everything else the drives send (boot-up at the first
//!   `O`, SDO answers, EMCY, heartbeats) is [`Reply::Device`];
//! - frames from the drives reach the host as the adapter's received-frame lines (with
//!   the millisecond timestamp after `Z1`), only while the channel is open.
//!
//! Time: the drives' clock for heartbeats and the host-heartbeat consumer is the wall
//! clock read **after** each read returns (so that frames that waited in the pty while the
//! emulator was not running are not taken for late ones); the clock of their velocity
//! is the plant's own ([`StepTime::plant_us`]). All of one read's answers go out as one
//! write, in the order a real adapter sends them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use hapbrake_hw::can::canopen::drive::{DriveEvent, DriveSession};
use hapbrake_hw::can::canopen::{self, Message as CoMessage};
use hapbrake_hw::can::slcan::adapter::{AdapterAction, AdapterSession, Channel};
use hapbrake_hw::can::slcan::{self, Chunk, LineSplitter};
use hapbrake_hw::can::CanFrame;

use crate::description::DeviceDescription;
use crate::error::{io_error, EmulateError};
use crate::fault_injector::{Batch, FaultInjector, Reply};
use crate::options::{EmulatorOptions, EmulatorReport};
use crate::plant::{Plant, StepTime};
use crate::protocol::Protocol;
use crate::record::{Recorded, Recorder};
use crate::trace::Trace;

/// The EMCY error code of the injected drive fault by default (defined with the device
/// description's defaults).
pub use crate::description::FAULT_EMCY_CODE;

/// The two drives of `device` for `plant`'s resolution and torque limits, not booted yet.
fn drives(device: &DeviceDescription, plant: &dyn Plant) -> [DriveSession; 2] {
    device
        .drives_for(plant.counts_per_rev(), plant.torque_limit())
        .map(DriveSession::with_description)
}

/// Serve two CANopen drives behind an emulated SLCAN adapter on `link` until `stop`.
pub fn serve(
    link: &mut FaultInjector<'_>,
    opts: &EmulatorOptions,
    plant: &mut dyn Plant,
    stop: &AtomicBool,
) -> Result<EmulatorReport, EmulateError> {
    let device = &opts.device;
    let mut drives = drives(device, plant);
    let mut adapter = AdapterSession::new();
    let mut rec = Recorder::new(&opts.record, Protocol::Slcan)?;
    let mut trace = Trace::new(&opts.trace)?;
    let mut report = EmulatorReport::default();
    let mut split: LineSplitter = LineSplitter::new();
    let mut rx = [0u8; 512];
    // the drives' frames of one line, tagged
    let mut outq: Vec<(Reply, CanFrame)> = Vec::with_capacity(16);
    let mut batch = Batch::new();
    let mut line_out = [0u8; slcan::MAX_LINE];
    let epoch = Instant::now();
    let mut step_time = StepTime::new(opts.lockstep, opts.period_s);
    let fixed = plant.fixed_step();
    let mut booted = false;
    let mut emcy_sent = false;
    let mut warned = false;
    let mut frozen: Option<[i32; 2]> = None;
    while !stop.load(Ordering::Relaxed) {
        let n = link.recv(&mut rx).map_err(io_error("reading"))?;
        // after the read: the time the bytes are handled
        let now_us = epoch.elapsed().as_micros() as u32;
        let read_at = trace.read_returned();
        batch.clear();
        let mut answered: Option<u64> = None;
        for &b in rx.get(..n).unwrap_or(&[]) {
            let Some(chunk) = split.push(b) else { continue };
            let line = match chunk {
                Chunk::Line(l) => l,
                // a line longer than any Lawicel command: an error, as any bad line
                Chunk::Overflow => {
                    report.bad_frames += 1;
                    batch.push(Reply::Adapter, &[slcan::BELL]);
                    continue;
                }
                Chunk::Bell => continue,
            };
            let mut bell = false;
            let action = adapter.handle_line(line, &mut |a| {
                bell = a == [slcan::BELL];
                batch.push(Reply::Adapter, a);
            });
            if bell {
                report.adapter_errors += 1;
                if report.rejected_lines.len() < crate::options::MAX_REJECTED {
                    let state = match adapter.channel() {
                        Channel::Closed => "closed",
                        Channel::Open => "open",
                        Channel::ListenOnly => "listen-only",
                    };
                    report
                        .rejected_lines
                        .push(format!("{:?} ({state})", String::from_utf8_lossy(line)));
                }
            }
            outq.clear();
            match action {
                AdapterAction::None | AdapterAction::Closed => {}
                AdapterAction::Opened => {
                    if !booted {
                        booted = true;
                        for d in &mut drives {
                            d.boot(now_us, &mut |f| outq.push((Reply::Device, f)));
                            // the plant starts at count 0 at time 0 of its clock
                            d.sample(0, 0);
                        }
                    }
                }
                AdapterAction::Transmit(f) => {
                    if let Ok(CoMessage::Rpdo1 {
                        node,
                        controlword,
                        target_torque,
                    }) = canopen::decode(&f)
                    {
                        rec.push(Recorded::Can {
                            t_us: u64::from(now_us),
                            node,
                            controlword,
                            target_permille: target_torque,
                        });
                    }
                    let mut sync = false;
                    for d in &mut drives {
                        sync |= d.handle(&f, now_us, &mut |g| outq.push((Reply::Device, g)))
                            == DriveEvent::Sync;
                    }
                    if sync {
                        report.commands += 1;
                        let k = report.commands;
                        answered = Some(k);
                        let faults = link.command(k);
                        if faults.fault && !emcy_sent {
                            emcy_sent = true;
                            let code = device.emcy.fault_code;
                            if device.emcy.on_fault {
                                drives[1]
                                    .inject_fault(code, &mut |g| outq.push((Reply::Device, g)));
                            } else {
                                // a drive that shows its fault in the statusword only
                                drives[1].inject_fault(code, &mut |_| {});
                            }
                        }
                        if let Some(at) = device.emcy.warning_after {
                            if k > at && !warned {
                                warned = true;
                                let code = device.emcy.warning_code;
                                drives[0].warn(code, &mut |g| outq.push((Reply::Device, g)));
                            }
                        }
                        let dt = step_time.step(fixed);
                        let t = [0, 1].map(|i| drives[i].output_mnm() as f32 * 1e-3);
                        let c = plant.step(t, dt).counts;
                        let drive_clock_us = step_time.plant_us() as u32;
                        for (i, d) in drives.iter_mut().enumerate() {
                            d.sample(c[i], drive_clock_us);
                            if faults.stale {
                                // the position freezes, the velocity goes on
                                let v = d.velocity();
                                d.set_feedback(frozen.get_or_insert(c)[i], v);
                            }
                        }
                        for d in &drives {
                            d.transmit_pdos(&mut |g| outq.push((Reply::Answer(k), g)));
                        }
                    }
                }
            }
            push_received(&adapter, &outq, now_us, &mut line_out, &mut batch);
        }
        // heartbeats and the host-heartbeat consumer, after this read's frames
        if adapter.channel() != Channel::Closed {
            outq.clear();
            for d in &mut drives {
                d.poll(now_us, &mut |f| outq.push((Reply::Device, f)));
            }
            push_received(&adapter, &outq, now_us, &mut line_out, &mut batch);
        }
        if batch.is_empty() {
            continue;
        }
        link.send(&batch).map_err(io_error("writing"))?;
        if let Some(k) = answered {
            trace.answered(k, read_at, trace.now_us());
        }
    }
    report.recorded = rec.into_records();
    Ok(report)
}

/// The drives' frames as the adapter's received-frame lines (none while closed).
fn push_received(
    adapter: &AdapterSession,
    frames: &[(Reply, CanFrame)],
    now_us: u32,
    line: &mut [u8; slcan::MAX_LINE],
    batch: &mut Batch,
) {
    for (what, f) in frames {
        if let Some(k) = adapter.received(f, now_us / 1000, line) {
            batch.push(*what, line.get(..k).unwrap_or(&[]));
        }
    }
}

#[cfg(test)]
mod tests;
