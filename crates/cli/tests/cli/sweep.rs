//! `hapbrake sweep`'s ranges, end to end: a scale per range (`from..to:steps:log`), a
//! range of one step refused, `--log-scale` only where it is unambiguous.

use std::process::{Command, Stdio};

fn sweep(sets: &[&str], extra: &[&str]) -> (i32, serde_json::Value, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hapbrake"));
    c.args([
        "sweep",
        "--scenario",
        "wall-following",
        "--duration",
        "0.05",
    ])
    .args(["--json", "--jobs", "1"])
    .args(extra)
    .stdin(Stdio::null());
    for s in sets {
        c.args(["--set", s]);
    }
    let out = c.output().expect("run hapbrake sweep");
    let json = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (
        out.status.code().unwrap_or(-1),
        json,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn column(json: &serde_json::Value, key: &str) -> Vec<f64> {
    let mut v: Vec<f64> = json
        .as_array()
        .expect("an array")
        .iter()
        .map(|p| p["set"][key].as_f64().expect(key))
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

#[test]
fn each_range_has_its_own_scale() {
    let (code, json, stderr) = sweep(
        &[
            "controller.delta_e_nd=-1e-2..-1e-4:3:log",
            "brakes.time_constant_s=0.002..0.006:3",
        ],
        &[],
    );
    assert_eq!(code, 0, "{stderr}");
    let d = column(&json, "controller.delta_e_nd");
    assert_eq!(d.len(), 3, "{d:?}");
    assert!((d[1] + 1e-3).abs() < 1e-12, "geometric: {d:?}");
    let t = column(&json, "brakes.time_constant_s");
    assert_eq!(t, [0.002, 0.004, 0.006], "linear: {t:?}");
    // `:lin` says the default explicitly
    let (code, json, stderr) = sweep(&["brakes.time_constant_s=0.002..0.006:3:lin"], &[]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        column(&json, "brakes.time_constant_s"),
        [0.002, 0.004, 0.006]
    );
}

#[test]
fn log_scale_flag_applies_to_a_single_range_only() {
    // one range: `--log-scale` is that range's `:log`
    let (code, json, stderr) = sweep(&["controller.delta_e_nd=-1e-2..-1e-4:3"], &["--log-scale"]);
    assert_eq!(code, 0, "{stderr}");
    let d = column(&json, "controller.delta_e_nd");
    assert!((d[1] + 1e-3).abs() < 1e-12, "{d:?}");
    // two ranges: which one is meant? Refused, naming the per-range form.
    let (code, _, stderr) = sweep(
        &[
            "controller.delta_e_nd=-1e-2..-1e-4:3",
            "brakes.time_constant_s=0.002..0.006:3",
        ],
        &["--log-scale"],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.starts_with("hapbrake: error: ") && stderr.contains(":log"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}

#[test]
fn a_range_of_one_step_is_refused() {
    for set in [
        "brakes.time_constant_s=0.002..0.006:1",
        "brakes.time_constant_s=0.002..0.006:0",
        "brakes.time_constant_s=0.002..0.006:3:cubic",
    ] {
        let (code, _, stderr) = sweep(&[set], &[]);
        assert_eq!(code, 2, "{set}: {stderr}");
        let msg = stderr.trim();
        assert!(
            msg.starts_with("hapbrake: error: --set ") && msg.contains(set),
            "{set}: {stderr}"
        );
        assert_eq!(msg.lines().count(), 1, "{stderr}");
    }
    let (_, _, stderr) = sweep(&["brakes.time_constant_s=0.002..0.006:1"], &[]);
    assert!(stderr.contains("at least 2 steps"), "{stderr}");
}
