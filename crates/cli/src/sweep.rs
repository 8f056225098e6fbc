//! `hapbrake sweep`: run a scenario over a grid of parameter values, in parallel.
//!
//! ```text
//! hapbrake sweep --scenario NAME [--controller basic,indirect] [--ve-rate 100,20]
//!     --set key=from..to:steps [--set key=value]... [--log-scale] [--duration S]
//!     [--config F] [--json] [--jobs N]
//! ```
//!
//! Any configuration key can be swept (`controller.delta_e_nd`, `brakes.time_constant_s`,
//! `sim.hand.stiffness_n_m`, …): a `--set` whose value is `from..to:steps` is a range of
//! `steps` values, linear or, with `--log-scale`, geometric (both ends of the same sign);
//! several ranges give their Cartesian product, and `--controller` and `--ve-rate` may be
//! comma-separated lists. Points run on all cores (rayon); a progress bar is drawn on
//! stderr when it is a terminal. The result is a table of metrics, or with `--json` one
//! JSON array with an object per point (`set`: the swept values, then the metrics).

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use hapbrake_core::ControllerKind;
use hapbrake_sim::scenario::{Metrics, Scenario, ScenarioName};
use hapbrake_sim::SimError;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde_json::{Map, Value};

use crate::config::Config;
use crate::sim_cmd::{build_scenario, parse_kind, sim_error};
use crate::{CliError, ExitCode};

/// Arguments of `hapbrake sweep`.
#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// Scenario: sdof-spring, wall-following, tilted-wall, curved-wall.
    #[arg(long, value_name = "NAME")]
    pub scenario: String,
    /// Controllers, comma separated (default: the configuration's).
    #[arg(long, value_delimiter = ',', value_name = "KIND,...")]
    pub controller: Vec<String>,
    /// VE update rates, Hz, comma separated (default: the configuration's).
    #[arg(long = "ve-rate", value_delimiter = ',', value_name = "HZ,...")]
    pub ve_rate: Vec<f64>,
    /// Simulated duration, s.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Device description (TOML); the paper's device when absent.
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// `key=value` override, or `key=from..to:steps` range to sweep (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE|KEY=FROM..TO:STEPS")]
    pub sets: Vec<String>,
    /// Space range values geometrically instead of linearly.
    #[arg(long)]
    pub log_scale: bool,
    /// Print one JSON array instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
}

/// A swept parameter: its key and values (as TOML text for `--set`).
#[derive(Clone, Debug, PartialEq)]
pub struct Range {
    /// The configuration key.
    pub key: String,
    /// The values, as they are passed to `--set`.
    pub values: Vec<String>,
}

/// Parse `key=from..to:steps` (None when the value is not a range).
pub fn parse_range(arg: &str, log_scale: bool) -> Result<Option<Range>, CliError> {
    let Some((key, value)) = arg.split_once('=') else {
        return Ok(None);
    };
    let Some((a, rest)) = value.split_once("..") else {
        return Ok(None);
    };
    let bad = |m: &str| CliError::new(ExitCode::Usage, format!("--set {arg}: {m}"));
    let (b, n) = rest
        .split_once(':')
        .ok_or_else(|| bad("a range is from..to:steps"))?;
    let from: f64 = a
        .trim()
        .parse()
        .map_err(|_| bad("`from` is not a number"))?;
    let to: f64 = b.trim().parse().map_err(|_| bad("`to` is not a number"))?;
    let steps: usize = n
        .trim()
        .parse()
        .map_err(|_| bad("`steps` is not a count"))?;
    if !(1..=100_000).contains(&steps) || !from.is_finite() || !to.is_finite() {
        return Err(bad("allowed 1 ≤ steps ≤ 100000 and finite ends"));
    }
    if log_scale && (from == 0.0 || to == 0.0 || from.signum() != to.signum()) {
        return Err(bad(
            "--log-scale needs both ends non-zero and of the same sign",
        ));
    }
    // integer ends and an integer step give integer values (for integer keys such as
    // `sim.sensor.seed`); anything else is a float
    let integer = !log_scale
        && [a, b].iter().all(|s| !s.trim().contains(['.', 'e', 'E']))
        && (steps == 1 || ((to - from) / (steps - 1) as f64).fract() == 0.0);
    let values = (0..steps)
        .map(|i| {
            let u = if steps == 1 {
                0.0
            } else {
                i as f64 / (steps - 1) as f64
            };
            let v = if log_scale {
                from.signum() * (from.abs().ln() + u * (to.abs().ln() - from.abs().ln())).exp()
            } else {
                from + u * (to - from)
            };
            if integer {
                format!("{}", v.round() as i64)
            } else {
                short(v)
            }
        })
        .collect();
    Ok(Some(Range {
        key: key.trim().to_string(),
        values,
    }))
}

/// `v` with 6 significant digits, shortest form (`-1e-3`, not `-1.0000000000000002e-3`).
fn short(v: f64) -> String {
    let s = format!("{v:.5e}");
    match s.split_once('e') {
        Some((m, e)) => {
            let m = m.trim_end_matches('0').trim_end_matches('.');
            let x: f64 = format!("{m}e{e}").parse().unwrap_or(v);
            if (1e-3..1e6).contains(&x.abs()) {
                format!("{x}")
            } else {
                format!("{m}e{e}")
            }
        }
        None => s,
    }
}

/// One point of a sweep: its swept values and its scenario.
#[derive(Clone, Debug)]
pub struct Point {
    /// `(key, value)` of every swept parameter (including controller and VE rate).
    pub set: Vec<(String, String)>,
    /// The scenario to run.
    pub scenario: Scenario,
}

/// Build the grid of scenarios of a sweep.
pub fn points(args: &SweepArgs) -> Result<Vec<Point>, CliError> {
    let name: ScenarioName = args.scenario.parse().map_err(sim_error)?;
    let mut fixed = Vec::new();
    let mut ranges = Vec::new();
    for s in &args.sets {
        match parse_range(s, args.log_scale)? {
            Some(r) => ranges.push(r),
            None => fixed.push(s.clone()),
        }
    }
    let kinds: Vec<Option<ControllerKind>> = if args.controller.is_empty() {
        vec![None]
    } else {
        args.controller
            .iter()
            .map(|c| parse_kind(c.trim()).map(Some))
            .collect::<Result<_, _>>()?
    };
    let rates: Vec<Option<f64>> = if args.ve_rate.is_empty() {
        vec![None]
    } else {
        args.ve_rate.iter().map(|r| Some(*r)).collect()
    };
    // the Cartesian product of the ranges
    let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for r in &ranges {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                r.values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((r.key.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    let mut out = Vec::new();
    for combo in &combos {
        let mut sets = fixed.clone();
        sets.extend(combo.iter().map(|(k, v)| format!("{k}={v}")));
        let cfg = Config::load(args.config.as_deref(), &sets)?;
        for kind in &kinds {
            for rate in &rates {
                let scenario = build_scenario(
                    &cfg,
                    name,
                    *kind,
                    *rate,
                    args.duration,
                    args.config.as_ref(),
                    &sets,
                )?;
                let mut set = combo.clone();
                if args.controller.len() > 1 {
                    set.push((
                        "controller".into(),
                        scenario.controller.kind.as_str().to_string(),
                    ));
                }
                if args.ve_rate.len() > 1 {
                    set.push(("ve_rate_hz".into(), format!("{}", scenario.ve_rate_hz())));
                }
                out.push(Point { set, scenario });
            }
        }
    }
    Ok(out)
}

/// Run scenarios in parallel on the current rayon pool, calling `tick` after each.
pub fn run_all(scenarios: &[Scenario], tick: impl Fn() + Sync) -> Vec<Result<Metrics, SimError>> {
    scenarios
        .par_iter()
        .map(|s| {
            let m = s.run_metrics();
            tick();
            m
        })
        .collect()
}

/// The metrics shown in the table.
const TABLE: [&str; 10] = [
    "separations",
    "min_energy_n",
    "final_energy_n",
    "mean_penetration_m",
    "max_penetration_m",
    "rms_normal_velocity_m_s",
    "mean_abs_fh_x_n",
    "alpha_mean",
    "brake2_slip_fraction",
    "brake_positive_work_j",
];

/// Run `hapbrake sweep`.
pub fn run(args: SweepArgs) -> Result<(), CliError> {
    let pts = points(&args)?;
    let scenarios: Vec<Scenario> = pts.iter().map(|p| p.scenario.clone()).collect();
    let bar = ProgressBar::new(pts.len() as u64);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} points, {elapsed} (eta {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let work = || run_all(&scenarios, || bar.inc(1));
    let results = match args.jobs {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| CliError::new(ExitCode::Failure, e))?
            .install(work),
        None => work(),
    };
    bar.finish_and_clear();
    let mut rows = Vec::new();
    for (p, r) in pts.iter().zip(results) {
        let m = r.map_err(sim_error)?;
        let mut obj = Map::new();
        let set: Map<String, Value> = p
            .set
            .iter()
            .map(|(k, v)| {
                let val = v
                    .parse::<f64>()
                    .ok()
                    .and_then(|f| serde_json::Number::from_f64(f).map(Value::Number))
                    .unwrap_or_else(|| Value::String(v.clone()));
                (k.clone(), val)
            })
            .collect();
        obj.insert("set".into(), Value::Object(set));
        if let Ok(Value::Object(mm)) = serde_json::to_value(&m) {
            obj.extend(mm);
        }
        rows.push(Value::Object(obj));
    }
    if args.json {
        let text = serde_json::to_string(&Value::Array(rows))
            .map_err(|e| CliError::new(ExitCode::Failure, e))?;
        println!("{text}");
        return Ok(());
    }
    print_table(&pts, &rows);
    Ok(())
}

fn print_table(pts: &[Point], rows: &[Value]) {
    let keys: Vec<String> = pts
        .first()
        .map(|p| p.set.iter().map(|(k, _)| k.clone()).collect())
        .unwrap_or_default();
    let mut header: Vec<String> = keys.clone();
    header.extend(TABLE.iter().map(|s| s.to_string()));
    let mut cells: Vec<Vec<String>> = Vec::new();
    for (p, row) in pts.iter().zip(rows) {
        let mut line: Vec<String> = p.set.iter().map(|(_, v)| v.clone()).collect();
        for k in TABLE {
            let v = &row[k];
            line.push(match v {
                Value::Number(n) => n.as_f64().map_or_else(
                    || n.to_string(),
                    |f| {
                        if f.fract() == 0.0 && f.abs() < 1e9 {
                            format!("{f}")
                        } else {
                            format!("{f:.4e}")
                        }
                    },
                ),
                Value::Null => "-".into(),
                o => o.to_string(),
            });
        }
        cells.push(line);
    }
    let widths: Vec<usize> = (0..header.len())
        .map(|i| {
            cells
                .iter()
                .map(|l| l[i].len())
                .chain([header[i].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let fmt = |l: &[String]| {
        l.iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
    };
    println!("{}", fmt(&header));
    for l in &cells {
        println!("{}", fmt(l));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges() {
        let r = parse_range("controller.delta_e_nd=-1e-2..-1e-6:5", true)
            .unwrap()
            .unwrap();
        assert_eq!(r.key, "controller.delta_e_nd");
        let v: Vec<f64> = r.values.iter().map(|s| s.parse().unwrap()).collect();
        assert!((v[0] + 1e-2).abs() < 1e-12 && (v[4] + 1e-6).abs() < 1e-15);
        assert!((v[2] + 1e-4).abs() < 1e-12);
        let r = parse_range("sim.sensor.seed=1..4:4", false)
            .unwrap()
            .unwrap();
        assert_eq!(r.values, ["1", "2", "3", "4"]);
        assert!(parse_range("a=1", false).unwrap().is_none());
        assert!(parse_range("a=1..2", false).is_err());
        assert!(parse_range("a=-1..1:3", true).is_err());
    }

    #[test]
    fn grid_is_the_product() {
        let args = SweepArgs {
            scenario: "wall-following".into(),
            controller: vec!["basic".into(), "indirect".into()],
            ve_rate: vec![100.0],
            duration: Some(0.5),
            config: None,
            sets: vec![
                "sim.hand.stiffness_n_m=200..400:3".into(),
                "brakes.time_constant_s=0.002..0.008:2".into(),
            ],
            log_scale: false,
            json: false,
            jobs: None,
        };
        let p = points(&args).unwrap();
        assert_eq!(p.len(), 12);
        assert_eq!(p[0].scenario.sim.hand.stiffness_n_m, 200.0);
        assert_eq!(p.last().unwrap().scenario.model.time_constant_s, 0.008);
    }
}
