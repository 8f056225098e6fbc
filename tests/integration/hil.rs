//! What the two HIL modules ([`super::hil_serial`], [`super::hil_slcan`]) share: the
//! paper's controller, the host loop that runs until the injected fault shows, and the
//! check that it was detected in time with an error of the right kind.

use std::fmt::Display;

use hapbrake_core::{
    AnyEnvironment, AnyKinematics, BrakeCommand, Controller, ControllerConfig, CoupledTendon,
    Device, DeviceError, ErrorKind, PlaneWall,
};

/// The paper's controller on the paper's device and wall.
pub fn paper_controller() -> Controller<AnyKinematics, AnyEnvironment> {
    Controller::new(
        AnyKinematics::CoupledTendon(CoupledTendon::PAPER),
        AnyEnvironment::Plane(PlaneWall::paper()),
        ControllerConfig::PAPER,
    )
    .expect("paper controller")
}

/// Activate the configured `dev`, then read and write `cmd` each tick until an error or
/// `max_ticks`: the tick of the error (1-based; 0 = the error came in `activate()`) and
/// the error. The device is deactivated before this returns (its release confirmed unless
/// the device failed). Ticks are paced at 1 ms (sleeping to each absolute deadline, late
/// ticks run at once) as the real loop does: the CANopen master judges a frozen encoder
/// by the time between SYNCs.
pub fn drive_until_error<D: Device>(
    dev: &mut D,
    cmd: BrakeCommand,
    max_ticks: u32,
) -> (u32, Option<D::Error>)
where
    D::Error: std::fmt::Debug,
{
    let mut err = dev.activate().err();
    let mut tick = 0;
    let start = std::time::Instant::now();
    while err.is_none() && tick < max_ticks {
        tick += 1;
        let due = start + std::time::Duration::from_millis(u64::from(tick));
        if let Some(wait) = due.checked_duration_since(std::time::Instant::now()) {
            std::thread::sleep(wait);
        }
        match dev.read() {
            Ok(_) => dev.write(&cmd).expect("write"),
            Err(e) => err = Some(e),
        }
    }
    // A device that worked must confirm the release; one that failed (went silent, sent
    // garbage) may not be able to: its driver says so, and the fault is what is checked.
    let released = dev.deactivate();
    if err.is_none() {
        released.expect("deactivate confirms the release");
    }
    (tick, err)
}

/// The fault was detected: an error of `kind` at tick `by` at the latest, whose message
/// names every one of `words`.
pub fn assert_detected<E: DeviceError + Display>(
    tick: u32,
    err: Option<E>,
    kind: ErrorKind,
    by: u32,
    words: &[&str],
) {
    let err = err.expect("an error");
    assert_eq!(err.kind(), kind, "{err}");
    assert!(
        tick <= by,
        "detected at tick {tick}, by {by} expected: {err}"
    );
    let msg = err.to_string();
    for w in words {
        assert!(msg.contains(w), "`{w}` missing in: {msg}");
    }
}
