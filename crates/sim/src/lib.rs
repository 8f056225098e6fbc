//! hapbrake-sim (being written)
