//! Means, standard errors, medians and spreads.

use serde::Serialize;

/// The mean and the standard error of the mean (sample standard deviation / sqrt n; `None`
/// with fewer than two values).
pub fn mean_sem(values: &[f64]) -> (f64, Option<f64>) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, None);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, None);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, Some((var / n as f64).sqrt()))
}

/// A timing over repeats: the median, the spread (min, max, interquartile range) and every
/// repeat's value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
    pub q1: f64,
    pub q3: f64,
    pub repeats: Vec<f64>,
}

impl Spread {
    /// The spread of `values` (at least one).
    pub fn of(values: &[f64]) -> Spread {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Spread {
            median: quantile(&v, 0.5),
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
            q1: quantile(&v, 0.25),
            q3: quantile(&v, 0.75),
            repeats: values.to_vec(),
        }
    }
}

/// Linear-interpolation quantile of sorted `v`.
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// How many standard errors apart two means are: `(a - b) / sqrt(se_a^2 + se_b^2)`; 0 when
/// both the difference and the errors are 0, `None` when undefined.
pub fn z_difference(a: f64, se_a: Option<f64>, b: f64, se_b: f64) -> Option<f64> {
    in_errors(a - b, (se_a?.powi(2) + se_b.powi(2)).sqrt())
}

/// `diff` in units of `se`: 0 when both are 0, `None` when only `se` is.
fn in_errors(diff: f64, se: f64) -> Option<f64> {
    if se > 0.0 {
        Some(diff / se)
    } else if diff == 0.0 {
        Some(0.0)
    } else {
        None
    }
}

/// A sample's mean, standard error of the mean and size.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub mean: f64,
    pub sem: f64,
    pub n: usize,
}

/// Student's two-sample t with pooled variance: `(a - b) / (s_p sqrt(1/n_a + 1/n_b))`, where
/// `s_p^2` pools both samples' variances (`sem^2 n`) by their degrees of freedom. The right
/// test when both samples are expected to come from one distribution, and the one that
/// stays usable when a sample has two values, whose own variance rests on one degree of
/// freedom. 0 when the difference and the spread are both 0, `None` when undefined.
pub fn pooled_t(a: Sample, b: Sample) -> Option<f64> {
    let df = (a.n + b.n).checked_sub(2).filter(|&df| df > 0)? as f64;
    let ss = |s: Sample| s.sem.powi(2) * s.n as f64 * s.n.saturating_sub(1) as f64;
    let pooled = (ss(a) + ss(b)) / df;
    in_errors(
        a.mean - b.mean,
        (pooled * (1.0 / a.n as f64 + 1.0 / b.n as f64)).sqrt(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_sem_and_quantiles() {
        let (m, s) = mean_sem(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((s.unwrap() - (1.6666666666666667f64 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_sem(&[3.0]).1, None);
        let s = Spread::of(&[5.0, 1.0, 3.0]);
        assert_eq!(
            (s.median, s.min, s.max, s.q1, s.q3),
            (3.0, 1.0, 5.0, 2.0, 4.0)
        );
        assert_eq!(z_difference(0.5, Some(0.03), 0.5, 0.04), Some(0.0));
        assert_eq!(
            z_difference(0.6, Some(0.03), 0.5, 0.04).map(|z| (z * 100.0).round()),
            Some(200.0)
        );
        assert_eq!(z_difference(0.0, Some(0.0), 0.0, 0.0), Some(0.0));
        assert_eq!(z_difference(0.1, Some(0.0), 0.0, 0.0), None);

        // 0.8 ± 0.2 (n = 2) against 0.5 ± 0.1 (n = 10): variances 0.08 and 0.1, pooled
        // (1 · 0.08 + 9 · 0.1) / 10 = 0.098, so t = 0.3 / sqrt(0.098 · (1/2 + 1/10)) = 1.2372
        let s = |mean, sem, n| Sample { mean, sem, n };
        let t = pooled_t(s(0.8, 0.2, 2), s(0.5, 0.1, 10)).unwrap();
        assert!((t - 1.2372).abs() < 1e-4, "{t}");
        assert_eq!(pooled_t(s(0.8, 0.2, 1), s(0.5, 0.1, 1)), None);
        assert_eq!(pooled_t(s(0.5, 0.0, 2), s(0.5, 0.0, 2)), Some(0.0));
        assert_eq!(pooled_t(s(0.6, 0.0, 2), s(0.5, 0.0, 2)), None);
    }
}
