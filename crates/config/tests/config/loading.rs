//! The schema, overrides and resolve on the built-in default and its edits.

use hapbrake_config::{Config, DeltaEnd, Overrides, Source, PAPER_2007_TOML};
use hapbrake_core::{
    AnyEnvironment, AnyKinematics, ControllerConfig, ControllerKind, CoupledTendon, PlaneWall,
    TwoLink, Vec2,
};

use crate::{err, file, file_err, line_of, paper};

/// `configs/paper-2007.toml` is the paper's device and experiment as core defines them
/// once (`DeviceModel::PAPER`, `ControllerConfig::PAPER`, which is derived from it).
#[test]
fn paper_config_loads() {
    let s = paper(&[]).unwrap();
    assert_eq!(s.controller, ControllerConfig::PAPER);
    assert_eq!(
        s.kinematics,
        AnyKinematics::CoupledTendon(CoupledTendon::PAPER)
    );
    assert_eq!(s.environment, AnyEnvironment::Plane(PlaneWall::paper()));
    s.build_controller().unwrap();
    assert_eq!(s.controller.ve_divider, 10);
    assert_eq!(s.delta_e_nd_j, -0.001);
    assert_eq!(s.device, hapbrake_core::DeviceModel::PAPER);
    assert_eq!(s.sim, hapbrake_config::schema::SimParams::default());
    assert!(s.config.rt.is_some() && s.guard.is_some());
    assert_eq!(
        *s.layers.base(),
        Source::BuiltIn(hapbrake_config::PAPER_2007_NAME)
    );
}

#[test]
fn set_overrides_parse_toml_then_string() {
    let s = paper(&[
        "kinematics.type=two-link",
        "kinematics.ratio=[2.0, 3]",
        "environment.rate_hz=20",
        "controller.kind=\"basic\"",
        "loop.cpu=1",
    ])
    .unwrap();
    // the built-in default's k1, k2 yield to the user's choice of type
    assert_eq!(
        s.kinematics,
        AnyKinematics::TwoLink(TwoLink {
            l1: 0.15,
            l2: 0.15,
            ratio: Vec2::new(2.0, 3.0)
        })
    );
    assert_eq!(s.controller.ve_divider, 50);
    assert_eq!(s.controller.kind, ControllerKind::Basic);
    assert_eq!(s.config.rt.unwrap().cpu, Some(1));
}

#[test]
fn driver_sections() {
    let s = paper(&[
        "serial.reply_timeout_ms=5",
        "serial.retries=0",
        "canopen.nodes=[3, 4]",
        "canopen.pdo_timeout_ms=20",
    ])
    .unwrap();
    assert_eq!(s.serial.reply_timeout, std::time::Duration::from_millis(5));
    assert_eq!(s.serial.retries, 0);
    assert_eq!(s.canopen.nodes, [3, 4]);
    assert_eq!(s.canopen.pdo_timeout, std::time::Duration::from_millis(20));
    let d = paper(&[]).unwrap();
    assert_eq!(d.serial, hapbrake_hw::serial::SerialConfig::default());
    assert_eq!(
        d.canopen,
        hapbrake_hw::can::canopen::CanopenConfig::default()
    );
}

#[test]
fn effective_config_round_trips() {
    let s = paper(&[
        "environment.rate_hz=20",
        "loop.cpu=1",
        "controller.delta_e_nd=auto",
    ])
    .unwrap();
    let text = hapbrake_config::effective_toml(&s).unwrap();
    let back = file(&text, "printed.toml", &[]).unwrap();
    assert_eq!(back.config, s.config);
    assert_eq!(back.controller, s.controller);
}

#[test]
fn unknown_key_in_set_is_rejected_naming_the_set() {
    let e = err(&["kinematics.l3=0.1"]);
    assert!(
        e.starts_with("--set kinematics.l3=0.1: unknown key `l3` in [kinematics]"),
        "{e}"
    );
    assert!(e.contains("paper-2007.toml"), "{e}");
    let e = err(&["sim.arm.wings=2"]);
    assert!(
        e.starts_with("--set sim.arm.wings=2") && e.contains("wings"),
        "{e}"
    );
    let e = err(&["nosuchtable.x=1"]);
    assert!(e.contains("nosuchtable") && e.contains("top level"), "{e}");
    let e = err(&["controler.kind=basic"]);
    assert!(e.contains("did you mean `controller`"), "{e}");
}

#[test]
fn unknown_key_in_file_names_file_line_and_key() {
    let text = PAPER_2007_TOML.replace("k2 = 0.4", "k2 = 0.4\nk3 = 1.0");
    let e = file_err(&text);
    let line = line_of(&text, "k3");
    assert!(e.starts_with(&format!("dev.toml:{line}:")), "{e}");
    assert!(e.contains("k3") && e.contains("[kinematics]"), "{e}");
    let text = PAPER_2007_TOML.replace("stiffness = 1.0e7", "stifness = 1.0e7");
    let e = file_err(&text);
    let line = line_of(&text, "stifness");
    assert!(e.starts_with(&format!("dev.toml:{line}:")), "{e}");
    assert!(
        e.contains("unknown field `stifness`")
            && e.contains("[environment]")
            && e.contains("did you mean `stiffness`"),
        "{e}"
    );
}

#[test]
fn invalid_values_name_key_value_and_range() {
    for (set, key, value) in [
        ("kinematics.l1=-0.15", "kinematics.l1", "-0.15"),
        ("kinematics.l2=0", "kinematics.l2", "0"),
        ("kinematics.k1=0", "kinematics.k1", "0"),
        ("controller.delta_e_nd=0", "controller.delta_e_nd", "0"),
        (
            "controller.delta_e_nd=0.001",
            "controller.delta_e_nd",
            "0.001",
        ),
        ("controller.rate_hz=0", "controller.rate_hz", "0"),
        ("environment.rate_hz=2000", "environment.rate_hz", "2000"),
        ("environment.rate_hz=300", "environment.rate_hz", "300"),
        ("environment.rate_hz=0", "environment.rate_hz", "0"),
        ("environment.stiffness=-1", "environment.stiffness", "-1"),
        ("environment.normal=[0, 0]", "environment.normal", "[0, 0]"),
        (
            "brakes.torque_limit=[0.5, -1]",
            "brakes.torque_limit[1]",
            "-1",
        ),
        ("brakes.gain=[0, 1]", "brakes.gain[0]", "0"),
        (
            "brakes.time_constant_s=nan",
            "brakes.time_constant_s",
            "NaN",
        ),
        ("sim.brake.overdrive=0.5", "sim.brake.overdrive", "0.5"),
        (
            "encoders.counts_per_rev=[0, 10]",
            "encoders.counts_per_rev[0]",
            "0",
        ),
        (
            "controller.velocity_deadband=[-1, 0]",
            "controller.velocity_deadband[0]",
            "-1",
        ),
        ("loop.busy_wait_us=1000", "loop.busy_wait_us", "1000"),
        (
            "loop.sched_fifo_priority=100",
            "loop.sched_fifo_priority",
            "100",
        ),
        (
            "loop.max_consecutive_misses=0",
            "loop.max_consecutive_misses",
            "0",
        ),
        (
            "loop.workspace_max=[0.3, -0.4]",
            "loop.workspace_max",
            "[0.3, -0.4]",
        ),
        ("loop.max_q_jump_rad=0", "loop.max_q_jump_rad", "0"),
        ("loop.max_qdot_rad_s=-5", "loop.max_qdot_rad_s", "-5"),
        (
            "loop.passivity_power_tolerance_w=-1",
            "loop.passivity_power_tolerance_w",
            "-1",
        ),
        (
            "loop.passivity_energy_n_floor=1",
            "loop.passivity_energy_n_floor",
            "1",
        ),
        ("loop.rate_hz=500", "loop.rate_hz", "500"),
        ("loop.log_buffer=1", "loop.log_buffer", "1"),
        ("sim.physics_rate_hz=1", "sim.physics_rate_hz", "1"),
        ("serial.reply_timeout_ms=0", "serial.reply_timeout_ms", "0"),
        ("serial.watchdog_ms=0", "serial.watchdog_ms", "0"),
        ("canopen.nodes=[1, 1]", "canopen.nodes", "[1, 1]"),
        ("canopen.nodes=[0, 2]", "canopen.nodes[0]", "0"),
        // issue 19 item 6: 1 … 8 nodes, distinct, 1 … 127 (the count against the
        // device's brakes is the run's: crates/cli/tests/cli/run_device.rs)
        ("canopen.nodes=[]", "canopen.nodes", "[]"),
        (
            "canopen.nodes=[1, 2, 3, 4, 5, 6, 7, 8, 9]",
            "canopen.nodes",
            "[1, 2, 3, 4, 5, 6, 7, 8, 9]",
        ),
        ("canopen.nodes=[1, 2, 200]", "canopen.nodes", "[1, 2, 200]"),
        ("canopen.nodes=[1, 300]", "canopen.nodes", "[1, 300]"),
        ("canopen.nodes=[5, 6, 5]", "canopen.nodes", "[5, 6, 5]"),
        ("canopen.nodes=[0]", "canopen.nodes", "[0]"),
        ("canopen.pdo_timeout_ms=-3", "canopen.pdo_timeout_ms", "-3"),
    ] {
        let e = err(&[set]);
        assert!(
            e.starts_with(&format!("--set {set}: {key} = {value}")) && e.contains("allowed"),
            "{set}: {e}"
        );
    }
    // 1 … 8 different ids load, whatever their count (a described device's drives)
    for (set, ids) in [
        ("canopen.nodes=[4]", &[4u8][..]),
        ("canopen.nodes=[1, 2, 3]", &[1, 2, 3][..]),
        (
            "canopen.nodes=[8, 7, 6, 5, 4, 3, 2, 1]",
            &[8, 7, 6, 5, 4, 3, 2, 1][..],
        ),
    ] {
        let s = paper(&[set]).unwrap_or_else(|e| panic!("{set}: {e}"));
        assert_eq!(s.canopen.nodes, ids, "{set}");
    }
}

#[test]
fn delta_e_nd_auto_resolves_and_names_what_is_undefined() {
    let s = paper(&["controller.delta_e_nd=auto", "controller.kind=bounded"]).unwrap();
    assert_eq!(s.config.controller.delta_e_nd, DeltaEnd::Auto);
    let j = s.delta_e_nd_j;
    assert!(j < -0.9e-6 && j > -1.1e-6, "{j}");
    assert_eq!(s.controller.kind, ControllerKind::Bounded);
    assert_eq!(f64::from(s.controller.delta_e_nd), j as f32 as f64);
    // finer encoders, smaller ΔE_nd: the scaling with the resolution at the handle
    let fine = paper(&[
        "controller.delta_e_nd=auto",
        "encoders.counts_per_rev=[32768, 32768]",
    ])
    .unwrap();
    assert!((fine.delta_e_nd_j / j - 0.5).abs() < 1e-3);
    let e = err(&[
        "controller.delta_e_nd=auto",
        "brakes.torque_limit=[0.0, 0.5]",
    ]);
    assert!(
        e.contains("controller.delta_e_nd = \"auto\"") && e.contains("brake force"),
        "{e}"
    );
    let e = err(&["controller.delta_e_nd=\"fast\""]);
    assert!(e.contains("auto") && e.contains("fast"), "{e}");
    let n = paper(&["controller.delta_e_nd=-2e-6"]).unwrap();
    assert_eq!(n.delta_e_nd_j, -2e-6);
}

#[test]
fn direct_needs_a_hand_force_sensor() {
    let e = err(&["controller.kind=direct", "sensors.hand_force=false"]);
    assert!(
        e.starts_with("--set controller.kind=direct: sensors.hand_force = false"),
        "{e}"
    );
    let text = PAPER_2007_TOML
        .replace("kind = \"indirect\"", "kind = \"direct\"")
        .replace("hand_force = true", "hand_force = false");
    let e = file_err(&text);
    assert!(
        e.starts_with(&format!("dev.toml:{}:", line_of(&text, "hand_force ="))),
        "{e}"
    );
    paper(&["controller.kind=direct"]).unwrap();
}

#[test]
fn required_by_type() {
    let text = PAPER_2007_TOML.replace("k2 = 0.4", "");
    let e = file_err(&text);
    assert!(
        e.contains("missing key `k2`")
            && e.contains("coupled-tendon")
            && e.contains("[kinematics]"),
        "{e}"
    );
    let e = err(&["environment.type=circle"]);
    assert!(
        e.starts_with("--set environment.type=circle: missing key `environment.center`"),
        "{e}"
    );
    let s = paper(&[
        "environment.type=circle",
        "environment.center=[0.05, 0.15]",
        "environment.radius=0.05",
    ])
    .unwrap();
    assert!(matches!(s.environment, AnyEnvironment::Circle(_)));
    let s = paper(&["environment.type=free"]).unwrap();
    assert_eq!(s.environment, AnyEnvironment::Free);
    // a key of the user's own file that the new type lacks is named, with its line
    let e = match file(PAPER_2007_TOML, "dev.toml", &["kinematics.type=two-link"]) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.starts_with("--set kinematics.type=two-link: `kinematics.k1` (dev.toml:")
            && e.contains("not a key of type \"two-link\""),
        "{e}"
    );
}

#[test]
fn type_errors_and_bad_enums() {
    let e = err(&["kinematics.type=three-link"]);
    assert!(
        e.starts_with(
            "--set kinematics.type=three-link: kinematics.type: unknown variant `three-link`"
        ),
        "{e}"
    );
    let e = err(&["kinematics.type=coupled_tendon"]);
    assert!(e.ends_with("did you mean `coupled-tendon`?"), "{e}");
    let e = err(&["kinematics.l1=long"]);
    assert!(
        e.starts_with("--set kinematics.l1=long: kinematics.l1: invalid type"),
        "{e}"
    );
    let e = err(&["controller.kind=fast"]);
    assert!(e.contains("fast") && e.contains("bounded"), "{e}");
    let e = err(&["sim.hand.model=robot"]);
    assert!(e.contains("robot") && e.contains("person"), "{e}");
}

#[test]
fn malformed_sets() {
    assert!(err(&["kinematics.l1"]).contains("key=value"));
    assert!(err(&["kinematics..l1=1"]).contains("empty segment"));
    assert!(err(&["kinematics.l1.x=1"]).contains("not a table"));
}

#[test]
fn not_toml() {
    let e = file_err("[kinematics\n");
    assert!(e.starts_with("dev.toml:1:"), "{e}");
}

#[test]
fn read_error_names_file() {
    let e = hapbrake_config::load(
        Some(std::path::Path::new("/nonexistent/dev.toml")),
        &Overrides::default(),
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("/nonexistent/dev.toml") && e.contains("No such file"),
        "{e}"
    );
}

#[test]
fn the_schema_round_trips_through_toml() {
    let s = paper(&[]).unwrap();
    let text = toml::to_string(&s.config).unwrap();
    let back: Config = toml::from_str(&text).unwrap();
    assert_eq!(back, s.config);
    // the tagged tables print `type` first
    assert!(
        text.contains("[kinematics]\ntype = \"coupled-tendon\"\nl1 = 0.15"),
        "{text}"
    );
}
