//! [`TickInput`]: what the loop takes in at each tick boundary besides the device's
//! sample — changes to the controller's environment from outside the loop (a virtual
//! environment in another process: `hapbrake-ve`'s inbox).
//!
//! The loop calls [`TickInput::before_step`] once per tick, after the wake-up and the stop
//! check and before the device is read, with the controller's environment: the changes
//! that arrived are applied there, between two steps, so a step never sees half of one.
//! [`TickInput::after_step`] then sees the step's output (whether it sampled the
//! environment: the first tick that renders a change). Both run on the real-time thread
//! and must be wait-free: no allocation, lock, syscall or unbounded loop (`tests/no_alloc`
//! counts the allocations of `hapbrake-ve`'s). An `Err` from `before_step` is a fault:
//! the tick's command is the release and the run ends, as for a sensor fault.
//!
//! [`NoInput`] is the loop without one (every run but `hapbrake run --ve`): its calls are
//! empty and inlined away, so the loop's results and its instructions are what they were.

use hapbrake_core::shape::{Planar, Shape};
use hapbrake_core::TickOutput;

use crate::safety::Fault;

/// What the loop takes in at each tick boundary (see the module docs), for a controller
/// of environment `E` on a device of shape `S` (the paper's [`Planar`] unless named).
pub trait TickInput<E, S: Shape = Planar> {
    /// Before tick `tick` (the index its step will carry, the log's `tick`) steps, at the
    /// loop clock's `now_ns` (its wake-up; `CLOCK_MONOTONIC` for the real clocks):
    /// apply what arrived to `env`. `Err`: release the brakes and end the run with the
    /// fault.
    fn before_step(&mut self, env: &mut E, tick: u64, now_ns: u64) -> Result<(), Fault>;

    /// After the tick's step (its output: `ve_updated` says whether it sampled the
    /// environment).
    fn after_step(&mut self, out: &TickOutput<S>);
}

/// No input: the loop as it always was.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoInput;

impl<E, S: Shape> TickInput<E, S> for NoInput {
    #[inline(always)]
    fn before_step(&mut self, _: &mut E, _: u64, _: u64) -> Result<(), Fault> {
        Ok(())
    }
    #[inline(always)]
    fn after_step(&mut self, _: &TickOutput<S>) {}
}

impl<E, S: Shape, I: TickInput<E, S> + ?Sized> TickInput<E, S> for &mut I {
    #[inline(always)]
    fn before_step(&mut self, env: &mut E, tick: u64, now_ns: u64) -> Result<(), Fault> {
        (**self).before_step(env, tick, now_ns)
    }
    #[inline(always)]
    fn after_step(&mut self, out: &TickOutput<S>) {
        (**self).after_step(out)
    }
}
