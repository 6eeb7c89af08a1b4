//! How shapes and text look.
use std::fmt::Write;

/// A colour cycle for series (colour-blind friendly, after Okabe & Ito).
pub const PALETTE: [&str; 6] = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9"];

/// Stroke and fill of a shape. `None` means no stroke or no fill.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    pub stroke: Option<String>,
    pub stroke_width: f64,
    pub fill: Option<String>,
    pub opacity: f64,
    /// An SVG dash pattern such as `"4 2"`.
    pub dash: Option<String>,
}

impl Style {
    /// A line of colour `color` and width `width` pixels, no fill.
    pub fn stroke(color: &str, width: f64) -> Self {
        Style { stroke: Some(color.into()), stroke_width: width, fill: None, opacity: 1.0, dash: None }
    }

    /// A filled shape without outline.
    pub fn fill(color: &str) -> Self {
        Style { stroke: None, stroke_width: 0.0, fill: Some(color.into()), opacity: 1.0, dash: None }
    }

    /// Adds a fill to a stroked style.
    pub fn with_fill(mut self, color: &str) -> Self {
        self.fill = Some(color.into());
        self
    }

    pub fn with_opacity(mut self, opacity: f64) -> Self {
        self.opacity = opacity;
        self
    }

    pub fn dashed(mut self, pattern: &str) -> Self {
        self.dash = Some(pattern.into());
        self
    }

    /// The SVG attributes of this style.
    pub(crate) fn attrs(&self) -> String {
        let mut s = String::new();
        match &self.stroke {
            Some(c) => {
                let _ = write!(s, r#" stroke="{}" stroke-width="{}""#, c, fmt(self.stroke_width));
            }
            None => s.push_str(r#" stroke="none""#),
        }
        let _ = write!(s, r#" fill="{}""#, self.fill.as_deref().unwrap_or("none"));
        if self.opacity < 1.0 {
            let _ = write!(s, r#" opacity="{}""#, fmt(self.opacity));
        }
        if let Some(d) = &self.dash {
            let _ = write!(s, r#" stroke-dasharray="{d}""#);
        }
        s
    }
}

/// Horizontal alignment of text at its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

/// How text looks.
#[derive(Debug, Clone, PartialEq)]
pub struct TextStyle {
    pub size: f64,
    pub color: String,
    pub anchor: Anchor,
    /// Rotation in degrees, clockwise on screen (−90 for a vertical axis label).
    pub rotate: f64,
    pub bold: bool,
}

impl Default for TextStyle {
    fn default() -> Self {
        TextStyle { size: 12.0, color: "#222".into(), anchor: Anchor::Start, rotate: 0.0, bold: false }
    }
}

impl TextStyle {
    pub fn sized(size: f64) -> Self {
        TextStyle { size, ..Default::default() }
    }

    pub fn anchored(mut self, anchor: Anchor) -> Self {
        self.anchor = anchor;
        self
    }

    pub fn rotated(mut self, degrees: f64) -> Self {
        self.rotate = degrees;
        self
    }

    pub fn bold(mut self) -> Self {
        self.bold = true;
        self
    }
}

/// Pixel numbers with two decimals, trailing zeros dropped: small files, stable output.
pub(crate) fn fmt(v: f64) -> String {
    let s = format!("{:.2}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}
