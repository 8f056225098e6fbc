//! `hapbrake emulate`'s arguments into the emulator's options
//! ([`hapbrake_cli::emulate::options`]): the flags land where they should, and bad node ids
//! and periods are named.

use clap::Parser;
use hapbrake_cli::emulate::{options, EmulateArgs};
use hapbrake_emu::{DeviceDescription, Protocol};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: EmulateArgs,
}

fn parse(argv: &[&str]) -> Result<EmulateArgs, clap::Error> {
    Cli::try_parse_from(std::iter::once("emulate").chain(argv.iter().copied())).map(|c| c.args)
}

#[test]
fn arguments_parse_into_options() {
    let a = parse(&[
        "--protocol",
        "slcan",
        "--pty",
        "--drop-every",
        "7",
        "--fault-after",
        "100",
        "--lockstep",
        "--nodes",
        "3,4",
    ])
    .unwrap();
    let o = options(&a, DeviceDescription::default()).unwrap();
    assert_eq!(o.protocol, Protocol::Slcan);
    assert_eq!(o.faults.drop_every, 7);
    assert_eq!(o.faults.fault_after, Some(100));
    assert!(o.lockstep);
    assert_eq!(o.device.nodes(), [3, 4]);
    assert!(parse(&["--pty", "--port", "/dev/null"]).is_err());
}

#[test]
fn bad_nodes_and_period_are_named() {
    let d = DeviceDescription::default;
    let a = parse(&["--nodes", "1,1"]).unwrap();
    let e = options(&a, d()).unwrap_err().to_string();
    assert!(e.starts_with("nodes 1,1") && e.contains("1..=127"), "{e}");
    let a = parse(&["--nodes", "1,2,3"]).unwrap();
    assert!(options(&a, d())
        .unwrap_err()
        .to_string()
        .contains("two ids"));
    let a = parse(&["--period", "0"]).unwrap();
    assert!(options(&a, d())
        .unwrap_err()
        .to_string()
        .starts_with("period 0 s"));
}
