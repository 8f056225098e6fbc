//! # hapbrake-plot
//!
//! Figures of hapbrake runs, drawn from their logs: `hapbrake plot` (any log of
//! `hapbrake sim --log` or `hapbrake run --log`) and `hapbrake sim --plot` (basic and
//! indirect side by side) draw them, and docs/figures are made with them
//! (docs/reproduction.md lists the commands).
//!
//! ## Design
//!
//! - **Panels from the record contract.** [`panels_for`] reads [`hapbrake_record::Record`]s
//!   and chooses the paper's panels for what wrote them ([`Source`]): a column a log does
//!   not have (NaN, an empty field) gives no line and no legend entry.
//! - **A figure is plain data** ([`Figure`] → [`Column`] → [`Panel`] → [`Series`]);
//!   [`render`] draws it with plotters' SVG backend (`default-features = false`: no font
//!   files, text stays text).
//! - **What a paper needs**: panel letters (a), (b), … row by row; legends outside the data
//!   (under each panel's title); the panels of a row share their x and y ranges, so that
//!   the basic and indirect columns compare directly; an axis whose values are very small
//!   or large is scaled by a power of ten that its label states; dense signals (α and τ′
//!   switch from one tick to the next) are drawn as min–max bands with a line through the
//!   bucket means ([`envelope`]); subscripts are typeset (`F_{hx}` → Fₕₓ, [`markup`]); a
//!   panel may carry a note (the energy panel says what its scale means).
//! - **A population's distributions** ([`population::draw`], `hapbrake evaluate --svg`):
//!   min Eₙ on a signed log axis and the separations, as CDFs over the members.
//!
//! ## Example
//!
//! ```
//! use hapbrake_plot::{panels_for, render, Column, Figure};
//! use hapbrake_record::Record;
//!
//! let records: Vec<Record> = (0..2000)
//!     .map(|k| Record {
//!         t: k as f64 * 1e-3,
//!         x: 0.06, y: 0.2, q1: 1.0, q2: 2.0,
//!         energy: 0.0, energy_n: 0.0,
//!         alpha: if k % 2 == 0 { 1.0 } else { 0.0 },
//!         tick: k,
//!         ..Record::UNKNOWN
//!     })
//!     .collect();
//! let figure = Figure {
//!     title: "a test".into(),
//!     columns: vec![Column { title: "indirect".into(), panels: panels_for(&records, None) }],
//! };
//! let svg = render(&figure)?;
//! assert!(svg.starts_with("<svg") && svg.contains("(a)"));
//! assert!(!svg.contains("F<tspan"), "no hand force in this log: no legend entry");
//! # Ok::<(), hapbrake_plot::PlotError>(())
//! ```

pub mod envelope;
pub mod figure;
pub mod markup;
pub mod panels;
pub mod population;
mod render;

pub use figure::{colors, Column, Figure, Panel, Series, Style};
pub use panels::{panels_for, Source};
pub use render::{render, PlotError};
