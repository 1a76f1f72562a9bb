//! Paired comparisons over run seeds: is a difference between two generators real or noise?
//!
//! All generators of one run seed replay one shared tree (design.md §8), so their results are paired by
//! seed. For a pair (A, B) and a per-seed quantity x, the differences d_s = x_A(s) − x_B(s) are
//! summarised by their mean and a 95 % percentile bootstrap confidence interval of that mean:
//! [`BOOTSTRAP_RESAMPLES`] resamples of the seeds with replacement, drawn from the project's
//! generator (`common/src/rng.rs`) seeded with [`BOOTSTRAP_SEED`], so a report is reproducible
//! byte for byte. "A is higher" is claimed only when the interval lies above 0 (below 0: B is
//! higher); an interval containing 0 is "no detectable difference". Identical series (d_s = 0 for
//! every seed) are reported as such. With fewer than [`MIN_PAIRED_SEEDS`] seeds no claim is made
//! (a bootstrap of 2–4 values cannot reach 95 % coverage).

use cursus_common::rng::Rng;
use serde::Serialize;

/// Bootstrap resamples per interval.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;
/// Seed of every bootstrap ("cursus-b").
pub const BOOTSTRAP_SEED: u64 = 0x6375_7273_7573_2d62;
/// Fewest paired seeds for which a difference is called.
pub const MIN_PAIRED_SEEDS: usize = 5;
/// Confidence level of the intervals.
pub const CONFIDENCE: f64 = 0.95;

/// What a paired comparison concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The interval lies above 0: the first is higher.
    FirstHigher,
    /// The interval lies below 0: the second is higher.
    SecondHigher,
    /// Every seed gives the same value for both: a tie, not a ranking.
    Identical,
    /// The interval contains 0.
    NoDetectableDifference,
    /// Fewer than [`MIN_PAIRED_SEEDS`] paired seeds.
    TooFewSeeds,
}

impl Verdict {
    /// A short phrase for tables.
    pub fn phrase(self) -> &'static str {
        match self {
            Verdict::FirstHigher => "first higher",
            Verdict::SecondHigher => "second higher",
            Verdict::Identical => "identical on every seed",
            Verdict::NoDetectableDifference => "no detectable difference",
            Verdict::TooFewSeeds => "too few seeds to tell",
        }
    }
}

/// The mean paired difference with its bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairedDifference {
    /// Mean of d_s (NaN without pairs).
    pub mean: f64,
    /// Lower end of the 95 % interval.
    pub low: f64,
    /// Upper end.
    pub high: f64,
    /// Seeds where both values exist.
    pub seeds: usize,
    /// The conclusion.
    pub verdict: Verdict,
}

impl PairedDifference {
    /// The verdict a claim may rest on: [`Verdict::TooFewSeeds`] below [`MIN_PAIRED_SEEDS`]
    /// seeds, also for series identical on every seed (two equal seeds say nothing of the next);
    /// the comparison's own verdict otherwise.
    pub fn claim_verdict(&self) -> Verdict {
        if self.seeds < MIN_PAIRED_SEEDS {
            Verdict::TooFewSeeds
        } else {
            self.verdict
        }
    }
}

/// Compares paired per-seed values (`None` = missing in that seed; such seeds are left out).
pub fn compare_paired(first: &[Option<f64>], second: &[Option<f64>]) -> PairedDifference {
    let differences: Vec<f64> = first
        .iter()
        .zip(second)
        .filter_map(|(a, b)| Some((*a)? - (*b)?))
        .collect();
    let seeds = differences.len();
    if seeds == 0 {
        return PairedDifference {
            mean: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
            seeds,
            verdict: Verdict::TooFewSeeds,
        };
    }
    let mean = differences.iter().sum::<f64>() / seeds as f64;
    let (low, high) = bootstrap_interval(&differences);
    let verdict = if differences.iter().all(|&d| d == 0.0) {
        Verdict::Identical
    } else if seeds < MIN_PAIRED_SEEDS {
        Verdict::TooFewSeeds
    } else if low > 0.0 {
        Verdict::FirstHigher
    } else if high < 0.0 {
        Verdict::SecondHigher
    } else {
        Verdict::NoDetectableDifference
    };
    PairedDifference {
        mean,
        low,
        high,
        seeds,
        verdict,
    }
}

/// The 95 % percentile bootstrap interval of the mean of `values` (at least one value).
pub fn bootstrap_interval(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    let mut rng = Rng::new(BOOTSTRAP_SEED);
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| values[rng.below(n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let tail = (1.0 - CONFIDENCE) / 2.0;
    let at = |quantile: f64| {
        let index = (quantile * (BOOTSTRAP_RESAMPLES - 1) as f64).round() as usize;
        means[index.min(BOOTSTRAP_RESAMPLES - 1)]
    };
    (at(tail), at(1.0 - tail))
}

/// The 95 % percentile bootstrap interval of the ratio of sums Σ numerators / Σ denominators,
/// resampling the seeds (a seed's numerator and denominator are drawn together: paired) with the
/// same generator, seed and resample count as [`bootstrap_interval`]. Resamples whose denominator
/// sums to 0 have no ratio and are left out; NaN when none has one. At least one pair.
pub fn bootstrap_ratio_interval(numerators: &[f64], denominators: &[f64]) -> (f64, f64) {
    assert_eq!(numerators.len(), denominators.len(), "paired values");
    let n = numerators.len();
    let mut rng = Rng::new(BOOTSTRAP_SEED);
    let mut ratios: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            let (mut top, mut bottom) = (0.0, 0.0);
            for _ in 0..n {
                let index = rng.below(n);
                top += numerators[index];
                bottom += denominators[index];
            }
            top / bottom
        })
        .filter(|ratio| ratio.is_finite())
        .collect();
    if ratios.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    ratios.sort_by(f64::total_cmp);
    let tail = (1.0 - CONFIDENCE) / 2.0;
    let last = ratios.len() - 1;
    let at = |quantile: f64| ratios[((quantile * last as f64).round() as usize).min(last)];
    (at(tail), at(1.0 - tail))
}

/// Ranks named per-seed series by their mean, highest first, stating ties: series equal on every
/// seed share a rank (competition ranking: 1, 1, 3). Returns (rank, index into `series`) in rank
/// order; within a tie the input order is kept and carries no meaning.
pub fn rank_with_ties(series: &[Vec<Option<f64>>]) -> Vec<(usize, usize)> {
    let mean = |values: &Vec<Option<f64>>| {
        let present: Vec<f64> = values.iter().flatten().copied().collect();
        if present.is_empty() {
            f64::NEG_INFINITY
        } else {
            present.iter().sum::<f64>() / present.len() as f64
        }
    };
    let mut order: Vec<usize> = (0..series.len()).collect();
    order.sort_by(|&a, &b| mean(&series[b]).total_cmp(&mean(&series[a])));
    let mut ranked: Vec<(usize, usize)> = Vec::with_capacity(order.len());
    for (position, &index) in order.iter().enumerate() {
        let rank = match ranked.last() {
            Some(&(rank, previous)) if series[previous] == series[index] => rank,
            _ => position + 1,
        };
        ranked.push((rank, index));
    }
    ranked
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(values: &[f64]) -> Vec<Option<f64>> {
        values.iter().copied().map(Some).collect()
    }

    /// Ten noisy seeds of a plausible score.
    const NOISY: [f64; 10] = [
        13_100.0, 12_850.0, 13_420.0, 12_990.0, 13_260.0, 13_050.0, 12_700.0, 13_380.0, 13_150.0,
        12_920.0,
    ];

    #[test]
    fn identical_series_are_never_called_a_win() {
        let same = compare_paired(&series(&NOISY), &series(&NOISY));
        assert_eq!(same.verdict, Verdict::Identical);
        assert_eq!((same.mean, same.low, same.high), (0.0, 0.0, 0.0));
    }

    #[test]
    fn a_clearly_shifted_series_is_called_and_the_direction_is_right() {
        // B = A − 200 ± 30 on every seed: the mean difference is ≈ 200 and far from 0.
        let jitter = [10.0, -30.0, 25.0, 0.0, -5.0, 30.0, -20.0, 15.0, -10.0, 5.0];
        let shifted: Vec<f64> = NOISY
            .iter()
            .zip(jitter)
            .map(|(a, j)| a - 200.0 + j)
            .collect();
        let result = compare_paired(&series(&NOISY), &series(&shifted));
        assert_eq!(result.verdict, Verdict::FirstHigher);
        assert!(result.low > 150.0 && result.high < 250.0, "{result:?}");
        let reverse = compare_paired(&series(&shifted), &series(&NOISY));
        assert_eq!(reverse.verdict, Verdict::SecondHigher);
    }

    #[test]
    fn noise_around_zero_is_no_detectable_difference() {
        let other: Vec<f64> = NOISY.iter().rev().copied().collect();
        let result = compare_paired(&series(&NOISY), &series(&other));
        assert_eq!(result.verdict, Verdict::NoDetectableDifference);
        assert!(result.low < 0.0 && result.high > 0.0);
    }

    #[test]
    fn few_or_missing_seeds_make_no_claim_and_the_bootstrap_is_reproducible() {
        let result = compare_paired(&series(&[5.0, 6.0, 7.0]), &series(&[1.0, 2.0, 3.0]));
        assert_eq!(result.verdict, Verdict::TooFewSeeds);
        let gaps = compare_paired(&[Some(1.0), None], &[None, Some(2.0)]);
        assert_eq!((gaps.seeds, gaps.verdict), (0, Verdict::TooFewSeeds));
        assert_eq!(bootstrap_interval(&NOISY), bootstrap_interval(&NOISY));
    }

    #[test]
    fn the_ratio_interval_resamples_pairs_and_contains_the_ratio() {
        // Every seed gains half of what it could: every resample's ratio is 0.5.
        let (low, high) = bootstrap_ratio_interval(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]);
        assert_eq!((low, high), (0.5, 0.5));
        let numerators = [5.0, 1.0, 4.0, 2.0, 6.0, 0.0, 3.0];
        let denominators = [6.0, 4.0, 5.0, 4.0, 7.0, 3.0, 5.0];
        let ratio = numerators.iter().sum::<f64>() / denominators.iter().sum::<f64>();
        let (low, high) = bootstrap_ratio_interval(&numerators, &denominators);
        assert!(low < ratio && ratio < high, "{low} {ratio} {high}");
        assert!(bootstrap_ratio_interval(&[1.0], &[0.0]).0.is_nan());
    }

    #[test]
    fn ties_share_a_rank_instead_of_being_broken_by_list_order() {
        let ranked = rank_with_ties(&[
            series(&[1.0, 2.0]),
            series(&[5.0, 6.0]),
            series(&[5.0, 6.0]),
            series(&[3.0, 3.0]),
        ]);
        // Means 1.5, 5.5, 5.5, 3: the two 5.5 series are identical and share rank 1; 3 is third.
        assert_eq!(ranked, vec![(1, 1), (1, 2), (3, 3), (4, 0)]);
    }
}
