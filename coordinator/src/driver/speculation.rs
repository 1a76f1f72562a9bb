//! How much extra compute a search may spend on speculation (design.md §6): evaluating nodes the
//! traversal is likely to ask for next on workers that would otherwise be idle. Speculation never
//! changes a result, only how soon it is known and how many steps are trained but not committed
//! (the speculative overhead).
//!
//! - `off`: only the nodes the search has asked for are evaluated (every node of the current
//!   batch at once), as before speculation existed.
//! - `auto`: in addition, every worker that would otherwise be idle evaluates the next node the
//!   lookahead predicts ([`cursus_search::lookahead`]).
//! - `N`: as `auto`, with at most N speculative evaluations running at once.
//!
//! The optional cap bounds the overhead: no speculative evaluation starts while the steps trained
//! but not committed reach `cap × budget` (evaluations already running finish, so the overhead can
//! pass the cap by what they cost). Without a budget there is no cap.

use std::fmt;
use std::str::FromStr;

/// The `--speculation` setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Speculation {
    /// No speculation.
    #[default]
    Off,
    /// Speculate on every idle worker.
    Auto,
    /// Speculate on idle workers, at most this many at once (≥ 1).
    AtMost(usize),
}

/// The largest N of `--speculation N`.
pub const MAX_SPECULATION: usize = 4096;

impl Speculation {
    /// How many speculative evaluations may start now, with `idle` workers idle and `running`
    /// speculative evaluations already running.
    pub fn allowance(self, idle: usize, running: usize) -> usize {
        match self {
            Speculation::Off => 0,
            Speculation::Auto => idle,
            Speculation::AtMost(limit) => idle.min(limit.saturating_sub(running)),
        }
    }
}

impl fmt::Display for Speculation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Speculation::Off => f.write_str("off"),
            Speculation::Auto => f.write_str("auto"),
            Speculation::AtMost(limit) => write!(f, "{limit}"),
        }
    }
}

/// A `--speculation` value that is not `off`, `auto` or a whole number in 1..=4096.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected off, auto or a whole number of evaluations in 1..={MAX_SPECULATION}, got {0:?}")]
pub struct SpeculationError(pub String);

impl FromStr for Speculation {
    type Err = SpeculationError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "off" => Ok(Speculation::Off),
            "auto" => Ok(Speculation::Auto),
            number => match number.parse::<usize>() {
                Ok(limit) if (1..=MAX_SPECULATION).contains(&limit) => {
                    Ok(Speculation::AtMost(limit))
                }
                _ => Err(SpeculationError(text.to_string())),
            },
        }
    }
}

/// What the driver is told about speculation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeculationPolicy {
    /// How many speculative evaluations may run.
    pub speculation: Speculation,
    /// The overhead cap as a share of the budget (`None`: no cap).
    pub cap: Option<f64>,
}

/// The largest `--speculation-cap`.
pub const MAX_CAP: f64 = 100.0;

/// A `--speculation-cap` that is not a number in 0..=100.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected a share of the budget in 0..={MAX_CAP} (e.g. 0.5), got {0:?}")]
pub struct CapError(pub String);

/// Parses a `--speculation-cap` share.
pub fn parse_cap(text: &str) -> Result<f64, CapError> {
    match text.parse::<f64>() {
        Ok(share) if (0.0..=MAX_CAP).contains(&share) => Ok(share),
        _ => Err(CapError(text.to_string())),
    }
}

impl SpeculationPolicy {
    /// No speculation.
    pub const OFF: SpeculationPolicy = SpeculationPolicy {
        speculation: Speculation::Off,
        cap: None,
    };

    /// Whether the overhead so far still lets a speculative evaluation start under `budget`.
    pub fn below_cap(&self, overhead: u64, budget: Option<u64>) -> bool {
        match (self.cap, budget) {
            (Some(share), Some(budget)) => (overhead as f64) < share * budget as f64,
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_and_print_back() {
        for text in ["off", "auto", "1", "64", "4096"] {
            assert_eq!(text.parse::<Speculation>().unwrap().to_string(), text);
        }
        for bad in ["0", "4097", "-1", "on", ""] {
            assert_eq!(
                bad.parse::<Speculation>(),
                Err(SpeculationError(bad.into()))
            );
        }
        assert_eq!(parse_cap("0.5"), Ok(0.5));
        assert!(parse_cap("101").is_err() && parse_cap("x").is_err() && parse_cap("NaN").is_err());
    }

    #[test]
    fn the_allowance_fills_idle_workers_up_to_the_limit() {
        assert_eq!(Speculation::Off.allowance(8, 0), 0);
        assert_eq!(Speculation::Auto.allowance(8, 3), 8);
        assert_eq!(Speculation::AtMost(4).allowance(8, 3), 1);
        assert_eq!(Speculation::AtMost(4).allowance(2, 0), 2);
        assert_eq!(Speculation::AtMost(4).allowance(8, 5), 0);
    }

    #[test]
    fn the_cap_is_a_share_of_the_budget() {
        let policy = SpeculationPolicy {
            speculation: Speculation::Auto,
            cap: Some(0.5),
        };
        assert!(policy.below_cap(499, Some(1000)));
        assert!(!policy.below_cap(500, Some(1000)));
        assert!(policy.below_cap(u64::MAX, None), "no budget, no cap");
        assert!(SpeculationPolicy::OFF.below_cap(u64::MAX, Some(1)));
    }
}
