//! `[loop]`: the real-time loop and its safety bounds (`hapbrake run` needs it; `sim`,
//! `sweep` and `analyze` do not, so it may be left out of their configurations).
//!
//! The schema is hapbrake-rt's own type, [`hapbrake_rt::LoopConfig`] (its keys, the one
//! default of each key that has one — equal to the shipped `configs/paper-2007.toml`'s —
//! its ranges, and the loop's parameters built from it), as `[canopen]` is hapbrake-hw's.

pub use hapbrake_rt::config::{GuardMode, LoopConfig};
