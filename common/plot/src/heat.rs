//! A heat map: a grid of cells coloured by value on a sequential scale (viridis), each
//! labelled with its value, and a colour bar on the right.
use crate::canvas::{Canvas, Rect};
use crate::colormap::{hex, ink_on, viridis};
use crate::style::{Anchor, Style, TextStyle};

/// Bands the colour bar is drawn in (SVG gradients would need `<defs>`; bands do not).
const BAR_STEPS: usize = 32;
/// Fill and label colour of a cell without a value.
const MISSING: (&str, &str) = ("#d9d9d9", "#555");

/// A grid of values over named columns (x) and rows (y).
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_ticks: Vec<String>,
    /// Row names, bottom row first: row 0 (the smallest y) is drawn at the bottom.
    pub y_ticks: Vec<String>,
    /// `values[row][column]`; `None`, a non-finite value or a missing entry is "n/a".
    pub values: Vec<Vec<Option<f64>>>,
    /// What the colours mean, beside the colour bar.
    pub value_label: String,
}

impl HeatMap {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        x_ticks: Vec<String>,
        y_ticks: Vec<String>,
        values: Vec<Vec<Option<f64>>>,
    ) -> Self {
        HeatMap {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_ticks,
            y_ticks,
            values,
            value_label: String::new(),
        }
    }

    pub fn with_value_label(mut self, label: impl Into<String>) -> Self {
        self.value_label = label.into();
        self
    }

    /// The finite value of a cell.
    fn value(&self, row: usize, col: usize) -> Option<f64> {
        self.values.get(row).and_then(|r| r.get(col)).copied().flatten().filter(|v| v.is_finite())
    }

    /// The chart as an SVG document of `width` × `height` pixels.
    pub fn to_svg(&self, width: f64, height: f64) -> String {
        let cols = self.x_ticks.len().max(self.values.iter().map(Vec::len).max().unwrap_or(0));
        let rows = self.y_ticks.len().max(self.values.len());
        let cells = || (0..rows).flat_map(move |r| (0..cols).map(move |c| (r, c)));
        let finite: Vec<f64> = cells().filter_map(|(r, c)| self.value(r, c)).collect();
        let range = finite
            .iter()
            .fold(None, |acc: Option<(f64, f64)>, &v| Some(acc.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v)))));
        // Where every value is equal, all cells take the middle of the scale.
        let t_of = |v: f64| match range {
            Some((lo, hi)) if hi > lo => (v - lo) / (hi - lo),
            _ => 0.5,
        };

        let mut c = Canvas::new(width, height);
        let area = Rect::new(80.0, 40.0, width - 110.0, height - 60.0);
        c.set_view(Rect::new(0.0, 0.0, cols.max(1) as f64, rows.max(1) as f64), area);
        let centred = |names: &[String], n: usize| -> Vec<(f64, String)> {
            (0..n).map(|i| (i as f64 + 0.5, names.get(i).cloned().unwrap_or_default())).collect()
        };
        c.axes(&centred(&self.x_ticks, cols), &centred(&self.y_ticks, rows), &self.x_label, &self.y_label);
        c.text_px(
            (0.5 * (area.x0 + area.x1), 24.0),
            &self.title,
            &TextStyle::sized(15.0).anchored(Anchor::Middle).bold(),
        );

        let (sx, sy) = c.scale();
        for (r, col) in cells() {
            let (fill, ink, label) = match self.value(r, col) {
                Some(v) => {
                    let rgb = viridis(t_of(v));
                    (hex(rgb), ink_on(rgb).to_string(), format_sig3(v))
                }
                None => (MISSING.0.to_string(), MISSING.1.to_string(), "n/a".to_string()),
            };
            let (x, y) = (col as f64, r as f64);
            c.rect((x, y), (x + 1.0, y + 1.0), &Style::stroke("white", 1.0).with_fill(&fill));
            // As big as fits the cell (≈ 0.6 em a glyph), up to 11 px; none below 6 px.
            let size = 11f64.min(0.45 * sy).min(sx / (0.62 * label.chars().count() as f64 + 0.4));
            if size >= 6.0 {
                let p = c.px(x + 0.5, y + 0.5);
                let style = TextStyle { color: ink, ..TextStyle::sized(size.floor()).anchored(Anchor::Middle) };
                c.text_px((p.0, p.1 + 0.35 * size), &label, &style);
            }
        }
        c.rect_px(area, &Style::stroke("#444", 1.0));
        if let Some((lo, hi)) = range {
            color_bar(&mut c, Rect::new(area.x1 + 14.0, area.y0, area.x1 + 30.0, area.y1), lo, hi);
        }
        let label = TextStyle::sized(13.0).anchored(Anchor::Middle).rotated(-90.0);
        c.text_px((width - 12.0, 0.5 * (area.y0 + area.y1)), &self.value_label, &label);
        c.finish()
    }
}

/// The colour scale from `lo` (bottom) to `hi` (top) in the pixel box `b`, labelled at
/// both ends; one colour throughout where they are equal, as the cells are.
fn color_bar(c: &mut Canvas, b: Rect, lo: f64, hi: f64) {
    let h = b.height() / BAR_STEPS as f64;
    for k in 0..BAR_STEPS {
        let t = if hi > lo { (k as f64 + 0.5) / BAR_STEPS as f64 } else { 0.5 };
        let y1 = b.y1 - k as f64 * h;
        // A hair taller than its band, so no seams show between bands.
        c.rect_px(Rect::new(b.x0, y1 - h - 0.3, b.x1, y1), &Style::fill(&hex(viridis(t))));
    }
    c.rect_px(b, &Style::stroke("#444", 1.0));
    let small = TextStyle::sized(11.0);
    c.text_px((b.x1 + 5.0, b.y0 + 8.0), &format_sig3(hi), &small);
    c.text_px((b.x1 + 5.0, b.y1), &format_sig3(lo), &small);
}

/// A finite value to three significant digits (0.00123, 4.50, 123, 1230, 1.23e6).
fn format_sig3(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let mag = |v: f64| v.abs().log10().floor() as i32;
    let unit = 10f64.powi(mag(v) - 2);
    let r = (v / unit).round() * unit;
    let m = mag(r);
    if !(-3..6).contains(&m) {
        format!("{r:.2e}")
    } else {
        format!("{:.*}", (2 - m).max(0) as usize, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_svg::assert_clean;

    fn names(n: usize, prefix: &str) -> Vec<String> {
        (0..n).map(|i| format!("{prefix}{i}")).collect()
    }

    /// Cells are the only rects with a white outline.
    fn cell_count(svg: &str) -> usize {
        svg.matches(r#"stroke="white" stroke-width="1""#).count()
    }

    fn bands(svg: &str) -> usize {
        svg.matches(r#"<rect"#).count() - svg.matches(r#"stroke="white""#).count()
    }

    #[test]
    fn significant_digits() {
        assert_eq!(format_sig3(0.0), "0");
        assert_eq!(format_sig3(4.5), "4.50");
        assert_eq!(format_sig3(0.0012345), "0.00123");
        assert_eq!(format_sig3(123.4), "123");
        assert_eq!(format_sig3(1234.0), "1230");
        assert_eq!(format_sig3(9.996), "10.0");
        assert_eq!(format_sig3(-0.5), "-0.500");
        assert_eq!(format_sig3(1.5e7), "1.50e7");
        assert_eq!(format_sig3(2e-5), "2.00e-5");
    }

    #[test]
    fn cells_labels_missing_values_and_colour_bar() {
        let map = HeatMap::new(
            "Error by speed and load",
            "speed",
            "load",
            names(3, "s"),
            names(2, "l"),
            vec![vec![Some(0.1), Some(0.2), None], vec![Some(0.3), Some(f64::NAN), Some(0.6)]],
        )
        .with_value_label("error [m]");
        let svg = map.to_svg(640.0, 400.0);
        assert_clean(&svg);
        assert_eq!(cell_count(&svg), 6);
        assert_eq!(svg.matches(">n/a</text>").count(), 2);
        assert_eq!(svg.matches(&format!(r#"fill="{}""#, MISSING.0)).count(), 2);
        for l in ["0.100", "0.200", "0.300", "0.600", "s0", "s2", "l1", "speed", "load", "error [m]"] {
            assert!(svg.contains(&format!(">{l}</text>")), "{l}");
        }
        // The colour bar's ends are the scale's ends; its labels are min and max.
        assert_eq!(bands(&svg), 2 + BAR_STEPS + 1 + 1);
        assert!(svg.contains(r##"fill="#440154""##) && svg.contains(r##"fill="#fde725""##));
        // Row 0 is at the bottom: its label is lower on the page (larger y) than row 1's.
        let y_of = |label: &str| -> f64 {
            let at = svg.find(&format!(">{label}</text>")).unwrap();
            let tag = &svg[svg[..at].rfind("<text").unwrap()..at];
            let y = tag.split(" y=\"").nth(1).unwrap();
            y[..y.find('"').unwrap()].parse().unwrap()
        };
        assert!(y_of("l0") > y_of("l1"));
        assert!(y_of("0.100") > y_of("0.300"));
        assert_eq!(svg, map.to_svg(640.0, 400.0));
    }

    #[test]
    fn one_value_equal_values_and_no_values() {
        let one = HeatMap::new("t", "x", "y", names(1, "x"), names(1, "y"), vec![vec![Some(2.0)]]).to_svg(300.0, 300.0);
        assert_clean(&one);
        assert_eq!(cell_count(&one), 1);
        assert!(one.contains(&format!(r#"fill="{}""#, hex(viridis(0.5)))));
        let equal =
            HeatMap::new("t", "x", "y", names(2, "x"), names(2, "y"), vec![vec![Some(1.0); 2]; 2]).to_svg(300.0, 300.0);
        assert_clean(&equal);
        assert_eq!(cell_count(&equal), 4);
        assert!(!equal.contains(r##"fill="#440154""##));
        // Nothing finite: grey cells, no colour bar.
        let none = HeatMap::new("t", "x", "y", names(2, "x"), names(1, "y"), vec![vec![None]]).to_svg(300.0, 300.0);
        assert_clean(&none);
        assert_eq!(cell_count(&none), 2);
        assert_eq!(none.matches(">n/a</text>").count(), 2);
        assert_eq!(bands(&none), 3);
        let empty = HeatMap::new("t", "x", "y", Vec::new(), Vec::new(), Vec::new()).to_svg(300.0, 300.0);
        assert_clean(&empty);
        assert_eq!(cell_count(&empty), 0);
    }
}
