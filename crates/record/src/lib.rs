//! # hapbrake-record
//!
//! The one record contract of hapbrake's CSV logs: [`Record`] is a tick, its fields are
//! the columns ([`COLUMNS`], in order; the first [`CONTRACT_COLUMNS`] are the contract of
//! docs/cli.md), and the same type is written by the simulator (`hapbrake sim --log`),
//! by the real-time loop's logger (`hapbrake run --log`) and read back by
//! `hapbrake plot`.
//!
//! ## Design
//!
//! - **Defined once.** The columns are the struct's fields; serde's derive gives their
//!   names and order to the `csv` crate, which writes ([`RecordWriter`]) and reads
//!   ([`RecordReader`]) them. No format string, no second header, no hand-written parser.
//!   The region label is [`Region::as_str`](hapbrake_core::fme::Region::as_str): there is no
//!   table of region names here.
//! - **Unknown is not zero.** A writer fills the columns it knows: the simulator knows the
//!   true handle and the brakes' slip, the real-time loop knows its timing, neither knows
//!   the other's. A float it does not know is NaN in memory and an empty field in the file;
//!   a reader can tell "not measured" from 0 (`hapbrake plot` draws no line and no legend
//!   entry for a column that is absent or empty).
//! - **Exact.** Floats are written as the shortest text that reads back to the same bits
//!   (ryu, through `csv`); the controller's quantities are `f32`, as computed, so a log
//!   read back reproduces them exactly (the energies follow from `fvec`, `x`, `y` as
//!   DESIGN.md promises).
//! - **Whole rows, counted.** One whole-row writer, [`RowWriter`] ([`rows`]), hands its
//!   sink whole rows only, counts the rows the sink accepted and, after a failed write,
//!   cuts the sink back to its last whole row: what a run reports as its log matches the
//!   file. [`RecordWriter`] is it with [`RowEncoder`]'s lines (the simulator's logs,
//!   [`RecordWriter::rows_flushed`]); the real-time logger drives it itself, from another
//!   thread, with the lines of [`RowEncoder`].
//!
//! - **Filled in one place per source.** [`Record::controller`] fills the controller's
//!   columns for every writer; [`SimColumns`] are what a simulated device adds (the
//!   scenarios of `hapbrake sim` and `hapbrake run --backend sim` write the same ones).
//!
//! [`Columns`] holds a log column by column (one `Vec` per field), for a columnar consumer
//! such as the Python package's numpy arrays.
//!
//! This crate is `std` (the `csv` crate is): a firmware has no CSV log. It depends on
//! `hapbrake-core` for [`Region`](hapbrake_core::fme::Region) and the controller's tick
//! ([`TickOutput`](hapbrake_core::TickOutput)).
//!
//! ## Example
//!
//! ```
//! use hapbrake_record::{Record, RecordReader, RecordWriter};
//! use hapbrake_core::fme::Region;
//!
//! let tick = Record { t: 0.0, x: 0.1, y: 0.2, region: Region::Full, contact: true, ..Record::UNKNOWN };
//! let mut w = RecordWriter::new(Vec::new())?;
//! w.write(&tick)?;
//! let bytes = w.into_inner()?;
//!
//! let mut r = RecordReader::new(bytes.as_slice())?;
//! let back: Vec<Record> = r.records().collect::<Result<_, _>>()?;
//! assert_eq!((back[0].x, back[0].region, back[0].contact), (0.1, Region::Full, true));
//! assert!(back[0].fh_x.is_nan()); // not known to this writer
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod axes;
pub mod columns;
mod encoder;
pub mod field;
mod reader;
mod record;
pub mod rows;
mod scene;
mod tick;
mod writer;

pub use axes::{component, AxisRecord, AXIS_COLUMNS};
pub use columns::{Column, Columns};
pub use encoder::RowEncoder;
pub use reader::{ReadError, RecordReader};
pub use record::{Record, COLUMNS, CONTRACT_COLUMNS};
pub use rows::{LogProgress, LogSink, NoTruncate, RowWriter};
pub use scene::{SceneRecord, SCENE_COLUMNS};
pub use tick::SimColumns;
pub use writer::{RecordWriter, DEFAULT_CAPACITY};

#[cfg(test)]
mod tests;
