//! Owner of the workspace-level integration tests and benchmarks; no code of its own.
