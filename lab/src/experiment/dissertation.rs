//! The dissertation's numbers set beside ours (design.md §8): Table 6.1, evaluations until the
//! estimated best was found, mean over 50 runs.

use cursus_common::registry::DomainKind;

/// One row of the dissertation's Table 6.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DissertationRow {
    /// The generator's name.
    pub generator: &'static str,
    /// Mean evaluations until the estimated best.
    pub count: f64,
    /// As a percentage of the tree.
    pub percent: f64,
    /// The tree's size.
    pub tree_size: usize,
}

/// Table 6.1 of the domain (Block Dude, Mini Grid = KeyCorridor); empty for the synthetic domain.
pub fn table_6_1(domain: DomainKind) -> &'static [DissertationRow] {
    const fn row(
        generator: &'static str,
        count: f64,
        percent: f64,
        tree_size: usize,
    ) -> DissertationRow {
        DissertationRow {
            generator,
            count,
            percent,
            tree_size,
        }
    }
    const BLOCK_DUDE: [DissertationRow; 3] = [
        row("SourceTaskUtilityLazyDFS", 387.64, 66.15, 586),
        row("RegretBeamSearch", 360.91, 61.59, 586),
        row("PolicyChangeDFS", 445.33, 75.99, 586),
    ];
    const MINI_GRID: [DissertationRow; 3] = [
        row("SourceTaskUtilityLazyDFS", 39.0, 45.35, 86),
        row("RegretBeamSearch", 39.19, 45.57, 86),
        row("PolicyChangeDFS", 40.58, 47.19, 86),
    ];
    match domain {
        DomainKind::BlockDude => &BLOCK_DUDE,
        DomainKind::KeyCorridor => &MINI_GRID,
        _ => &[],
    }
}

/// The dissertation's row of `generator` in the domain, if it has one.
pub fn dissertation_row(domain: DomainKind, generator: &str) -> Option<DissertationRow> {
    table_6_1(domain)
        .iter()
        .copied()
        .find(|row| row.generator == generator)
}
