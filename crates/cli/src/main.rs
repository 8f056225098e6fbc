//! The `hapbrake` command.
fn main() {}
