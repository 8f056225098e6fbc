//! `hapbrake evaluate`: every controller on every member of a seeded population of devices,
//! hands and walls, in parallel; shares with confidence intervals, distributions, paired
//! comparisons, and the paper's claim (3).
//!
//! ```text
//! hapbrake evaluate [--members 200] [--seed 1] [--ve-rates 100,20]
//!     [--controllers basic,indirect,direct,bounded] [--duration 10] [--jobs N]
//!     [--overdrive K] [--no-lag-prediction] [--scenes A.toml,B.toml,..] [--json]
//!     [--svg F.svg] [--runs F.json]
//! hapbrake evaluate --device FILE|CLASS [--members 200] [--seed 1] [--ve-rates 100,20]
//!     [--controllers ..] [--duration S] [--jobs N] [--json] [--runs F.json]
//! ```
//!
//! With `--device`, the population is of another device class (docs/devices.md,
//! [`hapbrake_sim::device_population`]): a description file's values (or the shipped
//! configs/*.toml of a model's name, or `all`) are its centre.
//!
//! With `--scenes`, the members are the same devices and hands, each in one of the
//! scenes (round robin), placed and stiffened at random ([`hapbrake_sim::scenes`]); the
//! table then ends with a line per scene, controller and rate: passive runs and runs in
//! which the handle popped through a solid.
//!
//! With `indirect` among the controllers every member is also run with indirect's ΔE_nd
//! × (1 + 10⁻⁴), for the chaos floor of the paired penetration criterion (the table prints
//! it beside the criterion). `--overdrive K` gives every member's brakes an amplifier with
//! overdrive K (`sim.brake.overdrive`, docs/config.md); `--no-lag-prediction` tells the
//! bounded controller its brakes have no lag (its holding limit as without one; the
//! simulated brakes keep theirs) — the levers of docs/robustness.md, one at a time.
//!
//! A thin wrapper: the evaluation ([`hapbrake_sim::evaluation`]: the plan checked, the
//! `members × controllers × rates` runs on the rayon pool, the report, its `--json` object
//! and table) is library code in `hapbrake-sim`, shared with the Python package, the
//! figure ([`hapbrake_plot::population`]) in `hapbrake-plot`; this shows an indicatif
//! progress bar on stderr (only on a terminal, never with `--json`), prints the table (or
//! the report as one JSON object), and writes the SVG of the min-Eₙ and separation
//! distributions per controller. `--runs` writes every
//! run's verdict (and the members) as JSON for one's own analysis. docs/robustness.md is
//! made with it.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use hapbrake_config::{load_with_scene, Overlay, Overrides, Source};
use hapbrake_core::ControllerKind;
use hapbrake_plot::population::draw;
use hapbrake_sim::evaluation::Plan;
use hapbrake_sim::scenes::PopulationScene;
use hapbrake_sim::HandParams;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::args::controller_kind;
use crate::{CliError, ExitCode};

/// Arguments of `hapbrake evaluate`.
#[derive(Args, Debug, Clone)]
pub struct EvaluateArgs {
    /// Members of the population (devices × hands × walls).
    #[arg(long, default_value_t = 200, value_name = "N")]
    pub members: u32,
    /// Seed of the population.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// VE rates to run every member at, Hz (10–100, dividing 1000).
    #[arg(
        long = "ve-rates",
        value_delimiter = ',',
        default_value = "100,20",
        value_name = "HZ,..",
        allow_negative_numbers = true
    )]
    pub ve_rates: Vec<f64>,
    /// Controllers to run on every member.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "basic,indirect,direct,bounded",
        value_name = "KIND,..",
        value_parser = controller_kind()
    )]
    pub controllers: Vec<ControllerKind>,
    /// Simulated duration of every run, s.
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "S",
        allow_negative_numbers = true
    )]
    pub duration: f64,
    /// Worker threads (default: rayon's, one per core).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Draw the min-E_n and separation distributions per controller as SVG.
    #[arg(long, value_name = "F.svg")]
    pub svg: Option<PathBuf>,
    /// Write the members and every run's verdict as JSON.
    #[arg(long, value_name = "F.json")]
    pub runs: Option<PathBuf>,
    /// Give every member's brake amplifier overdrive K (its voltage limit over R·i_max,
    /// 1–1000; `sim.brake.overdrive`). Not given: the first-order lag.
    #[arg(long, value_name = "K", allow_negative_numbers = true)]
    pub overdrive: Option<f64>,
    /// Tell the bounded controller its brakes have no lag (no prediction in its holding
    /// limit); the simulated brakes keep their lag.
    #[arg(long)]
    pub no_lag_prediction: bool,
    /// Scene files (configs/scenes/*.toml): every member in one of them, round robin,
    /// placed and stiffened at random (docs/scenes.md).
    #[arg(long, value_delimiter = ',', value_name = "F.toml,..")]
    pub scenes: Vec<PathBuf>,
    /// Evaluate another device class instead of the paper's arm: a device description
    /// (TOML, docs/devices.md; its values are the population's centre) or a model's name
    /// (`rotary-1dof`, `linear-1dof`, `redundant-planar`, `spatial-rrp`, or `all`: the
    /// shipped configs/*.toml).
    #[arg(long, value_name = "FILE|CLASS")]
    pub device: Option<String>,
}

/// What is wrong with a device population's size, run length (s) or VE rates (Hz), as
/// the line `--members`, `--duration` or `--ve-rates` gets (`None`: nothing).
pub fn device_plan_error(members: u32, duration_s: f64, ve_rates: &[f64]) -> Option<String> {
    if !(1..=100_000).contains(&members) {
        return Some(format!(
            "--members {members} is invalid: allowed 1 ≤ N ≤ 100000"
        ));
    }
    if !(duration_s > 0.0 && duration_s <= 600.0) {
        return Some(format!(
            "--duration {duration_s} is invalid: allowed 0 < S ≤ 600 s"
        ));
    }
    for &r in ve_rates {
        let d = 1000.0 / r;
        if !(10.0..=100.0).contains(&r) || (d - d.round()).abs() > 1e-9 {
            return Some(format!(
                "--ve-rates {r} is invalid: allowed 10–100 Hz dividing the 1000 Hz control rate"
            ));
        }
    }
    None
}

/// The device classes `device` names (`--device FILE|CLASS|all`): a description file, a
/// model's name (its shipped description) or all four, each with its classes (the knob's
/// end stop and detents, …), and the models the simulator has no body for.
#[allow(clippy::type_complexity)]
pub fn device_classes(
    device: &str,
) -> Result<
    (
        Vec<(
            hapbrake_sim::device_population::DeviceClass,
            hapbrake_config::schema::DeviceFile,
        )>,
        Vec<&'static str>,
    ),
    CliError,
> {
    use hapbrake_config::schema::{DeviceFile, DEVICE_DESCRIPTIONS};
    use hapbrake_sim::device_population::DeviceClass;
    let builtin = |name: &str| -> Result<DeviceFile, CliError> {
        let text = DEVICE_DESCRIPTIONS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .unwrap_or_default();
        Ok(hapbrake_config::parse_device(
            text,
            &format!("configs ({name})"),
        )?)
    };
    let names = [
        "rotary-1dof",
        "linear-1dof",
        "redundant-planar",
        "spatial-rrp",
    ];
    let files: Vec<DeviceFile> = match device {
        "all" => names.iter().map(|n| builtin(n)).collect::<Result<_, _>>()?,
        n if names.contains(&n) => vec![builtin(n)?],
        path => vec![hapbrake_config::load_device(std::path::Path::new(path))?],
    };
    let mut classes = Vec::new();
    let mut skipped = Vec::new();
    for f in files {
        match DeviceClass::of(&f) {
            Some(cs) => classes.extend(cs.iter().map(|c| (*c, f.clone()))),
            None => skipped.push(f.kinematics.name()),
        }
    }
    if classes.is_empty() {
        return Err(CliError::new(
            ExitCode::Usage,
            format!(
                "--device {device}: the simulator has no body for {} yet (issue 19); evaluate \
                 another class",
                skipped.join(", ")
            ),
        ));
    }
    Ok((classes, skipped))
}

/// `hapbrake evaluate --device`: the population of each class (docs/devices.md).
fn run_device(args: &EvaluateArgs, device: &str) -> Result<ExitCode, CliError> {
    use hapbrake_sim::device_population::evaluate;
    let usage = |m: String| CliError::new(ExitCode::Usage, m);
    for (given, flag) in [
        (!args.scenes.is_empty(), "--scenes"),
        (args.svg.is_some(), "--svg"),
        (args.overdrive.is_some(), "--overdrive"),
        (args.no_lag_prediction, "--no-lag-prediction"),
    ] {
        if given {
            return Err(usage(format!(
                "{flag} applies to the paper's arm only: drop it with --device (docs/devices.md)"
            )));
        }
    }
    if let Some(m) = device_plan_error(args.members, args.duration, &args.ve_rates) {
        return Err(usage(m));
    }
    let (classes, skipped) = device_classes(device)?;
    if let Some(j) = args.jobs {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(j)
            .build_global();
    }
    let report = evaluate(
        &classes,
        args.members,
        args.seed,
        &args.controllers,
        &args.ve_rates,
        args.duration,
    );
    if let Some(path) = &args.runs {
        let runs: Vec<serde_json::Value> = report
            .runs
            .iter()
            .map(|(c, m, v)| serde_json::json!({"class": c, "member": m, "verdict": v}))
            .collect();
        let text = serde_json::to_string(&runs).map_err(|e| CliError::new(ExitCode::Failure, e))?;
        std::fs::write(path, text)
            .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))?;
    }
    if args.json {
        let mut v =
            serde_json::to_value(&report).map_err(|e| CliError::new(ExitCode::Failure, e))?;
        if let Some(o) = v.as_object_mut() {
            o.insert("skipped".into(), serde_json::json!(skipped));
        }
        println!("{v}");
    } else {
        print!("{}", report.table());
        for s in &skipped {
            println!("{s}: not run: the simulator has no body for this model yet (issue 19)");
        }
    }
    let faults: usize = report.rows.iter().map(|r| r.errors).sum();
    if faults > 0 {
        return Err(CliError::new(
            ExitCode::Failure,
            format!(
                "{faults} runs ended with a fault (the table's faults column; --runs has each)"
            ),
        ));
    }
    Ok(ExitCode::Success)
}

/// The scenes of `--scenes`, each through the configuration (a bad one is the usual one
/// line, exit 2): its shapes, its hand, the `[sim.hand]` keys its file sets.
fn population_scenes(paths: &[PathBuf]) -> Result<Vec<PopulationScene>, CliError> {
    let mut out = Vec::new();
    for p in paths {
        let setup = load_with_scene(None, Some(p), &Overrides::default(), &[Overlay::SIM_DEVICE])?;
        let Some(scene) = setup.environment.scene().copied() else {
            return Err(CliError::new(
                ExitCode::Usage,
                format!("{}: not a scene", p.display()),
            ));
        };
        let file = Source::File(p.display().to_string());
        let keys = hapbrake_config::schema::tagged::fields::<HandParams>()
            .iter()
            .filter(|k| setup.layers.user_set(&format!("sim.hand.{k}")) == Some(&file))
            .map(|k| (*k).to_string())
            .collect();
        let name = p.file_stem().map_or_else(
            || p.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        out.push(PopulationScene {
            name,
            scene,
            hand: setup.sim.hand.clone(),
            keys,
        });
    }
    Ok(out)
}

/// Run `hapbrake evaluate`.
pub fn run(args: EvaluateArgs) -> Result<ExitCode, CliError> {
    if let Some(d) = args.device.clone() {
        return run_device(&args, &d);
    }
    let plan = Plan::new(
        args.members,
        args.seed,
        args.ve_rates.clone(),
        args.controllers.clone(),
        args.duration,
    )
    .and_then(|p| p.with_levers(args.overdrive, args.no_lag_prediction))
    .map_err(|e| {
        CliError::new(
            ExitCode::Usage,
            format!(
                "--{} {} is invalid: allowed {}",
                e.parameter.replace('_', "-"),
                e.value,
                e.allowed
            ),
        )
    })?;
    let plan = plan.with_scenes(population_scenes(&args.scenes)?);
    let bar = ProgressBar::new(plan.run_count());
    if std::io::stderr().is_terminal() && !args.json {
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let ev = plan
        .run(args.jobs, &|| bar.inc(1), None)
        .map_err(|e| CliError::new(ExitCode::Failure, e))?;
    bar.finish_and_clear();
    if let Some(path) = &args.runs {
        let text = serde_json::to_string(&ev.runs_file())
            .map_err(|e| CliError::new(ExitCode::Failure, e))?;
        std::fs::write(path, text)
            .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))?;
    }
    if let Some(path) = &args.svg {
        let names = plan.names();
        let svg = draw(&ev.runs, &names, &plan.ve_rates_hz, plan.members, plan.seed)
            .map_err(|e| CliError::new(ExitCode::Failure, format!("cannot draw the SVG: {e}")))?;
        std::fs::write(path, svg)
            .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))?;
    }
    if args.json {
        let text =
            serde_json::to_string(&ev.json()).map_err(|e| CliError::new(ExitCode::Failure, e))?;
        println!("{text}");
    } else {
        print!("{}", ev.table());
    }
    match ev.failed_runs() {
        Some(m) => Err(CliError::new(ExitCode::Failure, m)),
        None => Ok(ExitCode::Success),
    }
}
