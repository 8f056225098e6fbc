//! `hapbrake evaluate`: every controller on every member of a seeded population of devices,
//! hands and walls, in parallel; shares with confidence intervals, distributions, paired
//! comparisons, and the paper's claim (3).
//!
//! ```text
//! hapbrake evaluate [--members 200] [--seed 1] [--ve-rates 100,20]
//!     [--controllers basic,indirect,direct,bounded] [--duration 10] [--jobs N]
//!     [--json] [--svg F.svg] [--runs F.json]
//! ```
//!
//! A thin wrapper: the population ([`hapbrake_sim::population`]), the verdicts
//! ([`hapbrake_sim::verdict`]) and the statistics ([`hapbrake_sim::stats`]) are library
//! code in `hapbrake-sim`; this runs the `members × controllers × rates` runs on the rayon
//! pool with an indicatif progress bar on stderr (only on a terminal, never with
//! `--json`), prints a table (or the report as one JSON object), and draws the SVG of the
//! min-Eₙ and separation distributions per controller with `hapbrake-plot`. `--runs` writes every
//! run's verdict (and the members) as JSON for one's own analysis. docs/robustness.md is
//! made with it.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use hapbrake_core::ControllerKind;
use hapbrake_sim::population::{sample, Member, Ranges};
use hapbrake_sim::stats::{Quantiles, Report, Share};
use hapbrake_sim::verdict::RunVerdict;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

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
}

/// What `hapbrake evaluate --json` prints.
#[derive(serde::Serialize)]
struct Output<'a> {
    members: u32,
    seed: u64,
    duration_s: f64,
    ve_rates_hz: &'a [f64],
    controllers: &'a [&'static str],
    ranges: &'a Ranges,
    wall_time_s: f64,
    report: &'a Report,
}

/// What `hapbrake evaluate --runs F.json` writes: the members and every run's verdict.
#[derive(serde::Serialize)]
struct RunsFile<'a> {
    members: &'a [Member],
    runs: &'a [RunVerdict],
}

/// Run `hapbrake evaluate`.
pub fn run(args: EvaluateArgs) -> Result<ExitCode, CliError> {
    let usage = |m: String| CliError::new(ExitCode::Usage, m);
    if args.members == 0 || args.members > 100_000 {
        return Err(usage(format!(
            "--members {} is invalid: allowed 1 ≤ N ≤ 100000",
            args.members
        )));
    }
    if !(args.duration > 0.0 && args.duration <= 600.0) {
        return Err(usage(format!(
            "--duration {} is invalid: allowed 0 < S ≤ 600 s",
            args.duration
        )));
    }
    for &r in &args.ve_rates {
        let d = 1000.0 / r;
        if !((10.0..=100.0).contains(&r) && (d - d.round()).abs() < 1e-9) {
            return Err(usage(format!(
                "--ve-rates {r}: allowed 10–100 Hz dividing the 1000 Hz control rate \
                 (10, 20, 25, 40, 50, 100)"
            )));
        }
    }
    let mut kinds: Vec<ControllerKind> = Vec::new();
    for &k in &args.controllers {
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    let names: Vec<&'static str> = kinds.iter().map(|k| k.as_str()).collect();
    let ranges = Ranges::default();
    let members = sample(args.members, args.seed, &ranges);
    let mut jobs: Vec<(&Member, ControllerKind, f64)> = Vec::new();
    for m in &members {
        for &k in &kinds {
            for &r in &args.ve_rates {
                jobs.push((m, k, r));
            }
        }
    }
    let bar = ProgressBar::new(jobs.len() as u64);
    if std::io::stderr().is_terminal() && !args.json {
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let start = std::time::Instant::now();
    let work = || -> Vec<RunVerdict> {
        jobs.par_iter()
            .map(|(m, k, r)| {
                let v = m.run(*k, *r, args.duration);
                bar.inc(1);
                v
            })
            .collect()
    };
    let runs = match args.jobs {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| CliError::new(ExitCode::Failure, e))?
            .install(work),
        None => work(),
    };
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let report = Report::of(&runs, &names, &args.ve_rates);
    if let Some(path) = &args.runs {
        let text = serde_json::to_string(&RunsFile {
            members: &members,
            runs: &runs,
        })
        .map_err(|e| CliError::new(ExitCode::Failure, e))?;
        std::fs::write(path, text)
            .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))?;
    }
    if let Some(path) = &args.svg {
        let svg = draw(&runs, &names, &args.ve_rates, args.members, args.seed)?;
        std::fs::write(path, svg)
            .map_err(|e| CliError::new(ExitCode::Failure, format!("{}: {e}", path.display())))?;
    }
    if args.json {
        let out = Output {
            members: args.members,
            seed: args.seed,
            duration_s: args.duration,
            ve_rates_hz: &args.ve_rates,
            controllers: &names,
            ranges: &ranges,
            wall_time_s: wall,
            report: &report,
        };
        let text = serde_json::to_string(&out).map_err(|e| CliError::new(ExitCode::Failure, e))?;
        println!("{text}");
    } else {
        print!("{}", table(&report, args.members, args.seed, wall));
    }
    let errors: Vec<&RunVerdict> = runs.iter().filter(|v| v.error.is_some()).collect();
    match errors.first() {
        Some(e) => Err(CliError::new(
            ExitCode::Failure,
            format!(
                "{} of {} runs could not be made; the first: member {} {} at {} Hz: {}",
                errors.len(),
                runs.len(),
                e.member,
                e.controller,
                e.ve_rate_hz,
                e.error.as_deref().unwrap_or("")
            ),
        )),
        None => Ok(ExitCode::Success),
    }
}

fn pct(s: &Share) -> String {
    format!(
        "{:5.1} % [{:4.1}, {:5.1}]",
        100.0 * s.p,
        100.0 * s.lo,
        100.0 * s.hi
    )
}

fn q(x: &Option<Quantiles>, f: impl Fn(&Quantiles) -> f64, prec: usize) -> String {
    x.as_ref()
        .map_or("-".to_string(), |q| format!("{:.*}", prec, f(q)))
}

fn qe(x: &Option<Quantiles>, f: impl Fn(&Quantiles) -> f64) -> String {
    x.as_ref()
        .map_or("-".to_string(), |q| format!("{:.2e}", f(q)))
}

/// The human-readable table.
pub fn table(r: &Report, members: u32, seed: u64, wall_s: f64) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "population: {members} members, seed {seed}; {:.1} s wall time",
        wall_s
    );
    let _ = writeln!(
        s,
        "shares with 95 % Wilson intervals; passive: min E_n ≥ −|ΔE_nd|·ticks (strict: ≥ −|ΔE_nd|); \
         smooth: ≤ 1 separation > 0.1 mm"
    );
    for p in &r.paired {
        let _ = writeln!(s, "\nVE {} Hz", p.ve_rate_hz);
        let _ = writeln!(
            s,
            "  {:9} {:24} {:24} {:24} {:>10} {:>10} {:>7} {:>7} {:>6} {:>6}",
            "controller",
            "passive",
            "passive (strict)",
            "smooth",
            "minEn p5",
            "minEn med",
            "sep>.1",
            "pen mm",
            "pen95",
            "|Ft| N"
        );
        for g in r.groups.iter().filter(|g| g.ve_rate_hz == p.ve_rate_hz) {
            let _ = writeln!(
                s,
                "  {:9} {:24} {:24} {:24} {:>10} {:>10} {:>7} {:>7} {:>6} {:>6}",
                g.controller,
                pct(&g.passive),
                pct(&g.passive_strict),
                pct(&g.smooth),
                qe(&g.min_energy_n_j, |q| q.p5),
                qe(&g.min_energy_n_j, |q| q.median),
                q(&g.separations_over_0_1mm, |q| q.median, 0),
                q(&g.mean_penetration_mm, |q| q.median, 2),
                q(&g.mean_penetration_mm, |q| q.p95, 2),
                q(&g.mean_tangential_force_n, |q| q.median, 2),
            );
            if g.controller == "bounded" {
                let _ = writeln!(
                    s,
                    "  {:9} assumption (A2) violated in {} of {} runs ({} ticks); ΔE_nd auto median {}; \
                     allowance used median {} p95 {} max {}",
                    "",
                    g.runs_with_bound_violations,
                    g.runs,
                    g.bound_violation_ticks,
                    qe(&g.delta_e_nd_j, |q| q.median),
                    q(&g.allowance_used, |q| q.median, 3),
                    q(&g.allowance_used, |q| q.p95, 3),
                    q(&g.allowance_used, |q| q.max, 3),
                );
            }
            if g.errors > 0 || g.positive_brake_work_runs > 0 {
                let _ = writeln!(
                    s,
                    "  {:9} {} runs failed, {} with positive brake work",
                    "", g.errors, g.positive_brake_work_runs
                );
            }
        }
        let _ = writeln!(
            s,
            "  bounded separations > 0.1 mm ≤ basic's: {}   all separations ≤ basic's: {}",
            pct(&p.bounded_deep_separations_le_basic),
            pct(&p.bounded_separations_le_basic)
        );
        let _ = writeln!(
            s,
            "  bounded mean penetration ≤ 2 × indirect's: {}   ratio median {} p95 {}",
            pct(&p.bounded_penetration_le_2x_indirect),
            q(&p.penetration_ratio_bounded_indirect, |q| q.median, 2),
            q(&p.penetration_ratio_bounded_indirect, |q| q.p95, 2),
        );
        let _ = writeln!(
            s,
            "  bounded smooth and penetration ≤ 2 × indirect's: {}   penetration ≤ 2 × where indirect is passive: {}",
            pct(&p.bounded_smooth_and_penetration),
            pct(&p.bounded_penetration_where_indirect_passive),
        );
        let _ = writeln!(
            s,
            "  claim (3), tangential hand force per N of push at equal γ, against basic:"
        );
        for c in &p.claim3 {
            let _ = writeln!(
                s,
                "    {:9} {:10} lower in {} of {} members: {}   median relative difference {}",
                c.controller,
                c.hand_model.map_or("all", |m| m.as_str()),
                c.lower.k,
                c.members,
                pct(&c.lower),
                c.relative_difference
                    .as_ref()
                    .map_or("-".to_string(), |q| format!("{:+.1} %", 100.0 * q.median)),
            );
        }
    }
    s
}

/// A signed logarithmic axis for energies: `sign(E) log10(1 + |E| / E0)`.
const E0: f64 = 1.0e-6;

fn symlog(e: f64) -> f64 {
    e.signum() * (1.0 + e.abs() / E0).log10()
}

#[cfg(test)]
fn symlog_inv(x: f64) -> f64 {
    x.signum() * E0 * (10f64.powf(x.abs()) - 1.0)
}

/// Ticks of the signed log axis at 0 and ±10ᵏ J.
fn symlog_ticks() -> Vec<(f64, String)> {
    let mut t = vec![(0.0, "0".to_string())];
    for k in -5..=4 {
        let e = 10f64.powi(k);
        let mag = match k {
            0 => "1".to_string(),
            1 => "10".to_string(),
            _ => format!("10{}", hapbrake_plot::markup::superscript(k)),
        };
        t.push((symlog(-e), format!("−{mag}")));
        t.push((symlog(e), mag));
    }
    t
}

/// The SVG (with `hapbrake-plot`): one column per VE rate, two rows sharing their scales —
/// the empirical distribution (CDF over the members) of min Eₙ on a signed log axis, and
/// of the separations deeper than 0.1 mm; one line per controller.
fn draw(
    runs: &[RunVerdict],
    names: &[&'static str],
    rates: &[f64],
    members: u32,
    seed: u64,
) -> Result<String, CliError> {
    use hapbrake_plot::{colors, Column, Figure, Panel, Series, Style};
    let palette = [
        colors::GREY,
        colors::BLUE,
        colors::GREEN,
        colors::RED,
        colors::PURPLE,
        colors::ORANGE,
    ];
    // the empirical CDF as a staircase
    let cdf = |mut vals: Vec<f64>| -> Vec<(f64, f64)> {
        vals.sort_by(f64::total_cmp);
        let n = vals.len().max(1) as f64;
        vals.iter()
            .enumerate()
            .flat_map(|(i, &x)| [(x, i as f64 / n), (x, (i + 1) as f64 / n)])
            .collect()
    };
    let columns = rates
        .iter()
        .map(|&rate| {
            let at: Vec<&RunVerdict> = runs
                .iter()
                .filter(|v| (v.ve_rate_hz - rate).abs() < 1e-9 && v.error.is_none())
                .collect();
            let lines = |f: &dyn Fn(&RunVerdict) -> f64| -> Vec<Series> {
                names
                    .iter()
                    .enumerate()
                    .map(|(ci, &c)| Series {
                        label: c.to_string(),
                        color: palette.get(ci % palette.len()).copied().unwrap_or(colors::GREY),
                        style: Style::Curve,
                        points: cdf(at.iter().filter(|v| v.controller == c).map(|v| f(v)).collect()),
                    })
                    .collect()
            };
            let panel = |key, title: String, x_label: &str, series| Panel {
                key,
                title,
                x_label: x_label.to_string(),
                y_label: "share of members ≤".to_string(),
                y_unit: String::new(),
                y_range: Some((0.0, 1.02)),
                x_ticks: None,
                note: None,
                series,
            };
            let mut energy = panel(
                "min-energy-n",
                "min E_{n} over a run".to_string(),
                "min E_{n} [J] (signed log axis)",
                lines(&|v| symlog(v.min_energy_n)),
            );
            energy.x_ticks = Some(symlog_ticks());
            energy.note = Some(
                "y: the share of the members whose min E_{n} is ≤ x. A run is passive when min E_{n} ≥ −|ΔE_{nd}|·ticks; the jump at 0 is the members whose E_{n} never went below 0."
                    .to_string(),
            );
            let separations = panel(
                "separations",
                "separations deeper than 0.1 mm".to_string(),
                "separations > 0.1 mm per run",
                lines(&|v| v.separations_over_0_1mm as f64),
            );
            Column {
                title: format!("VE at {rate} Hz"),
                panels: vec![energy, separations],
            }
        })
        .collect();
    let figure = Figure {
        title: format!(
            "hapbrake evaluate: {members} members (seed {seed}), distributions over the members"
        ),
        columns,
    };
    hapbrake_plot::render(&figure)
        .map_err(|e| CliError::new(ExitCode::Failure, format!("cannot draw the SVG: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symlog_round_trips() {
        for e in [-2.0e3, -1.0e-6, 0.0, 3.0e-9, 0.5] {
            let back = symlog_inv(symlog(e));
            assert!((back - e).abs() <= 1e-9 * e.abs().max(1e-6), "{e} → {back}");
        }
    }

    /// A tiny population end to end: the report has every group, and the SVG is drawn.
    #[test]
    fn tiny_evaluation() {
        let members = sample(2, 3, &Ranges::default());
        let names = ["basic", "indirect", "bounded"];
        let runs: Vec<RunVerdict> = members
            .iter()
            .flat_map(|m| {
                names
                    .iter()
                    .map(|n| m.run(ControllerKind::from_name(n).unwrap(), 100.0, 1.0))
            })
            .collect();
        let r = Report::of(&runs, &names, &[100.0]);
        assert_eq!(r.groups.len(), 3);
        assert_eq!(r.groups[0].runs, 2);
        assert_eq!(r.paired[0].bounded_separations_le_basic.n, 2);
        let text = table(&r, 2, 3, 0.1);
        assert!(
            text.contains("bounded") && text.contains("claim (3)"),
            "{text}"
        );
        let svg = draw(&runs, &names, &[100.0], 2, 3).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("bounded"),
            "{}",
            &svg[..200.min(svg.len())]
        );
    }
}
