//! The one place where wire messages and domain types convert into each other: settings, task-set
//! and policy references, curricula by name, and evaluation numbers. Conversions from the wire are
//! checked and fail with a [`ConvertError`] naming the field.
//!
//! The numbers of a node evaluation from the wire are checked by [`NodeResult::validate`] (the
//! bounds are in `cursus_common::node_result`), the rule the coordinator also applies to records
//! read back from its cache.

use cursus_common::agent::q_learning::QLearningConfig;
use cursus_common::agent::sarsa_lambda_config::SarsaLambdaConfig;
use cursus_common::curriculum::Curriculum;
use cursus_common::domain::external::task_file::check_name;
use cursus_common::domain::ServedDomain;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::{InvalidResult, NodeResult};
use cursus_common::registry::DomainKind;
use cursus_common::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use cursus_common::task_set::{hex, TaskSet};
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

/// The domains this build serves, for a worker's registration: every registered domain it
/// evaluates in process, at its version.
pub fn served_domains_to_wire() -> Vec<v1::ServedDomain> {
    DomainKind::ALL
        .iter()
        .filter(|kind| kind.domain().evaluated_in_process())
        .map(|kind| v1::ServedDomain {
            name: kind.name().to_string(),
            version: kind.domain().version(),
        })
        .collect()
}

/// The most domains a worker may declare at registration.
pub const MAX_SERVED_DOMAINS: usize = 64;

/// The domains a worker declares at registration, checked: at most [`MAX_SERVED_DOMAINS`], each
/// name following the rule of an external task file's `domain` (1 to 64 letters, digits, `-`,
/// `_` or `.`, since names go into log lines), none twice (which version would it serve?).
pub fn served_domains_from_wire(
    served: &[v1::ServedDomain],
) -> Result<Vec<ServedDomain>, ConvertError> {
    if served.len() > MAX_SERVED_DOMAINS {
        return Err(invalid(
            "domains",
            format!(
                "{} domains listed, at most {MAX_SERVED_DOMAINS} are accepted",
                served.len()
            ),
        ));
    }
    let mut domains: Vec<ServedDomain> = Vec::with_capacity(served.len());
    for (index, entry) in served.iter().enumerate() {
        if let Err(reason) = check_name(&entry.name) {
            // The rule's message quotes the name: keep a long one short.
            let reason = if entry.name.chars().count() > 64 {
                format!(
                    "a name of {} characters is too long",
                    entry.name.chars().count()
                )
            } else {
                reason
            };
            return Err(invalid("domains", format!("entry {}: {reason}", index + 1)));
        }
        if domains.iter().any(|known| known.name == entry.name) {
            return Err(invalid(
                "domains",
                format!(
                    "entry {}: `{}` is listed twice (list each domain once, at the version served)",
                    index + 1,
                    entry.name
                ),
            ));
        }
        domains.push(ServedDomain {
            name: entry.name.clone(),
            version: entry.version,
        });
    }
    Ok(domains)
}

/// The version of the run's domain `run` that a worker which registered with `served` (checked by
/// [`served_domains_from_wire`]) serves, `None` if it does not serve it. An empty list is a worker
/// from before the field: it serves every built-in domain evaluated in process, at this build's
/// version (never an external one).
pub fn served_version(served: &[ServedDomain], run: &ServedDomain) -> Option<u32> {
    if served.is_empty() {
        return DomainKind::from_name(&run.name)
            .filter(|kind| kind.domain().evaluated_in_process())
            .map(|kind| kind.domain().version());
    }
    served
        .iter()
        .find(|entry| entry.name == run.name)
        .map(|entry| entry.version)
}

/// Evaluation settings to the wire.
pub fn settings_to_wire(settings: &EvaluationSettings) -> v1::EvaluationSettings {
    let agent = match settings.agent {
        AgentSettings::SarsaLambda(SarsaLambdaConfig {
            lambda,
            alpha,
            gamma,
            epsilon,
            trace_threshold,
        }) => v1::evaluation_settings::Agent::SarsaLambda(v1::SarsaLambdaSettings {
            lambda,
            alpha,
            gamma,
            epsilon,
            trace_threshold,
        }),
        AgentSettings::QLearning(QLearningConfig {
            alpha,
            gamma,
            epsilon,
        }) => v1::evaluation_settings::Agent::QLearning(v1::QLearningSettings {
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
        score_seeds: (settings.score_seeds != 1).then_some(settings.score_seeds),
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
        v1::evaluation_settings::Agent::SarsaLambda(sarsa) => {
            AgentSettings::SarsaLambda(SarsaLambdaConfig {
                lambda: sarsa.lambda,
                alpha: sarsa.alpha,
                gamma: sarsa.gamma,
                epsilon: sarsa.epsilon,
                trace_threshold: sarsa.trace_threshold,
            })
        }
        v1::evaluation_settings::Agent::QLearning(q) => AgentSettings::QLearning(QLearningConfig {
            alpha: q.alpha,
            gamma: q.gamma,
            epsilon: q.epsilon,
        }),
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
        score_seeds: wire.score_seeds.unwrap_or(1),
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
        content_digest: task_set.wire_digest(),
        selected_sources: task_set.selection.clone().unwrap_or_default(),
        has_selection: task_set.selection.is_some(),
    }
}

/// The content message answering a fetch for `task_set`.
pub fn task_set_content(task_set: &TaskSet) -> v1::TaskSetContent {
    v1::TaskSetContent {
        domain: task_set.served_domain().name,
        origin: task_set.origin.clone(),
        content: task_set.content.clone(),
        content_digest: task_set.wire_digest(),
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
        .map_err(|error| invalid("task_set.selected_sources", error.to_string()))
}

/// Hex SHA-256 of policy bytes: the key workers keep policies under.
pub fn policy_digest(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The format tag of encoded policy bytes, read from their header (kind byte at offset 6, see
/// `docs/policy-format.md`); `None` if the bytes do not start like an encoded policy.
pub fn policy_format_of(bytes: &[u8]) -> Option<&'static str> {
    use cursus_common::agent::codec::{PolicyKind, POLICY_MAGIC};
    if bytes.len() < 8 || bytes[..4] != POLICY_MAGIC {
        return None;
    }
    PolicyKind::from_byte(bytes[6])
        .ok()
        .map(PolicyKind::format_tag)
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

/// The longest worker name accepted at registration, in characters.
pub const MAX_WORKER_NAME_CHARS: usize = 128;

/// The characters a worker name may have besides ASCII letters and digits.
pub const WORKER_NAME_PUNCTUATION: &str = "-_.:@+";

/// A worker name from the wire: 1 to [`MAX_WORKER_NAME_CHARS`] characters, each an ASCII letter,
/// a digit or one of [`WORKER_NAME_PUNCTUATION`] (host and pod names, `<host>-<pid>`), since it is
/// written into log lines, where a newline, an escape sequence or a space could forge one.
pub fn worker_name_from_wire(name: &str) -> Result<&str, ConvertError> {
    let rule = format!(
        "a name has 1 to {MAX_WORKER_NAME_CHARS} characters, each an ASCII letter, a digit or one of `{WORKER_NAME_PUNCTUATION}`"
    );
    if name.is_empty() {
        return Err(invalid("worker_name", format!("empty ({rule})")));
    }
    let length = name.chars().count();
    if length > MAX_WORKER_NAME_CHARS {
        return Err(invalid(
            "worker_name",
            format!("{length} characters ({rule})"),
        ));
    }
    if let Some((position, bad)) = name
        .chars()
        .enumerate()
        .find(|(_, c)| !c.is_ascii_alphanumeric() && !WORKER_NAME_PUNCTUATION.contains(*c))
    {
        return Err(invalid(
            "worker_name",
            format!("character {:?} at position {} ({rule})", bad, position + 1),
        ));
    }
    Ok(name)
}

impl From<InvalidResult> for ConvertError {
    fn from(error: InvalidResult) -> Self {
        ConvertError::Invalid {
            field: error.field,
            reason: error.reason,
        }
    }
}

/// A successful result header carrying `result`.
pub fn result_header(
    result: &NodeResult,
    worker_id: &str,
    job_id: &str,
    child: v1::PolicyRef,
) -> v1::ResultHeader {
    v1::ResultHeader {
        worker_id: worker_id.to_string(),
        job_id: job_id.to_string(),
        score: result.score,
        policy_change: result.policy_change,
        source_steps: result.source_steps,
        source_episodes: result.source_episodes,
        target_steps: result.target_steps,
        target_episodes: result.target_episodes,
        capped_configurations: result.capped_configurations,
        child_policy: Some(child),
        error: String::new(),
        want_next: false,
        next_wait_ms: 0,
        score_stderr: result.score_stderr,
        test_curve: Vec::new(),
    }
}

/// The numbers of a successful result header, validated ([`NodeResult::validate`]).
pub fn result_from_header(header: &v1::ResultHeader) -> Result<NodeResult, ConvertError> {
    let result = NodeResult {
        score: header.score,
        score_stderr: header.score_stderr,
        policy_change: header.policy_change,
        source_steps: header.source_steps,
        source_episodes: header.source_episodes,
        target_steps: header.target_steps,
        target_episodes: header.target_episodes,
        capped_configurations: header.capped_configurations,
    };
    result.validate()?;
    Ok(result)
}

/// The header of a finished test job (design.md §10): the score, the steps as `target_steps`,
/// the episodes (E_test × test tasks) as `target_episodes`, the curve, and no child policy.
pub fn test_header(outcome: &TestOutcome, worker_id: &str, job_id: &str) -> v1::ResultHeader {
    v1::ResultHeader {
        worker_id: worker_id.to_string(),
        job_id: job_id.to_string(),
        score: outcome.score,
        target_steps: outcome.steps,
        target_episodes: outcome.episodes,
        test_curve: outcome.curve.clone(),
        ..Default::default()
    }
}

/// The test outcome of a successful test job's header, validated: the score and steps within
/// [`NodeResult::validate`]'s bounds, a curve of exactly `test_episodes` finite numbers, nothing
/// of a node evaluation (source costs, policy change, score error) and no child policy.
pub fn test_from_header(
    header: &v1::ResultHeader,
    test_episodes: u64,
) -> Result<TestOutcome, ConvertError> {
    if header.child_policy.is_some() {
        return Err(invalid("child_policy", "a test job returns no policy"));
    }
    if header.source_steps != 0
        || header.source_episodes != 0
        || header.capped_configurations != 0
        || header.policy_change != 0.0
        || header.score_stderr.is_some()
    {
        return Err(invalid(
            "source_steps",
            "a test job trains nothing: source costs, policy change and score error must be unset",
        ));
    }
    NodeResult {
        score: header.score,
        target_steps: header.target_steps,
        target_episodes: header.target_episodes,
        ..NodeResult::default()
    }
    .validate()?;
    if header.test_curve.len() as u64 != test_episodes {
        return Err(invalid(
            "test_curve",
            format!(
                "{} points, the job's test_episodes is {test_episodes}",
                header.test_curve.len()
            ),
        ));
    }
    if let Some(point) = header.test_curve.iter().find(|point| !point.is_finite()) {
        return Err(invalid(
            "test_curve",
            format!("{point} is not a finite number"),
        ));
    }
    Ok(TestOutcome {
        score: header.score,
        curve: header.test_curve.clone(),
        steps: header.target_steps,
        episodes: header.target_episodes,
    })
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
    use cursus_common::node_result::{MAX_ABS_SCORE, MAX_COUNT};
    use cursus_common::task_set::content_digest;

    #[test]
    fn a_test_result_round_trips_and_a_wrong_one_names_its_field() {
        let outcome = TestOutcome {
            score: 12.5,
            curve: vec![1.0, 2.0, 3.0],
            steps: 40,
            episodes: 6,
        };
        let header = test_header(&outcome, "w", "j");
        assert_eq!(test_from_header(&header, 3), Ok(outcome.clone()));
        let field =
            |header: &v1::ResultHeader, episodes: u64| match test_from_header(header, episodes) {
                Err(ConvertError::Invalid { field, .. }) => field,
                other => panic!("{other:?}"),
            };
        assert_eq!(field(&header, 4), "test_curve");
        let mut infinite = header.clone();
        infinite.test_curve[1] = f64::INFINITY;
        assert_eq!(field(&infinite, 3), "test_curve");
        let with_policy = v1::ResultHeader {
            child_policy: Some(policy_ref(b"x")),
            ..header.clone()
        };
        assert_eq!(field(&with_policy, 3), "child_policy");
        let trained = v1::ResultHeader {
            source_steps: 1,
            ..header.clone()
        };
        assert_eq!(field(&trained, 3), "source_steps");
        let huge = v1::ResultHeader {
            score: f64::NAN,
            ..header
        };
        assert_eq!(field(&huge, 3), "score");
    }

    #[test]
    fn a_worker_serves_the_domains_it_lists_and_an_old_one_the_built_ins() {
        let listed = |entries: &[(&str, u32)]| -> Vec<ServedDomain> {
            entries
                .iter()
                .map(|&(name, version)| ServedDomain {
                    name: name.into(),
                    version,
                })
                .collect()
        };
        let run = |name: &str, version| ServedDomain {
            name: name.into(),
            version,
        };
        assert_eq!(served_version(&[], &run("keycorridor", 1)), Some(1));
        assert_eq!(served_version(&[], &run("frozenlake", 3)), None);
        assert_eq!(served_version(&[], &run("external", 1)), None);
        let served = listed(&[("frozenlake", 3), ("blockdude", 2)]);
        assert_eq!(served_version(&served, &run("blockdude", 1)), Some(2));
        assert_eq!(served_version(&served, &run("frozenlake", 3)), Some(3));
        assert_eq!(served_version(&served, &run("keycorridor", 1)), None);
        let ours = served_domains_from_wire(&served_domains_to_wire()).unwrap();
        for &kind in DomainKind::ALL {
            let served = served_version(&ours, &TaskSet::shipped(kind).served_domain());
            if kind.domain().evaluated_in_process() {
                assert_eq!(served, Some(kind.domain().version()));
            } else {
                assert_eq!(served, None, "{}", kind.name());
            }
        }
    }

    #[test]
    fn declared_domains_are_bounded_named_by_the_rule_and_listed_once() {
        let wire = |names: &[&str]| -> Vec<v1::ServedDomain> {
            names
                .iter()
                .map(|&name| v1::ServedDomain {
                    name: name.into(),
                    version: 1,
                })
                .collect()
        };
        let reason_of = |names: &[&str]| match served_domains_from_wire(&wire(names)) {
            Err(ConvertError::Invalid {
                field: "domains",
                reason,
            }) => reason,
            other => panic!("{names:?}: {other:?}"),
        };
        let good = served_domains_from_wire(&wire(&["frozenlake", "block-dude.v2"])).unwrap();
        assert_eq!(good[1].name, "block-dude.v2");
        assert!(served_domains_from_wire(&[]).unwrap().is_empty());
        let huge = "x".repeat(1 << 20);
        let reason = reason_of(&["frozenlake", &huge]);
        assert_eq!(reason, "entry 2: a name of 1048576 characters is too long");
        assert!(reason_of(&["evil\nINFO forged"])
            .starts_with("entry 1: `evil\\nINFO forged` is not a name"));
        assert!(reason_of(&[""]).starts_with("entry 1: `` is not a name"));
        assert_eq!(
            reason_of(&["frozenlake", "chain", "frozenlake"]),
            "entry 3: `frozenlake` is listed twice (list each domain once, at the version served)"
        );
        let many: Vec<String> = (0..=MAX_SERVED_DOMAINS).map(|i| format!("d{i}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        assert_eq!(
            reason_of(&many),
            "65 domains listed, at most 64 are accepted"
        );
        assert!(served_domains_from_wire(&wire(&many[..MAX_SERVED_DOMAINS])).is_ok());
    }

    #[test]
    fn settings_round_trip_for_every_domain() {
        for &domain in DomainKind::ALL {
            let settings = EvaluationSettings::default_for(domain);
            let back = settings_from_wire(&settings_to_wire(&settings), domain).unwrap();
            assert_eq!(back, settings);
        }
    }

    #[test]
    fn score_seeds_travel_only_when_not_one_and_absent_means_one() {
        let mut settings = EvaluationSettings::default_for(DomainKind::KeyCorridor);
        assert_eq!(settings_to_wire(&settings).score_seeds, None);
        settings.score_seeds = 3;
        let wire = settings_to_wire(&settings);
        assert_eq!(wire.score_seeds, Some(3));
        assert_eq!(
            settings_from_wire(&wire, DomainKind::KeyCorridor),
            Ok(settings)
        );
        for (sent, expected) in [(None, 1), (Some(1), 1)] {
            let wire = v1::EvaluationSettings {
                score_seeds: sent,
                ..wire
            };
            let read = settings_from_wire(&wire, DomainKind::KeyCorridor).unwrap();
            assert_eq!(read.score_seeds, expected);
        }
        for refused in [0, 1001] {
            let wire = v1::EvaluationSettings {
                score_seeds: Some(refused),
                ..wire
            };
            let error = settings_from_wire(&wire, DomainKind::KeyCorridor).unwrap_err();
            assert!(error.to_string().contains("score_seeds"), "{error}");
        }
        let synthetic = settings_to_wire(&EvaluationSettings {
            score_seeds: 2,
            ..EvaluationSettings::default_for(DomainKind::Synthetic)
        });
        let error = settings_from_wire(&synthetic, DomainKind::Synthetic).unwrap_err();
        assert!(
            error.to_string().contains("score_seeds") && error.to_string().contains("synthetic"),
            "{error}"
        );
    }

    #[test]
    fn a_standard_error_round_trips_on_the_wire_and_is_validated() {
        let numbers = NodeResult {
            score_stderr: Some(12.25),
            ..cursus_common::testing::sample_result(-3.5)
        };
        let header = result_header(&numbers, "w", "j", policy_ref(b"x"));
        assert_eq!(header.score_stderr, Some(12.25));
        assert_eq!(result_from_header(&header), Ok(numbers));
        let once = cursus_common::testing::sample_result(-3.5);
        assert_eq!(
            result_header(&once, "w", "j", policy_ref(b"x")).score_stderr,
            None
        );
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            let header = v1::ResultHeader {
                score_stderr: Some(bad),
                ..header.clone()
            };
            let error = result_from_header(&header).unwrap_err();
            assert!(
                matches!(
                    &error,
                    ConvertError::Invalid {
                        field: "score_stderr",
                        ..
                    }
                ),
                "{bad}: {error}"
            );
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
    fn worker_names_are_restricted() {
        let longest = "x".repeat(128);
        let too_long = "x".repeat(129);
        for good in [
            "a",
            "node-3.cluster.local-4194304",
            "gpu_1:slot@rack+2",
            &longest,
        ] {
            assert_eq!(worker_name_from_wire(good), Ok(good));
        }
        for (bad, expected) in [
            ("", "empty"),
            ("evil\nINFO fake line", "'\\n' at position 5"),
            ("\u{1b}[31mred", "'\\u{1b}' at position 1"),
            ("two words", "' ' at position 4"),
            ("key=value", "'=' at position 4"),
            (too_long.as_str(), "129 characters"),
        ] {
            let error = worker_name_from_wire(bad).unwrap_err();
            assert!(
                matches!(&error, ConvertError::Invalid { field: "worker_name", reason } if reason.contains(expected)),
                "{bad:?}: {error}"
            );
        }
    }

    #[test]
    fn result_numbers_from_the_wire_are_validated() {
        let numbers = NodeResult {
            score: -3.5,
            score_stderr: None,
            policy_change: 1.0,
            source_steps: MAX_COUNT,
            source_episodes: 2,
            target_steps: 0,
            target_episodes: 4,
            capped_configurations: 2,
        };
        let header = result_header(&numbers, "w", "j", policy_ref(b"x"));
        assert_eq!(result_from_header(&header), Ok(numbers));
        for (header, field) in [
            (
                v1::ResultHeader {
                    score: f64::NAN,
                    ..header.clone()
                },
                "score",
            ),
            (
                v1::ResultHeader {
                    score: f64::NEG_INFINITY,
                    ..header.clone()
                },
                "score",
            ),
            (
                v1::ResultHeader {
                    score: 1e16,
                    ..header.clone()
                },
                "score",
            ),
            (
                v1::ResultHeader {
                    policy_change: -0.1,
                    ..header.clone()
                },
                "policy_change",
            ),
            (
                v1::ResultHeader {
                    source_steps: MAX_COUNT + 1,
                    ..header.clone()
                },
                "source_steps",
            ),
            (
                v1::ResultHeader {
                    target_episodes: u64::MAX,
                    ..header.clone()
                },
                "target_episodes",
            ),
            (
                v1::ResultHeader {
                    capped_configurations: 3,
                    ..header.clone()
                },
                "capped_configurations",
            ),
        ] {
            let error = result_from_header(&header).unwrap_err();
            assert!(
                matches!(&error, ConvertError::Invalid { field: named, .. } if *named == field),
                "{field}: {error}"
            );
        }
    }

    #[test]
    fn policy_refs_name_the_format() {
        use cursus_common::agent::codec::{encode_policy, Policy, OPAQUE_FORMAT_TAG};
        let bytes = encode_policy(&Policy::opaque(vec![1, 2, 3]));
        let reference = policy_ref(&bytes);
        assert_eq!(reference.format, OPAQUE_FORMAT_TAG);
        assert_eq!(reference.size_bytes, bytes.len() as u64);
        assert_eq!(reference.digest.len(), 64);
        assert_eq!(policy_format_of(b"not a policy"), None);
    }

    /// Property tests of the conversions from the wire: bounded (256 cases each), seeded, and each
    /// asserts that no input panics and that what converts is a valid value.
    mod fuzz {
        use super::*;
        use cursus_common::testing::{any_count, any_number};
        use proptest::prelude::*;
        use proptest::test_runner::Config;

        fn config() -> Config {
            cursus_common::testing::proptest_config(256, 0xc0de_2026)
        }

        prop_compose! {
            fn wire_settings()(
                target_episodes in any_count(),
                test_episodes in any_count(),
                episode_step_cap in any_count(),
                convergence in proptest::option::of(
                    (any_count(), any_number(), any_count(), any_count())
                ),
                rates in [any_number(), any_number(), any_number(), any_number(), any_number()],
                agent in proptest::option::of(0..3u8),
                score_seeds in proptest::option::of(prop_oneof![0..4u64, any::<u64>()]),
            ) -> v1::EvaluationSettings {
                v1::EvaluationSettings {
                    target_episodes,
                    test_episodes,
                    episode_step_cap,
                    convergence: convergence.map(|(window, tolerance, patience, max_episodes)| {
                        v1::ConvergenceSettings { window, tolerance, patience, max_episodes }
                    }),
                    agent: agent.map(|kind| match kind {
                        0 => v1::evaluation_settings::Agent::SarsaLambda(v1::SarsaLambdaSettings {
                            lambda: rates[0],
                            alpha: rates[1],
                            gamma: rates[2],
                            epsilon: rates[3],
                            trace_threshold: rates[4],
                        }),
                        1 => v1::evaluation_settings::Agent::QLearning(v1::QLearningSettings {
                            alpha: rates[0],
                            gamma: rates[1],
                            epsilon: rates[2],
                        }),
                        _ => v1::evaluation_settings::Agent::NoAgent(v1::NoAgent {}),
                    }),
                    score_seeds,
                }
            }
        }

        proptest! {
            #![proptest_config(config())]

            #[test]
            fn settings_convert_to_valid_settings_that_round_trip_or_fail_typed(
                wire in wire_settings(),
            ) {
                for &domain in DomainKind::ALL {
                    match settings_from_wire(&wire, domain) {
                        Ok(settings) => {
                            prop_assert!(settings.validate(domain).is_ok());
                            // An explicit 1 is the default, which goes out absent.
                            let sent = v1::EvaluationSettings {
                                score_seeds: wire.score_seeds.filter(|&k| k != 1),
                                ..wire
                            };
                            prop_assert_eq!(settings_to_wire(&settings), sent);
                        }
                        Err(ConvertError::Missing(field)) => {
                            prop_assert!(field.starts_with("settings."));
                        }
                        Err(ConvertError::Invalid { field, .. }) => {
                            prop_assert!(field.starts_with("settings"));
                        }
                    }
                }
            }

            #[test]
            fn result_numbers_convert_to_valid_numbers_or_name_the_field(
                sent in cursus_common::testing::any_result(),
            ) {
                let header = result_header(&sent, "w", "j", policy_ref(b""));
                match result_from_header(&header) {
                    Ok(numbers) => {
                        prop_assert!(numbers.score.is_finite() && numbers.score.abs() <= MAX_ABS_SCORE);
                        prop_assert!((0.0..=1.0).contains(&numbers.policy_change));
                        let counts = [
                            numbers.source_steps,
                            numbers.source_episodes,
                            numbers.target_steps,
                            numbers.target_episodes,
                        ];
                        prop_assert!(counts.iter().all(|&count| count <= MAX_COUNT));
                        // Each count is exact as an f64 (JSON), and a sum of two fits in u64.
                        for count in counts {
                            prop_assert_eq!(count as f64 as u64, count);
                        }
                        prop_assert!(numbers.source_steps.checked_add(numbers.target_steps).is_some());
                        let back = result_header(&numbers, "w", "j", policy_ref(b""));
                        prop_assert_eq!(result_from_header(&back), Ok(numbers));
                    }
                    Err(ConvertError::Invalid { field, .. }) => {
                        prop_assert!(
                            NodeResult::FIELDS.contains(&field) || field == NodeResult::SCORE_STDERR
                        )
                    }
                    Err(other) => prop_assert!(false, "unexpected {other}"),
                }
            }

            #[test]
            fn curricula_by_name_convert_to_their_names_or_fail_typed(
                names in proptest::collection::vec(
                    prop_oneof![
                        proptest::sample::select(vec!["a", "b", "c", "d", "e"]).prop_map(String::from),
                        any::<String>(),
                    ],
                    0..6,
                ),
            ) {
                let set = TaskSet::shipped(DomainKind::Synthetic);
                match curriculum_from_wire(&set, &names) {
                    Ok(node) => prop_assert_eq!(curriculum_to_wire(&set, &node), names),
                    Err(error) => {
                        let typed = matches!(error, ConvertError::Invalid { field: "curriculum", .. });
                        prop_assert!(typed, "{}", error);
                    }
                }
            }

            #[test]
            fn task_set_content_converts_to_a_matching_set_or_fails_typed(
                extra in "[ -~\n]{0,40}",
                domain in proptest::sample::select(vec!["synthetic", "blockdude", "nonsense"]),
                honest_digest in any::<bool>(),
                selection in proptest::option::of(proptest::collection::vec(
                    proptest::sample::select(vec!["a", "b", "zz"]).prop_map(String::from),
                    0..3,
                )),
            ) {
                let set = TaskSet::shipped(DomainKind::Synthetic);
                let content = format!("{}{extra}", set.content);
                let digest = match (DomainKind::from_name(domain), honest_digest) {
                    (Some(kind), true) => content_digest(kind.name(), &content),
                    _ => content_digest("synthetic", &set.content),
                };
                let reference = v1::TaskSetRef {
                    origin: set.origin.clone(),
                    content_digest: digest.clone(),
                    selected_sources: selection.clone().unwrap_or_default(),
                    has_selection: selection.is_some(),
                };
                let wire = v1::TaskSetContent {
                    domain: domain.to_string(),
                    origin: set.origin.clone(),
                    content,
                    content_digest: digest,
                };
                match task_set_from_wire(wire, &reference) {
                    Ok(rebuilt) => {
                        prop_assert_eq!(rebuilt.kind.name(), domain);
                        prop_assert_eq!(rebuilt.selection, selection);
                    }
                    Err(error) => {
                        let typed = matches!(error, ConvertError::Invalid { .. });
                        prop_assert!(typed, "{}", error);
                    }
                }
            }

            #[test]
            fn any_bytes_have_a_known_policy_format_or_none(
                bytes in proptest::collection::vec(any::<u8>(), 0..16),
            ) {
                if let Some(format) = policy_format_of(&bytes) {
                    prop_assert!(bytes.len() >= 8);
                    prop_assert_eq!(&policy_ref(&bytes).format, format);
                }
            }

            #[test]
            fn worker_names_convert_to_themselves_or_name_the_rule(name in any::<String>()) {
                match worker_name_from_wire(&name) {
                    Ok(same) => {
                        prop_assert_eq!(same, name.as_str());
                        prop_assert!(name.bytes().all(|b| b.is_ascii_graphic() && b != b'='));
                    }
                    Err(error) => {
                        let typed = matches!(error, ConvertError::Invalid { field: "worker_name", .. });
                        prop_assert!(typed, "{}", error);
                    }
                }
            }
        }
    }
}
