//! The stop flag: SIGINT and SIGTERM ask the loop to release the brakes and end.
//!
//! The flag is read by the loop once per tick, before the device is touched, so a signal
//! never interrupts a read or a write halfway. A second signal while the flag is raised
//! gets the default action: the process ends at once (for a loop that does not come
//! back, e.g. a device read that hangs in the kernel).
//!
//! A driver that waits for the device (a reply timeout of hundreds of ms, a handshake)
//! would delay the end by that wait: [`wait_interrupt`] is a second flag, raised by the
//! same signals, that a driver checks inside its waits (`SerialDevice::set_interrupt`,
//! `SlcanBus::set_interrupt`: at least every millisecond) to return at once with an error
//! of kind `Interrupted`. The runner lowers it again before the final `deactivate`
//! (`RunConfig::wait_interrupt`), so the release is still confirmed. Bound: SIGINT →
//! release on the wire ≤ 1 tick + 1 ms (docs/safety.md measures it).

use std::io;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Install the handlers and return the flag they raise.
pub fn stop_flag() -> io::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::flag;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        flag::register_conditional_default(sig, stop.clone())?;
        flag::register(sig, stop.clone())?;
    }
    Ok(stop)
}

/// A flag raised by SIGINT and SIGTERM for the drivers' waits (see the module docs);
/// install [`stop_flag`] first, which owns the second-signal rule.
pub fn wait_interrupt() -> io::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let waits = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register(sig, waits.clone())?;
    }
    Ok(waits)
}
