//! The statistics every AURA crate uses, in one place and without dependencies (so the
//! runtime, the bus examples and the tests can use it as well as the experiments): mean and
//! sample spread, the median with failed trials ranked last, nearest-rank quantiles, and the
//! distribution-free 95% interval of the median. NaN is never a value: it is dropped before
//! ranking; +∞ (a failure) ranks last and counts.

/// The arithmetic mean (NaN for no values).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The sample standard deviation (n − 1 in the denominator; 0 for fewer than two values).
pub fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// The median of the finite values; +∞ values (failed trials) rank last and count. None
/// for no values, +∞ when at least half are +∞.
pub fn median(v: &[f64]) -> Option<f64> {
    let s = sorted(v);
    let n = s.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(s[n / 2]),
        _ => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

/// A distribution-free 95% confidence interval of the median from order statistics: the
/// widest-coverage pair (x₍ⱼ₎, x₍ₙ₊₁₋ⱼ₎) with P(Bin(n, ½) < j) ≤ 2.5%. For n ≤ 5 no pair
/// reaches 95%, and the interval is [min, max] (coverage 1 − 2¹⁻ⁿ). +∞ bounds stay +∞.
pub fn median_ci95(v: &[f64]) -> Option<(f64, f64)> {
    let s = sorted(v);
    let n = s.len();
    if n == 0 {
        return None;
    }
    // j = 1 is [min, max]; grow j while the tail below it stays within 2.5%.
    let mut j = 1;
    while j < n / 2 && binomial_half_cdf(n, j + 1) <= 0.025 {
        j += 1;
    }
    Some((s[j - 1], s[n - j]))
}

/// P(Bin(n, ½) ≤ k − 1): the chance that fewer than k of n values lie below the median.
fn binomial_half_cdf(n: usize, k: usize) -> f64 {
    let mut term = 0.5f64.powi(n as i32); // C(n, 0) / 2ⁿ
    let mut sum = 0.0;
    for i in 0..k {
        sum += term;
        term *= (n - i) as f64 / (i + 1) as f64;
    }
    sum
}

/// The median over runs where a run without a value (`None`, e.g. unsolved) counts as +∞,
/// as OMPL's benchmark tools do; `None` when there are no runs or at least half lack one.
pub fn median_with_failures(values: &[Option<f64>]) -> Option<f64> {
    let v: Vec<f64> = values.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    median(&v).filter(|m| m.is_finite())
}

/// The `q`-quantile (0..=1) of values sorted ascending, by nearest rank: the smallest value
/// with at least a fraction `q` of the values at or below it (`q` = 0 gives the minimum).
/// Panics on no values.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The `q`-quantile ([`quantile`]) of unsorted values; `None` when there are none.
pub fn quantile_of(values: &[f64], q: f64) -> Option<f64> {
    let s = sorted(values);
    (!s.is_empty()).then(|| quantile(&s, q))
}

/// The values without NaN, ascending (+∞ last).
pub fn sorted(v: &[f64]) -> Vec<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    s.sort_by(f64::total_cmp);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_ranks_failures_last() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[1.0, f64::INFINITY, f64::INFINITY]), Some(f64::INFINITY));
        assert_eq!(median(&[1.0, 2.0, f64::INFINITY]), Some(2.0));
        assert_eq!(median(&[f64::NAN]), None);
    }

    #[test]
    fn the_median_interval_follows_the_binomial_tables() {
        // n = 5: [min, max]; n = 10: (x₂, x₉) covers 97.9%; n = 20: (x₆, x₁₅) covers 95.9%.
        let v = |n: usize| (1..=n).map(|i| i as f64).collect::<Vec<_>>();
        assert_eq!(median_ci95(&v(5)), Some((1.0, 5.0)));
        assert_eq!(median_ci95(&v(10)), Some((2.0, 9.0)));
        assert_eq!(median_ci95(&v(20)), Some((6.0, 15.0)));
        assert_eq!(median_ci95(&[7.0]), Some((7.0, 7.0)));
        assert_eq!(median_ci95(&[]), None);
        // n = 9 uses (x₂, x₈): one failure stays outside, two reach the upper bound.
        let mut failing = v(9);
        failing[8] = f64::INFINITY;
        assert_eq!(median_ci95(&failing), Some((2.0, 8.0)));
        failing[7] = f64::INFINITY;
        assert_eq!(median_ci95(&failing).map(|c| c.1), Some(f64::INFINITY));
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.95), 95.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 100.0);
        assert_eq!(quantile(&[3.0], 0.5), 3.0);
        assert_eq!(quantile_of(&[3.0, f64::NAN, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile_of(&[], 0.5), None);
    }

    #[test]
    fn a_missing_value_counts_as_a_failure() {
        assert_eq!(median_with_failures(&[Some(1.0), None, Some(3.0)]), Some(3.0));
        assert_eq!(median_with_failures(&[Some(1.0), None]), None);
        assert_eq!(median_with_failures(&[Some(1.0), Some(2.0)]), Some(1.5));
        assert_eq!(median_with_failures(&[]), None);
    }

    #[test]
    fn mean_and_sample_std() {
        assert_eq!(mean(&[1.0, 2.0, 3.0]), 2.0);
        assert!((std_dev(&[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-15);
        assert_eq!(std_dev(&[5.0]), 0.0);
    }
}
