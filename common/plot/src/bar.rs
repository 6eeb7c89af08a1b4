//! A grouped bar chart: one cluster per group, one bar per [`Bars`] in each, with
//! confidence whiskers and a legend on the right.
use crate::canvas::{Canvas, Rect};
use crate::style::{Anchor, Style, TextStyle, PALETTE};
use crate::ticks::{format_tick, nice_ticks};
use crate::whisker::Whisker;

/// The share of a group's slot its cluster fills; the rest separates the clusters.
const CLUSTER: f64 = 0.8;
/// Whiskers are dark so they read on any bar colour.
const WHISKER_INK: &str = "#333";

/// One named set of bars: a value per group, in the chart's group order.
#[derive(Debug, Clone, PartialEq)]
pub struct Bars {
    pub name: String,
    /// `None` (or a non-finite value, or no entry) is drawn as "n/a" instead of a bar.
    pub values: Vec<Option<f64>>,
    /// A confidence interval (low, high) per group; a high of +∞ runs to the top of the
    /// plot with an arrowhead. Only drawn where the bar is.
    pub intervals: Vec<Option<(f64, f64)>>,
    /// Defaults to the palette colour of the set's position.
    pub color: Option<String>,
}

impl Bars {
    pub fn new(name: impl Into<String>, values: Vec<Option<f64>>) -> Self {
        Bars { name: name.into(), values, intervals: Vec::new(), color: None }
    }

    pub fn with_intervals(mut self, intervals: Vec<Option<(f64, f64)>>) -> Self {
        self.intervals = intervals;
        self
    }

    pub fn with_color(mut self, color: &str) -> Self {
        self.color = Some(color.into());
        self
    }

    /// The finite value for group `g`.
    fn value(&self, g: usize) -> Option<f64> {
        self.values.get(g).copied().flatten().filter(|v| v.is_finite())
    }

    fn interval(&self, g: usize) -> Option<(f64, f64)> {
        self.intervals.get(g).copied().flatten()
    }
}

/// A titled bar chart of several sets of bars over named groups; y starts at zero.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub groups: Vec<String>,
    pub bars: Vec<Bars>,
}

impl BarChart {
    pub fn new(title: impl Into<String>, y_label: impl Into<String>, groups: Vec<String>) -> Self {
        BarChart { title: title.into(), y_label: y_label.into(), groups, bars: Vec::new() }
    }

    pub fn with_bars(mut self, b: Bars) -> Self {
        self.bars.push(b);
        self
    }

    /// The y range on show: zero, every bar and every whisker's finite ends (the low ends
    /// only where some bar is negative, so a CI dipping below zero does not move the axis).
    fn y_range(&self) -> (f64, f64) {
        let n = self.groups.len();
        let cells = || self.bars.iter().flat_map(|b| (0..n).filter_map(|g| b.value(g).map(|v| (v, b.interval(g)))));
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for (v, _) in cells() {
            (lo, hi) = (lo.min(v), hi.max(v));
        }
        let below = lo < 0.0;
        for (l, h) in cells().filter_map(|(_, iv)| iv) {
            for e in [l, h].into_iter().filter(|e| e.is_finite()) {
                hi = hi.max(e);
                if below {
                    lo = lo.min(e);
                }
            }
        }
        if hi <= lo {
            hi = lo + 1.0;
        }
        let pad = 0.05 * (hi - lo);
        (if below { lo - pad } else { lo }, hi + pad)
    }

    /// The chart as an SVG document of `width` × `height` pixels.
    pub fn to_svg(&self, width: f64, height: f64) -> String {
        let (y0, y1) = self.y_range();
        let world = Rect::new(0.0, y0, self.groups.len().max(1) as f64, y1);
        let mut c = Canvas::new(width, height);
        // The legend sits right of the plot, as wide as its longest name (≈ 7 px a glyph).
        let longest = self.bars.iter().map(|b| b.name.chars().count()).max().unwrap_or(0);
        let legend = 50.0 + 7.0 * longest as f64;
        let area = Rect::new(80.0, 40.0, width - legend, height - 60.0);
        c.set_view(world, area);

        // Group names stand in for x ticks, which would draw grid lines through the bars.
        let t = nice_ticks(y0, y1, 6);
        let step = if t.len() > 1 { t[1] - t[0] } else { y1 - y0 };
        let yt: Vec<(f64, String)> = t.into_iter().map(|v| (v, format_tick(v, step))).collect();
        c.axes(&[], &yt, "", &self.y_label);
        let small = TextStyle::sized(11.0).anchored(Anchor::Middle);
        for (g, name) in self.groups.iter().enumerate() {
            let x = c.px(g as f64 + 0.5, y0).0;
            c.text_px((x, area.y1 + 18.0), name, &small);
        }
        c.text_px(
            (0.5 * (area.x0 + area.x1), 24.0),
            &self.title,
            &TextStyle::sized(15.0).anchored(Anchor::Middle).bold(),
        );
        if y0 < 0.0 {
            c.line((world.x0, 0.0), (world.x1, 0.0), &Style::stroke("#444", 1.0));
        }

        let bw = CLUSTER / self.bars.len().max(1) as f64;
        let narrow = bw * c.scale().0 < 18.0;
        for (j, b) in self.bars.iter().enumerate() {
            let color = b.color.clone().unwrap_or_else(|| PALETTE[j % PALETTE.len()].to_string());
            for g in 0..self.groups.len() {
                let x0 = g as f64 + 0.5 * (1.0 - CLUSTER) + j as f64 * bw;
                let xc = x0 + 0.5 * bw;
                let Some(v) = b.value(g) else {
                    // "n/a" just above the baseline, reading upwards where the bar is narrow.
                    let (px, py) = c.px(xc, 0.0);
                    let na = TextStyle { color: "#666".into(), ..TextStyle::sized(9.0) };
                    if narrow {
                        c.text_px((px + 3.0, py - 4.0), "n/a", &na.rotated(-90.0));
                    } else {
                        c.text_px((px, py - 4.0), "n/a", &na.anchored(Anchor::Middle));
                    }
                    continue;
                };
                c.rect((x0, 0.0), (x0 + bw, v), &Style::stroke("white", 0.8).with_fill(&color));
                if let Some(w) = b.interval(g).and_then(|iv| Whisker::clip(iv, |v| v, y0, y1)) {
                    w.draw(&mut c, xc, WHISKER_INK);
                }
            }
            // Legend entry: a swatch and the name.
            let y = area.y0 + 14.0 + 20.0 * j as f64;
            let x = area.x1 + 14.0;
            c.rect_px(Rect::new(x, y - 6.0, x + 12.0, y + 6.0), &Style::fill(&color));
            c.text_px((x + 18.0, y + 4.0), &b.name, &TextStyle::sized(12.0));
        }
        c.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_svg::assert_clean;
    use crate::whisker::WIDTH;

    fn groups(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    /// Bars are the only rects with a white outline.
    fn bar_count(svg: &str) -> usize {
        svg.matches(r#"stroke="white" stroke-width="0.8""#).count()
    }

    fn whisker_lines(svg: &str) -> usize {
        svg.matches(&format!(r#"stroke="{WHISKER_INK}" stroke-width="{WIDTH}""#)).count()
    }

    #[test]
    fn clusters_bars_whiskers_legend_and_missing_values() {
        let chart = BarChart::new("Success rate", "rate", groups(&["easy", "medium", "hard"]))
            .with_bars(Bars::new("AURA", vec![Some(0.9), Some(0.7), Some(0.4)]).with_intervals(vec![
                Some((0.85, 0.95)),
                Some((0.6, 0.8)),
                Some((0.3, 0.5)),
            ]))
            .with_bars(Bars::new("baseline", vec![Some(0.8), None, Some(0.1)]).with_intervals(vec![
                Some((0.7, 0.9)),
                Some((0.1, 0.2)),
                Some((0.0, f64::INFINITY)),
            ]));
        let svg = chart.to_svg(640.0, 400.0);
        assert_clean(&svg);
        assert!(svg.contains(">Success rate</text>") && svg.contains(">rate</text>"));
        assert!(svg.contains(">easy</text>") && svg.contains(">medium</text>") && svg.contains(">hard</text>"));
        assert!(svg.contains(">AURA</text>") && svg.contains(">baseline</text>"));
        assert_eq!(bar_count(&svg), 5);
        assert_eq!(svg.matches(">n/a</text>").count(), 1);
        // Four closed whiskers (a line and two caps), one open at the top (a line, a cap
        // at the bottom, an arrowhead); the missing bar's interval is not drawn.
        assert_eq!(whisker_lines(&svg), 4 * 3 + 2);
        assert_eq!(svg.matches("<polygon").count(), 1);
        // y from zero with nice ticks, reaching the highest whisker.
        assert!(svg.contains(">0</text>") && svg.contains(">0.8</text>"));
        assert_eq!(svg, chart.to_svg(640.0, 400.0));
    }

    #[test]
    fn one_value_all_zero_and_nothing_at_all() {
        let one =
            BarChart::new("t", "y", groups(&["g"])).with_bars(Bars::new("a", vec![Some(3.0)])).to_svg(400.0, 300.0);
        assert_clean(&one);
        assert_eq!(bar_count(&one), 1);
        let zeros = BarChart::new("t", "y", groups(&["g", "h"]))
            .with_bars(Bars::new("a", vec![Some(0.0), Some(0.0)]).with_intervals(vec![Some((0.0, 0.0)), None]))
            .to_svg(400.0, 300.0);
        assert_clean(&zeros);
        assert_eq!(bar_count(&zeros), 2);
        assert_eq!(whisker_lines(&zeros), 3);
        // Missing, non-finite and absent values are all "n/a".
        let none = BarChart::new("t", "y", groups(&["g", "h", "i"]))
            .with_bars(Bars::new("a", vec![None, Some(f64::NAN)]))
            .to_svg(400.0, 300.0);
        assert_clean(&none);
        assert_eq!(bar_count(&none), 0);
        assert_eq!(none.matches(">n/a</text>").count(), 3);
        let empty = BarChart::new("t", "y", Vec::new()).to_svg(400.0, 300.0);
        assert_clean(&empty);
    }

    #[test]
    fn negative_bars_extend_the_axis_below_zero() {
        let chart = BarChart::new("t", "y", groups(&["g", "h"]))
            .with_bars(Bars::new("a", vec![Some(-2.0), Some(1.0)]).with_intervals(vec![Some((-3.0, -1.0)), None]));
        assert_eq!(chart.y_range(), (-3.2, 1.2));
        let svg = chart.to_svg(400.0, 300.0);
        assert_clean(&svg);
        assert!(svg.contains(">-3</text>"));
        // Without negative bars a CI below zero is clipped, open at the bottom.
        let chart = BarChart::new("t", "y", groups(&["g"]))
            .with_bars(Bars::new("a", vec![Some(0.5)]).with_intervals(vec![Some((-1.0, 1.0))]));
        assert_eq!(chart.y_range().0, 0.0);
        let svg = chart.to_svg(400.0, 300.0);
        assert_eq!(svg.matches("<polygon").count(), 1);
    }
}
