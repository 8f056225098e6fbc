//! [`RecordReader`]: a CSV log back into [`Record`]s, with errors that name the line and
//! the column.

use std::io::{self, Read};

use crate::axes::{AxisRecord, AXIS_COLUMNS};
use crate::record::Record;
use crate::scene::{SceneRecord, SCENE_COLUMNS};

/// Why a log could not be read: one line naming what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The input could not be read.
    #[error("{0}")]
    Io(#[from] io::Error),
    /// The header lacks a column every log has.
    #[error(
        "not a hapbrake log: the header has no column `{0}` (the columns are listed in docs/cli.md)"
    )]
    MissingColumn(&'static str),
    /// A row is not what its columns say.
    #[error("line {line}: {message}")]
    Row {
        /// Line of the file, from 1 (the header).
        line: u64,
        /// What is wrong, naming the column.
        message: String,
    },
}

/// Reads a CSV log written by [`crate::RecordWriter`] (or by an older hapbrake, or by a
/// script): columns are matched by name, so their order does not matter, extra columns
/// are ignored and missing ones read as unknown (NaN); only `t` is required.
///
/// ```
/// use hapbrake_record::RecordReader;
///
/// let log = "t,x,y,region,contact\n0,0.1,0.2,full,1\n0.001,0.1,0.2,none,0\n";
/// let mut r = RecordReader::new(log.as_bytes())?;
/// assert!(r.has_column("contact") && !r.has_column("fh_x"));
/// let rows = r.records().collect::<Result<Vec<_>, _>>()?;
/// assert_eq!(rows.len(), 2);
/// assert!(rows[0].contact && rows[1].fh_x.is_nan());
/// # Ok::<(), hapbrake_record::ReadError>(())
/// ```
pub struct RecordReader<R: Read> {
    csv: csv::Reader<R>,
    columns: Vec<String>,
}

impl<R: Read> RecordReader<R> {
    /// Read and check the header.
    pub fn new(input: R) -> Result<Self, ReadError> {
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(input);
        let columns: Vec<String> = csv
            .headers()
            .map_err(|e| error(e, &[]))?
            .iter()
            .map(str::to_string)
            .collect();
        if !columns.iter().any(|c| c == "t") {
            return Err(ReadError::MissingColumn("t"));
        }
        Ok(RecordReader { csv, columns })
    }

    /// The header's columns, in the file's order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Whether the header has column `name`.
    pub fn has_column(&self, name: &str) -> bool {
        self.columns.iter().any(|c| c == name)
    }

    /// The rows, in order; an error names its line and column.
    pub fn records(&mut self) -> impl Iterator<Item = Result<Record, ReadError>> + '_ {
        let mut row = csv::StringRecord::new();
        let header = csv::StringRecord::from(self.columns.clone());
        std::iter::from_fn(move || match self.csv.read_record(&mut row) {
            Ok(false) => None,
            Ok(true) => Some(
                row.deserialize::<Record>(Some(&header))
                    .map_err(|e| row_error(e, &row, &header)),
            ),
            Err(e) => Some(Err(error(e, &self.columns))),
        })
    }
}

impl<R: Read> RecordReader<R> {
    /// Whether the log has the scene columns ([`SCENE_COLUMNS`]: a run in a scene).
    pub fn has_scene(&self) -> bool {
        SCENE_COLUMNS.iter().all(|c| self.has_column(c))
    }

    /// The rows with their scene columns (`None` for a log without them), in order; an
    /// error names its line and column.
    pub fn scene_records(
        &mut self,
    ) -> impl Iterator<Item = Result<(Record, Option<SceneRecord>), ReadError>> + '_ {
        let scene = self.has_scene();
        self.records_with(scene)
    }

    /// Whether the log has the axis columns ([`AXIS_COLUMNS`]: a device of a third task
    /// axis or more than two brakes, docs/log.md "Other devices").
    pub fn has_axes(&self) -> bool {
        AXIS_COLUMNS.iter().all(|c| self.has_column(c))
    }

    /// The rows with their axis columns (`None` for a log without them), in order; an
    /// error names its line and column.
    pub fn axis_records(
        &mut self,
    ) -> impl Iterator<Item = Result<(Record, Option<AxisRecord>), ReadError>> + '_ {
        let axes = self.has_axes();
        self.records_with(axes)
    }

    /// The rows with the columns of `T` beside the record's (when `with`), in order.
    fn records_with<T: serde::de::DeserializeOwned>(
        &mut self,
        with: bool,
    ) -> impl Iterator<Item = Result<(Record, Option<T>), ReadError>> + '_ {
        let mut row = csv::StringRecord::new();
        let header = csv::StringRecord::from(self.columns.clone());
        std::iter::from_fn(move || match self.csv.read_record(&mut row) {
            Ok(false) => None,
            Ok(true) => {
                let r = row
                    .deserialize::<Record>(Some(&header))
                    .map_err(|e| row_error(e, &row, &header));
                let extra = if with {
                    row.deserialize::<T>(Some(&header))
                        .map(Some)
                        .map_err(|e| row_error(e, &row, &header))
                } else {
                    Ok(None)
                };
                Some(r.and_then(|r| extra.map(|x| (r, x))))
            }
            Err(e) => Some(Err(error(e, &self.columns))),
        })
    }
}

/// A row that did not deserialize. A type's own check (a boolean that is not 0 or 1, an
/// unknown region) reaches serde without its column, so the column is found by reading
/// each field alone.
fn row_error(e: csv::Error, row: &csv::StringRecord, header: &csv::StringRecord) -> ReadError {
    let line = row.position().map_or(0, csv::Position::line);
    let mut col = String::new();
    if let csv::ErrorKind::Deserialize { err, .. } = e.kind() {
        if err.field().is_none() {
            for (name, value) in header.iter().zip(row.iter()) {
                let (h, v) = if name == "t" {
                    (vec![name], vec![value])
                } else {
                    (vec!["t", name], vec!["0", value])
                };
                let alone = csv::StringRecord::from(v);
                if alone
                    .deserialize::<Record>(Some(&csv::StringRecord::from(h)))
                    .is_err()
                {
                    col = format!("column `{name}`: ");
                    break;
                }
            }
        }
    }
    match error(e, &header.iter().map(str::to_string).collect::<Vec<_>>()) {
        ReadError::Row { message, .. } => ReadError::Row {
            line,
            message: format!("{col}{message}"),
        },
        other => other,
    }
}

/// A `csv` error as one line naming the line and the column.
fn error(e: csv::Error, columns: &[String]) -> ReadError {
    let line = e.position().map_or(0, csv::Position::line);
    let text = e.to_string();
    let message = match e.into_kind() {
        csv::ErrorKind::Io(e) => return ReadError::Io(e),
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("{len} fields, the header has {expected_len}"),
        csv::ErrorKind::Utf8 { err, .. } => {
            let col = column(columns, Some(err.field() as u64));
            format!("{col}not UTF-8")
        }
        csv::ErrorKind::Deserialize { err, .. } => {
            let col = column(columns, err.field());
            format!("{col}{}", err.kind())
        }
        _ => text,
    };
    ReadError::Row { line, message }
}

fn column(columns: &[String], field: Option<u64>) -> String {
    field
        .and_then(|i| usize::try_from(i).ok())
        .and_then(|i| columns.get(i))
        .map_or_else(String::new, |c| format!("column `{c}`: "))
}
