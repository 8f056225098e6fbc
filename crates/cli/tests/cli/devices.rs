//! `hapbrake evaluate --device FILE|CLASS` (issue 19): every shipped description runs a
//! short population; a device model given to `sim` or `run`, and a bad description, are
//! one line and exit 2.

use std::process::Command;

fn hapbrake(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hapbrake"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn configs(name: &str) -> String {
    format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Every shipped description runs a 2-member, 1 s population
/// of every controller at 100 and 20 Hz: the table has a row per class, controller and
/// rate and every bounded row is 100 % passive.
#[test]
fn every_shipped_description_evaluates() {
    for (file, classes) in [
        ("knob.toml", &["rotary-1dof", "rotary-1dof-detents"][..]),
        ("linear.toml", &["linear-1dof"][..]),
        ("pter.toml", &["redundant-planar"][..]),
        ("spatial.toml", &["spatial-rrp"][..]),
    ] {
        let o = hapbrake(&[
            "evaluate",
            "--device",
            &configs(file),
            "--members",
            "2",
            "--duration",
            "1",
            "--json",
        ]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
        let rows = v["rows"].as_array().expect("rows");
        assert_eq!(rows.len(), classes.len() * 4 * 2, "{file}");
        for r in rows {
            assert!(classes.contains(&r["class"].as_str().unwrap_or("")), "{r}");
            assert_eq!(r["runs"], 2);
            assert_eq!(r["errors"], 0);
            assert!(
                r["max_brake_step_work_j"].as_f64().unwrap_or(1.0) <= 1e-15,
                "{r}"
            );
            if r["controller"] == "bounded" {
                assert_eq!(r["passive_pct"], 100.0, "{r}");
            }
        }
    }
}

/// `sim` with a device model's kinematics: one line that says so and where to go, exit 2;
/// a description with a wrong brake count: the key and the fix, exit 2.
#[test]
fn a_device_model_where_it_cannot_run_is_one_line() {
    let o = hapbrake(&[
        "sim",
        "--scenario",
        "wall-following",
        "--set",
        "kinematics.type=linear-1dof",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("`linear-1dof` is a device model that this command cannot drive")
            && err.contains("hapbrake evaluate --device FILE"),
        "{err}"
    );
    let dir = std::env::temp_dir().join(format!("hapbrake-devices-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let bad = dir.join("knob3.toml");
    let knob = std::fs::read_to_string(configs("knob.toml")).expect("knob");
    let brake = knob.split("[[brake]]").nth(1).expect("a brake");
    std::fs::write(&bad, format!("{knob}[[brake]]{brake}")).expect("write");
    let o = hapbrake(&["evaluate", "--device", bad.to_str().unwrap_or("")]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("rotary-1dof has 1 brake, this file 2"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `run --device` with a `[workspace]` the run leaves: the knob pushed to its end stop
/// (0.1 rad) past a workspace of ±0.05 rad ends as a safety fault — exit 4,
/// `left_workspace`, the line naming the description's `[workspace]`, the log whole and
/// its last row released.
#[test]
fn leaving_a_described_workspace_is_a_safety_fault() {
    let dir = tempfile::tempdir().unwrap();
    let desc = dir.path().join("knob.toml");
    let knob = std::fs::read_to_string(configs("knob.toml")).unwrap();
    std::fs::write(
        &desc,
        format!("{knob}\n[workspace]\nmin = [-0.05]\nmax = [0.05]\n"),
    )
    .unwrap();
    let log = dir.path().join("run.csv");
    let o = hapbrake(&[
        "run",
        "--device",
        desc.to_str().unwrap(),
        "--lockstep",
        "--no-rt",
        "--json",
        "--log",
        log.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["exit_reason"], "left_workspace");
    assert!(
        err.contains("the handle left the workspace at 0.05")
            && err.contains("(the device description's [workspace])"),
        "{err}"
    );
    let text = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(
        rows.len() as u64,
        j["ticks"].as_u64().unwrap(),
        "the log is whole"
    );
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let cmd = header.iter().position(|h| *h == "tau_cmd1").unwrap();
    let last: Vec<&str> = rows.last().unwrap().split(',').collect();
    assert_eq!(
        last[cmd], "0.0",
        "the faulting tick's command is the release"
    );
}

/// The live view draws the configuration's planar arm: `run --device … --view` is one
/// line naming both, exit 2, before anything runs.
#[test]
fn the_live_view_of_a_described_device_is_refused() {
    let o = hapbrake(&["run", "--device", &configs("knob.toml"), "--view"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--view with --device") && err.contains("hapbrake plot"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}
