//! The checks every registered domain passes (as Farama Minigrid tests every registered
//! environment): its name round-trips through the registry, its defaults are valid, its shipped
//! task file is recognised by it alone and parses, it declares actions exactly when its tasks have
//! environments, every environment passes the environment suite ([`crate::env::conformance`])
//! with the domain's action count, node evaluation from the fresh policy is a pure function of
//! its inputs (a domain only workers evaluate must refuse instead), and the child policies it
//! gives belong to the task set while policies of the other kinds do not
//! ([`check_child_policy`]). The test at the bottom runs it
//! over [`DomainKind::ALL`], so a new domain is checked as soon as it is registered.

use super::policy_check::check_child_policy;
use crate::agent::codec::{decode_policy, encode_policy, Policy};
use crate::curriculum::Curriculum;
use crate::domain::blockdude::learner::BlockDudeLearner;
use crate::domain::blockdude::TileWeights;
use crate::domain::keycorridor::learner::KeyCorridorLearner;
use crate::domain::keycorridor::QTable;
use crate::evaluation::Learner;
use crate::registry::DomainKind;
use crate::task_set::TaskSet;
use crate::task_set_evaluation::evaluate_node;

/// Runs every check on `kind`; panics with a message naming the domain and the failed check.
pub fn check(kind: DomainKind) {
    let domain = kind.domain();
    let name = domain.name();
    assert_eq!(
        DomainKind::from_name(name),
        Some(kind),
        "{name}: the name does not find the domain in the registry"
    );
    let defaults = domain.default_settings();
    if let Err(error) = defaults.validate(domain) {
        panic!("{name}: the default settings are invalid: {error}");
    }
    assert_eq!(
        defaults.agent.kind(),
        domain.agent_kind(),
        "{name}: the default agent is not the domain's agent"
    );
    let recognising: Vec<&str> = DomainKind::ALL
        .iter()
        .filter(|other| other.domain().recognises(domain.shipped_tasks()))
        .map(|other| other.name())
        .collect();
    assert_eq!(
        recognising,
        [name],
        "{name}: the shipped task file must be recognised by this domain alone"
    );
    let task_set = TaskSet::shipped(kind);
    assert!(task_set.source_count() > 0, "{name}: no source tasks");
    let environments = task_set.tasks.check_environments();
    assert_eq!(
        environments.is_empty(),
        domain.action_count() == 0,
        "{name}: a domain declares actions if and only if its tasks have environments"
    );
    for count in environments {
        assert_eq!(
            count,
            domain.action_count(),
            "{name}: an environment has {count} actions, the domain declares {}",
            domain.action_count()
        );
    }
    let one_source = task_set
        .restricted_to(&task_set.source_names[..1])
        .expect("the first source exists");
    assert_eq!(one_source.source_count(), 1, "{name}: restriction");
    let fresh_kind = task_set.tasks.fresh_policy().kind();
    for other in [
        BlockDudeLearner::into_policy(TileWeights::new()),
        KeyCorridorLearner::into_policy(QTable::new()),
        Policy::opaque(Vec::new()),
    ] {
        if other.kind() != fresh_kind {
            assert!(
                check_child_policy(&*task_set.tasks, &encode_policy(&other)).is_err(),
                "{name}: a child policy of another kind than its fresh policy is accepted: {other:?}"
            );
        }
    }
    if !domain.evaluated_in_process() {
        // Only its workers evaluate it: here it must say so, typed, and serve another name.
        let refused = evaluate_node(
            &task_set,
            &defaults,
            &Curriculum::root(),
            &task_set.tasks.fresh_policy(),
            11,
        );
        assert!(
            matches!(
                refused,
                Err(crate::evaluation::EvaluationError::External { .. })
            ),
            "{name}: a domain not evaluated in process must refuse to evaluate: {refused:?}"
        );
        assert!(
            task_set.tasks.served_domain().is_some(),
            "{name}: a domain not evaluated in process must name the domain its workers serve"
        );
        return;
    }

    // Small settings keep the evaluation quick; purity does not depend on their size.
    let mut settings = defaults;
    settings.target_episodes = settings.target_episodes.min(3);
    settings.convergence.max_episodes = settings.convergence.max_episodes.min(20);
    let fresh = task_set.tasks.fresh_policy();
    let decoded = decode_policy(&encode_policy(&fresh))
        .unwrap_or_else(|error| panic!("{name}: the fresh policy does not round-trip: {error}"));
    assert_eq!(
        decoded, fresh,
        "{name}: the fresh policy does not round-trip"
    );
    let root = Curriculum::root();
    let evaluate = |node: &Curriculum, parent| {
        evaluate_node(&task_set, &settings, node, parent, 11)
            .unwrap_or_else(|error| panic!("{name}: evaluating {node} failed: {error}"))
    };
    let root_result = evaluate(&root, &fresh);
    assert_eq!(
        root_result.result.source_steps, 0,
        "{name}: the root trains on no source"
    );
    assert_eq!(
        root_result,
        evaluate(&root, &fresh),
        "{name}: the root's evaluation is not a pure function of its inputs"
    );
    assert!(
        root_result.result.score.is_finite(),
        "{name}: the root's score is not finite"
    );
    let belongs = |node: &Curriculum, policy: &Policy| {
        if let Err(error) = check_child_policy(&*task_set.tasks, &encode_policy(policy)) {
            panic!("{name}: the child policy of {node} does not belong to its task set: {error}");
        }
    };
    belongs(&root, &root_result.child_policy);
    let child = root.child(0).expect("the root has a child");
    let child_result = evaluate(&child, &root_result.child_policy);
    belongs(&child, &child_result.child_policy);
    assert_eq!(
        child_result,
        evaluate(&child, &root_result.child_policy),
        "{name}: a child's evaluation is not a pure function of its inputs"
    );
    assert!(
        (0.0..=1.0).contains(&child_result.result.policy_change),
        "{name}: policy change {} is outside 0..=1",
        child_result.result.policy_change
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_domain_conforms() {
        for &kind in DomainKind::ALL {
            check(kind);
        }
    }
}
