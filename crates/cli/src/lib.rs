//! Library half of the `hapbrake` binary (being written).
