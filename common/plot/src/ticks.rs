//! Tick positions and labels for axes.

/// About `target` evenly spaced "nice" ticks (steps of 1, 2 or 5 × 10ᵏ) inside [lo, hi].
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let (first, last) = ((lo / step).ceil(), (hi / step).floor());
    // A span no step can divide (subnormal, or past f64's range): its two ends only.
    if !(step.is_finite() && step > 0.0 && first.is_finite() && last.is_finite()) || last - first > MAX_TICKS {
        return vec![lo, hi];
    }
    (first as i64..=last as i64).map(|k| k as f64 * step).collect()
}

/// The most ticks [`nice_ticks`] gives whatever it is asked.
const MAX_TICKS: f64 = 1000.0;

/// The tick step of [`nice_ticks`] for a raw step.
fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Ticks at 1, 2 and 5 × 10ᵏ inside [lo, hi] (both > 0), for a log axis; only powers of
/// ten where the range spans more than two and a half decades.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo) {
        return vec![lo];
    }
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mults: &[f64] = if (hi / lo).log10() > 2.5 { &[1.0] } else { &[1.0, 2.0, 5.0] };
    let mut out = Vec::new();
    for k in k0..=k1 {
        for m in mults {
            let v = m * 10f64.powi(k);
            if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                out.push(v);
            }
        }
    }
    out
}

/// A tick label: as many decimals as the step needs, no float noise (0.30000000000000004).
pub fn format_tick(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-4..1e6).contains(&a) {
        return format!("{v:e}");
    }
    let decimals = if step > 0.0 { (-step.log10().floor()).max(0.0) as usize } else { 3 };
    let s = format!("{:.*}", decimals.min(8), v);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_inside() {
        assert_eq!(nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        assert_eq!(nice_ticks(-3.3, 7.9, 5), vec![0.0, 5.0]);
        assert_eq!(nice_ticks(-3.3, 7.9, 10), vec![-2.0, 0.0, 2.0, 4.0, 6.0]);
        assert_eq!(nice_ticks(1.0, 1.0, 5), vec![1.0]);
        assert_eq!(log_ticks(0.001, 0.1), vec![0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1]);
        assert_eq!(log_ticks(1.0, 1e4), vec![1.0, 10.0, 100.0, 1000.0, 10000.0]);
    }

    #[test]
    fn spans_no_step_divides_give_their_ends() {
        assert_eq!(nice_ticks(0.0, 5e-324, 6), vec![0.0, 5e-324]);
        assert_eq!(nice_ticks(-f64::MAX, f64::MAX, 6), vec![-f64::MAX, f64::MAX]);
        assert_eq!(nice_ticks(0.0, 1.0, usize::MAX), vec![0.0, 1.0]);
        assert!(!log_ticks(5e-324, 1e-300).is_empty());
        assert_eq!(format_tick(5e-324, 5e-324), "5e-324");
    }

    #[test]
    fn labels_have_no_float_noise() {
        assert_eq!(format_tick(0.6000000000000001, 0.2), "0.6");
        assert_eq!(format_tick(1000.0, 500.0), "1000");
        assert_eq!(format_tick(0.0025, 0.0005), "0.0025");
        assert_eq!(format_tick(0.0, 1.0), "0");
        assert_eq!(format_tick(2e-6, 1e-6), "2e-6");
    }
}
