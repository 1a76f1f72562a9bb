//! The one place where wire messages and domain types convert into each other: settings, task-set
//! and policy references, curricula by name, and evaluation numbers. Conversions from the wire are
//! checked and fail with a [`ConvertError`] naming the field.

use cursus_common::curriculum::Curriculum;
use cursus_common::settings::{AgentSettings, ConvergenceSettings, DomainKind, EvaluationSettings};
use cursus_common::task_set::{content_digest, hex, TaskSet};
use sha2::{Digest, Sha256};

use crate::v1;

/// A wire message that does not convert to a domain value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// A required field is absent.
    #[error("missing field `{0}`")]
    Missing(&'static str),
    /// A field's value is not acceptable.
    #[error("field `{field}`: {reason}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
}

fn invalid(field: &'static str, reason: impl Into<String>) -> ConvertError {
    ConvertError::Invalid {
        field,
        reason: reason.into(),
    }
}

/// The domain named on the wire.
pub fn domain_from_wire(name: &str) -> Result<DomainKind, ConvertError> {
    DomainKind::from_name(name).ok_or_else(|| invalid("domain", format!("unknown domain `{name}`")))
}

/// Evaluation settings to the wire.
pub fn settings_to_wire(settings: &EvaluationSettings) -> v1::EvaluationSettings {
    let agent = match settings.agent {
        AgentSettings::SarsaLambda {
            lambda,
            alpha,
            gamma,
            epsilon,
            trace_threshold,
        } => v1::evaluation_settings::Agent::SarsaLambda(v1::SarsaLambdaSettings {
            lambda,
            alpha,
            gamma,
            epsilon,
            trace_threshold,
        }),
        AgentSettings::QLearning {
            alpha,
            gamma,
            epsilon,
        } => v1::evaluation_settings::Agent::QLearning(v1::QLearningSettings {
            alpha,
            gamma,
            epsilon,
        }),
        AgentSettings::None => v1::evaluation_settings::Agent::NoAgent(v1::NoAgent {}),
    };
    let convergence = &settings.convergence;
    v1::EvaluationSettings {
        target_episodes: settings.target_episodes,
        test_episodes: settings.test_episodes,
        episode_step_cap: settings.episode_step_cap as u64,
        convergence: Some(v1::ConvergenceSettings {
            window: convergence.window as u64,
            tolerance: convergence.tolerance,
            patience: convergence.patience as u64,
            max_episodes: convergence.max_episodes as u64,
        }),
        agent: Some(agent),
    }
}

fn usize_field(field: &'static str, value: u64) -> Result<usize, ConvertError> {
    usize::try_from(value).map_err(|_| invalid(field, format!("{value} is too large")))
}

/// Evaluation settings from the wire, validated for `domain`.
pub fn settings_from_wire(
    wire: &v1::EvaluationSettings,
    domain: DomainKind,
) -> Result<EvaluationSettings, ConvertError> {
    let convergence = wire
        .convergence
        .as_ref()
        .ok_or(ConvertError::Missing("settings.convergence"))?;
    let agent = match wire
        .agent
        .as_ref()
        .ok_or(ConvertError::Missing("settings.agent"))?
    {
        v1::evaluation_settings::Agent::SarsaLambda(sarsa) => AgentSettings::SarsaLambda {
            lambda: sarsa.lambda,
            alpha: sarsa.alpha,
            gamma: sarsa.gamma,
            epsilon: sarsa.epsilon,
            trace_threshold: sarsa.trace_threshold,
        },
        v1::evaluation_settings::Agent::QLearning(q) => AgentSettings::QLearning {
            alpha: q.alpha,
            gamma: q.gamma,
            epsilon: q.epsilon,
        },
        v1::evaluation_settings::Agent::NoAgent(_) => AgentSettings::None,
    };
    let settings = EvaluationSettings {
        target_episodes: wire.target_episodes,
        test_episodes: wire.test_episodes,
        episode_step_cap: usize_field("settings.episode_step_cap", wire.episode_step_cap)?,
        convergence: ConvergenceSettings {
            window: usize_field("settings.convergence.window", convergence.window)?,
            tolerance: convergence.tolerance,
            patience: usize_field("settings.convergence.patience", convergence.patience)?,
            max_episodes: usize_field(
                "settings.convergence.max_episodes",
                convergence.max_episodes,
            )?,
        },
        agent,
    };
    settings
        .validate(domain)
        .map_err(|error| invalid("settings", error.to_string()))?;
    Ok(settings)
}

/// The reference to a task set: the digest of its raw file content (not of the selection) and the
/// selected sources.
pub fn task_set_ref(task_set: &TaskSet) -> v1::TaskSetRef {
    v1::TaskSetRef {
        origin: task_set.origin.clone(),
        content_digest: content_digest(task_set.kind, &task_set.content),
        selected_sources: task_set.selection.clone().unwrap_or_default(),
        has_selection: task_set.selection.is_some(),
    }
}

/// The content message answering a fetch for `task_set`.
pub fn task_set_content(task_set: &TaskSet) -> v1::TaskSetContent {
    v1::TaskSetContent {
        domain: task_set.kind.name().to_string(),
        origin: task_set.origin.clone(),
        content: task_set.content.clone(),
        content_digest: content_digest(task_set.kind, &task_set.content),
    }
}

/// Rebuilds a task set from fetched content: checks the digest, parses, applies the selection.
pub fn task_set_from_wire(
    content: v1::TaskSetContent,
    reference: &v1::TaskSetRef,
) -> Result<TaskSet, ConvertError> {
    let domain = domain_from_wire(&content.domain)?;
    if content.content_digest != reference.content_digest {
        return Err(invalid(
            "task_set.content_digest",
            format!(
                "asked for {}, received {}",
                reference.content_digest, content.content_digest
            ),
        ));
    }
    let task_set = TaskSet::parse_verified(
        domain,
        &content.origin,
        content.content,
        &reference.content_digest,
    )
    .map_err(|error| invalid("task_set.content", error.to_string()))?;
    if !reference.has_selection {
        return Ok(task_set);
    }
    task_set
        .restricted_to(&reference.selected_sources)
        .map_err(|unknown| {
            invalid(
                "task_set.selected_sources",
                format!("unknown source `{unknown}`"),
            )
        })
}

/// Hex SHA-256 of policy bytes: the key workers keep policies under.
pub fn policy_digest(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The format tag of encoded policy bytes, read from their header (kind byte at offset 6, see
/// `docs/policy-format.md`); `None` if the bytes do not start like an encoded policy.
pub fn policy_format_of(bytes: &[u8]) -> Option<&'static str> {
    use cursus_common::agent::codec::{
        OPAQUE_FORMAT_TAG, POLICY_MAGIC, Q_TABLE_FORMAT_TAG, TILE_WEIGHTS_FORMAT_TAG,
    };
    if bytes.len() < 8 || bytes[..4] != POLICY_MAGIC {
        return None;
    }
    match bytes[6] {
        1 => Some(TILE_WEIGHTS_FORMAT_TAG),
        2 => Some(Q_TABLE_FORMAT_TAG),
        3 => Some(OPAQUE_FORMAT_TAG),
        _ => None,
    }
}

/// The reference to encoded policy bytes (digest, format tag, size).
pub fn policy_ref(bytes: &[u8]) -> v1::PolicyRef {
    policy_ref_with_digest(bytes, policy_digest(bytes))
}

/// [`policy_ref`] with a digest computed before (hashing a large policy for every job costs).
pub fn policy_ref_with_digest(bytes: &[u8], digest: String) -> v1::PolicyRef {
    v1::PolicyRef {
        digest,
        format: policy_format_of(bytes).unwrap_or_default().to_string(),
        size_bytes: bytes.len() as u64,
    }
}

/// A curriculum as source-task names (training order).
pub fn curriculum_to_wire(task_set: &TaskSet, node: &Curriculum) -> Vec<String> {
    task_set.names_of(node)
}

/// A curriculum from source-task names.
pub fn curriculum_from_wire(
    task_set: &TaskSet,
    names: &[String],
) -> Result<Curriculum, ConvertError> {
    let mut tasks = Vec::with_capacity(names.len());
    for name in names {
        let index = task_set
            .source_index(name)
            .ok_or_else(|| invalid("curriculum", format!("unknown source task `{name}`")))?;
        tasks.push(index);
    }
    Curriculum::from_tasks(tasks).ok_or_else(|| invalid("curriculum", "a source task repeats"))
}

/// The numbers of one node evaluation, as they cross the wire (everything but the policy).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvaluationNumbers {
    /// The node score.
    pub score: f64,
    /// PolicyChange heuristic value.
    pub policy_change: f64,
    /// Steps training on the appended task.
    pub source_steps: u64,
    /// Episodes training on the appended task.
    pub source_episodes: u64,
    /// Steps scoring on the target training set.
    pub target_steps: u64,
    /// Episodes scoring on the target training set.
    pub target_episodes: u64,
    /// Configurations whose training hit the episode cap.
    pub capped_configurations: u32,
}

impl EvaluationNumbers {
    /// The numbers of a finished evaluation.
    pub fn of(evaluation: &cursus_common::evaluation::NodeEvaluation) -> Self {
        EvaluationNumbers {
            score: evaluation.score,
            policy_change: evaluation.policy_change,
            source_steps: evaluation.source_steps,
            source_episodes: evaluation.source_episodes,
            target_steps: evaluation.target_steps,
            target_episodes: evaluation.target_episodes,
            capped_configurations: evaluation.capped_configurations,
        }
    }

    /// A successful result header.
    pub fn to_header(
        &self,
        worker_id: &str,
        job_id: &str,
        child: v1::PolicyRef,
    ) -> v1::ResultHeader {
        v1::ResultHeader {
            worker_id: worker_id.to_string(),
            job_id: job_id.to_string(),
            score: self.score,
            policy_change: self.policy_change,
            source_steps: self.source_steps,
            source_episodes: self.source_episodes,
            target_steps: self.target_steps,
            target_episodes: self.target_episodes,
            capped_configurations: self.capped_configurations,
            child_policy: Some(child),
            error: String::new(),
            want_next: false,
            next_wait_ms: 0,
        }
    }

    /// The numbers of a successful result header.
    pub fn from_header(header: &v1::ResultHeader) -> Self {
        EvaluationNumbers {
            score: header.score,
            policy_change: header.policy_change,
            source_steps: header.source_steps,
            source_episodes: header.source_episodes,
            target_steps: header.target_steps,
            target_episodes: header.target_episodes,
            capped_configurations: header.capped_configurations,
        }
    }
}

/// A header reporting a failed evaluation.
pub fn failure_header(worker_id: &str, job_id: &str, message: String) -> v1::ResultHeader {
    v1::ResultHeader {
        worker_id: worker_id.to_string(),
        job_id: job_id.to_string(),
        error: message,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_round_trip_for_every_domain() {
        for domain in DomainKind::ALL {
            let settings = EvaluationSettings::default_for(domain);
            let back = settings_from_wire(&settings_to_wire(&settings), domain).unwrap();
            assert_eq!(back, settings);
        }
    }

    #[test]
    fn settings_from_the_wire_are_validated() {
        let mut wire = settings_to_wire(&EvaluationSettings::default_for(DomainKind::BlockDude));
        wire.target_episodes = 0;
        let error = settings_from_wire(&wire, DomainKind::BlockDude).unwrap_err();
        assert!(error.to_string().contains("target_episodes"), "{error}");
        wire.agent = None;
        assert_eq!(
            settings_from_wire(&wire, DomainKind::BlockDude),
            Err(ConvertError::Missing("settings.agent"))
        );
    }

    #[test]
    fn task_sets_and_curricula_round_trip_with_a_selection() {
        let full = TaskSet::shipped(DomainKind::Synthetic);
        let selected = full.restricted_to(&["c".into(), "a".into()]).unwrap();
        let reference = task_set_ref(&selected);
        let rebuilt = task_set_from_wire(task_set_content(&selected), &reference).unwrap();
        assert_eq!(rebuilt.digest, selected.digest);
        let node = Curriculum::from_tasks(vec![1, 0]).unwrap();
        let names = curriculum_to_wire(&selected, &node);
        assert_eq!(names, vec!["a".to_string(), "c".to_string()]);
        assert_eq!(curriculum_from_wire(&rebuilt, &names).unwrap(), node);
        assert!(curriculum_from_wire(&rebuilt, &["b".into()]).is_err());
    }

    #[test]
    fn tampered_task_set_content_is_refused() {
        let set = TaskSet::shipped(DomainKind::Synthetic);
        let mut content = task_set_content(&set);
        content.content.push_str("\nutility a 9\n");
        let error = task_set_from_wire(content, &task_set_ref(&set)).unwrap_err();
        assert!(error.to_string().contains("task_set"), "{error}");
    }

    #[test]
    fn policy_refs_name_the_format() {
        use cursus_common::agent::codec::{encode_policy, Policy, OPAQUE_FORMAT_TAG};
        let bytes = encode_policy(&Policy::Opaque(vec![1, 2, 3]));
        let reference = policy_ref(&bytes);
        assert_eq!(reference.format, OPAQUE_FORMAT_TAG);
        assert_eq!(reference.size_bytes, bytes.len() as u64);
        assert_eq!(reference.digest.len(), 64);
        assert_eq!(policy_format_of(b"not a policy"), None);
    }
}
