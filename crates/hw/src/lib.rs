//! hapbrake-hw (being written)
