//! A [`Figure`] as SVG, with plotters' SVG backend (text stays text: no font files, any
//! viewer renders it).
//!
//! Layout: the title, the column titles, then one row per panel key. Every panel has a
//! header above its plotting area: its letter and title, the legend (outside the data),
//! and a note when it has one. A row's panels share their x and y ranges, so that columns
//! compare at a glance; its ticks are scaled by a power of ten that the axis label states.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::envelope::{envelope, finite_runs, thin};
use crate::figure::{Figure, Panel, Style};
use crate::markup;

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure has no column or no panel.
    #[error("nothing to draw: {0}")]
    Empty(&'static str),
    /// plotters failed (a drawing error).
    #[error("cannot draw the figure: {0}")]
    Draw(String),
}

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Width of a column, px.
const COL_W: u32 = 560;
/// Height of a panel's plotting area with its tick labels, px.
const CHART_H: u32 = 178;
/// Left label area (y ticks and the y label), px.
const Y_AREA: u32 = 74;
/// Right margin of a chart, px.
const RIGHT: u32 = 14;
/// Height of one header line, px.
const LINE_H: u32 = 17;
/// Gap below a panel, px.
const GAP: u32 = 8;
/// Pixels per envelope bucket.
const PX_PER_BUCKET: u32 = 2;

const FONT: &str = "sans-serif";

/// Font sizes as plotters takes them (it writes `size / 1.24` px).
const TITLE_PT: f64 = 22.0;
const COLUMN_PT: f64 = 18.5;
const PANEL_PT: f64 = 15.0;
const TEXT_PT: f64 = 14.0;
const NOTE_PT: f64 = 12.5;

/// A row: the panels with one key, one per column (`None` where a column lacks it).
struct Row<'a> {
    panels: Vec<Option<&'a Panel>>,
    x: (f64, f64),
    /// Per panel: its y range (the row's, or its own, see [`OWN_SCALE_BELOW`]), the power
    /// of ten its ticks are divided by, and whether the range is its own.
    scales: Vec<(f64, f64, i32, bool)>,
    /// The row's note (the first panel's), drawn once across the figure.
    note: Option<&'a str>,
    header_lines: u32,
}

/// The SVG of `figure`.
pub fn render(figure: &Figure) -> Result<String, PlotError> {
    let cols = figure.columns.len();
    if cols == 0 {
        return Err(PlotError::Empty("no column"));
    }
    let rows = rows(figure);
    if rows.is_empty() {
        return Err(PlotError::Empty("no panel has data"));
    }
    let title_h = if figure.title.is_empty() { 8 } else { 36 };
    let col_title_h = 26;
    let top = title_h + col_title_h;
    let heights: Vec<u32> = rows
        .iter()
        .map(|r| r.header_lines * LINE_H + 6 + CHART_H + GAP)
        .collect();
    let width = COL_W * u32::try_from(cols).unwrap_or(1);
    let height = top + heights.iter().sum::<u32>() + 4;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        if !figure.title.is_empty() {
            // as large as fits the width
            let fit = f64::from(width - 16) * 1.24
                / (0.6 * markup::visible_len(&figure.title).max(1) as f64);
            root.draw(&text(
                &figure.title,
                (i32::try_from(width / 2).unwrap_or(0), 10),
                TITLE_PT.min(fit),
                FontStyle::Bold,
                &BLACK,
                HPos::Center,
            ))
            .map_err(draw_err)?;
        }
        for (c, col) in figure.columns.iter().enumerate() {
            let cx = COL_W * u32::try_from(c).unwrap_or(0);
            root.draw(&text(
                &col.title,
                (px(cx + COL_W / 2), px(title_h + 4)),
                COLUMN_PT,
                FontStyle::Bold,
                &BLACK,
                HPos::Center,
            ))
            .map_err(draw_err)?;
        }
        let mut y = top;
        let mut letter = 0u32;
        for (row, h) in rows.iter().zip(&heights) {
            for (c, p) in row.panels.iter().enumerate() {
                let Some(p) = p else { continue };
                let cx = COL_W * u32::try_from(c).unwrap_or(0);
                let area = root.clone().shrink((cx, y), (COL_W, *h - GAP));
                draw_panel(&area, p, row, c, letter_of(letter))?;
                letter = letter.saturating_add(1);
            }
            if let Some(note) = row.note {
                let grey = RGBColor(0x55, 0x55, 0x55);
                let lines = markup::wrap(note, note_width(cols));
                for (i, line) in lines.iter().enumerate() {
                    let ly = y + 2 * LINE_H + 3 + u32::try_from(i).unwrap_or(0) * (LINE_H - 1);
                    root.draw(&text(
                        line,
                        (8, px(ly)),
                        NOTE_PT,
                        FontStyle::Italic,
                        &grey,
                        HPos::Left,
                    ))
                    .map_err(draw_err)?;
                }
            }
            y += h;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(markup::subscripts_to_svg(&svg))
}

fn px(v: u32) -> i32 {
    i32::try_from(v).unwrap_or(i32::MAX)
}

/// (a), (b), … (z), (aa), …
fn letter_of(i: u32) -> String {
    let a = |k: u32| char::from_u32(u32::from(b'a') + k % 26).unwrap_or('?');
    if i < 26 {
        format!("({})", a(i))
    } else {
        format!("({}{})", a(i / 26 - 1), a(i))
    }
}

fn text<'a>(
    s: &str,
    at: (i32, i32),
    size: f64,
    style: FontStyle,
    color: &'a RGBColor,
    h: HPos,
) -> Text<'a, (i32, i32), String> {
    let font = TextStyle::from((FONT, size, style).into_font())
        .color(color)
        .pos(Pos::new(h, VPos::Top));
    Text::new(markup::to_markers(s), at, font)
}

/// The rows of a figure: panels matched by key, in the order they first appear, with
/// their shared ranges.
fn rows(figure: &Figure) -> Vec<Row<'_>> {
    let cols = figure.columns.len();
    let mut keys: Vec<&'static str> = Vec::new();
    for col in &figure.columns {
        for p in &col.panels {
            if !keys.contains(&p.key) {
                keys.push(p.key);
            }
        }
    }
    keys.into_iter()
        .filter_map(|key| {
            let panels: Vec<Option<&Panel>> = figure
                .columns
                .iter()
                .map(|c| c.panels.iter().find(|p| p.key == key))
                .collect();
            let (x, y) = ranges(&panels)?;
            let fixed = panels.iter().flatten().find_map(|p| p.y_range);
            let y = fixed.unwrap_or(y);
            let scales = panels
                .iter()
                .map(|p| {
                    // a panel whose data would be a flat line on the row's scale gets its own
                    let own = p
                        .filter(|_| fixed.is_none())
                        .and_then(|p| ranges(&[Some(p)]))
                        .map(|(_, r)| r)
                        .filter(|r| {
                            let span = r.1 - r.0;
                            span > 0.0 && span < OWN_SCALE_BELOW * (y.1 - y.0) && {
                                // a constant padded to ±1 or ±10 % is not data that varies
                                let (lo, hi) = data_y(p.as_ref().copied());
                                hi > lo
                            }
                        });
                    let (lo, hi) = own.unwrap_or(y);
                    (lo, hi, exponent(lo, hi), own.is_some())
                })
                .collect();
            let note = panels.iter().flatten().find_map(|p| p.note.as_deref());
            let header_lines = 2 + note.map_or(0, |n| note_lines(n, cols));
            Some(Row {
                panels,
                x,
                scales,
                note,
                header_lines,
            })
        })
        .collect()
}

/// A panel of a row keeps its own y scale (and says so) when its data would span less
/// than this share of the row's shared scale: there it would be a flat line (the direct
/// controller's energies, 0.1 J beside the others' 400 J).
const OWN_SCALE_BELOW: f64 = 0.05;

/// The smallest and largest finite y of a panel's series.
fn data_y(p: Option<&Panel>) -> (f64, f64) {
    p.into_iter()
        .flat_map(|p| &p.series)
        .flat_map(|s| &s.points)
        .filter(|q| q.0.is_finite() && q.1.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q.1), hi.max(q.1))
        })
}

/// Characters of a note per line across `cols` columns.
fn note_width(cols: usize) -> usize {
    let width = f64::from(COL_W) * cols as f64 - 16.0;
    (width / (NOTE_PT / 1.24 * 0.5)).floor().max(1.0) as usize
}

/// How many header lines a note takes across `cols` columns.
fn note_lines(note: &str, cols: usize) -> u32 {
    u32::try_from(markup::wrap(note, note_width(cols)).len()).unwrap_or(1)
}

/// The x and y ranges of a row's data (padded), or `None` when it has none.
fn ranges(panels: &[Option<&Panel>]) -> Option<((f64, f64), (f64, f64))> {
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in panels.iter().flatten() {
        for s in &p.series {
            for &(x, y) in &s.points {
                if x.is_finite() && y.is_finite() {
                    b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
                }
            }
        }
    }
    if !b[0].is_finite() {
        return None;
    }
    let pad = |lo: f64, hi: f64, frac: f64| {
        if hi - lo <= 1e-12 * (1.0 + lo.abs()) {
            let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
            (lo - d, hi + d)
        } else {
            let d = (hi - lo) * frac;
            (lo - d, hi + d)
        }
    };
    Some((pad(b[0], b[1], 0.0), pad(b[2], b[3], 0.06)))
}

/// The power of ten (a multiple of 3) that brings the axis' largest magnitude into
/// [0.01, 10⁴): 0 for most axes, −3 for millimetres shown in metres, 3 for kJ.
fn exponent(lo: f64, hi: f64) -> i32 {
    let m = lo.abs().max(hi.abs());
    if !(m.is_finite() && m > 0.0) || (1e-2..1e4).contains(&m) {
        return 0;
    }
    let e = m.log10().floor() as i32;
    e.div_euclid(3) * 3
}

/// Tick labels: as many decimals as the tick spacing needs.
fn tick_label(v: f64, span: f64) -> String {
    if v.abs() < span * 1e-9 {
        return "0".to_string();
    }
    let step = span / 5.0;
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    format!("{v:.decimals$}").replace('-', "−")
}

fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    p: &Panel,
    row: &Row<'_>,
    column: usize,
    letter: String,
) -> Result<(), PlotError> {
    let (y_lo, y_hi, y_exp, own) = row
        .scales
        .get(column)
        .copied()
        .unwrap_or((0.0, 1.0, 0, false));
    let header_h = row.header_lines * LINE_H + 6;
    let (head, body) = area.split_vertically(header_h);
    // (a) title
    head.draw(&text(
        &letter,
        (8, 3),
        PANEL_PT,
        FontStyle::Bold,
        &BLACK,
        HPos::Left,
    ))
    .map_err(draw_err)?;
    let lw = (markup::visible_len(&letter) as f64 * PANEL_PT / 1.24 * 0.62) as i32 + 6;
    let title = if own {
        format!("{} (own y scale)", p.title)
    } else {
        p.title.clone()
    };
    head.draw(&text(
        &title,
        (8 + lw, 3),
        PANEL_PT,
        FontStyle::Normal,
        &BLACK,
        HPos::Left,
    ))
    .map_err(draw_err)?;
    // legend: outside the data, under the title
    let mut lx = i32::try_from(Y_AREA).unwrap_or(60);
    let ly = i32::try_from(LINE_H).unwrap_or(17) + 4;
    for s in &p.series {
        let mid = ly + 7;
        match s.style {
            Style::Signal => {
                head.draw(&Rectangle::new(
                    [(lx, mid - 5), (lx + 20, mid + 5)],
                    s.color.mix(0.28).filled(),
                ))
                .map_err(draw_err)?;
                head.draw(&PathElement::new(
                    vec![(lx, mid), (lx + 20, mid)],
                    s.color.stroke_width(2),
                ))
                .map_err(draw_err)?;
            }
            Style::Path | Style::Curve => {
                head.draw(&PathElement::new(
                    vec![(lx, mid), (lx + 20, mid)],
                    s.color.stroke_width(2),
                ))
                .map_err(draw_err)?;
            }
            Style::Reference => {
                head.draw(&PathElement::new(
                    vec![(lx, mid), (lx + 20, mid)],
                    s.color.stroke_width(4),
                ))
                .map_err(draw_err)?;
            }
        }
        head.draw(&text(
            &s.label,
            (lx + 25, ly),
            TEXT_PT,
            FontStyle::Normal,
            &BLACK,
            HPos::Left,
        ))
        .map_err(draw_err)?;
        lx += 25 + (markup::visible_len(&s.label) as f64 * TEXT_PT / 1.24 * 0.56) as i32 + 16;
    }
    // the chart
    let scale = 10f64.powi(-y_exp);
    let (y0, y1) = (y_lo * scale, y_hi * scale);
    let (x0, x1) = row.x;
    let mut chart = ChartBuilder::on(&body)
        .margin_right(RIGHT)
        .margin_top(2)
        .x_label_area_size(34)
        .y_label_area_size(Y_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    let unit = match (y_exp, p.y_unit.as_str()) {
        (0, "") => String::new(),
        (0, u) => format!(" [{u}]"),
        (e, u) => format!(" [10{} {u}]", markup::superscript(e)).replace(" ]", "]"),
    };
    let y_desc = markup::to_markers(&format!("{}{unit}", p.y_label));
    let x_desc = markup::to_markers(&p.x_label);
    let (xs, ys) = (x1 - x0, y1 - y0);
    let custom_x = p.x_ticks.as_ref();
    chart
        .configure_mesh()
        .x_labels(if custom_x.is_some() { 0 } else { 7 })
        .y_labels(5)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, TEXT_PT - 1.0))
        .axis_desc_style((FONT, TEXT_PT))
        .max_light_lines(0)
        .bold_line_style(RGBColor(0xe4, 0xe4, 0xe4))
        .x_label_formatter(&|v| tick_label(*v, xs))
        .y_label_formatter(&|v| tick_label(*v, ys))
        .draw()
        .map_err(draw_err)?;
    if let Some(ticks) = custom_x {
        let label = TextStyle::from((FONT, TEXT_PT - 1.0).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top));
        for (x, text) in ticks.iter().filter(|(x, _)| (x0..=x1).contains(x)) {
            chart
                .draw_series(LineSeries::new(
                    vec![(*x, y0), (*x, y1)],
                    RGBColor(0xe4, 0xe4, 0xe4).stroke_width(1),
                ))
                .map_err(draw_err)?;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((*x, y0))
                        + PathElement::new(vec![(0, 0), (0, 5)], BLACK.stroke_width(1))
                        + Text::new(markup::to_markers(text), (0, 7), label.clone()),
                ))
                .map_err(draw_err)?;
        }
    }
    if y0 < 0.0 && y1 > 0.0 {
        chart
            .draw_series(LineSeries::new(
                vec![(x0, 0.0), (x1, 0.0)],
                RGBColor(0x99, 0x99, 0x99).stroke_width(1),
            ))
            .map_err(draw_err)?;
    }
    let buckets = ((COL_W - Y_AREA - RIGHT) / PX_PER_BUCKET) as usize;
    for s in &p.series {
        let pts: Vec<(f64, f64)> = s.points.iter().map(|&(x, y)| (x, y * scale)).collect();
        match s.style {
            Style::Reference => {
                for run in finite_runs(&pts) {
                    chart
                        .draw_series(LineSeries::new(run, s.color.stroke_width(4)))
                        .map_err(draw_err)?;
                }
            }
            Style::Path | Style::Curve => {
                let width = if s.style == Style::Curve { 2 } else { 1 };
                for run in finite_runs(&pts) {
                    chart
                        .draw_series(LineSeries::new(
                            thin(&run, 800),
                            s.color.stroke_width(width),
                        ))
                        .map_err(draw_err)?;
                }
            }
            Style::Signal => {
                let finite = pts
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .count();
                if finite <= 2 * buckets {
                    for run in finite_runs(&pts) {
                        chart
                            .draw_series(LineSeries::new(run, s.color.stroke_width(1)))
                            .map_err(draw_err)?;
                    }
                    continue;
                }
                for run in envelope(&pts, x0, x1, buckets) {
                    let mut band: Vec<(f64, f64)> = run.iter().map(|b| (b.x, b.max)).collect();
                    band.extend(run.iter().rev().map(|b| (b.x, b.min)));
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            band,
                            s.color.mix(0.28).filled(),
                        )))
                        .map_err(draw_err)?;
                    chart
                        .draw_series(LineSeries::new(
                            run.iter().map(|b| (b.x, b.mean)),
                            s.color.stroke_width(1),
                        ))
                        .map_err(draw_err)?;
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::{colors, Column, Series};

    fn panel(key: &'static str, ys: &[f64]) -> Panel {
        Panel {
            key,
            title: key.to_string(),
            x_label: "t [s]".into(),
            y_label: "E".into(),
            y_unit: "J".into(),
            y_range: None,
            x_ticks: None,
            note: None,
            series: vec![Series {
                label: "E".into(),
                color: colors::BLUE,
                style: Style::Signal,
                points: ys.iter().enumerate().map(|(i, &y)| (i as f64, y)).collect(),
            }],
        }
    }

    /// A row's panels share one y range that holds both columns' data; a key only one
    /// column has still makes a row; letters run row by row.
    #[test]
    fn columns_share_their_rows() {
        let fig = Figure {
            title: String::new(),
            columns: vec![
                Column {
                    title: "basic".into(),
                    panels: vec![panel("energy", &[-100.0, 0.0]), panel("only-left", &[1.0])],
                },
                Column {
                    title: "indirect".into(),
                    panels: vec![panel("energy", &[0.0, 400.0, 450.0])],
                },
            ],
        };
        let rows = rows(&fig);
        assert_eq!(rows.len(), 2);
        let (lo, hi, _, own) = rows[0].scales[0];
        assert!(lo < -100.0 && hi > 450.0 && !own, "{lo} {hi}");
        assert_eq!(
            rows[0].scales[0], rows[0].scales[1],
            "one scale for the row"
        );
        assert_eq!(rows[0].x, (0.0, 2.0));
        assert!(rows[1].panels[1].is_none());
        let svg = render(&fig).unwrap();
        let (a, b, c) = (svg.find("(a)"), svg.find("(b)"), svg.find("(c)"));
        assert!(a < b && b < c && c.is_some(), "letters in order");
        assert!(!svg.contains("(d)"));
    }

    /// A panel that would be a flat line on its row's scale keeps its own and says so.
    #[test]
    fn a_tiny_panel_keeps_its_own_scale() {
        let fig = Figure {
            title: String::new(),
            columns: vec![
                Column {
                    title: "indirect".into(),
                    panels: vec![panel("energy", &[0.0, 450.0])],
                },
                Column {
                    title: "direct".into(),
                    panels: vec![panel("energy", &[0.0, 0.1, 0.02])],
                },
                Column {
                    title: "idle".into(),
                    panels: vec![panel("energy", &[0.0, 0.0])],
                },
            ],
        };
        let rows = rows(&fig);
        let s = &rows[0].scales;
        assert!(!s[0].3 && s[1].3, "{s:?}");
        assert!(s[1].1 < 0.2, "the small panel's own range: {s:?}");
        assert!(!s[2].3, "a constant stays on the row's scale: {s:?}");
        let svg = render(&fig).unwrap();
        assert_eq!(svg.matches("(own y scale)").count(), 1);
    }

    #[test]
    fn axes_are_scaled_by_powers_of_ten() {
        assert_eq!(exponent(0.0, 3.2e-4), -6);
        assert_eq!(exponent(-1804.0, 329.0), 0);
        assert_eq!(exponent(0.0, 5e4), 3);
        assert_eq!(exponent(0.0, 0.0), 0);
        assert_eq!(tick_label(-0.4, 0.6), "−0.4");
        assert_eq!(tick_label(1e-17, 0.6), "0");
        assert_eq!(tick_label(200.0, 500.0), "200");
        assert_eq!(letter_of(0), "(a)");
        assert_eq!(letter_of(27), "(ab)");
        assert!(render(&Figure::default()).is_err());
    }
}
