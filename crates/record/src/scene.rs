//! [`SceneRecord`]: the columns a run in a scene (`--scene`) appends to its log, after
//! every column of [`Record`](crate::Record): which shapes the held VE sample touches,
//! where the proxy is, and how deep the handle is in the scene. A run without a scene
//! writes none of them, so its log is what it was; a reader that does not know them
//! ignores them (columns are matched by name).

use serde::{Deserialize, Serialize};

use crate::field;

/// The scene columns of one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    /// How many shapes the held VE sample is in contact with (0 out of contact).
    #[serde(default)]
    pub contacts: u8,
    /// The id of the first of them (empty out of contact).
    #[serde(default)]
    pub contact_id: Option<u32>,
    /// The held proxy (god-object) x, m (the handle's measured x for the penalty
    /// renderer).
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub proxy_x: f32,
    /// The held proxy y, m.
    #[serde(default = "field::nan32", with = "field::nan32")]
    pub proxy_y: f32,
    /// How deep the handle is in the scene, m: the largest depth of any shape at the true
    /// position (simulator) or the measured one (`hapbrake run`); > 0 inside a solid or
    /// outside a fixture's band.
    #[serde(default = "field::nan64", with = "field::nan64")]
    pub scene_depth_m: f64,
}

impl SceneRecord {
    /// The columns of a scene's report ([`hapbrake_core::Environment::scene_report`]).
    pub fn of<V: hapbrake_core::vector::Vector>(
        r: &hapbrake_core::scene::SceneReport<V>,
    ) -> SceneRecord {
        let c = &r.contact;
        SceneRecord {
            contacts: u8::try_from(c.ids().len()).unwrap_or(u8::MAX),
            contact_id: c.first().map(|id| id.0),
            proxy_x: crate::component(c.proxy, 0),
            proxy_y: crate::component(c.proxy, 1),
            scene_depth_m: if r.depth.is_finite() {
                f64::from(r.depth)
            } else {
                f64::NAN
            },
        }
    }

    /// Nothing known.
    pub const UNKNOWN: SceneRecord = SceneRecord {
        contacts: 0,
        contact_id: None,
        proxy_x: f32::NAN,
        proxy_y: f32::NAN,
        scene_depth_m: f64::NAN,
    };
}

/// The scene columns, in order (after [`COLUMNS`](crate::COLUMNS)).
pub const SCENE_COLUMNS: [&str; 5] = [
    "contacts",
    "contact_id",
    "proxy_x",
    "proxy_y",
    "scene_depth_m",
];

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The names are the struct's fields, in order.
    #[test]
    fn columns_are_the_fields() {
        let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
        w.serialize(SceneRecord::UNKNOWN).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), SCENE_COLUMNS.join(","));
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod round_trip {
    use crate::{Record, RecordReader, RecordWriter, RowEncoder, SceneRecord, COLUMNS};

    /// A scene log: the record's columns unchanged and first, the scene's after them; read
    /// back exactly, by the plain reader too (which ignores them); the encoder writes the
    /// same bytes.
    #[test]
    fn scene_columns_are_appended() {
        let r = Record {
            t: 0.5,
            x: 0.1,
            y: 0.2,
            contact: true,
            ..Record::UNKNOWN
        };
        let s = SceneRecord {
            contacts: 2,
            contact_id: Some(7),
            proxy_x: 0.15,
            proxy_y: 0.2,
            scene_depth_m: 1.5e-4,
        };
        let free = SceneRecord {
            contacts: 0,
            contact_id: None,
            ..s
        };
        let mut w = RecordWriter::with_scene(Vec::new()).unwrap();
        w.write_scene(&r, &s).unwrap();
        w.write_scene(&r, &free).unwrap();
        let bytes = w.into_inner().unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        let mut plain = RecordWriter::new(Vec::new()).unwrap();
        plain.write(&r).unwrap();
        let plain = String::from_utf8(plain.into_inner().unwrap()).unwrap();
        // every line of the plain log is the start of the scene log's line
        for (a, b) in plain.lines().zip(text.lines()) {
            assert!(b.starts_with(a) && b.len() > a.len(), "{a}\n{b}");
        }
        assert!(
            text.lines()
                .nth(1)
                .unwrap()
                .ends_with(",2,7,0.15,0.2,0.00015"),
            "{text}"
        );
        assert!(
            text.lines()
                .nth(2)
                .unwrap()
                .ends_with(",0,,0.15,0.2,0.00015"),
            "{text}"
        );
        let mut rd = RecordReader::new(bytes.as_slice()).unwrap();
        assert!(rd.has_scene() && rd.columns().len() == COLUMNS.len() + 5);
        let back: Vec<_> = rd.scene_records().collect::<Result<_, _>>().unwrap();
        assert_eq!(back[0].1, Some(s));
        assert_eq!(back[1].1, Some(free));
        assert_eq!(format!("{:?}", back[0].0), format!("{r:?}"));
        let rows: Vec<Record> = RecordReader::new(bytes.as_slice())
            .unwrap()
            .records()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(rows.len(), 2);
        // a log without them: no scene
        let mut rd = RecordReader::new(plain.as_bytes()).unwrap();
        assert!(!rd.has_scene());
        assert_eq!(rd.scene_records().next().unwrap().unwrap().1, None);
        // the encoder: the same header and line
        let mut enc = RowEncoder::new();
        let mut again = enc.scene_header().unwrap().to_vec();
        again.extend_from_slice(enc.encode_scene(&r, &s).unwrap());
        assert!(text.starts_with(std::str::from_utf8(&again).unwrap()));
    }
}
