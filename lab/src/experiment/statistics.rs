//! Mean ± standard deviation over run seeds. The deviation is the sample standard deviation
//! (divisor n − 1), 0 for a single value; values that are absent (`None`, e.g. a budget too small
//! for the root in one seed) are left out and `count` says how many were used.

use serde::Serialize;

/// Mean, sample standard deviation and count of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Arithmetic mean (NaN, written as null, when `count` is 0).
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 when `count` ≤ 1.
    pub std: f64,
    /// How many values.
    pub count: usize,
}

impl MeanStd {
    /// Of the present values of `values`.
    pub fn of_present(values: impl IntoIterator<Item = Option<f64>>) -> Self {
        Self::of(values.into_iter().flatten())
    }

    /// Of `values`.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let values: Vec<f64> = values.into_iter().collect();
        let count = values.len();
        if count == 0 {
            return MeanStd {
                mean: f64::NAN,
                std: f64::NAN,
                count,
            };
        }
        let mean = values.iter().sum::<f64>() / count as f64;
        let std = if count == 1 {
            0.0
        } else {
            let squares: f64 = values.iter().map(|value| (value - mean).powi(2)).sum();
            (squares / (count - 1) as f64).sqrt()
        };
        MeanStd { mean, std, count }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_deviation() {
        let stats = MeanStd::of([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(stats.mean, 5.0);
        assert!((stats.std - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!(MeanStd::of([3.0]).std, 0.0);
        let present = MeanStd::of_present([Some(1.0), None, Some(3.0)]);
        assert_eq!((present.mean, present.count), (2.0, 2));
        assert!(MeanStd::of([]).mean.is_nan());
    }
}
