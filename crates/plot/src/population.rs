//! The figure of a population's evaluation (`hapbrake evaluate --svg`): the empirical
//! distributions over the members of min Eₙ and of the separations deeper than 0.1 mm,
//! one line per controller, one column per VE rate.
//!
//! Energies span ten orders of magnitude and both signs, so min Eₙ is drawn on a signed
//! logarithmic axis `sign(E) log10(1 + |E| / E0)` with E0 = 1 µJ, ticked at 0 and ±10ᵏ J
//! (k = −5…4). The panels of a row share their scales, as in every figure of this crate.

use hapbrake_sim::verdict::RunVerdict;

use crate::PlotError;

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
            _ => format!("10{}", crate::markup::superscript(k)),
        };
        t.push((symlog(-e), format!("−{mag}")));
        t.push((symlog(e), mag));
    }
    t
}

/// The SVG of `runs` (the verdicts of `members` members drawn with `seed`, of the
/// controllers `names` at the VE `rates`, Hz): one column per VE rate, two rows sharing their scales —
/// the empirical distribution (CDF over the members) of min Eₙ on a signed log axis, and
/// of the separations deeper than 0.1 mm; one line per controller.
pub fn draw(
    runs: &[RunVerdict],
    names: &[&'static str],
    rates: &[f64],
    members: u32,
    seed: u64,
) -> Result<String, PlotError> {
    use crate::{colors, Column, Figure, Panel, Series, Style};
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
    crate::render(&figure)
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

    /// A tiny population end to end: the SVG is drawn, with a line for the bounded
    /// controller.
    #[test]
    fn tiny_evaluation() {
        use hapbrake_core::ControllerKind;
        use hapbrake_sim::population::{sample, Ranges};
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
        let svg = draw(&runs, &names, &[100.0], 2, 3).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("bounded"),
            "{}",
            &svg[..200.min(svg.len())]
        );
    }
}
