//! What a figure is made of: columns (one per run) of panels (one per quantity), each
//! with its series. Plain data: [`crate::panels`] fills it from a log,
//! [`crate::render`] draws it.

use plotters::style::RGBColor;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A signal over time: one line where the samples are sparse enough to be seen; a
    /// min–max band with a line through the means where they are denser than the
    /// pixels ([`crate::envelope`]).
    Signal,
    /// A path in the plane (x–y), drawn as a line in sample order (thinned, turning
    /// points kept).
    Path,
    /// A curve that series are compared by (a distribution, a staircase): like `Path`,
    /// drawn twice as wide.
    Curve,
    /// A reference drawn under the data: a wide light line (a wall's surface).
    Reference,
}

/// One line of a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label; `_{…}` is a subscript (`F_{hx}`).
    pub label: String,
    /// Its colour.
    pub color: RGBColor,
    /// How it is drawn.
    pub style: Style,
    /// (x, y) points in the panel's units; a non-finite point is a gap.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// Whether the series has anything to draw (a finite point). A series without one is
    /// left out of the figure, legend included.
    pub fn has_data(&self) -> bool {
        self.points
            .iter()
            .any(|p| p.0.is_finite() && p.1.is_finite())
    }
}

/// One panel: a quantity against time (or a path), with its axes.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Identifies the panel across columns: panels with the same key form a row and
    /// share their scales.
    pub key: &'static str,
    /// Title after the panel letter; `_{…}` is a subscript.
    pub title: String,
    /// x axis: quantity and unit, e.g. `t [s]`.
    pub x_label: String,
    /// y axis: the quantity, e.g. `E`.
    pub y_label: String,
    /// y axis: the unit, e.g. `J` (`""` for a pure number). A power of ten that the
    /// ticks are scaled by is put in front of it.
    pub y_unit: String,
    /// A fixed y range (both columns), or `None` to fit the data.
    pub y_range: Option<(f64, f64)>,
    /// The x ticks as (position, label), for an axis whose labels are not its
    /// coordinates (a signed logarithmic axis); `None`: chosen by plotters.
    pub x_ticks: Option<Vec<(f64, String)>>,
    /// A line of explanation under the title (small, grey).
    pub note: Option<String>,
    /// The series, drawn in order (the legend lists them in the same order).
    pub series: Vec<Series>,
}

/// A column of panels: one run.
#[derive(Clone, Debug)]
pub struct Column {
    /// Column title (e.g. the controller).
    pub title: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
}

/// A figure: a title over columns whose panels line up in rows.
#[derive(Clone, Debug, Default)]
pub struct Figure {
    /// Title (`""`: none).
    pub title: String,
    /// One column per run.
    pub columns: Vec<Column>,
}

/// The colours (matplotlib's tab10, which reads in print and for the colour-blind).
pub mod colors {
    use plotters::style::RGBColor;

    /// Blue.
    pub const BLUE: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
    /// Orange.
    pub const ORANGE: RGBColor = RGBColor(0xff, 0x7f, 0x0e);
    /// Green.
    pub const GREEN: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
    /// Red.
    pub const RED: RGBColor = RGBColor(0xd6, 0x27, 0x28);
    /// Purple.
    pub const PURPLE: RGBColor = RGBColor(0x94, 0x67, 0xbd);
    /// Grey.
    pub const GREY: RGBColor = RGBColor(0x7f, 0x7f, 0x7f);
    /// Light grey (references under the data).
    pub const LIGHT: RGBColor = RGBColor(0xbb, 0xbb, 0xbb);
}
