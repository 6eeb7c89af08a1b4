//! Error bars: a vertical whisker with caps, shared by the line and bar charts. A bound
//! that is unbounded or off the plot is drawn as an arrowhead at the plot's edge instead
//! of a cap, so the reader sees the interval goes on.
use crate::canvas::Canvas;
use crate::style::Style;

/// Half the width of a cap and of an arrowhead, in pixels.
const CAP: f64 = 4.0;
/// Stroke width of whiskers and caps (thinner than a series line).
pub(crate) const WIDTH: f64 = 1.2;

/// A whisker's ends in world y, clipped to the range on show; an end is open where its
/// bound lies beyond that range (±∞, ≤ 0 on a log axis, or simply off the plot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Whisker {
    pub lo: f64,
    pub hi: f64,
    pub open_lo: bool,
    pub open_hi: bool,
}

impl Whisker {
    /// The whisker of the data interval `bounds` (low, high) once mapped by the axis'
    /// `map`, on a plot showing world y in [y0, y1]. None where nothing can be drawn: a NaN
    /// bound, or an interval wholly off the plot.
    pub(crate) fn clip(bounds: (f64, f64), map: impl Fn(f64) -> f64, y0: f64, y1: f64) -> Option<Whisker> {
        let (a, b) = bounds;
        if a.is_nan() || b.is_nan() {
            return None;
        }
        let (a, b) = (a.min(b), a.max(b));
        if a == f64::INFINITY {
            return None;
        }
        // A low end that maps to nothing finite (−∞, or ≤ 0 on a log axis) is below it all.
        let lo = Some(map(a)).filter(|v| v.is_finite()).unwrap_or(f64::NEG_INFINITY);
        let hi = if b == f64::INFINITY { b } else { Some(map(b)).filter(|v| v.is_finite())? };
        if hi < y0 || lo > y1 {
            return None;
        }
        Some(Whisker { lo: lo.max(y0), hi: hi.min(y1), open_lo: lo < y0, open_hi: hi > y1 })
    }

    /// Draws the whisker at world x `x`: a line, then a cap or an arrowhead at each end.
    pub(crate) fn draw(&self, c: &mut Canvas, x: f64, color: &str) {
        let style = Style::stroke(color, WIDTH);
        c.line((x, self.lo), (x, self.hi), &style);
        // (end, open, which way "outward" is in pixel y)
        for (y, open, out) in [(self.lo, self.open_lo, 1.0), (self.hi, self.open_hi, -1.0)] {
            let p = c.px(x, y);
            if open {
                let base = p.1 - out * 1.5 * CAP;
                let head = [p, (p.0 - CAP, base), (p.0 + CAP, base)].map(|q| c.world_at(q));
                c.polygon(&head, &Style::fill(color));
            } else {
                c.line(c.world_at((p.0 - CAP, p.1)), c.world_at((p.0 + CAP, p.1)), &style);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(v: f64) -> f64 {
        v
    }

    #[test]
    fn bounds_clip_to_the_plot_and_open_where_unbounded() {
        let w = Whisker::clip((1.0, 2.0), id, 0.0, 10.0).unwrap();
        assert_eq!(w, Whisker { lo: 1.0, hi: 2.0, open_lo: false, open_hi: false });
        // Reversed bounds are the same interval.
        assert_eq!(Whisker::clip((2.0, 1.0), id, 0.0, 10.0), Some(w));
        let w = Whisker::clip((1.0, f64::INFINITY), id, 0.0, 10.0).unwrap();
        assert_eq!(w, Whisker { lo: 1.0, hi: 10.0, open_lo: false, open_hi: true });
        let w = Whisker::clip((f64::NEG_INFINITY, 12.0), id, 0.0, 10.0).unwrap();
        assert_eq!(w, Whisker { lo: 0.0, hi: 10.0, open_lo: true, open_hi: true });
        assert_eq!(Whisker::clip((f64::NAN, 1.0), id, 0.0, 10.0), None);
        assert_eq!(Whisker::clip((f64::INFINITY, f64::INFINITY), id, 0.0, 10.0), None);
        assert_eq!(Whisker::clip((f64::NEG_INFINITY, f64::NEG_INFINITY), id, 0.0, 10.0), None);
        assert_eq!(Whisker::clip((11.0, 12.0), id, 0.0, 10.0), None);
        // On a log axis a non-positive low bound is open-ended at the bottom.
        let log = |v: f64| if v > 0.0 { v.log10() } else { f64::NAN };
        let w = Whisker::clip((0.0, 10.0), log, -1.0, 2.0).unwrap();
        assert_eq!(w, Whisker { lo: -1.0, hi: 1.0, open_lo: true, open_hi: false });
        assert_eq!(Whisker::clip((-2.0, -1.0), log, -1.0, 2.0), None);
    }
}
