//! The one clock every process stamps messages with, so that latencies can be compared
//! across processes: CLOCK_MONOTONIC, which all processes on a host share.
use nix::time::{clock_gettime, ClockId};

/// Nanoseconds of CLOCK_MONOTONIC.
pub fn monotonic_ns() -> u64 {
    let t = clock_gettime(ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC is always available");
    t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64
}

/// `later - earlier` in seconds, zero if the stamps are out of order.
pub fn seconds_between(earlier_ns: u64, later_ns: u64) -> f64 {
    later_ns.saturating_sub(earlier_ns) as f64 * 1e-9
}

/// The longest wall time a deadline may lie ahead, nanoseconds (about 146 years): every
/// `now + span` on CLOCK_MONOTONIC (which counts from boot) stays far below `u64::MAX`.
/// Scenario validation refuses any budget that would exceed it.
pub const MAX_SPAN_NS: u64 = u64::MAX / 4;

/// Wall nanoseconds of `plant_s` seconds of plant time at `time_scale` wall seconds per plant
/// second, clamped to `[0, MAX_SPAN_NS]` (NaN counts as 0): a span never wraps a deadline.
pub fn scaled_ns(plant_s: f64, time_scale: f64) -> u64 {
    let ns = plant_s * time_scale * 1e9;
    if ns.is_nan() || ns <= 0.0 {
        0
    } else if ns >= MAX_SPAN_NS as f64 {
        MAX_SPAN_NS
    } else {
        ns as u64
    }
}

/// The deadline `span_ns` after `from_ns`: saturating, so a huge span means "never" rather
/// than a time in the past.
pub fn deadline_after(from_ns: u64, span_ns: u64) -> u64 {
    from_ns.saturating_add(span_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scaled_span_saturates_instead_of_wrapping() {
        assert_eq!(scaled_ns(1.5, 0.25), 375_000_000);
        assert_eq!(scaled_ns(1e6, 1e5), MAX_SPAN_NS);
        assert_eq!(scaled_ns(f64::INFINITY, 1.0), MAX_SPAN_NS);
        assert_eq!(scaled_ns(f64::NAN, 1.0), 0);
        assert_eq!(scaled_ns(-1.0, 1.0), 0);
        let now = monotonic_ns();
        assert!(deadline_after(now, scaled_ns(1e6, 1e5)) > now, "a huge span lies in the future");
        assert_eq!(deadline_after(u64::MAX - 1, 10), u64::MAX);
    }
}
