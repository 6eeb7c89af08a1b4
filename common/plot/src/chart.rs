//! A line chart with a legend: the figure most experiments need.
use crate::canvas::{Canvas, Rect};
use crate::style::{Anchor, Style, TextStyle, PALETTE};
use crate::ticks::{format_tick, log_ticks, nice_ticks};
use crate::whisker::Whisker;

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Base-10 logarithmic; non-positive values are left out.
    Log10,
}

impl Scale {
    fn map(self, v: f64) -> f64 {
        match self {
            Scale::Linear => v,
            Scale::Log10 if v > 0.0 => v.log10(),
            Scale::Log10 => f64::NAN,
        }
    }
}

/// One named line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Defaults to the palette colour of the series' position.
    pub color: Option<String>,
    pub markers: bool,
    pub dash: Option<String>,
    /// A confidence interval (low, high) of y per point, drawn as a whisker; a missing or
    /// `None` entry draws none.
    pub intervals: Vec<Option<(f64, f64)>>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, color: None, markers: true, dash: None, intervals: Vec::new() }
    }

    pub fn with_color(mut self, color: &str) -> Self {
        self.color = Some(color.into());
        self
    }

    pub fn dashed(mut self, pattern: &str) -> Self {
        self.dash = Some(pattern.into());
        self
    }

    pub fn without_markers(mut self) -> Self {
        self.markers = false;
        self
    }

    /// Whiskers at the points: entry `i` is the (low, high) of point `i`'s y, `None` for
    /// none. Unbounded bounds run to the plot's edge.
    pub fn with_intervals(mut self, intervals: Vec<Option<(f64, f64)>>) -> Self {
        self.intervals = intervals;
        self
    }
}

/// A titled chart of several series, a legend on the right.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_scale: Scale,
    pub y_scale: Scale,
    /// On a linear y axis, start it at zero whatever the data.
    pub y_from_zero: bool,
    pub series: Vec<Series>,
    /// Horizontal reference lines (value, label), drawn dashed.
    pub references: Vec<(f64, String)>,
}

impl LineChart {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        LineChart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            y_from_zero: true,
            series: Vec::new(),
            references: Vec::new(),
        }
    }

    pub fn with_series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    pub fn with_reference(mut self, y: f64, label: impl Into<String>) -> Self {
        self.references.push((y, label.into()));
        self
    }

    pub fn log_log(mut self) -> Self {
        self.x_scale = Scale::Log10;
        self.y_scale = Scale::Log10;
        self
    }

    /// The chart as an SVG document of `width` × `height` pixels.
    pub fn to_svg(&self, width: f64, height: f64) -> String {
        let (xs, ys) = (self.x_scale, self.y_scale);
        let mapped: Vec<Vec<(f64, f64)>> =
            self.series.iter().map(|s| s.points.iter().map(|&(x, y)| (xs.map(x), ys.map(y))).collect()).collect();
        let refs: Vec<f64> = self.references.iter().map(|r| ys.map(r.0)).collect();
        let mut all: Vec<(f64, f64)> = mapped.iter().flatten().copied().collect();
        // The whiskers' finite ends count towards the range (`around` skips the others).
        for s in &self.series {
            for (&(x, _), iv) in s.points.iter().zip(&s.intervals) {
                if let Some((lo, hi)) = *iv {
                    all.extend([(xs.map(x), ys.map(lo)), (xs.map(x), ys.map(hi))]);
                }
            }
        }
        if let Some(&(x, _)) = all.first() {
            all.extend(refs.iter().map(|&y| (x, y)));
        }
        if self.y_from_zero && ys == Scale::Linear {
            if let Some(&(x, _)) = all.first() {
                all.push((x, 0.0));
            }
        }
        let mut world = Rect::around(all).unwrap_or(Rect::new(0.0, 0.0, 1.0, 1.0));
        let pad_y = 0.05 * world.height();
        world.y1 += pad_y;
        if !(self.y_from_zero && ys == Scale::Linear && world.y0 == 0.0) {
            world.y0 -= pad_y;
        }
        let pad_x = 0.02 * world.width();
        world.x0 -= pad_x;
        world.x1 += pad_x;

        let mut c = Canvas::new(width, height);
        // The legend sits right of the plot, as wide as its longest name (≈ 7 px a glyph).
        let longest = self.series.iter().map(|s| s.name.chars().count()).max().unwrap_or(0);
        let legend = 60.0 + 7.0 * longest as f64;
        let area = Rect::new(80.0, 40.0, width - legend, height - 60.0);
        c.set_view(world, area);
        let xt = ticks(xs, world.x0, world.x1);
        let yt = ticks(ys, world.y0, world.y1);
        c.axes(&xt, &yt, &self.x_label, &self.y_label);
        c.text_px(
            (0.5 * (area.x0 + area.x1), 24.0),
            &self.title,
            &TextStyle::sized(15.0).anchored(Anchor::Middle).bold(),
        );

        for (i, (y, (_, label))) in refs.iter().zip(&self.references).enumerate() {
            if !y.is_finite() {
                continue;
            }
            let style = Style::stroke("#888", 1.2).dashed("6 4");
            c.line((world.x0, *y), (world.x1, *y), &style);
            let p = c.px(world.x1, *y);
            c.text_px((p.0 - 4.0, p.1 - 4.0 - 12.0 * i as f64), label, &TextStyle::sized(11.0).anchored(Anchor::End));
        }
        for (i, (s, pts)) in self.series.iter().zip(&mapped).enumerate() {
            let color = s.color.clone().unwrap_or_else(|| PALETTE[i % PALETTE.len()].to_string());
            let mut style = Style::stroke(&color, 2.0);
            style.dash = s.dash.clone();
            for (&(x, _), iv) in s.points.iter().zip(&s.intervals) {
                let x = xs.map(x);
                match iv.and_then(|iv| Whisker::clip(iv, |v| ys.map(v), world.y0, world.y1)) {
                    Some(w) if x.is_finite() => w.draw(&mut c, x, &color),
                    _ => {}
                }
            }
            c.polyline(pts, &style);
            if s.markers {
                for &(x, y) in pts.iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
                    c.dot((x, y), 3.0, &Style::fill(&color));
                }
            }
            // Legend entry.
            let y = area.y0 + 14.0 + 20.0 * i as f64;
            let x = area.x1 + 14.0;
            let mut entry = Style::stroke(&color, 2.5);
            entry.dash = s.dash.clone();
            let (wx0, wy) = c.world_at((x, y));
            let (wx1, _) = c.world_at((x + 24.0, y));
            c.line((wx0, wy), (wx1, wy), &entry);
            c.text_px((x + 30.0, y + 4.0), &s.name, &TextStyle::sized(12.0));
        }
        c.finish()
    }
}

/// Tick positions in mapped units with labels in data units.
fn ticks(scale: Scale, lo: f64, hi: f64) -> Vec<(f64, String)> {
    match scale {
        Scale::Linear => {
            let t = nice_ticks(lo, hi, 6);
            let step = if t.len() > 1 { t[1] - t[0] } else { (hi - lo).abs() };
            t.into_iter().map(|v| (v, format_tick(v, step))).collect()
        }
        Scale::Log10 => {
            log_ticks(10f64.powf(lo), 10f64.powf(hi)).into_iter().map(|v| (v.log10(), format_tick(v, v))).collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_svg::assert_clean;

    #[test]
    fn chart_has_title_legend_lines_and_reference() {
        let svg = LineChart::new("Error per step", "step", "error")
            .with_series(Series::new("AURA", vec![(1.0, 0.01), (2.0, 0.015), (3.0, 0.02)]))
            .with_series(Series::new("open loop", vec![(1.0, 0.02), (2.0, 0.05), (3.0, 0.09)]).dashed("5 3"))
            .with_reference(0.05, "paper")
            .to_svg(640.0, 400.0);
        assert!(svg.contains(">Error per step</text>"));
        assert!(svg.contains(">AURA</text>") && svg.contains(">open loop</text>"));
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains(">paper</text>"));
        assert!(svg.contains(r#"stroke-dasharray="5 3""#));
        // Identical input, identical bytes.
        let again = LineChart::new("Error per step", "step", "error")
            .with_series(Series::new("AURA", vec![(1.0, 0.01), (2.0, 0.015), (3.0, 0.02)]))
            .with_series(Series::new("open loop", vec![(1.0, 0.02), (2.0, 0.05), (3.0, 0.09)]).dashed("5 3"))
            .with_reference(0.05, "paper")
            .to_svg(640.0, 400.0);
        assert_eq!(svg, again);
    }

    #[test]
    fn log_axes_label_data_values() {
        let svg = LineChart::new("t", "b", "ms")
            .log_log()
            .with_series(Series::new("1 thread", vec![(1000.0, 2.0), (40000.0, 80.0), (0.0, 1.0)]))
            .to_svg(640.0, 400.0);
        assert!(svg.contains(">1000</text>") && svg.contains(">10000</text>"));
        assert!(svg.contains(">10</text>"));
        assert!(!svg.contains("NaN"));
    }

    /// Whiskers are drawn in the series colour at `WIDTH`: count those lines.
    fn whisker_lines(svg: &str, color: &str) -> usize {
        svg.matches(&format!(r#"stroke="{color}" stroke-width="{}""#, crate::whisker::WIDTH)).count()
    }

    #[test]
    fn intervals_draw_capped_whiskers_and_widen_the_range() {
        let chart = LineChart::new("t", "x", "y").with_series(
            Series::new("a", vec![(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)]).with_intervals(vec![
                Some((0.5, 1.5)),
                None,
                Some((2.0, 9.0)),
            ]),
        );
        let svg = chart.to_svg(640.0, 400.0);
        assert_clean(&svg);
        // Two whiskers, each a line and two caps; no arrowheads.
        assert_eq!(whisker_lines(&svg, PALETTE[0]), 6);
        assert_eq!(svg.matches("<polygon").count(), 0);
        // The y axis reaches the top whisker (9 is labelled), not just the points.
        assert!(svg.contains(">8</text>"));
        // Without intervals the same chart draws no whiskers.
        let mut plain = chart.clone();
        plain.series[0].intervals.clear();
        assert_eq!(whisker_lines(&plain.to_svg(640.0, 400.0), PALETTE[0]), 0);
    }

    #[test]
    fn unbounded_intervals_run_to_the_edge_or_are_skipped() {
        let svg = LineChart::new("t", "x", "y")
            .with_series(Series::new("a", vec![(1.0, 1.0), (2.0, 2.0), (3.0, 3.0), (4.0, 4.0)]).with_intervals(vec![
                Some((0.5, f64::INFINITY)),
                Some((f64::NEG_INFINITY, f64::INFINITY)),
                Some((f64::NAN, 4.0)),
                Some((f64::INFINITY, f64::INFINITY)),
                Some((0.0, 1.0)), // no fifth point: ignored
            ]))
            .to_svg(640.0, 400.0);
        assert_clean(&svg);
        // The first: a line, a cap below, an arrowhead on top; the second: a line and two
        // arrowheads; the third and fourth: nothing.
        assert_eq!(whisker_lines(&svg, PALETTE[0]), 3);
        assert_eq!(svg.matches("<polygon").count(), 3);
        // On a log axis a non-positive low bound is open at the bottom.
        let svg = LineChart::new("t", "x", "y")
            .log_log()
            .with_series(Series::new("a", vec![(1.0, 1.0), (10.0, 10.0)]).with_intervals(vec![Some((0.0, 2.0))]))
            .to_svg(640.0, 400.0);
        assert_clean(&svg);
        assert_eq!(whisker_lines(&svg, PALETTE[0]), 2);
        assert_eq!(svg.matches("<polygon").count(), 1);
    }

    #[test]
    fn a_single_point_with_a_zero_width_interval_is_fine() {
        let svg = LineChart::new("t", "x", "y")
            .with_series(Series::new("a", vec![(1.0, 1.0)]).with_intervals(vec![Some((1.0, 1.0))]))
            .to_svg(640.0, 400.0);
        assert_clean(&svg);
        assert_eq!(whisker_lines(&svg, PALETTE[0]), 3);
    }
}
