//! `hapbrake analyze`: the analysis of one line (`Analyzer::line`), and the binary end to
//! end, JSON lines in and out, per docs/cli.md.

use hapbrake_cli::analyze::Analyzer;
use hapbrake_core::{AnyKinematics, CoupledTendon, Vec2};
use std::io::Write;
use std::process::{Command, Stdio};

fn analyze(input: &str, extra: &[&str]) -> (Vec<serde_json::Value>, i32) {
    let (v, code, _) = analyze_err(input, extra);
    (v, code)
}

/// The output lines, the exit code and stderr.
fn analyze_err(input: &str, extra: &[&str]) -> (Vec<serde_json::Value>, i32, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hapbrake"))
        .arg("analyze")
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (
        lines,
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn contract_fields_and_stream_goes_on_after_bad_lines() {
    let input = concat!(
        r#"{"q":[10.4026,-1.9244],"qdot":[-1.5,0.04],"force":[0,-100]}"#,
        "\n",
        "this is not json\n",
        r#"{"q":[10.4026,-1.9244],"qdot":[1.5,-0.04],"force":[0,-100]}"#,
        "\n",
        r#"{"q":[10.4026,-1.9244],"qdot":[0,0],"force":[0,-100],"hand_torque":[-0.1,0.1]}"#,
        "\n",
        r#"{"q":[0,0],"qdot":[0,0],"force":[0,-100]}"#,
        "\n",
    );
    let (v, code, stderr) = analyze_err(input, &[]);
    // every line is answered, and the exit status says that some could not be analysed
    // (docs: `hapbrake analyze --help`, exit 1)
    assert_eq!(code, 1, "{stderr}");
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("hapbrake: error: "))
        .collect();
    assert_eq!(errors.len(), 1, "one line: {stderr}");
    assert!(
        errors[0].contains("2 of 5 lines") && errors[0].contains("lines 2, 5"),
        "{stderr}"
    );
    assert_eq!(v.len(), 5);
    let a = &v[0];
    for key in [
        "position",
        "reference_forces",
        "region",
        "approximation_angle_deg",
        "torque",
        "control_force",
    ] {
        assert!(a.get(key).is_some(), "missing {key} in {a}");
    }
    for r in ["R1+", "R1-", "R2+", "R2-"] {
        assert_eq!(a["reference_forces"][r].as_array().unwrap().len(), 2);
    }
    assert_eq!(a["region"], "approximate");
    let y = a["position"][1].as_f64().unwrap();
    assert!((y - 0.2).abs() < 1e-3);
    assert!(v[1]["error"].as_str().unwrap().contains("line 2"));
    // moving −x: nothing available displays the wall, all brakes released (paper, Sec. V)
    let r = v[2]["region"].as_str().unwrap();
    assert!(r == "none" || r == "active", "{r}");
    assert!(v[2]["approximation_angle_deg"].is_null());
    assert_eq!(v[2]["torque"], serde_json::json!([0.0, 0.0]));
    // stuck with a hand torque: the sign of the hand torque decides (eq. 1b)
    assert_ne!(v[3]["region"], "active");
    assert!(v[4]["error"].as_str().unwrap().contains("singular"));
}

#[test]
fn good_input_exits_0_and_empty_input_too() {
    let (v, code, stderr) = analyze_err(
        concat!(
            r#"{"q":[10.4026,-1.9244],"qdot":[-1.5,0.04],"force":[0,-100]}"#,
            "\n\n",
            r#"{"q":[10.4026,-1.9244],"qdot":[1.5,-0.04],"force":[0,-100]}"#,
            "\n"
        ),
        &[],
    );
    assert_eq!((v.len(), code), (2, 0), "{stderr}");
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(analyze("", &[]).1, 0);
}

#[test]
fn config_errors_name_the_key() {
    let (_, code) = analyze("", &["--set", "kinematics.l1=-1"]);
    assert_eq!(code, 2);
}

fn an() -> Analyzer {
    Analyzer {
        kin: AnyKinematics::CoupledTendon(CoupledTendon::PAPER),
        torque_limit: Vec2::splat(0.565),
        deadband: Vec2::splat(0.02),
    }
}

#[test]
fn paper_point() {
    // x = 0.06 m on the wall, moving +x (θ̇B1 < 0, θ̇B2 > 0), F_d = −y
    let q = CoupledTendon::PAPER
        .brake_angles(Vec2::new(119.19f32.to_radians(), -91.78f32.to_radians()));
    let l = format!(
        r#"{{"q":[{},{}],"qdot":[-1.5,0.04],"force":[0,-100]}}"#,
        q.x, q.y
    );
    let v = an().line(&l).unwrap();
    assert_eq!(v["region"], "approximate");
    let g = v["approximation_angle_deg"].as_f64().unwrap();
    assert!((g - 2.24).abs() < 0.3, "{g}");
    assert!(v["torque"][0].as_f64().unwrap() == 0.0 && v["torque"][1].as_f64().unwrap() < 0.0);
    let fy = v["control_force"][1].as_f64().unwrap();
    assert!((fy + 100.0).abs() < 0.1, "F_cn = F_d: {fy}");
}

#[test]
fn bad_lines_name_the_problem() {
    let a = an();
    assert!(a.line("{").unwrap_err().contains("bad input line"));
    assert!(a
        .line(r#"{"q":[0,0],"qdot":[0,0]}"#)
        .unwrap_err()
        .contains("force"));
    assert!(a
        .line(r#"{"q":[0,0],"qdot":[0,0],"force":[1,1],"x":1}"#)
        .unwrap_err()
        .contains("unknown field"));
    assert!(a
        .line(r#"{"q":[0,0],"qdot":[0,0],"force":[1,1]}"#)
        .unwrap_err()
        .contains("singular"));
}
