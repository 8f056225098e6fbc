//! `hapbrake plot`: the paper's panels of one or more logs as an SVG, one column per log.
//!
//! `hapbrake plot A.csv B.csv … --output F.svg` reads logs written by `hapbrake sim --log`
//! or `hapbrake run --log` (the record contract, [`hapbrake_record`]) and draws a column
//! of panels for each ([`hapbrake_plot::panels_for`]: the handle's path, E and Eₙ, θ̇B2,
//! the brake-2 torques, the hand force, α, and for a real-time log the loop's lateness;
//! Fig. 5's panels for an `sdof-spring` log). The columns share their scales row by row.
//! `hapbrake sim --plot` draws the same figure with basic and indirect side by side.
//!
//! The renderer is `hapbrake-plot` (plotters); this is the command line around it.

use std::path::{Path, PathBuf};

use clap::Args;
use hapbrake_plot::{panels_for, render, Column, Figure};
use hapbrake_record::{Record, RecordReader};

use crate::{CliError, ExitCode};

/// Arguments of `hapbrake plot`.
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// CSV logs written by `hapbrake sim --log` or `hapbrake run --log` (one column of
    /// panels each).
    #[arg(required = true, value_name = "LOG.csv")]
    pub logs: Vec<PathBuf>,
    /// Output SVG file.
    #[arg(long, short, value_name = "F.svg")]
    pub output: PathBuf,
    /// Column titles, comma separated (default: the file names).
    #[arg(long, value_delimiter = ',')]
    pub labels: Vec<String>,
    /// Title of the figure.
    #[arg(long, default_value = "")]
    pub title: String,
}

/// Read a log; an error names the file and the line.
pub fn read_log(path: &Path) -> Result<Vec<Record>, CliError> {
    let file = std::fs::File::open(path)
        .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))?;
    let bad = |e: hapbrake_record::ReadError| {
        CliError::new(ExitCode::Usage, format!("{}: {e}", path.display()))
    };
    let mut reader = RecordReader::new(std::io::BufReader::new(file)).map_err(bad)?;
    let records = reader
        .records()
        .collect::<Result<Vec<_>, _>>()
        .map_err(bad)?;
    Ok(records)
}

/// Write a figure's SVG.
pub fn write_figure(figure: &Figure, path: &Path) -> Result<(), CliError> {
    let svg = render(figure).map_err(|e| CliError::new(ExitCode::Failure, e))?;
    std::fs::write(path, svg)
        .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))
}

/// Run `hapbrake plot`.
pub fn run(args: PlotArgs) -> Result<(), CliError> {
    let mut columns = Vec::new();
    for (i, path) in args.logs.iter().enumerate() {
        let records = read_log(path)?;
        if records.is_empty() {
            return Err(CliError::new(
                ExitCode::Usage,
                format!("{}: the log has a header but no rows", path.display()),
            ));
        }
        let title = args.labels.get(i).cloned().unwrap_or_else(|| {
            path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        });
        columns.push(Column {
            title,
            panels: panels_for(&records, None),
        });
    }
    write_figure(
        &Figure {
            title: args.title,
            columns,
        },
        &args.output,
    )
}
