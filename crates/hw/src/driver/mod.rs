//! The driver layer (`std`): the host's side — ports and buses, and the devices built on
//! them that implement [`hapbrake_core::Device`] (smoltcp's `phy` and `iface` for a host).
//!
//! - [`serial`]: [`serial::SerialDevice`], the board protocol over a serial port (a
//!   `Device<S>` of any shape `S`, the board's brake count `S::BRAKES`), with
//!   its settings [`serial::SerialConfig`] (a configuration's `[serial]`, whose schema is
//!   hapbrake-config's);
//! - [`can`]: the [`can::CanBus`] trait, [`can::slcan::SlcanBus`] and SocketCAN;
//! - [`canopen`]: [`canopen::CanopenDevice`] (the CiA 402 master), its SDO client,
//!   settings ([`canopen::CanopenConfig`], `[canopen]`, whose schema is config's), EDS
//!   check, plan, timing checks and the bus probe;
//! - `port`, [`wait`]: the serial port's receive buffer and the waits that tell a stall
//!   of the host from a silent device.

pub mod can;
pub mod canopen;
pub(crate) mod port;
pub mod serial;
pub mod wait;
