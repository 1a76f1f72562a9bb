//! The registry: every domain Cursus knows, one line each, above the domains it names. A
//! [`DomainKind`] names a domain in files, on the wire and in cache namespaces; its serialised
//! form (`block-dude`, …) and [`Domain::name`] (`blockdude`, …) are both fixed for compatibility
//! with existing caches and results. Adding a domain is one new folder under `domain/` and one
//! line below (`docs/adding-a-domain.md`).

use serde::{Deserialize, Serialize};

use crate::domain::Domain;
use crate::settings::DomainFit;

/// Declares [`DomainKind`] from the registry list below: the enum, [`DomainKind::ALL`] and
/// [`DomainKind::domain`] all come from the one line of each domain.
macro_rules! registry {
    ($($(#[$doc:meta])* $variant:ident => $domain:expr,)*) => {
        /// A registered domain (the registry below lists them).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum DomainKind {
            $($(#[$doc])* $variant,)*
        }

        impl DomainKind {
            /// Every domain, in registry order.
            pub const ALL: &'static [DomainKind] = &[$(DomainKind::$variant,)*];

            /// The domain itself.
            pub fn domain(self) -> &'static dyn Domain {
                match self {
                    $(DomainKind::$variant => &$domain,)*
                }
            }
        }
    };
}

// The registry: every domain Cursus knows, one line each.
registry! {
    /// Block Dude (design.md §9.1), SARSA(λ) over tile-coded features.
    BlockDude => crate::domain::blockdude::BlockDudeDomain,
    /// KeyCorridor (design.md §9.2), tabular Q-learning.
    KeyCorridor => crate::domain::keycorridor::KeyCorridorDomain,
    /// Scores from a formula or a table, no RL (design.md §9.3).
    Synthetic => crate::domain::synthetic::SyntheticDomain,
    /// A walk along a line, tabular Q-learning with two actions (docs/adding-a-domain.md).
    Chain => crate::domain::chain::ChainDomain,
    /// The user's own domain, evaluated by the user's workers (docs/external-tasks.md).
    External => crate::domain::external::ExternalDomain { is_built_in: is_registered },
}

impl DomainKind {
    /// The name used on the command line, in files, in digests and on the wire.
    pub fn name(self) -> &'static str {
        self.domain().name()
    }

    /// Every domain's name, in registry order.
    pub fn names() -> Vec<&'static str> {
        Self::ALL.iter().map(|kind| kind.name()).collect()
    }

    /// Parses a name written by [`DomainKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|kind| kind.name() == name)
    }
}

/// What a registered domain's settings must fit
/// ([`crate::settings::EvaluationSettings::validate`],
/// [`crate::settings::EvaluationSettings::default_for`]): the registry is looked up here, by the
/// caller's kind, not by the settings.
impl From<DomainKind> for DomainFit {
    fn from(kind: DomainKind) -> Self {
        kind.domain().into()
    }
}

/// Whether `name` is a registered domain's: a user's external domain may not take it.
fn is_registered(name: &str) -> bool {
    DomainKind::from_name(name).is_some()
}
