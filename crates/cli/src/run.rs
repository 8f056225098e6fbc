//! `hapbrake run` (being written).

use crate::{CliError, ExitCode};

/// Arguments of `hapbrake run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {}

/// Run the loop.
pub fn run(_args: RunArgs) -> Result<ExitCode, CliError> {
    Err(CliError::new(
        ExitCode::Failure,
        "hapbrake run: not implemented yet",
    ))
}
