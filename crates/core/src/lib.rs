#![no_std]
#![forbid(unsafe_code)]
//! hapbrake-core (being written)
pub mod device;
/// Scalar type.
pub type Real = f32;
pub use device::*;
pub use glam::{Mat2, Vec2};
