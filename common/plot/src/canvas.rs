//! The drawing surface: world coordinates in, an SVG document out.
use crate::style::{fmt, Anchor, Style, TextStyle};
use crate::ticks::{format_tick, nice_ticks};
use std::fmt::Write;

/// An axis-aligned box: `x0 < x1`, `y0 < y1` (world units, or pixels with y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    pub fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Rect { x0, y0, x1, y1 }
    }

    /// The smallest box holding every point (a unit box around a single point).
    pub fn around(points: impl IntoIterator<Item = (f64, f64)>) -> Option<Self> {
        let mut r: Option<Rect> = None;
        for (x, y) in points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            r = Some(match r {
                None => Rect::new(x, y, x, y),
                Some(b) => Rect::new(b.x0.min(x), b.y0.min(y), b.x1.max(x), b.y1.max(y)),
            });
        }
        r.map(|b| {
            let (w, h) = (b.x1 - b.x0, b.y1 - b.y0);
            let (dx, dy) = (if w > 0.0 { 0.0 } else { 0.5 }, if h > 0.0 { 0.0 } else { 0.5 });
            Rect::new(b.x0 - dx, b.y0 - dy, b.x1 + dx, b.y1 + dy)
        })
    }

    /// The box grown by `f` of its size on every side.
    pub fn padded(&self, f: f64) -> Self {
        let (dx, dy) = (f * (self.x1 - self.x0), f * (self.y1 - self.y0));
        Rect::new(self.x0 - dx, self.y0 - dy, self.x1 + dx, self.y1 + dy)
    }

    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }
}

/// An SVG canvas of `width` × `height` pixels showing the world box `world` inside the
/// pixel box `area` (y up in the world, down in pixels).
#[derive(Debug, Clone)]
pub struct Canvas {
    width: f64,
    height: f64,
    world: Rect,
    area: Rect,
    body: String,
}

impl Canvas {
    /// A white canvas; until a view is set, world units are pixels with y up.
    pub fn new(width: f64, height: f64) -> Self {
        let mut c = Canvas {
            width,
            height,
            world: Rect::new(0.0, 0.0, width, height),
            area: Rect::new(0.0, 0.0, width, height),
            body: String::new(),
        };
        c.rect_px(Rect::new(0.0, 0.0, width, height), &Style::fill("white"));
        c
    }

    /// Shows `world` stretched over the pixel box `area`.
    pub fn set_view(&mut self, world: Rect, area: Rect) {
        self.world = world;
        self.area = area;
    }

    /// Shows `world` inside the canvas less `margin` pixels on every side, with equal
    /// scales on both axes (a map or a scene), centred.
    pub fn fit_equal(&mut self, world: Rect, margin: f64) {
        let (aw, ah) = (self.width - 2.0 * margin, self.height - 2.0 * margin);
        let s = (aw / world.width()).min(ah / world.height());
        let (w, h) = (s * world.width(), s * world.height());
        let (x0, y0) = (margin + 0.5 * (aw - w), margin + 0.5 * (ah - h));
        self.set_view(world, Rect::new(x0, y0, x0 + w, y0 + h));
    }

    /// The world box on show and the pixel box it fills.
    pub fn view(&self) -> (Rect, Rect) {
        (self.world, self.area)
    }

    /// Pixels per world unit along x and y.
    pub fn scale(&self) -> (f64, f64) {
        (self.area.width() / self.world.width(), self.area.height() / self.world.height())
    }

    /// The pixel position of a world point.
    pub fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let (sx, sy) = self.scale();
        (self.area.x0 + (x - self.world.x0) * sx, self.area.y1 - (y - self.world.y0) * sy)
    }

    /// The world point under a pixel position (the inverse of [`Canvas::px`]), so that
    /// pixel-sized marks (caps, arrowheads, legend swatches) can use the world-coordinate calls.
    pub fn world_at(&self, p: (f64, f64)) -> (f64, f64) {
        let (sx, sy) = self.scale();
        (self.world.x0 + (p.0 - self.area.x0) / sx, self.world.y0 + (self.area.y1 - p.1) / sy)
    }

    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), style: &Style) {
        let (p, q) = (self.px(a.0, a.1), self.px(b.0, b.1));
        let _ = writeln!(
            self.body,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}"{}/>"#,
            fmt(p.0),
            fmt(p.1),
            fmt(q.0),
            fmt(q.1),
            style.attrs()
        );
    }

    pub fn polyline(&mut self, points: &[(f64, f64)], style: &Style) {
        self.poly("polyline", points, style);
    }

    /// A closed polygon.
    pub fn polygon(&mut self, points: &[(f64, f64)], style: &Style) {
        self.poly("polygon", points, style);
    }

    fn poly(&mut self, tag: &str, points: &[(f64, f64)], style: &Style) {
        let pts: Vec<String> = points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|&(x, y)| {
                let p = self.px(x, y);
                format!("{},{}", fmt(p.0), fmt(p.1))
            })
            .collect();
        if pts.is_empty() {
            return;
        }
        let _ = writeln!(self.body, r#"<{tag} points="{}"{}/>"#, pts.join(" "), style.attrs());
    }

    /// A circle of world radius `r` (scaled along x).
    pub fn circle(&mut self, c: (f64, f64), r: f64, style: &Style) {
        let r_px = r * self.scale().0;
        self.dot(c, r_px, style);
    }

    /// A circle of `r_px` pixels at a world point (a marker).
    pub fn dot(&mut self, c: (f64, f64), r_px: f64, style: &Style) {
        let p = self.px(c.0, c.1);
        let _ =
            writeln!(self.body, r#"<circle cx="{}" cy="{}" r="{}"{}/>"#, fmt(p.0), fmt(p.1), fmt(r_px), style.attrs());
    }

    /// A rectangle between two world corners.
    pub fn rect(&mut self, min: (f64, f64), max: (f64, f64), style: &Style) {
        let (a, b) = (self.px(min.0, min.1), self.px(max.0, max.1));
        self.rect_px(Rect::new(a.0.min(b.0), a.1.min(b.1), a.0.max(b.0), a.1.max(b.1)), style);
    }

    /// A rectangle in pixels.
    pub fn rect_px(&mut self, r: Rect, style: &Style) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{}" y="{}" width="{}" height="{}"{}/>"#,
            fmt(r.x0),
            fmt(r.y0),
            fmt(r.width()),
            fmt(r.height()),
            style.attrs()
        );
    }

    /// Text anchored at a world point.
    pub fn text(&mut self, at: (f64, f64), text: &str, style: &TextStyle) {
        let p = self.px(at.0, at.1);
        self.text_px(p, text, style);
    }

    /// Text anchored at a pixel position (titles, legends).
    pub fn text_px(&mut self, p: (f64, f64), text: &str, style: &TextStyle) {
        let anchor = match style.anchor {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        };
        let rotate = if style.rotate != 0.0 {
            format!(r#" transform="rotate({} {} {})""#, fmt(style.rotate), fmt(p.0), fmt(p.1))
        } else {
            String::new()
        };
        let weight = if style.bold { r#" font-weight="bold""# } else { "" };
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}" font-size="{}" fill="{}" text-anchor="{anchor}"{weight}{rotate}>{}</text>"#,
            fmt(p.0),
            fmt(p.1),
            fmt(style.size),
            style.color,
            escape(text)
        );
    }

    /// A frame around the plot area with ticks at world positions (value, label) and axis
    /// labels.
    pub fn axes(&mut self, x_ticks: &[(f64, String)], y_ticks: &[(f64, String)], x_label: &str, y_label: &str) {
        let a = self.area;
        let grid = Style::stroke("#ddd", 0.8);
        let ink = Style::stroke("#444", 1.0);
        let small = TextStyle::sized(11.0);
        for (v, label) in x_ticks {
            let x = self.px(*v, 0.0).0;
            self.raw_line((x, a.y0), (x, a.y1), &grid);
            self.raw_line((x, a.y1), (x, a.y1 + 5.0), &ink);
            self.text_px((x, a.y1 + 18.0), label, &small.clone().anchored(Anchor::Middle));
        }
        for (v, label) in y_ticks {
            let y = self.px(0.0, *v).1;
            self.raw_line((a.x0, y), (a.x1, y), &grid);
            self.raw_line((a.x0 - 5.0, y), (a.x0, y), &ink);
            self.text_px((a.x0 - 8.0, y + 4.0), label, &small.clone().anchored(Anchor::End));
        }
        self.rect_px(a, &ink);
        let label = TextStyle::sized(13.0).anchored(Anchor::Middle);
        self.text_px((0.5 * (a.x0 + a.x1), a.y1 + 40.0), x_label, &label);
        self.text_px((a.x0 - 58.0, 0.5 * (a.y0 + a.y1)), y_label, &label.rotated(-90.0));
    }

    /// [`Canvas::axes`] with nice linear ticks over the world box on show.
    pub fn linear_axes(&mut self, x_label: &str, y_label: &str) {
        let w = self.world;
        let ticks = |lo: f64, hi: f64| {
            let t = nice_ticks(lo, hi, 6);
            let step = if t.len() > 1 { t[1] - t[0] } else { hi - lo };
            t.into_iter().map(|v| (v, format_tick(v, step))).collect::<Vec<_>>()
        };
        let (xt, yt) = (ticks(w.x0, w.x1), ticks(w.y0, w.y1));
        self.axes(&xt, &yt, x_label, y_label);
    }

    /// A line in pixels.
    fn raw_line(&mut self, p: (f64, f64), q: (f64, f64), style: &Style) {
        let _ = writeln!(
            self.body,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}"{}/>"#,
            fmt(p.0),
            fmt(p.1),
            fmt(q.0),
            fmt(q.1),
            style.attrs()
        );
    }

    /// The finished SVG document.
    pub fn finish(self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\">\n{}</svg>\n",
            self.body,
            w = fmt(self.width),
            h = fmt(self.height)
        )
    }
}

/// XML-escapes text content.
fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_maps_onto_the_area_with_y_up() {
        let mut c = Canvas::new(200.0, 100.0);
        c.set_view(Rect::new(-1.0, 0.0, 1.0, 10.0), Rect::new(10.0, 10.0, 190.0, 90.0));
        assert_eq!(c.px(-1.0, 0.0), (10.0, 90.0));
        assert_eq!(c.px(1.0, 10.0), (190.0, 10.0));
        assert_eq!(c.px(0.0, 5.0), (100.0, 50.0));
        assert_eq!(c.world_at((100.0, 50.0)), (0.0, 5.0));
        assert_eq!(c.world_at(c.px(0.5, 7.5)), (0.5, 7.5));
    }

    #[test]
    fn equal_fit_keeps_aspect_and_centres() {
        let mut c = Canvas::new(300.0, 100.0);
        c.fit_equal(Rect::new(0.0, 0.0, 2.0, 1.0), 10.0);
        let (sx, sy) = c.scale();
        assert!((sx - sy).abs() < 1e-12 && (sx - 80.0).abs() < 1e-12);
        assert_eq!(c.px(1.0, 0.5), (150.0, 50.0));
    }

    #[test]
    fn shapes_and_text_become_svg_elements() {
        let mut c = Canvas::new(100.0, 100.0);
        c.line((0.0, 0.0), (100.0, 100.0), &Style::stroke("red", 1.5).dashed("4 2"));
        c.polyline(&[(0.0, 0.0), (50.0, 10.0), (f64::NAN, 1.0)], &Style::stroke("blue", 1.0));
        c.circle((50.0, 50.0), 5.0, &Style::fill("green").with_opacity(0.5));
        c.rect((10.0, 10.0), (20.0, 30.0), &Style::stroke("k", 1.0).with_fill("#eee"));
        c.text((5.0, 5.0), "a < b & \"c\"", &TextStyle::default().bold());
        c.linear_axes("x", "y");
        let svg = c.finish();
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains(r#"<line x1="0" y1="100" x2="100" y2="0" stroke="red" stroke-width="1.5" fill="none" stroke-dasharray="4 2"/>"#));
        assert!(svg.contains(r#"<polyline points="0,100 50,90" stroke="blue""#));
        assert!(svg.contains(r#"<circle cx="50" cy="50" r="5" stroke="none" fill="green" opacity="0.5"/>"#));
        assert!(svg.contains(r#"<rect x="10" y="70" width="10" height="20""#));
        assert!(svg.contains("a &lt; b &amp; &quot;c&quot;</text>"));
        assert_eq!(svg.matches("<text").count(), svg.matches("</text>").count());
    }

    #[test]
    fn bounding_boxes_skip_non_finite_points() {
        let r = Rect::around([(1.0, 2.0), (f64::NAN, 0.0), (3.0, -1.0)]).unwrap();
        assert_eq!(r, Rect::new(1.0, -1.0, 3.0, 2.0));
        assert_eq!(Rect::around([(1.0, 1.0)]).unwrap(), Rect::new(0.5, 0.5, 1.5, 1.5));
        assert!(Rect::around(std::iter::empty()).is_none());
    }
}
