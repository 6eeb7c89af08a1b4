//! Value parsers for the numeric flags of every command: clap refuses a bad value with the
//! flag's name, the value and the reason (`aura_model::number`), before anything runs.
use aura_model::number;
use clap::builder::{RangedU64ValueParser, TypedValueParser};

/// The most of anything counted per run (iterations, samples, steps, repetitions).
pub const MAX_COUNT: u64 = 100_000_000;

/// Seconds in (0, `number::MAX_SECONDS`], finite.
pub fn seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("not a number of seconds ({e})"))?;
    number::seconds(v, number::MAX_SECONDS)?;
    Ok(v)
}

/// A finite number in [0, 1e6] (a scale or a rate).
pub fn factor(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("not a number ({e})"))?;
    number::in_range(v, 0.0, 1e6)
}

/// A count in `min..=max` as a `usize`.
pub fn count(min: u64, max: u64) -> impl TypedValueParser<Value = usize> {
    RangedU64ValueParser::<usize>::new().range(min..=max)
}

/// A count in `min..=max` as a `u64`.
pub fn count_u64(min: u64, max: u64) -> impl TypedValueParser<Value = u64> {
    RangedU64ValueParser::<u64>::new().range(min..=max)
}

/// A seed any file can hold (TOML integers are i64).
pub fn seed() -> impl TypedValueParser<Value = u64> {
    count_u64(0, number::MAX_TOML_SEED)
}

/// Trials of one cell.
pub fn trials() -> impl TypedValueParser<Value = usize> {
    count(1, number::MAX_TRIALS)
}

/// Refuses `runs` runs of `seconds` each that would take longer than `number::MAX_SECONDS`
/// in all, naming `flag`.
pub fn fits_one_command(flag: &str, seconds: f64, runs: u64) -> anyhow::Result<()> {
    let total = seconds * runs as f64;
    anyhow::ensure!(
        total <= number::MAX_SECONDS,
        "{flag}: {} s × {runs} runs = {total:e} s, more than the {:e} s one command may take",
        number::show(seconds),
        number::MAX_SECONDS
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct T {
        #[arg(long, value_parser = seconds, default_value_t = 1.0)]
        time: f64,
        #[arg(long, value_parser = trials(), default_value_t = 1)]
        trials: usize,
        #[arg(long, value_parser = seed(), default_value_t = 0)]
        seed: u64,
    }

    fn refusal(args: &[&str]) -> String {
        let mut argv = vec!["t"];
        argv.extend(args);
        T::try_parse_from(argv).unwrap_err().to_string()
    }

    #[test]
    fn bad_values_are_refused_with_the_flag_and_the_reason() {
        let e = refusal(&["--time", "1e30"]);
        assert!(e.contains("--time") && e.contains("at most 1e6 s"), "{e}");
        for bad in ["--time=nan", "--time=inf", "--time=-1", "--time=0", "--time=x"] {
            assert!(refusal(&[bad]).contains("--time"), "{bad}");
        }
        let e = refusal(&["--trials", "18446744073709551615"]);
        assert!(e.contains("--trials") && e.contains("1..=10000"), "{e}");
        let e = refusal(&["--seed", "18446744073709551615"]);
        assert!(e.contains("--seed") && e.contains("9223372036854775807"), "{e}");
        let ok = T::try_parse_from(["t", "--time", "2.5", "--trials", "3", "--seed", "9223372036854775807"]).unwrap();
        assert_eq!((ok.time, ok.trials, ok.seed), (2.5, 3, i64::MAX as u64));
    }
}
