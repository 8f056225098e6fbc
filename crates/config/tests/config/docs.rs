//! docs/config.md against the schema and the effective configuration, so that it cannot
//! drift: every key of the schema is documented, every documented key exists, every key
//! that `--print-config` prints is one of them, and each documented default is what the
//! effective configuration holds when the key is not given.

use std::collections::{BTreeMap, BTreeSet};

use hapbrake_config::schema::tagged::{fields, fields_of};
use hapbrake_config::schema::{ArmParams, BrakeParams, HandParams, SensorParams, SimParams};
use hapbrake_config::schema::{
    BrakesSection, CanopenKeys, CircleKeys, ControllerSection, CoupledTendonKeys, DriveKeys,
    EncodersSection, FreeKeys, LoopConfig, MotionTable, PlaneKeys, SceneSection, SensorsSection,
    SerialKeys, ShapeTable, TwoLinkKeys, VeKeys,
};
use hapbrake_config::{effective_toml, Config, Setup};

use crate::{paper, sim};

const ALL: &str = include_str!("../../../../docs/config.md");
/// The heading of the device descriptions' section, the last of docs/config.md.
const DEVICE_HEADING: &str = "## Device descriptions";

/// docs/config.md up to the device descriptions (the configuration's keys).
static DOC: std::sync::LazyLock<&str> =
    std::sync::LazyLock::new(|| ALL.split(DEVICE_HEADING).next().unwrap_or(ALL));

/// `(key, default cell)` of every row of docs/config.md's tables; `driveN` stands for
/// `drive1` … `drive8`.
fn documented() -> BTreeMap<String, String> {
    rows(&DOC)
}

/// `(key, default cell)` of the key rows of `doc`.
fn rows(doc: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for line in doc.lines() {
        let Some(rest) = line.strip_prefix("| `") else {
            continue;
        };
        let Some((key, rest)) = rest.split_once('`') else {
            continue;
        };
        if !key.contains('.') {
            continue; // not a key row
        }
        let cells: Vec<&str> = rest.split('|').map(str::trim).collect();
        // | key | type | unit | default | allowed | what |
        let default = cells.get(3).copied().unwrap_or("").to_string();
        for k in expand(key) {
            assert!(
                out.insert(k.clone(), default.clone()).is_none(),
                "{k} is documented twice"
            );
        }
    }
    out
}

fn expand(key: &str) -> Vec<String> {
    if key.contains("driveN") {
        (1..=8)
            .map(|n| key.replace("driveN", &format!("drive{n}")))
            .collect()
    } else {
        vec![key.to_string()]
    }
}

/// Every key of the schema: the fields of each section's type (and of each tagged
/// section's variants), with their table's prefix.
fn schema_keys() -> BTreeSet<String> {
    let tables: Vec<(&str, Vec<&'static [&'static str]>)> = vec![
        (
            "kinematics",
            vec![
                &["type"],
                fields::<CoupledTendonKeys>(),
                fields::<TwoLinkKeys>(),
            ],
        ),
        ("brakes", vec![fields::<BrakesSection>()]),
        ("encoders", vec![fields::<EncodersSection>()]),
        ("sensors", vec![fields::<SensorsSection>()]),
        (
            "environment",
            vec![
                &["type"],
                fields::<PlaneKeys>(),
                fields::<CircleKeys>(),
                fields::<FreeKeys>(),
            ],
        ),
        ("controller", vec![fields::<ControllerSection>()]),
        ("scene", vec![fields::<SceneSection>()]),
        // an array of tables: its keys are documented as `scene.shape.KEY`
        ("scene.shape", vec![fields::<ShapeTable>()]),
        ("scene.shape.motion", vec![fields::<MotionTable>()]),
        ("loop", vec![fields::<LoopConfig>()]),
        ("serial", vec![fields_of(|d| SerialKeys::deserialize(d))]),
        ("canopen", vec![fields_of(|d| CanopenKeys::deserialize(d))]),
        (
            "canopen.drive1",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive2",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive3",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive4",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive5",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive6",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive7",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        (
            "canopen.drive8",
            vec![fields_of(|d| DriveKeys::deserialize(d))],
        ),
        ("sim", vec![fields::<SimParams>()]),
        ("sim.arm", vec![fields::<ArmParams>()]),
        ("sim.brake", vec![fields::<BrakeParams>()]),
        ("sim.sensor", vec![fields::<SensorParams>()]),
        ("sim.hand", vec![fields::<HandParams>()]),
        ("ve", vec![fields_of(|d| VeKeys::deserialize(d))]),
    ];
    let names: BTreeSet<&str> = tables.iter().map(|(t, _)| *t).collect();
    let schema_tables: BTreeSet<&str> = hapbrake_config::schema::TABLES
        .into_iter()
        .chain(["scene.shape", "scene.shape.motion"])
        .collect();
    assert_eq!(names, schema_tables, "schema::TABLES");
    // every table of the configuration is listed (a new section must be added here)
    let top: BTreeSet<&str> = fields::<Config>().iter().copied().collect();
    let listed: BTreeSet<&str> = names.iter().filter(|t| !t.contains('.')).copied().collect();
    assert_eq!(top, listed, "the configuration's tables");
    let mut keys = BTreeSet::new();
    for (table, lists) in &tables {
        assert!(
            lists.iter().all(|l| !l.is_empty()),
            "{table}: no fields found"
        );
        for f in lists.iter().flat_map(|l| l.iter()) {
            let key = format!("{table}.{f}");
            // a field that is a table of its own is not a key
            if !names.contains(key.as_str()) {
                keys.insert(key);
            }
        }
    }
    keys
}

/// The leaf keys and values of a printed configuration.
fn printed(s: &Setup) -> BTreeMap<String, toml::Value> {
    let text = effective_toml(s).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let mut out = BTreeMap::new();
    flatten(&table, "", &mut out);
    out
}

fn flatten(t: &toml::Table, prefix: &str, out: &mut BTreeMap<String, toml::Value>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten(t, &key, out),
            // an array of tables (`[[scene.shape]]`): each table's keys, the first one's
            // value kept
            toml::Value::Array(a) if !a.is_empty() && a.iter().all(toml::Value::is_table) => {
                for t in a.iter().rev().filter_map(toml::Value::as_table) {
                    flatten(t, &key, out);
                }
            }
            v => {
                out.insert(key, v.clone());
            }
        }
    }
}

/// Configurations that reach every type of every tagged table, with nothing optional set
/// (for the defaults) …
fn minimal() -> Vec<Setup> {
    vec![
        paper(&[]).unwrap(),
        sim(&[]).unwrap(),
        paper(&["kinematics.type=two-link"]).unwrap(),
        paper(&[
            "environment.type=circle",
            "environment.center=[0.12, 0.3]",
            "environment.radius=0.1",
        ])
        .unwrap(),
        paper(&["environment.type=free"]).unwrap(),
        // a scene with the keys each kind requires, nothing optional
        scene(
            "[scene]\n\
             [[scene.shape]]\nkind = \"path\"\npoints = [[0, 0.19], [0.1, 0.19]]\nstiffness = 1e4\n\
             [[scene.shape]]\nkind = \"half-space\"\npoint = [0, 0.2]\nnormal = [0, 1]\nstiffness = 1e4\n\
             [[scene.shape]]\nkind = \"ball\"\ncenter = [0.1, 0.25]\nradius = 0.01\nstiffness = 1e4\n\
             [[scene.shape]]\nkind = \"cavity\"\ncenter = [0.1, 0.19]\nradius = 0.05\nstiffness = 1e4\n\
             [[scene.shape]]\nkind = \"capsule\"\na = [0, 0.23]\nb = [0.1, 0.23]\nradius = 0.01\nstiffness = 1e4\n\
             [[scene.shape]]\nkind = \"polygon\"\nvertices = [[0, 0.3], [0.1, 0.3], [0, 0.4]]\nstiffness = 1e4\n\
             [[scene.shape]]\nkind = \"point\"\nat = [0.1, 0.19]\nstiffness = 1e4\n",
        ),
    ]
}

/// A setup with the scene file `text` (written to a temporary file of its own: the tests
/// that call this run in parallel, and one's `remove_file` must not take another's file).
fn scene(text: &str) -> Setup {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let p = std::env::temp_dir().join(format!(
        "hapbrake-docs-scene-{}-{n}.toml",
        std::process::id()
    ));
    std::fs::write(&p, text).unwrap();
    let s = hapbrake_config::load_with_scene(
        None,
        Some(&p),
        &hapbrake_config::Overrides::default(),
        &[],
    )
    .unwrap();
    let _ = std::fs::remove_file(&p);
    s
}

/// A scene with every optional key of a shape set.
fn scene_maximal() -> Setup {
    scene(
        "[scene]\nrenderer = \"penalty\"\n\
         [[scene.shape]]\nid = 4\nkind = \"ball\"\ncenter = [0.1, 0.25]\nradius = 0.01\n\
         stiffness = 1e4\ndamping = 1.0\nfriction = 0.2\noffset = [0.001, 0.0]\n\
         motion = { velocity = [0.0, 0.001], amplitude = [0.0, 0.002], period_s = 2.0 }\n\
         [[scene.shape]]\nkind = \"path\"\npoints = [[0, 0.19], [0.1, 0.19]]\ntolerance = 0.001\nstiffness = 1e4\n",
    )
}

/// … and with every optional key set (for the key list).
fn maximal() -> Setup {
    paper(&[
        "loop.rate_hz=1000",
        "loop.cpu=0",
        "loop.passivity_energy_n_floor=-0.1",
        "sim.brake.time_constant_s=0.004",
        "sim.brake.overdrive=5",
        "canopen.abort_connection_option=3",
        "canopen.quick_stop_option=0",
        "canopen.drive1.encoder=fixed",
        "canopen.drive1.increments_per_rev=4096",
        "canopen.drive1.units=given",
        "canopen.drive1.position_unit_rad=0.001",
        "canopen.drive1.velocity_unit_rad_s=0.001",
        "canopen.drive2.encoder=fixed",
        "canopen.drive2.increments_per_rev=4096",
        "canopen.drive2.units=given",
        "canopen.drive2.position_unit_rad=0.001",
        "canopen.drive2.velocity_unit_rad_s=0.001",
        "canopen.drive3.encoder=fixed",
        "canopen.drive3.increments_per_rev=4096",
        "canopen.drive3.units=given",
        "canopen.drive3.position_unit_rad=0.001",
        "canopen.drive3.velocity_unit_rad_s=0.001",
        "canopen.drive4.encoder=fixed",
        "canopen.drive4.increments_per_rev=4096",
        "canopen.drive4.units=given",
        "canopen.drive4.position_unit_rad=0.001",
        "canopen.drive4.velocity_unit_rad_s=0.001",
        "canopen.drive5.encoder=fixed",
        "canopen.drive5.increments_per_rev=4096",
        "canopen.drive5.units=given",
        "canopen.drive5.position_unit_rad=0.001",
        "canopen.drive5.velocity_unit_rad_s=0.001",
        "canopen.drive6.encoder=fixed",
        "canopen.drive6.increments_per_rev=4096",
        "canopen.drive6.units=given",
        "canopen.drive6.position_unit_rad=0.001",
        "canopen.drive6.velocity_unit_rad_s=0.001",
        "canopen.drive7.encoder=fixed",
        "canopen.drive7.increments_per_rev=4096",
        "canopen.drive7.units=given",
        "canopen.drive7.position_unit_rad=0.001",
        "canopen.drive7.velocity_unit_rad_s=0.001",
        "canopen.drive8.encoder=fixed",
        "canopen.drive8.increments_per_rev=4096",
        "canopen.drive8.units=given",
        "canopen.drive8.position_unit_rad=0.001",
        "canopen.drive8.velocity_unit_rad_s=0.001",
    ])
    .unwrap()
}

#[test]
fn every_schema_key_is_documented_and_every_documented_key_exists() {
    let schema = schema_keys();
    let doc: BTreeSet<String> = documented().into_keys().collect();
    let undocumented: Vec<_> = schema.difference(&doc).collect();
    let unknown: Vec<_> = doc.difference(&schema).collect();
    assert!(
        undocumented.is_empty() && unknown.is_empty(),
        "docs/config.md lacks {undocumented:?} and lists keys that do not exist: {unknown:?}"
    );
}

#[test]
fn every_printed_key_is_in_the_schema() {
    let schema = schema_keys();
    let mut seen = BTreeSet::new();
    for s in minimal().iter().chain([maximal(), scene_maximal()].iter()) {
        for k in printed(s).into_keys() {
            assert!(
                schema.contains(&k),
                "--print-config prints `{k}`, not in the schema"
            );
            seen.insert(k);
        }
    }
    // `driveN.eds` is a path no test run has, a box's keys are 3-D (no planar device
    // takes them); everything else was printed by one of them
    let three_d = ["scene.shape.half_extents", "scene.shape.rotation_deg"];
    let never: Vec<_> = schema
        .difference(&seen)
        .filter(|k| !k.ends_with(".eds") && !three_d.contains(&k.as_str()))
        .collect();
    assert!(
        never.is_empty(),
        "keys no effective configuration printed: {never:?}"
    );
}

#[test]
fn documented_defaults_are_the_effective_values() {
    let mut effective: BTreeMap<String, toml::Value> = BTreeMap::new();
    for s in minimal() {
        for (k, v) in printed(&s) {
            effective.entry(k).or_insert(v);
        }
    }
    let sim_overlay = ["controller.delta_e_nd", "controller.velocity_deadband"];
    let mut checked = 0;
    for (key, cell) in documented() {
        let Some(text) = cell.strip_prefix('`').and_then(|c| c.strip_suffix('`')) else {
            assert!(
                cell == "required" || cell == "not set",
                "{key}: default `{cell}`: a TOML value in backticks, `required` or `not set`"
            );
            continue;
        };
        if sim_overlay.contains(&key.as_str()) {
            continue;
        }
        let want: toml::Value = toml::from_str::<toml::Table>(&format!("v = {text}"))
            .unwrap_or_else(|e| panic!("{key}: default {text} is not TOML: {e}"))
            .remove("v")
            .unwrap();
        let got = effective
            .get(&key)
            .unwrap_or_else(|| panic!("{key}: documented default {text}, but not printed"));
        assert!(
            same(&want, got),
            "{key}: documented {text}, effective {got}"
        );
        checked += 1;
    }
    assert!(checked > 60, "{checked} defaults checked");
}

/// Equal as TOML values, numbers compared as numbers (`50` and `50.0`).
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    let num = |v: &toml::Value| match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    };
    match (a, b) {
        (toml::Value::Array(x), toml::Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        _ => match (num(a), num(b)) {
            (Some(x), Some(y)) => x == y,
            _ => a == b,
        },
    }
}

/// The device descriptions' section lists exactly the keys of the device schema
/// (`[kinematics]` of every model, `[[brake]]` as `brake.KEY`, the optional
/// `[workspace]`), each required but the workspace's.
#[test]
fn every_device_key_is_documented_and_every_documented_device_key_exists() {
    use hapbrake_config::schema::{BrakeTable, DeviceKinematics, WorkspaceTable, DEVICE_NAMES};
    let (_, section) = ALL.split_once(DEVICE_HEADING).expect("the section");
    let doc = rows(section);
    let mut schema = BTreeSet::new();
    schema.insert("kinematics.type".to_string());
    for name in DEVICE_NAMES {
        for f in DeviceKinematics::keys(name).unwrap() {
            schema.insert(format!("kinematics.{f}"));
        }
    }
    for f in fields::<BrakeTable>() {
        schema.insert(format!("brake.{f}"));
    }
    let optional: BTreeSet<String> = fields::<WorkspaceTable>()
        .iter()
        .map(|f| format!("workspace.{f}"))
        .collect();
    schema.extend(optional.iter().cloned());
    let documented: BTreeSet<String> = doc.keys().cloned().collect();
    assert_eq!(
        documented, schema,
        "docs/config.md's device section vs the schema"
    );
    for (k, default) in &doc {
        if optional.contains(k) {
            assert_eq!(default, "none", "{k}: the optional [workspace]'s default");
        } else {
            assert_eq!(
                default, "required",
                "{k}: every other device key is required"
            );
        }
    }
}
