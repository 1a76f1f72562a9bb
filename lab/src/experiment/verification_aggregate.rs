//! The verified test scores over seeds (design.md §8, "Verified test scores"): the
//! achievable-gain table. A series is a compared generator's answer at the fixed budget, a
//! selection rule's answer or a reference curriculum; its **share of the achievable gain** is
//! Σ_s (V(answer) − V(empty)) / Σ_s (V(B) − V(empty)) with a paired 95 % bootstrap interval
//! resampling seeds, and its gap V(B) − V(answer) splits into the train/test mismatch V(B) − V(T)
//! and the noise V(T) − V(answer). With K ≥ 2 there are also each row's held-out share and the
//! re-tests' noise components ([`super::reference_noise`]).

use serde::Serialize;

use super::config::VerifySettings;
use super::paired_statistics::{bootstrap_interval, bootstrap_ratio_interval};
use super::reference_noise::{held_out_gain, noise_components, NoiseComponents};
use super::seed_report::SeedReport;
use super::seed_verification::SeedVerification;
use super::statistics::MeanStd;
use cursus_search::Generator;

/// A series of the achievable-gain table: a compared generator or a reference curriculum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Series<'a> {
    /// A compared generator's answer at the fixed budget.
    Generator(&'a str),
    /// The train phase's best over the whole tree (where every generator ends).
    EstimatedBest,
    /// T: the candidate of highest verified training score (a noise-free search's pick).
    BestTrain,
    /// The first test phase's best (the in-seed reference).
    FirstTestBest,
}

impl Series<'_> {
    /// Its name in the outputs.
    pub fn name(&self) -> String {
        match self {
            Series::Generator(name) => name.to_string(),
            Series::EstimatedBest => "(train phase's best over the whole tree)".into(),
            Series::BestTrain => "(T: best verified training score)".into(),
            Series::FirstTestBest => "(first test phase's best)".into(),
        }
    }

    /// Its candidate in one seed.
    pub fn candidate(&self, verification: &SeedVerification) -> Option<usize> {
        match self {
            Series::Generator(name) => verification.answer(name),
            Series::EstimatedBest => Some(verification.estimated_best),
            Series::BestTrain => Some(verification.best_train),
            Series::FirstTestBest => Some(verification.first_test_best),
        }
    }
}

/// One seed's numbers of one series: V(answer), V(empty), V(B), V(T).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedGain {
    /// The run seed.
    pub seed: u64,
    /// The answer's index into [`SeedVerification::candidates`].
    pub candidate: usize,
    /// V(answer).
    pub answer: f64,
    /// V(empty).
    pub empty: f64,
    /// V(B), the verified best.
    pub best: f64,
    /// V(T), T the candidate of highest verified training score.
    pub best_train: f64,
    /// H, the held-out achievable gain ([`held_out_gain`]; absent for K < 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_gain: Option<f64>,
}

/// The gap to the verified best and its two parts (design.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GapSplit {
    /// V(B) − V(answer).
    pub gap: f64,
    /// V(B) − V(T): the train/test mismatch.
    pub mismatch: f64,
    /// V(T) − V(answer): the noise.
    pub noise: f64,
}

impl SeedGain {
    /// The gap and its split (gap = mismatch + noise).
    pub fn split(&self) -> GapSplit {
        GapSplit {
            gap: self.best - self.answer,
            mismatch: self.best - self.best_train,
            noise: self.best_train - self.answer,
        }
    }
}

/// Σ_s (V(answer) − V(empty)) / Σ_s (V(B) − V(empty)); NaN when the denominator is 0 or there
/// are no seeds.
pub fn share_of_gain(seeds: &[SeedGain]) -> f64 {
    let gained: Vec<f64> = seeds.iter().map(|s| s.answer - s.empty).collect();
    let achievable: Vec<f64> = seeds.iter().map(|s| s.best - s.empty).collect();
    ratio_of_sums(&gained, &achievable)
}

/// Σ gained / Σ achievable; NaN when the denominator is 0 (or there are no values).
fn ratio_of_sums(gained: &[f64], achievable: &[f64]) -> f64 {
    let achievable: f64 = achievable.iter().sum();
    if achievable == 0.0 {
        f64::NAN
    } else {
        gained.iter().sum::<f64>() / achievable
    }
}

/// A share (ratio of sums over seeds) with its paired bootstrap interval; all NaN without seeds.
fn share_interval(gained: &[f64], achievable: &[f64]) -> Interval {
    let (low, high) = if gained.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        bootstrap_ratio_interval(gained, achievable)
    };
    Interval {
        value: ratio_of_sums(gained, achievable),
        low,
        high,
    }
}

/// A mean with its 95 % bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The estimate.
    pub value: f64,
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

fn mean_interval(values: &[f64]) -> Interval {
    if values.is_empty() {
        return Interval {
            value: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
        };
    }
    let (low, high) = bootstrap_interval(values);
    Interval {
        value: values.iter().sum::<f64>() / values.len() as f64,
        low,
        high,
    }
}

/// One row of the achievable-gain table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainRow {
    /// The series' name.
    pub series: String,
    /// Share of the achievable gain, with its paired bootstrap interval over seeds.
    pub share: Interval,
    /// Seeds with a value.
    pub seeds: usize,
    /// V(answer) over seeds.
    pub verified_test: MeanStd,
    /// Mean gap V(B) − V(answer), bootstrap interval.
    pub gap: Interval,
    /// Mean train/test mismatch V(B) − V(T).
    pub mismatch: Interval,
    /// Mean noise V(T) − V(answer).
    pub noise: Interval,
    /// The held-out share Σ_s (V(answer) − V(empty)) / Σ_s H, paired bootstrap interval (design.md
    /// §8; absent for K < 2). It errs high where [`GainRow::share`] errs low.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_share: Option<Interval>,
    /// Per seed.
    pub per_seed: Vec<SeedGain>,
}

/// The aggregate of the verified test scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerificationAggregate {
    /// K.
    pub verify_seeds: u32,
    /// M.
    pub verify_candidates: usize,
    /// V(B) over seeds.
    pub best: MeanStd,
    /// V(empty) over seeds.
    pub empty: MeanStd,
    /// V(T) over seeds.
    pub best_train: MeanStd,
    /// The first test phase's score of its own best (the in-seed reference of figure 6.4).
    pub first_test_best_in_seed: MeanStd,
    /// Candidates per seed.
    pub candidates: MeanStd,
    /// The verified best's rank by the first test phase, over seeds (mean, and the largest).
    pub best_first_test_rank: MeanStd,
    /// The largest such rank.
    pub best_first_test_rank_max: usize,
    /// Seeds where the verified best is not in the top M of the first test phase (it came from
    /// the top M by search score or was an answer).
    pub best_outside_top_test: usize,
    /// H, the held-out achievable gain, over seeds (absent for K < 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_gain: Option<MeanStd>,
    /// The re-tests' noise components and the detectable difference (absent for K < 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseComponents>,
    /// Per compared generator, then the reference series.
    pub rows: Vec<GainRow>,
}

fn gain_row(reports: &[SeedReport], series: Series<'_>) -> GainRow {
    let per_seed: Vec<SeedGain> = reports
        .iter()
        .filter_map(|report| {
            let verification = report.verification.as_ref()?;
            let answer = series.candidate(verification)?;
            Some(SeedGain {
                seed: report.seed,
                candidate: answer,
                answer: verification.test(answer),
                empty: verification.test(verification.empty),
                best: verification.test(verification.best),
                best_train: verification.test(verification.best_train),
                held_out_gain: held_out_gain(verification),
            })
        })
        .collect();
    let gained: Vec<f64> = per_seed.iter().map(|s| s.answer - s.empty).collect();
    let achievable: Vec<f64> = per_seed.iter().map(|s| s.best - s.empty).collect();
    let splits: Vec<GapSplit> = per_seed.iter().map(SeedGain::split).collect();
    let held_out: Option<Vec<f64>> = per_seed.iter().map(|s| s.held_out_gain).collect();
    let held_out_share = held_out
        .filter(|held_out| !held_out.is_empty())
        .map(|held_out| share_interval(&gained, &held_out));
    GainRow {
        series: series.name(),
        share: share_interval(&gained, &achievable),
        seeds: per_seed.len(),
        verified_test: MeanStd::of(per_seed.iter().map(|s| s.answer)),
        gap: mean_interval(&splits.iter().map(|s| s.gap).collect::<Vec<_>>()),
        mismatch: mean_interval(&splits.iter().map(|s| s.mismatch).collect::<Vec<_>>()),
        noise: mean_interval(&splits.iter().map(|s| s.noise).collect::<Vec<_>>()),
        held_out_share,
        per_seed,
    }
}

/// The aggregate over seeds, if the experiment verified (every seed report has a verification).
pub fn aggregate_verification(
    reports: &[SeedReport],
    compared: &[Generator],
    verify: Option<VerifySettings>,
) -> Option<VerificationAggregate> {
    let verify = verify?;
    let verifications: Vec<&SeedVerification> = reports
        .iter()
        .filter_map(|report| report.verification.as_ref())
        .collect();
    if verifications.is_empty() {
        return None;
    }
    let mut names: Vec<String> = compared.iter().map(ToString::to_string).collect();
    // The selection rules' answers (`--rules`), in the order their seeds list them.
    for verification in &verifications {
        for answer in &verification.answers {
            if !names.contains(&answer.generator) {
                names.push(answer.generator.clone());
            }
        }
    }
    let mut series: Vec<Series<'_>> = names.iter().map(|name| Series::Generator(name)).collect();
    series.extend([
        Series::EstimatedBest,
        Series::BestTrain,
        Series::FirstTestBest,
    ]);
    let of = |pick: &dyn Fn(&SeedVerification) -> f64| {
        MeanStd::of(verifications.iter().map(|verification| pick(verification)))
    };
    Some(VerificationAggregate {
        verify_seeds: verify.seeds,
        verify_candidates: verify.candidates,
        best: of(&|v| v.test(v.best)),
        empty: of(&|v| v.test(v.empty)),
        best_train: of(&|v| v.test(v.best_train)),
        first_test_best_in_seed: of(&|v| v.candidates[v.first_test_best].first_test_score),
        candidates: of(&|v| v.candidates.len() as f64),
        best_first_test_rank: of(&|v| v.best_first_test_rank as f64),
        best_first_test_rank_max: verifications
            .iter()
            .map(|v| v.best_first_test_rank)
            .max()
            .unwrap_or(0),
        best_outside_top_test: verifications
            .iter()
            .filter(|v| v.best_first_test_rank > verify.candidates)
            .count(),
        held_out_gain: verifications
            .iter()
            .map(|v| held_out_gain(v))
            .collect::<Option<Vec<f64>>>()
            .map(MeanStd::of),
        noise: noise_components(&verifications),
        rows: series
            .into_iter()
            .map(|series| gain_row(reports, series))
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gain(seed: u64, answer: f64, empty: f64, best: f64, best_train: f64) -> SeedGain {
        SeedGain {
            seed,
            candidate: 0,
            answer,
            empty,
            best,
            best_train,
            held_out_gain: None,
        }
    }

    #[test]
    fn the_share_is_a_ratio_of_sums_and_the_gap_splits_into_mismatch_and_noise() {
        // Seed 1: gained 6 of 10; seed 2: gained 1 of 4 → (6 + 1) / (10 + 4) = 0.5, not the mean
        // of the per-seed shares (0.425).
        let seeds = [
            gain(1, 106.0, 100.0, 110.0, 108.0),
            gain(2, 51.0, 50.0, 54.0, 54.0),
        ];
        assert_eq!(share_of_gain(&seeds), 0.5);
        let split = seeds[0].split();
        assert_eq!(
            (split.gap, split.mismatch, split.noise),
            (4.0, 2.0, 2.0),
            "gap 110 − 106 = mismatch (110 − 108) + noise (108 − 106)"
        );
        // T is the best: no mismatch, the whole gap is noise.
        assert_eq!(seeds[1].split().mismatch, 0.0);
        assert_eq!(seeds[1].split().noise, 3.0);
        // The answer may beat T: negative noise, the split still adds up.
        let beaten = gain(3, 9.0, 0.0, 10.0, 7.0).split();
        assert_eq!(
            (beaten.gap, beaten.mismatch, beaten.noise),
            (1.0, 3.0, -2.0)
        );
        // No achievable gain at all: undefined, not a division by 0.
        assert!(share_of_gain(&[gain(4, 5.0, 5.0, 5.0, 5.0)]).is_nan());
        assert!(share_of_gain(&[]).is_nan());
    }
}
