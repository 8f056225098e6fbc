//! [`RowEncoder`]: one [`Record`] to the bytes of one CSV line, for a writer that does its
//! own accounting of what reached its sink (hapbrake-rt's logger cuts a file back to its
//! last whole row after a full disk, which needs the rows as separate byte strings).

use std::io;

use crate::axes::{AxisRecord, AXIS_COLUMNS};
use crate::record::{Record, COLUMNS};
use crate::scene::{SceneRecord, SCENE_COLUMNS};

/// Encodes records as CSV lines with the `csv` crate, exactly as
/// [`RecordWriter`](crate::RecordWriter) writes them (same columns, same float text), one
/// line at a time into a reused buffer.
///
/// ```
/// use hapbrake_record::{Record, RecordReader, RowEncoder};
///
/// let mut enc = RowEncoder::new();
/// let mut file = enc.header()?.to_vec();
/// file.extend_from_slice(enc.encode(&Record { t: 0.001, x: 0.12, ..Record::UNKNOWN })?);
/// assert!(file.ends_with(b"\n"));
/// let back: Vec<Record> = RecordReader::new(file.as_slice())?.records().collect::<Result<_, _>>()?;
/// assert_eq!((back[0].t, back[0].x), (0.001, 0.12));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct RowEncoder {
    csv: csv::Writer<Vec<u8>>,
}

/// The encoder's output grows by one line per call (the `csv` writer lends its output
/// only by shared reference); past this many bytes it starts over with a new writer.
const RESTART_BYTES: usize = 64 * 1024;

fn writer() -> csv::Writer<Vec<u8>> {
    csv::WriterBuilder::new()
        .has_headers(false)
        .buffer_capacity(1024)
        .from_writer(Vec::with_capacity(RESTART_BYTES + 1024))
}

impl Default for RowEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl RowEncoder {
    /// An encoder with an empty buffer.
    pub fn new() -> Self {
        RowEncoder { csv: writer() }
    }

    /// The header line ([`COLUMNS`]) with its newline.
    pub fn header(&mut self) -> io::Result<&[u8]> {
        let start = self.start();
        self.csv.write_record(COLUMNS)?;
        self.csv.flush()?;
        Ok(self.csv.get_ref().get(start..).unwrap_or_default())
    }

    /// One record's line with its newline (valid until the next call).
    pub fn encode(&mut self, r: &Record) -> io::Result<&[u8]> {
        let start = self.start();
        self.csv.serialize(r).map_err(io::Error::from)?;
        self.csv.flush()?;
        Ok(self.csv.get_ref().get(start..).unwrap_or_default())
    }

    /// The header line of a run in a scene: [`COLUMNS`], then [`SCENE_COLUMNS`].
    pub fn scene_header(&mut self) -> io::Result<&[u8]> {
        self.header_with(true, false)
    }

    /// One line of a run in a scene: the record's columns, then the scene's.
    pub fn encode_scene(&mut self, r: &Record, s: &SceneRecord) -> io::Result<&[u8]> {
        self.encode_with(r, Some(s), None)
    }

    /// The header line of a log with the optional blocks: [`COLUMNS`], then
    /// [`SCENE_COLUMNS`] (`scene`), then [`AXIS_COLUMNS`] (`axes`: a device of more than
    /// two task axes or brakes).
    pub fn header_with(&mut self, scene: bool, axes: bool) -> io::Result<&[u8]> {
        let start = self.start();
        let none: &[&str] = &[];
        let header: Vec<&str> = COLUMNS
            .iter()
            .chain(if scene { &SCENE_COLUMNS[..] } else { none })
            .chain(if axes { &AXIS_COLUMNS[..] } else { none })
            .copied()
            .collect();
        self.csv.write_record(&header)?;
        self.csv.flush()?;
        Ok(self.csv.get_ref().get(start..).unwrap_or_default())
    }

    /// One line of [`RowEncoder::header_with`]'s log: the record's columns, then the
    /// scene's and the axes' where given (give the same blocks on every line).
    pub fn encode_with(
        &mut self,
        r: &Record,
        scene: Option<&SceneRecord>,
        axes: Option<&AxisRecord>,
    ) -> io::Result<&[u8]> {
        let start = self.start();
        match (scene, axes) {
            (None, None) => self.csv.serialize(r),
            (Some(s), None) => self.csv.serialize((r, s)),
            (None, Some(a)) => self.csv.serialize((r, a)),
            (Some(s), Some(a)) => self.csv.serialize((r, s, a)),
        }
        .map_err(io::Error::from)?;
        self.csv.flush()?;
        Ok(self.csv.get_ref().get(start..).unwrap_or_default())
    }

    /// Where the next line starts in the output (after a restart when it is full).
    fn start(&mut self) -> usize {
        if self.csv.get_ref().len() > RESTART_BYTES {
            self.csv = writer();
        }
        self.csv.get_ref().len()
    }
}
