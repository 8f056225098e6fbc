//! Nothing on the real-time path allocates: a counting `#[global_allocator]`
//! ([`counting_alloc`], per thread and only while armed) around the code under test. Its
//! own binary, because a global allocator is per binary.
//!
//! Index:
//! - [`controller`]: `Controller::step` for every controller kind and both kinematic
//!   models on the firmware's wall-following sensor data, every other shape (the knob, the
//!   3-DOF arm, PTER's four brakes, the knob's detents) on theirs, and the simulator
//!   device's `read`/`write`;
//! - [`run_loop`]: `hapbrake-rt`'s `run_loop` with the simulated device, the real ring
//!   buffer and the histograms, on the mock clock and on the real one;
//! - [`serial`]: `SerialDevice<S>`'s `read`/`write` for the planar, knob, spatial and
//!   four-brake shapes against a board thread over a pty;
//! - [`ve`]: the same loop with a VE's inbox (`hapbrake run --ve`) while a client floods
//!   the socket.

mod controller;
mod counting_alloc;
mod run_loop;
mod serial;
mod ve;

#[path = "../../firmware/src/scenario.rs"]
#[allow(dead_code)]
mod scenario;
#[path = "../../firmware/src/shapes.rs"]
#[allow(dead_code)]
mod shapes;
