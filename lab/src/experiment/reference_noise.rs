//! The held-out reference and the noise floor of the verified test scores (design.md §8,
//! "Held-out reference and the noise floor"; `cursus experiment --verify-seeds K` with K ≥ 2).
//!
//! The verified best V(B) is the maximum of the candidates' noisy means, so it errs high. Two
//! figures say by how much and what the experiment can tell:
//! - [`held_out_gain`]: per seed, H = (1/K) Σⱼ (x(B₋ⱼ, j) − x(empty, j)), B₋ⱼ the candidate of
//!   highest mean over the other K − 1 re-tests, scored by re-test j alone. The share against H
//!   errs high, the share against V(B) errs low.
//! - [`NoiseComponents`]: the re-test noise σ_e (the two-way residual of x(c, j) = μ(c) + ρ(j) +
//!   e(c, j) within each seed, pooled over the non-empty candidates of every seed), the true spread
//!   of the candidates σ_c, the smallest true difference a paired comparison over the seeds
//!   detects with 80 % power at the 5 % level, (1.96 + 0.84)·√(2/K)·σ_e/√n, and the K at which
//!   that equals σ_c.

use serde::Serialize;

use super::seed_verification::SeedVerification;

/// z(0.975) + z(0.80): a two-sided 5 % test with 80 % power.
pub const POWER_Z: f64 = 1.96 + 0.84;

/// The held-out achievable gain H of one seed (see the module header); `None` for K < 2.
pub fn held_out_gain(verification: &SeedVerification) -> Option<f64> {
    let k = verification.seeds as usize;
    if k < 2 {
        return None;
    }
    let candidates = &verification.candidates;
    let empty = &candidates[verification.empty].test_scores;
    let mut total = 0.0;
    for (held_out, empty_score) in empty.iter().enumerate() {
        let others = |scores: &[f64]| -> f64 {
            (0..k)
                .filter(|&j| j != held_out)
                .map(|j| scores[j])
                .sum::<f64>()
        };
        // Ties to the first candidate, as for B.
        let mut best = 0;
        for index in 1..candidates.len() {
            if others(&candidates[index].test_scores) > others(&candidates[best].test_scores) {
                best = index;
            }
        }
        total += candidates[best].test_scores[held_out] - empty_score;
    }
    Some(total / k as f64)
}

/// The noise components of the re-tests, pooled over seeds (see the module header).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NoiseComponents {
    /// K.
    pub verify_seeds: u32,
    /// Seeds pooled.
    pub seeds: usize,
    /// σ_e: the standard deviation of one re-test around its candidate's and round's effects.
    pub retest_sd: f64,
    /// σ_c: the standard deviation of the non-empty candidates' true test scores within a seed
    /// (0 when the method-of-moments variance is negative).
    pub candidate_sd: f64,
    /// (1.96 + 0.84)·√(2/K)·σ_e/√n: the smallest true mean difference between two answers that
    /// the paired comparison over the n seeds detects with 80 % power at the 5 % level.
    pub detectable_difference: f64,
    /// 2·(2.8·σ_e/σ_c)²/n: the K at which the detectable difference equals σ_c (infinite when
    /// σ_c = 0).
    pub seeds_for_candidate_sd: f64,
}

/// The noise components over `verifications` (every seed's K must be the same); `None` for K < 2,
/// without seeds, or without two non-empty candidates in some seed.
pub fn noise_components(verifications: &[&SeedVerification]) -> Option<NoiseComponents> {
    let first = verifications.first()?;
    let k = first.seeds as usize;
    if k < 2 || verifications.iter().any(|v| v.seeds as usize != k) {
        return None;
    }
    let mut residual_squares = 0.0;
    let mut residual_freedom = 0usize;
    let mut spread_of_means = Vec::with_capacity(verifications.len());
    for verification in verifications {
        let scores: Vec<&[f64]> = verification
            .candidates
            .iter()
            .enumerate()
            .filter(|(index, _)| *index != verification.empty)
            .map(|(_, candidate)| candidate.test_scores.as_slice())
            .collect();
        let n = scores.len();
        if n < 2 {
            return None;
        }
        let candidate_means: Vec<f64> = scores
            .iter()
            .map(|row| row.iter().sum::<f64>() / k as f64)
            .collect();
        let round_means: Vec<f64> = (0..k)
            .map(|j| scores.iter().map(|row| row[j]).sum::<f64>() / n as f64)
            .collect();
        let grand = candidate_means.iter().sum::<f64>() / n as f64;
        for (row, candidate_mean) in scores.iter().zip(&candidate_means) {
            for (x, round_mean) in row.iter().zip(&round_means) {
                residual_squares += (x - candidate_mean - round_mean + grand).powi(2);
            }
        }
        residual_freedom += (n - 1) * (k - 1);
        let variance = candidate_means
            .iter()
            .map(|mean| (mean - grand).powi(2))
            .sum::<f64>()
            / (n - 1) as f64;
        spread_of_means.push(variance);
    }
    let retest_variance = residual_squares / residual_freedom as f64;
    let candidate_variance = spread_of_means.iter().sum::<f64>() / spread_of_means.len() as f64
        - retest_variance / k as f64;
    let candidate_sd = candidate_variance.max(0.0).sqrt();
    let retest_sd = retest_variance.sqrt();
    let seeds = verifications.len();
    let detectable_difference =
        POWER_Z * (2.0 / k as f64).sqrt() * retest_sd / (seeds as f64).sqrt();
    let seeds_for_candidate_sd = if candidate_sd > 0.0 {
        2.0 * (POWER_Z * retest_sd / candidate_sd).powi(2) / seeds as f64
    } else {
        f64::INFINITY
    };
    Some(NoiseComponents {
        verify_seeds: k as u32,
        seeds,
        retest_sd,
        candidate_sd,
        detectable_difference,
        seeds_for_candidate_sd,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::seed_verification::VerifiedCandidate;

    fn candidate(test_scores: &[f64]) -> VerifiedCandidate {
        VerifiedCandidate {
            curriculum: Vec::new(),
            roles: Vec::new(),
            search_score: 0.0,
            first_test_score: 0.0,
            test_scores: test_scores.to_vec(),
            train_scores: vec![0.0; test_scores.len()],
            verified_test: test_scores.iter().sum::<f64>() / test_scores.len() as f64,
            verified_train: 0.0,
        }
    }

    fn seed(rows: &[&[f64]]) -> SeedVerification {
        SeedVerification {
            seeds: rows[0].len() as u32,
            candidates: rows.iter().map(|row| candidate(row)).collect(),
            answers: Vec::new(),
            best: 0,
            best_train: 0,
            empty: 0,
            estimated_best: 0,
            first_test_best: 0,
            best_first_test_rank: 1,
            rules: Vec::new(),
            computed: 0,
            from_store: 0,
            seconds: 0.0,
        }
    }

    #[test]
    fn the_held_out_best_is_chosen_on_the_other_re_tests_and_scored_on_the_held_out_one() {
        // Candidate 0 is the empty curriculum (0 everywhere). Candidate 1 is lucky on re-test 1
        // only, candidate 2 steady. In-sample B = 1 (mean 20 > 12); held out:
        // j = 1: others = re-tests 2, 3 → 1: 0 + 0, 2: 12 + 12 → B = 2, scored 12;
        // j = 2: others = 1, 3 → 1: 60, 2: 24 → B = 1, scored 0;
        // j = 3: the same → B = 1, scored 0. H = (12 + 0 + 0) / 3 = 4, V(B) − V(empty) = 20.
        let verification = seed(&[&[0.0, 0.0, 0.0], &[60.0, 0.0, 0.0], &[12.0, 12.0, 12.0]]);
        assert_eq!(held_out_gain(&verification), Some(4.0));
        // K = 1 has nothing to hold out.
        assert_eq!(held_out_gain(&seed(&[&[0.0], &[1.0]])), None);
    }

    #[test]
    fn noise_components_separate_round_effects_candidate_spread_and_re_test_noise() {
        // μ = 0, 10, 20 for the three non-empty candidates, ρ = (0, 100) shared by every candidate
        // (common random numbers), e = ±1 alternating so that each row and column sums to 0.
        let rows: [&[f64]; 4] = [
            &[-500.0, -500.0],
            &[1.0, 99.0],
            &[9.0, 111.0],
            &[20.0, 120.0],
        ];
        let verification = seed(&rows);
        let noise = noise_components(&[&verification]).expect("K = 2");
        // Residuals of the non-empty rows: row means 50, 60, 70; round means 10, 110; grand 60:
        // (1 − 50 − 10 + 60) = 1, (99 − 50 − 110 + 60) = −1, (9 − 60 − 10 + 60) = −1, 1, 0, 0.
        // σ_e² = 4 / ((3 − 1)(2 − 1)) = 2.
        assert!((noise.retest_sd - 2f64.sqrt()).abs() < 1e-12);
        // Variance of the means 50, 60, 70 = 100; minus σ_e²/K = 1 → σ_c² = 99.
        assert!((noise.candidate_sd - 99f64.sqrt()).abs() < 1e-12);
        let expected = POWER_Z * (2.0f64 / 2.0).sqrt() * 2f64.sqrt() / 1.0;
        assert!((noise.detectable_difference - expected).abs() < 1e-12);
        assert!((noise.seeds_for_candidate_sd - 2.0 * POWER_Z.powi(2) * 2.0 / 99.0).abs() < 1e-12);
        // Pure noise: the candidates' means differ less than the noise explains → σ_c = 0.
        let flat = seed(&[&[0.0, 0.0], &[5.0, -5.0], &[-5.0, 5.0], &[5.0, -5.0]]);
        let noise = noise_components(&[&flat]).expect("K = 2");
        assert_eq!(noise.candidate_sd, 0.0);
        assert!(noise.seeds_for_candidate_sd.is_infinite());
        // K = 1: no residual to measure.
        assert!(noise_components(&[&seed(&[&[0.0], &[1.0], &[2.0]])]).is_none());
    }
}
