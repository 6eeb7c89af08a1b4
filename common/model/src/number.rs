//! Numbers from a flag or a file field, checked before they are used: finite, within their
//! range, and representable as what they become (a `Duration`, a deadline, a TOML integer,
//! a count of seeds). Each check returns the reason without the name; [`named`] prefixes it.
use std::time::Duration;

/// The longest time any flag or field may give (seconds): about 11.6 days, far beyond any
/// run, and small enough that every deadline built from it stays representable.
pub const MAX_SECONDS: f64 = 1e6;

/// The most trials of one experiment cell.
pub const MAX_TRIALS: u64 = 10_000;

/// The largest seed a TOML file can hold (its integers are i64).
pub const MAX_TOML_SEED: u64 = i64::MAX as u64;

/// `name: reason` for a failed check.
pub fn named<T>(name: &str, r: Result<T, String>) -> Result<T, String> {
    r.map_err(|why| format!("{name}: {why}"))
}

/// `v` as written in a reason: plain, or in e-notation when very large or small.
pub fn show(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A time in seconds in (0, `max`], `max` at most [`MAX_SECONDS`], as a `Duration`.
pub fn seconds(v: f64, max: f64) -> Result<Duration, String> {
    let max = max.min(MAX_SECONDS);
    if !v.is_finite() {
        return Err(format!("{v} is not a finite number of seconds"));
    }
    if v <= 0.0 {
        return Err(format!("{} s: must be more than 0 s", show(v)));
    }
    if v > max {
        return Err(format!("{} s: must be at most {max:e} s", show(v)));
    }
    Duration::try_from_secs_f64(v).map_err(|e| format!("{} s: {e}", show(v)))
}

/// A finite number in [`min`, `max`].
pub fn in_range(v: f64, min: f64, max: f64) -> Result<f64, String> {
    if v.is_finite() && (min..=max).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{}: must be a finite number in [{min:e}, {max:e}]", show(v)))
    }
}

/// A count in [`min`, `max`].
pub fn count(v: u64, min: u64, max: u64) -> Result<u64, String> {
    if (min..=max).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v}: must be in {min}..={max}"))
    }
}

/// The seeds `first`, `first + 1`, …, `first + n − 1` (trial i runs with `first + i`): every
/// one must exist as a u64 and, written into a scenario file, as a TOML integer.
pub fn seed_range(first: u64, n: u64) -> Result<(), String> {
    let last = first.checked_add(n.saturating_sub(1));
    match last {
        Some(last) if last <= MAX_TOML_SEED => Ok(()),
        _ => Err(format!(
            "{first}: with {n} trials the seeds reach {first} + {}, past {MAX_TOML_SEED} (2^63 − 1, the largest \
             integer a scenario file can hold)",
            n.saturating_sub(1)
        )),
    }
}

/// A seed as the TOML integer it is written as.
pub fn toml_seed(seed: u64) -> Result<i64, String> {
    i64::try_from(seed)
        .map_err(|_| format!("{seed}: past {MAX_TOML_SEED} (2^63 − 1, the largest integer a scenario file can hold)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_are_finite_positive_and_fit_a_duration() {
        assert_eq!(seconds(1.5, 10.0), Ok(Duration::from_millis(1500)));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e30, 11.0] {
            assert!(seconds(bad, 10.0).is_err(), "{bad}");
        }
        assert!(seconds(2e6, f64::MAX).unwrap_err().contains("at most 1e6 s"));
        assert_eq!(named("--time", seconds(1e30, f64::MAX)).unwrap_err(), "--time: 1e30 s: must be at most 1e6 s");
    }

    #[test]
    fn counts_and_ranges() {
        assert_eq!(count(5, 1, 10), Ok(5));
        assert!(count(0, 1, 10).unwrap_err().contains("1..=10"));
        assert!(count(u64::MAX, 1, 10).is_err());
        assert!(in_range(f64::NAN, 0.0, 1.0).is_err());
        assert_eq!(in_range(0.5, 0.0, 1.0), Ok(0.5));
    }

    #[test]
    fn seeds_fit_a_toml_integer() {
        assert_eq!(seed_range(0, MAX_TRIALS), Ok(()));
        assert_eq!(seed_range(MAX_TOML_SEED, 1), Ok(()));
        assert!(seed_range(MAX_TOML_SEED, 2).is_err());
        assert!(seed_range(u64::MAX, 1).unwrap_err().contains("2^63 − 1"));
        assert!(seed_range(u64::MAX, 3).is_err(), "no overflow");
        assert_eq!(toml_seed(42), Ok(42));
        assert!(toml_seed(u64::MAX).is_err());
    }
}
