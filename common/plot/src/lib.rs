//! A tiny SVG writer for AURA's figures: a [`Canvas`] that maps world coordinates to
//! pixels and draws lines, polylines, polygons, circles, rectangles, text and axes, and a
//! [`LineChart`] (with optional confidence whiskers), a grouped [`BarChart`] and a
//! [`HeatMap`].
//!
//! Why hand-written: the figures are lines, dots and labels on one page. `plotters` would
//! bring a font stack (ab_glyph or fontconfig) and image codecs for bitmaps; SVG needs
//! none of that (the viewer renders the text), so a few hundred lines with no
//! dependencies compile in a second and write byte-identical files for identical data.
//!
//! World coordinates have y pointing up; the canvas flips them into SVG's y-down pixels.

mod bar;
mod canvas;
mod chart;
mod colormap;
mod heat;
mod style;
#[cfg(test)]
mod test_svg;
mod ticks;
mod whisker;

pub use bar::{BarChart, Bars};
pub use canvas::{Canvas, Rect};
pub use chart::{LineChart, Scale, Series};
pub use heat::HeatMap;
pub use style::{Anchor, Style, TextStyle, PALETTE};
pub use ticks::{format_tick, log_ticks, nice_ticks};
