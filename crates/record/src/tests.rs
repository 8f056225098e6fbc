//! The contract's own tests: the header is the struct, rows read back exactly, the writer
//! hands out whole rows and counts them, the reader names what is wrong.

use std::io::{self, Write};

use hapbrake_core::fme::Region;
use proptest::prelude::*;

use crate::{
    Columns, ReadError, Record, RecordReader, RecordWriter, COLUMNS, CONTRACT_COLUMNS,
    SCENE_COLUMNS,
};

/// DESIGN.md's "at least" columns of a log, in its order.
const DESIGN: &str = "t,x,y,vx,vy,q1,q2,qdot1,qdot2,fve_x,fve_y,fvec_x,fvec_y,alpha,energy,energy_n,tau1,tau2,fh_x,fh_y,region,gamma_deg,contact";

fn csv_of(records: &[Record]) -> String {
    let mut w = RecordWriter::new(Vec::new()).unwrap();
    for r in records {
        w.write(r).unwrap();
    }
    String::from_utf8(w.into_inner().unwrap()).unwrap()
}

fn read(text: &str) -> Result<Vec<Record>, ReadError> {
    RecordReader::new(text.as_bytes())?.records().collect()
}

#[test]
fn the_header_is_the_struct() {
    // serde's own header for the struct equals COLUMNS
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(Record::default()).unwrap();
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
    assert_eq!(COLUMNS[..CONTRACT_COLUMNS].join(","), DESIGN);
    // and every row has as many fields
    let text = csv_of(&[Record::UNKNOWN, Record::default()]);
    for line in text.lines() {
        assert_eq!(line.split(',').count(), COLUMNS.len(), "{line}");
    }
}

#[test]
fn unknown_is_empty_and_booleans_are_bits() {
    let text = csv_of(&[Record {
        t: 0.5,
        x: 0.1,
        region: Region::Approximate,
        contact: true,
        missed: Some(false),
        tick: 7,
        ..Record::UNKNOWN
    }]);
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let col = |n: &str| row[COLUMNS.iter().position(|c| *c == n).unwrap()];
    assert_eq!(
        (col("t"), col("x"), col("y"), col("region"), col("contact")),
        ("0.5", "0.1", "", "approximate", "1")
    );
    assert_eq!((col("fault"), col("tick"), col("missed")), ("0", "7", "0"));
    assert_eq!(col("gamma_deg"), "");
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<f32>(),
        Just(f32::NAN),
        Just(-0.0f32),
        Just(f32::INFINITY),
        -1.0f32..1.0
    ]
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(-0.0f64),
        Just(f64::NEG_INFINITY),
        -1.0f64..1.0
    ]
}

prop_compose! {
    fn any_record()(
        a in proptest::collection::vec(any_f32(), 23),
        b in proptest::collection::vec(any_f64(), 23),
        region in 0u8..4,
        bits in any::<[bool; 3]>(),
        missed in proptest::option::of(any::<bool>()),
        tick in any::<u64>(),
    ) -> Record {
        let region = [Region::None, Region::Full, Region::Approximate, Region::Active][usize::from(region)];
        Record {
            t: b[0], x: a[0], y: a[1], vx: a[2], vy: a[3], q1: a[4], q2: a[5], qdot1: a[6],
            qdot2: a[7], fve_x: a[8], fve_y: a[9], fvec_x: a[10], fvec_y: a[11], alpha: a[12],
            energy: a[13], energy_n: a[14], tau1: b[1], tau2: b[2], fh_x: b[3], fh_y: b[4],
            region, gamma_deg: b[5], contact: bits[0], ve_contact: bits[1], true_x: b[6],
            true_y: b[7], penetration_m: b[8], depth_m: b[9], normal_velocity_m_s: b[10],
            arc_m: b[11], tau_vec1: a[15], tau_vec2: a[16], tau_vec_sat2: a[17],
            tau_alpha1: a[18], tau_alpha2: a[19], tau_cmd1: a[20], tau_cmd2: a[21],
            slip1: b[12], slip2: b[13], qdot_true1: b[14], qdot_true2: b[15], ref_x: b[16],
            ref_y: b[17], brake_work_j: b[18], fault: bits[2], max_outward_m: a[22], tick,
            lateness_us: b[19], read_us: b[20], step_us: b[21], write_us: b[22], missed,
        }
    }
}

/// Bits of a float, NaN's payload and sign forgotten (NaN is "unknown").
fn bits32(v: f32) -> u32 {
    if v.is_nan() {
        u32::MAX
    } else {
        v.to_bits()
    }
}

fn bits64(v: f64) -> u64 {
    if v.is_nan() {
        u64::MAX
    } else {
        v.to_bits()
    }
}

/// A `Write` that records the size of every write and fails after `budget` bytes (the
/// write that crosses it writes nothing and fails, like a full disk refusing a block).
struct Disk {
    data: Vec<u8>,
    writes: Vec<usize>,
    budget: usize,
}

impl Write for Disk {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.data.len() + buf.len() > self.budget {
            return Err(io::Error::other("disk full"));
        }
        self.data.extend_from_slice(buf);
        self.writes.push(buf.len());
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

proptest! {
    /// A row reads back to the same values, bit for bit (NaN: unknown), and writing what
    /// was read gives the same text.
    #[test]
    fn rows_read_back_exactly(records in proptest::collection::vec(any_record(), 0..8)) {
        let text = csv_of(&records);
        let back = read(&text).unwrap();
        prop_assert_eq!(back.len(), records.len());
        for (a, b) in records.iter().zip(&back) {
            prop_assert_eq!(bits64(a.t), bits64(b.t));
            prop_assert_eq!(bits32(a.x), bits32(b.x));
            prop_assert_eq!(bits32(a.energy_n), bits32(b.energy_n));
            prop_assert_eq!(bits32(a.max_outward_m), bits32(b.max_outward_m));
            prop_assert_eq!(bits64(a.gamma_deg), bits64(b.gamma_deg));
            prop_assert_eq!(bits64(a.write_us), bits64(b.write_us));
            prop_assert_eq!((a.region, a.contact, a.ve_contact, a.fault), (b.region, b.contact, b.ve_contact, b.fault));
            prop_assert_eq!((a.tick, a.missed), (b.tick, b.missed));
        }
        prop_assert_eq!(csv_of(&back), text);
    }

    /// The columns hold every record's fields: the rows they give back write the same CSV,
    /// whether the records were pushed one by one or moved in batches of any size.
    #[test]
    fn columns_hold_the_records(
        records in proptest::collection::vec(any_record(), 0..12),
        batch in 1usize..5,
    ) {
        let mut pushed = Columns::default();
        let mut batched = Columns::default();
        for r in &records {
            pushed.push(r);
        }
        for b in records.chunks(batch) {
            batched.extend_from_slice(b);
        }
        prop_assert_eq!(pushed.len(), records.len());
        let rows = |c: &Columns| (0..c.len()).map(|i| c.row(i).unwrap()).collect::<Vec<_>>();
        prop_assert_eq!(csv_of(&rows(&pushed)), csv_of(&records));
        prop_assert_eq!(csv_of(&rows(&batched)), csv_of(&records));
    }

    /// Every write the output sees ends a row; the rows counted as flushed are the rows in
    /// the output, also when the output fails part-way; after a failure nothing is written.
    #[test]
    fn whole_rows_counted(
        n in 0usize..400,
        capacity in 0usize..5000,
        budget in 0usize..200_000,
    ) {
        let disk = Disk { data: Vec::new(), writes: Vec::new(), budget };
        let mut w = RecordWriter::with_capacity(disk, capacity).unwrap();
        let rec = Record { t: 0.25, x: 0.125, region: Region::Active, ..Record::default() };
        let mut failed_at = None;
        for k in 0..n {
            let r = Record { tick: k as u64, ..rec };
            if w.write(&r).is_err() {
                failed_at = Some(k);
                break;
            }
        }
        let flushed = w.flush();
        prop_assert_eq!(flushed.is_err(), w.failed());
        if failed_at.is_some() {
            prop_assert!(w.failed() && w.write(&rec).is_err());
        }
        let rows_flushed = w.rows_flushed();
        prop_assert!(rows_flushed <= w.rows_written());
        let disk = w.get_ref();
        let mut at = 0;
        for &len in &disk.writes {
            at += len;
            prop_assert_eq!(disk.data[at - 1], b'\n');
        }
        let lines = disk.data.iter().filter(|&&b| b == b'\n').count() as u64;
        prop_assert_eq!(rows_flushed, lines.saturating_sub(1));
        if !w.failed() {
            prop_assert_eq!(rows_flushed, n as u64);
        }
        // what reached the disk reads back, every row whole
        let text = String::from_utf8(disk.data.clone()).unwrap();
        if !text.is_empty() {
            let back = read(&text).unwrap();
            prop_assert_eq!(back.len() as u64, rows_flushed);
            prop_assert!(back.iter().enumerate().all(|(k, r)| r.tick == k as u64));
        }
    }
}

#[test]
fn columns_by_name_extra_ignored_missing_unknown() {
    let text = "energy,t,extra,region,contact\n-1.5,0.002,zzz,2,true\n";
    let r = read(text).unwrap();
    assert_eq!(r[0].t, 0.002);
    assert_eq!(r[0].energy, -1.5);
    assert_eq!(r[0].region, Region::Approximate, "a region code reads too");
    assert!(r[0].contact);
    assert!(r[0].x.is_nan() && r[0].true_x.is_nan());
    assert_eq!(r[0].missed, None);
}

/// Logs of the earlier writers (the simulator's 46 columns, the runtime's 29) read.
#[test]
fn earlier_logs_read() {
    let sim = "t,x,y,vx,vy,q1,q2,qdot1,qdot2,fve_x,fve_y,fvec_x,fvec_y,alpha,energy,energy_n,tau1,tau2,fh_x,fh_y,region,gamma_deg,contact,ve_contact,true_x,true_y,penetration_m,depth_m,normal_velocity_m_s,arc_m,tau_vec1,tau_vec2,tau_vec_sat2,tau_alpha1,tau_alpha2,tau_cmd1,tau_cmd2,slip1,slip2,qdot_true1,qdot_true2,ref_x,ref_y,brake_work_j,fault,max_outward_m\n\
0,0.05999999865889549,0.15,0,0,1.2,2.3,0,0,0,0,0,0,1,0,0,0.003,0.003,0.1,-0.2,none,,0,0,0.06,0.15,0,-0.05,0,0.01,0,0,0,0,0,0,0,0,0,0,0,0.06,0.15,0,0,0\n";
    let r = read(sim).unwrap();
    assert_eq!(r[0].x, 0.06f32);
    assert_eq!((r[0].fh_y, r[0].depth_m), (-0.2, -0.05));
    assert!(r[0].gamma_deg.is_nan());
    let rt = "t,x,y,vx,vy,q1,q2,qdot1,qdot2,fve_x,fve_y,fvec_x,fvec_y,alpha,energy,energy_n,tau1,tau2,fh_x,fh_y,region,gamma_deg,contact,tick,lateness_us,read_us,step_us,write_us,missed\n\
0.001000,0.1,0.2,0,0,1,2,0,0,0,0,0,0,1,0,0,0,0,,,full,3.5,1,1,12.345,1.5,2.5,3.5,0\n";
    let r = read(rt).unwrap();
    assert_eq!(
        (r[0].tick, r[0].lateness_us, r[0].missed),
        (1, 12.345, Some(false))
    );
    assert!(r[0].fh_x.is_nan() && r[0].true_x.is_nan());
}

#[test]
fn errors_name_the_line_and_the_column() {
    let e = read("x,y\n1,2\n").err().unwrap().to_string();
    assert!(e.contains("no column `t`"), "{e}");
    let e = read("t,x,alpha\n0,1,1\n0.001,1,one\n")
        .err()
        .unwrap()
        .to_string();
    assert!(e.starts_with("line 3: column `alpha`: "), "{e}");
    let e = read("t,x\n0,1,2\n").err().unwrap().to_string();
    assert_eq!(e, "line 2: 3 fields, the header has 2");
    let e = read("t,contact\n0,2\n").err().unwrap().to_string();
    assert!(
        e.contains("column `contact`") && e.contains("0 or 1"),
        "{e}"
    );
    let e = read("t,region\n0,sideways\n").err().unwrap().to_string();
    assert!(
        e.contains("column `region`") && e.contains("approximate"),
        "{e}"
    );
    assert!(read("").is_err());
}

proptest! {
    /// The reader never panics on any input (the fuzz target `record_log` does the same
    /// with libFuzzer); every error is a non-empty line.
    #[test]
    fn the_reader_never_panics(
        header in proptest::sample::subsequence(COLUMNS.to_vec(), 0..COLUMNS.len()),
        cells in proptest::collection::vec(
            proptest::collection::vec("[-+0-9.eENaInfa-z,\"]{0,6}", 0..12), 0..6),
        junk in proptest::collection::vec(any::<u8>(), 0..64),
    ) {
        let mut text = header.join(",");
        for row in &cells {
            text.push('\n');
            text.push_str(&row.join(","));
        }
        for input in [text.as_bytes(), junk.as_slice()] {
            match RecordReader::new(input) {
                Ok(mut r) => {
                    for row in r.records() {
                        if let Err(e) = row {
                            prop_assert!(!e.to_string().is_empty());
                        }
                    }
                }
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }
}

/// docs/log.md lists every column, in order, then a scene's columns, then the axis
/// columns of other devices, and nothing else:
/// the user's reference cannot drift from the structs.
#[test]
fn docs_log_md_lists_the_columns() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/log.md");
    let text = std::fs::read_to_string(path).unwrap();
    let documented: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .collect();
    let columns: Vec<&str> = COLUMNS
        .iter()
        .chain(SCENE_COLUMNS.iter())
        .chain(crate::AXIS_COLUMNS.iter())
        .copied()
        .collect();
    assert_eq!(documented, columns, "docs/log.md's tables");
}
