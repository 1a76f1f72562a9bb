//! What the fuzz targets share: the task sets the real code checks messages against.

use std::sync::OnceLock;

use cursus_common::registry::DomainKind;
use cursus_common::task_set::TaskSet;

/// Every domain's shipped task set, parsed once, in the order of [`DomainKind::ALL`].
pub fn shipped() -> &'static [TaskSet] {
    static SHIPPED: OnceLock<Vec<TaskSet>> = OnceLock::new();
    SHIPPED.get_or_init(|| {
        DomainKind::ALL
            .iter()
            .map(|kind| TaskSet::shipped(*kind))
            .collect()
    })
}

/// The shipped task set of `domain`.
pub fn shipped_of(domain: DomainKind) -> &'static TaskSet {
    let index = DomainKind::ALL
        .iter()
        .position(|kind| *kind == domain)
        .expect("every domain is in DomainKind::ALL");
    &shipped()[index]
}
