//! Print the metrics of a scenario: `cargo run --release -p hapbrake-sim --example quick -- wall-following basic 100 [key=value]`.
use hapbrake_core::ControllerKind;
use hapbrake_sim::{Scenario, ScenarioName};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name: ScenarioName = a.get(1).map_or("wall-following", |s| s).parse().unwrap();
    let kind = match a.get(2).map_or("basic", |s| s.as_str()) {
        "indirect" => ControllerKind::Indirect,
        "direct" => ControllerKind::Direct,
        _ => ControllerKind::Basic,
    };
    let ve: f64 = a.get(3).map_or(100.0, |s| s.parse().unwrap());
    let mut s = Scenario::preset(name, kind, ve).unwrap();
    for kv in a.iter().skip(4) {
        let (k, v) = kv.split_once('=').unwrap();
        let v: f64 = v.parse().unwrap();
        match k {
            "dend" => s.controller.delta_e_nd = v as f32,
            "tc" => s.model.time_constant_s = v,
            "k" => s.sim.hand.stiffness_n_m = v,
            "b" => s.sim.hand.damping_n_s_m = v,
            "ft" => s.sim.hand.max_tangential_force_n = v,
            "vt" => s.sim.hand.tangential_speed_m_s = v,
            "dur" => s.duration_s = v,
            "db" => s.controller.velocity_deadband = hapbrake_core::Vec2::splat(v as f32),
            "vf" => s.sim.sensor.velocity_filter_hz = v,
            _ => panic!("{k}"),
        }
    }
    let out = s.run().unwrap();
    println!("{}", serde_json::to_string_pretty(&out.metrics).unwrap());
    if std::env::var("CSV").is_ok() {
        hapbrake_sim::scenario::write_csv(
            std::fs::File::create("/tmp/quick.csv").unwrap(),
            &out.records,
        )
        .unwrap();
    }
}
