//! Device descriptions (`hapbrake evaluate --device FILE`): the shipped ones parse, and
//! every bad description is one line naming the key and the fix.

use hapbrake_config::parse_device;
use hapbrake_config::schema::{DeviceKinematics, DeviceModel};

const KNOB: &str = include_str!("../../../../configs/knob.toml");
const LINEAR: &str = include_str!("../../../../configs/linear.toml");
const SPATIAL: &str = include_str!("../../../../configs/spatial.toml");
const PTER: &str = include_str!("../../../../configs/pter.toml");

fn err(text: &str) -> String {
    match parse_device(text, "dev.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_descriptions_parse() {
    for (text, name, brakes) in [
        (KNOB, "rotary-1dof", 1),
        (LINEAR, "linear-1dof", 1),
        (SPATIAL, "spatial-rrp", 3),
        (PTER, "redundant-planar", 4),
    ] {
        let d = parse_device(text, name).unwrap();
        assert_eq!(d.kinematics.name(), name);
        assert_eq!(d.brake.len(), brakes);
        let _ = d.model();
    }
    let d = parse_device(PTER, "pter.toml").unwrap();
    assert!(matches!(d.kinematics, DeviceKinematics::Redundant(_)));
    assert!(matches!(d.model(), DeviceModel::Redundant(_)));
}

/// The knob's text with its one brake table replaced by `brakes`.
fn knob_with(brakes: &str) -> String {
    let head = KNOB.split("[[brake]]").next().unwrap();
    format!("{head}{brakes}")
}

const BRAKE: &str = "[[brake]]\ntorque_limit = 0.4\ntime_constant_s = 0.01\n\
                     counts_per_unit = 4096\nratio = 0.25\nrotor_inertia = 1e-6\n";

#[test]
fn bad_descriptions_are_one_line_each() {
    let three = knob_with(&[BRAKE, BRAKE, BRAKE].concat());
    let line = three.lines().position(|l| l == "[[brake]]").unwrap() + 1;
    assert_eq!(
        err(&three),
        format!(
            "dev.toml:{line}:3: [[brake]]: rotary-1dof has 1 brake, this file 3: give exactly \
             1 [[brake]] table, the coordinate shafts first (docs/devices.md)"
        )
    );
    let zero = knob_with(&BRAKE.replace("torque_limit = 0.4", "torque_limit = 0"));
    let line = zero.lines().position(|l| l == "torque_limit = 0").unwrap() + 1;
    assert_eq!(
        err(&zero),
        format!(
            "dev.toml:{line}:1: brake[0].torque_limit = 0: rank-deficient: the brakes with a \
             torque limit (no brake) display forces in only 0 of the 1 directions of \
             rotary-1dof, at every configuration: give brake[0].torque_limit a limit > 0"
        )
    );
    let ratio = knob_with(&BRAKE.replace("ratio = 0.25", "ratio = 0"));
    let line = ratio.lines().position(|l| l == "ratio = 0").unwrap() + 1;
    assert_eq!(
        err(&ratio),
        format!(
            "dev.toml:{line}:1: brake[0].ratio = 0 is invalid: allowed 0.001 ≤ |ratio| ≤ 1000 \
             (a zero ratio moves nothing: the model is singular)"
        )
    );
    let nan = knob_with(&BRAKE.replace("time_constant_s = 0.01", "time_constant_s = nan"));
    assert!(
        err(&nan).contains(
            "brake[0].time_constant_s = NaN is invalid: allowed 0 ≤ time_constant_s ≤ 1 s"
        ),
        "{}",
        err(&nan)
    );
    // PTER without its base brakes: the couplings alone still span the plane …
    let no_base = PTER.replacen("torque_limit = 5.0", "torque_limit = 0.0", 2);
    assert!(parse_device(&no_base, "p.toml").is_ok());
    // … but one coupling alone does not
    let mut one = PTER.to_string();
    for _ in 0..3 {
        one = one.replacen("torque_limit = 5.0", "torque_limit = 0.0", 1);
    }
    let e = err(&one);
    assert!(
        e.contains("brake[0].torque_limit = 0: rank-deficient: the brakes with a torque limit (brake[3]) display forces in only 1 of the 2 directions of redundant-planar"),
        "{e}"
    );
    // a planar type of a configuration, and a misspelt key
    let planar = "[kinematics]\ntype = \"two-link\"\nl1 = 0.1\nl2 = 0.1\n";
    assert_eq!(
        err(planar),
        "dev.toml:2:1: kinematics.type: `two-link` is a planar arm of a configuration, not a \
         device description: describe it in a configuration (`--config`, docs/config.md), which `hapbrake sim`, `run` and `evaluate` take"
    );
    let e = err(&KNOB.replace("inertia =", "inertie ="));
    assert!(
        e.contains("unknown field `inertie`") && e.contains("did you mean `inertia`?"),
        "{e}"
    );
}

/// `[workspace]` (optional, `run --device`'s): one value per task axis, the upper corner
/// above the lower one; a bad one is one line naming the key.
#[test]
fn a_workspace_has_one_corner_value_per_axis() {
    let d = parse_device(SPATIAL, "spatial.toml").unwrap();
    let w = d.workspace.expect("spatial.toml has a [workspace]");
    assert_eq!((w.min.len(), w.max.len()), (3, 3));
    assert!(parse_device(KNOB, "knob.toml").unwrap().workspace.is_none());
    let two = format!("{KNOB}\n[workspace]\nmin = [-1.0, -1.0]\nmax = [1.0]\n");
    let e = err(&two);
    assert!(
        e.contains(
            "workspace.min has 2 value(s), rotary-1dof has 1 task axis/axes: give one per axis"
        ),
        "{e}"
    );
    let inverted = format!("{KNOB}\n[workspace]\nmin = [1.0]\nmax = [-1.0]\n");
    let e = err(&inverted);
    assert!(
        e.contains("workspace.max[0] = -1 is not above workspace.min[0] = 1"),
        "{e}"
    );
    let far = format!("{KNOB}\n[workspace]\nmin = [-1e9]\nmax = [1.0]\n");
    assert!(
        err(&far).contains("workspace.min[0] = -1000000000 is invalid"),
        "{}",
        err(&far)
    );
    let typo = format!("{KNOB}\n[workspace]\nmin = [-1.0]\nmax = [1.0]\nmaks = [2.0]\n");
    assert!(
        err(&typo).contains("unknown field `maks`"),
        "{}",
        err(&typo)
    );
    for e in [err(&two), err(&inverted)] {
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

/// A configuration (`run`, `sim`) with a device model's type: one line that says this
/// command cannot drive it and where to go instead.
#[test]
fn a_configuration_with_a_device_model_is_refused() {
    let e = crate::err(&["kinematics.type=rotary-1dof"]);
    assert_eq!(
        e,
        "--set kinematics.type=rotary-1dof: kinematics.type: `rotary-1dof` is a device model \
         that this command cannot drive (`hapbrake run` and `sim` are 2-DOF, `coupled-tendon` \
         or `two-link`, this round): evaluate it with `hapbrake evaluate --device FILE` \
         (docs/devices.md)"
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

    /// Edits of a shipped description never panic: a checked description, or one line
    /// (the proptest equivalent of the `device_load` fuzz target).
    #[test]
    fn descriptions_never_panic(cut in 0usize..2000, junk in "[ -~\n]{0,40}") {
        for text in [KNOB, PTER] {
            let at = text.char_indices().map(|(i, _)| i).nth(cut % text.chars().count()).unwrap_or(0);
            let edited = format!("{}{junk}{}", &text[..at], &text[at..]);
            match parse_device(&edited, "p.toml") {
                Ok(d) => proptest::prop_assert_eq!(d.brake.len(), d.kinematics.brakes()),
                Err(e) => {
                    let m = e.to_string();
                    proptest::prop_assert!(!m.is_empty() && !m.contains('\n'), "{:?}", m);
                }
            }
        }
    }
}
