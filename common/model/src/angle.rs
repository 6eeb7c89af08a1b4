//! Angle helpers for SE(2) states.
use std::f64::consts::{PI, TAU};

/// Wraps an angle into (-π, π].
#[inline]
pub fn wrap(a: f64) -> f64 {
    // Fast paths: differences of wrapped angles land within one turn (fmod is slow).
    if a > -PI && a <= PI {
        return a;
    }
    if a > PI && a <= 3.0 * PI {
        return a - TAU;
    }
    if a <= -PI && a > -3.0 * PI {
        return a + TAU;
    }
    let mut r = a.rem_euclid(TAU);
    if r > PI {
        r -= TAU;
    }
    r
}

/// The signed shortest angular difference `a - b`, in (-π, π].
#[inline]
pub fn diff(a: f64, b: f64) -> f64 {
    wrap(a - b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_stays_in_half_open_interval() {
        for k in -20..20 {
            let a = k as f64 * 0.77;
            let w = wrap(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12, "{a} -> {w}");
            assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-9);
        }
        assert!((diff(3.1, -3.1) - (6.2 - TAU)).abs() < 1e-12);
    }
}
