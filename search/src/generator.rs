//! A curriculum generator = a heuristic (design.md §4) × a traversal (design.md §5): 25 generators,
//! named HeuristicTraversal, e.g. `SourceTaskUtilityLazyDFS` (the dissertation's pick),
//! `PolicyChangeLazyDFS` (after Narvekar et al. 2017) and `RegretBeamSearch` (after Foglino et al.
//! 2019b). Names are matched exactly (case-sensitive). Serialised as the name.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::heuristic::HeuristicKind;

/// The five traversals of design.md §5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TraversalKind {
    Dfs,
    LazyDfs,
    Bfs,
    BeamSearch,
    AStar,
}

impl TraversalKind {
    /// Every traversal, in the order of design.md §5.
    pub const ALL: [TraversalKind; 5] = [
        TraversalKind::Dfs,
        TraversalKind::LazyDfs,
        TraversalKind::Bfs,
        TraversalKind::BeamSearch,
        TraversalKind::AStar,
    ];

    /// The name used in generator names (`DFS`, `LazyDFS`, `BFS`, `BeamSearch`, `AStar`).
    pub fn name(self) -> &'static str {
        match self {
            TraversalKind::Dfs => "DFS",
            TraversalKind::LazyDfs => "LazyDFS",
            TraversalKind::Bfs => "BFS",
            TraversalKind::BeamSearch => "BeamSearch",
            TraversalKind::AStar => "AStar",
        }
    }
}

impl fmt::Display for TraversalKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// A curriculum generator: which heuristic ranks candidates and which traversal picks them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Generator {
    pub heuristic: HeuristicKind,
    pub traversal: TraversalKind,
}

impl Generator {
    /// All 25 generators: heuristics in design.md §4's order, each with the traversals in §5's order.
    pub fn all() -> Vec<Generator> {
        HeuristicKind::ALL
            .iter()
            .flat_map(|&heuristic| {
                TraversalKind::ALL.iter().map(move |&traversal| Generator {
                    heuristic,
                    traversal,
                })
            })
            .collect()
    }
}

impl fmt::Display for Generator {
    /// `SourceTaskUtilityLazyDFS`: the heuristic's name, then the traversal's (honours width flags).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(&format!(
            "{}{}",
            self.heuristic.name(),
            self.traversal.name()
        ))
    }
}

/// A generator name that is none of the 25.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GeneratorNameError {
    #[error(
        "unknown curriculum generator `{name}`; valid names are: {}",
        valid_names()
    )]
    Unknown { name: String },
}

/// The 25 names, comma-separated, in [`Generator::all`] order.
fn valid_names() -> String {
    Generator::all()
        .iter()
        .map(Generator::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

impl FromStr for Generator {
    type Err = GeneratorNameError;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Generator::all()
            .into_iter()
            .find(|generator| generator.to_string() == name)
            .ok_or_else(|| GeneratorNameError::Unknown {
                name: name.to_string(),
            })
    }
}

impl Serialize for Generator {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Generator {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn there_are_25_distinct_generators() {
        let all = Generator::all();
        assert_eq!(all.len(), 25);
        let names: std::collections::BTreeSet<String> =
            all.iter().map(Generator::to_string).collect();
        assert_eq!(names.len(), 25);
        assert_eq!(all[0].to_string(), "RegretDFS");
        assert_eq!(all[24].to_string(), "CurriculumUtilityAStar");
        assert_eq!(format!("{:<12}|", all[0]), "RegretDFS   |");
    }

    #[test]
    fn names_round_trip() {
        use HeuristicKind::{
            CurriculumUtility, PolicyChange, Regret, RegretChange, SourceTaskUtility,
        };
        use TraversalKind::{AStar, BeamSearch, Bfs, Dfs, LazyDfs};

        for generator in Generator::all() {
            let name = generator.to_string();
            assert_eq!(name.parse::<Generator>(), Ok(generator), "{name}");
        }
        for (name, heuristic, traversal) in [
            ("SourceTaskUtilityLazyDFS", SourceTaskUtility, LazyDfs),
            ("PolicyChangeDFS", PolicyChange, Dfs),
            ("RegretBeamSearch", Regret, BeamSearch),
            ("CurriculumUtilityAStar", CurriculumUtility, AStar),
            ("RegretBFS", Regret, Bfs),
            ("RegretChangeBFS", RegretChange, Bfs),
        ] {
            let generator = Generator {
                heuristic,
                traversal,
            };
            assert_eq!(name.parse(), Ok(generator), "{name}");
        }
    }

    #[test]
    fn unknown_names_list_the_valid_ones() {
        for bad in [
            "",
            "Regret",
            "regretdfs",
            "RegretDFS ",
            "RegretDfs",
            "SourceTaskUtilityA*",
        ] {
            let error = bad.parse::<Generator>().unwrap_err();
            assert_eq!(
                error,
                GeneratorNameError::Unknown {
                    name: bad.to_string()
                }
            );
            let message = error.to_string();
            assert!(message.contains(&format!("`{bad}`")), "{message}");
            for generator in Generator::all() {
                assert!(message.contains(&generator.to_string()), "{message}");
            }
        }
    }

    #[test]
    fn serialises_as_its_name() {
        let generator: Generator = "PolicyChangeLazyDFS".parse().unwrap();
        let json = serde_json::to_string(&generator).unwrap();
        assert_eq!(json, "\"PolicyChangeLazyDFS\"");
        assert_eq!(serde_json::from_str::<Generator>(&json).unwrap(), generator);
        let error = serde_json::from_str::<Generator>("\"Nope\"").unwrap_err();
        assert!(error.to_string().contains("RegretDFS"), "{error}");
    }
}
