//! The deployment manifests in `deploy/`, checked offline: the Kubernetes manifests of
//! `deploy/k8s/` (parsed as YAML) keep the invariants that make a run on a cluster work and end by
//! itself, and the compose file works without its secrets set. (Schema validation of the same
//! manifests: `.ci/run`, with `kubernetes-validate`. The compose and Slurm deployments are run for
//! real by `deploy/docker/compose-smoke.sh` and `deploy/slurm/slurm-test.sh`.)

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_norway::Value;

fn deploy_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy")
}

/// Every YAML document of `path` (documents separated by `---` lines).
fn documents(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|error| panic!("cannot read {}: {error}", path.display()));
    text.split("\n---\n")
        .map(|document| {
            serde_norway::from_str::<Value>(document)
                .unwrap_or_else(|error| panic!("{}: not valid YAML: {error}", path.display()))
        })
        .filter(|document| !document.is_null())
        .collect()
}

/// The value at `path` (mapping keys) under `value`, if every step exists.
fn at<'a>(value: &'a Value, path: &[&str]) -> Option<&'a Value> {
    path.iter().try_fold(value, |value, key| value.get(key))
}

fn text<'a>(value: &'a Value, path: &[&str]) -> &'a str {
    at(value, path).and_then(Value::as_str).unwrap_or("")
}

fn items<'a>(value: &'a Value, path: &[&str]) -> &'a [Value] {
    at(value, path)
        .and_then(Value::as_sequence)
        .map_or(&[], Vec::as_slice)
}

/// The exit codes of the pod failure policy `rules` whose action is `action`.
fn exit_codes(rules: &[Value], action: &str) -> BTreeSet<u64> {
    rules
        .iter()
        .filter(|rule| text(rule, &["action"]) == action)
        .flat_map(|rule| items(rule, &["onExitCodes", "values"]))
        .filter_map(Value::as_u64)
        .collect()
}

fn name(resource: &Value) -> String {
    format!(
        "{}/{}",
        text(resource, &["kind"]),
        text(resource, &["metadata", "name"])
    )
}

/// The numeric value of `--flag=N` or `--flag N` in `args`, if given.
fn flag_value(args: &[Value], flag: &str) -> Option<f64> {
    let args: Vec<&str> = args.iter().filter_map(Value::as_str).collect();
    args.iter().enumerate().find_map(|(index, arg)| {
        let value = if let Some(value) = arg.strip_prefix(&format!("{flag}=")) {
            value
        } else if *arg == flag {
            args.get(index + 1)?
        } else {
            return None;
        };
        Some(
            value
                .parse()
                .unwrap_or_else(|_| panic!("{flag}: not a number: {value}")),
        )
    })
}

/// The resources of `deploy/k8s/` that kustomization.yaml lists, read from their files.
fn kubernetes_resources() -> Vec<Value> {
    let k8s = deploy_dir().join("k8s");
    let kustomization = documents(&k8s.join("kustomization.yaml"));
    items(&kustomization[0], &["resources"])
        .iter()
        .flat_map(|file| documents(&k8s.join(file.as_str().expect("resource file name"))))
        .collect()
}

fn jobs(resources: &[Value]) -> Vec<&Value> {
    resources
        .iter()
        .filter(|resource| text(resource, &["kind"]) == "Job")
        .collect()
}

/// The Job whose pods run `cursus <subcommand>`.
fn job_running<'a>(resources: &'a [Value], subcommand: &str) -> &'a Value {
    jobs(resources)
        .into_iter()
        .find(|job| {
            items(job, &["spec", "template", "spec", "containers"])
                .iter()
                .any(|container| {
                    items(container, &["args"])
                        .iter()
                        .any(|arg| arg.as_str() == Some(subcommand))
                })
        })
        .unwrap_or_else(|| panic!("no Job runs `cursus {subcommand}`"))
}

/// Every pod spec: Jobs' templates and bare Pods (the tools too).
fn pod_specs(resources: &[Value]) -> Vec<(String, &Value)> {
    resources
        .iter()
        .filter_map(|resource| match text(resource, &["kind"]) {
            "Job" => at(resource, &["spec", "template", "spec"]).map(|spec| (name(resource), spec)),
            "Pod" => at(resource, &["spec"]).map(|spec| (name(resource), spec)),
            _ => None,
        })
        .collect()
}

#[test]
fn kustomization_lists_every_manifest_and_each_exists() {
    let k8s = deploy_dir().join("k8s");
    let kustomization = documents(&k8s.join("kustomization.yaml"));
    let listed: BTreeSet<String> = items(&kustomization[0], &["resources"])
        .iter()
        .map(|file| file.as_str().expect("resource file name").to_string())
        .collect();
    let present: BTreeSet<String> = std::fs::read_dir(&k8s)
        .expect("deploy/k8s")
        .map(|entry| {
            entry
                .expect("entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|file| file.ends_with(".yaml") && file != "kustomization.yaml")
        .collect();
    assert!(!listed.is_empty(), "kustomization.yaml lists no resources");
    assert_eq!(
        listed, present,
        "kustomization.yaml must list exactly the manifests in deploy/k8s/ (on-demand ones go in tools/)"
    );
    // The image every container uses is the one kustomization.yaml's `images:` rewrites.
    let images: BTreeSet<&str> = items(&kustomization[0], &["images"])
        .iter()
        .map(|image| text(image, &["name"]))
        .collect();
    for resource in kubernetes_resources() {
        for (pod, spec) in pod_specs(std::slice::from_ref(&resource)) {
            for container in items(spec, &["containers"]) {
                let image = text(container, &["image"]);
                let repository = image.split(':').next().unwrap_or("");
                assert!(
                    images.contains(repository),
                    "{pod}: image {image} is not set by kustomization.yaml's images"
                );
            }
        }
    }
}

#[test]
fn the_worker_job_has_no_completions_cap_and_ends_when_the_run_is_over() {
    let resources = kubernetes_resources();
    let workers = job_running(&resources, "worker");
    let spec = at(workers, &["spec"]).expect("spec");
    // With `completions`, parallelism patches above it are ignored; without it the Job is complete
    // once a worker exited 0 (only a worker whose run is over does) and none runs.
    assert!(
        spec.get("completions").is_none(),
        "{}: `completions` caps parallelism",
        name(workers)
    );
    assert!(
        spec.get("completionMode").is_none() || text(spec, &["completionMode"]) == "NonIndexed",
        "{}: an Indexed Job needs completions",
        name(workers)
    );
    assert!(
        at(spec, &["parallelism"])
            .and_then(Value::as_u64)
            .is_some_and(|parallelism| parallelism >= 2),
        "{}: parallelism (the number of workers) must be set",
        name(workers)
    );
    // Exit 2 (bad configuration) and 4 (refused for good) fail the Job at once; 3 (no coordinator
    // for --give-up-after) is only counted: a late worker must not fail a finished run.
    let rules = items(spec, &["podFailurePolicy", "rules"]);
    assert_eq!(
        exit_codes(rules, "FailJob"),
        BTreeSet::from([2, 4]),
        "{}: podFailurePolicy must fail the Job on exit 2 and 4 only",
        name(workers)
    );
    // Exit 5 (drained by SIGTERM before the run was over: node drain, eviction, scale-down) is
    // ignored: the pod is replaced without counting against backoffLimit.
    assert_eq!(
        exit_codes(rules, "Ignore"),
        BTreeSet::from([5]),
        "{}: podFailurePolicy must replace a drained worker (exit 5) without counting",
        name(workers)
    );
    assert_eq!(
        text(spec, &["template", "spec", "restartPolicy"]),
        "Never",
        "{}: podFailurePolicy requires restartPolicy Never",
        name(workers)
    );
}

#[test]
fn every_job_is_cleaned_up_after_it_finished() {
    let resources = kubernetes_resources();
    assert!(
        jobs(&resources).len() >= 2,
        "a coordinator Job and a worker Job"
    );
    for job in jobs(&resources) {
        let ttl = at(job, &["spec", "ttlSecondsAfterFinished"]).and_then(Value::as_u64);
        assert!(
            ttl.is_some_and(|ttl| ttl > 0),
            "{}: ttlSecondsAfterFinished must be set",
            name(job)
        );
    }
}

#[test]
fn pods_run_as_non_root_and_can_write_their_volumes() {
    let resources = kubernetes_resources();
    for (pod, spec) in pod_specs(&resources) {
        assert_eq!(
            at(spec, &["securityContext", "runAsNonRoot"]).and_then(Value::as_bool),
            Some(true),
            "{pod}: runAsNonRoot"
        );
        assert!(
            at(spec, &["securityContext", "runAsUser"]).is_some(),
            "{pod}: runAsUser (the image's user is cursus, uid 1000)"
        );
        if !items(spec, &["volumes"]).is_empty() {
            assert!(
                at(spec, &["securityContext", "fsGroup"]).is_some(),
                "{pod}: mounts a volume without fsGroup: the non-root user cannot write the cache"
            );
        }
    }
}

#[test]
fn every_container_has_resources() {
    let resources = kubernetes_resources();
    let mut containers = 0;
    for (pod, spec) in pod_specs(&resources) {
        for container in items(spec, &["containers"]) {
            containers += 1;
            let container_name = text(container, &["name"]);
            for path in [
                ["resources", "requests", "cpu"],
                ["resources", "requests", "memory"],
                ["resources", "limits", "memory"],
            ] {
                assert!(
                    at(container, &path).is_some(),
                    "{pod}, container {container_name}: {} not set",
                    path.join(".")
                );
            }
        }
    }
    assert!(containers >= 2, "a coordinator and a worker container");
}

#[test]
fn the_coordinator_is_probed_and_waits_long_enough_for_workers() {
    let resources = kubernetes_resources();
    let coordinator = job_running(&resources, "coordinator");
    let containers = items(coordinator, &["spec", "template", "spec", "containers"]);
    let container = containers
        .iter()
        .find(|container| {
            items(container, &["args"])
                .iter()
                .any(|arg| arg.as_str() == Some("coordinator"))
        })
        .expect("the coordinator container");
    for probe in ["livenessProbe", "readinessProbe"] {
        assert_eq!(
            at(container, &[probe, "grpc", "port"]).and_then(Value::as_u64),
            Some(50051),
            "{}: {probe} on the gRPC health service",
            name(coordinator)
        );
    }
    // Worker pods may wait minutes for a node: the default 60 s with no live worker is too short.
    let grace = flag_value(items(container, &["args"]), "--no-worker-grace");
    assert!(
        grace.is_some_and(|grace| grace >= 300.0),
        "{}: --no-worker-grace must be at least 300 s, is {grace:?}",
        name(coordinator)
    );
    assert_eq!(
        text(
            coordinator,
            &["spec", "template", "metadata", "labels", "app"]
        ),
        text(
            resources
                .iter()
                .find(|resource| text(resource, &["kind"]) == "Service")
                .expect("the coordinator's Service"),
            &["spec", "selector", "app"]
        ),
        "the Service selects the coordinator's pods"
    );
}

#[test]
fn workers_outlast_a_coordinator_restart_and_may_drain() {
    let resources = kubernetes_resources();
    let workers = job_running(&resources, "worker");
    let spec = at(workers, &["spec", "template", "spec"]).expect("pod spec");
    let args = items(&items(spec, &["containers"])[0], &["args"]);
    // The worker's own default --give-up-after is 300 s; a smaller value would make workers leave
    // while a coordinator pod is being rescheduled.
    if let Some(give_up) = flag_value(args, "--give-up-after") {
        assert!(
            give_up >= 300.0,
            "{}: --give-up-after {give_up} s is below 300 s",
            name(workers)
        );
    }
    let drain_grace = flag_value(args, "--drain-grace").unwrap_or(30.0);
    let termination_grace = at(spec, &["terminationGracePeriodSeconds"])
        .and_then(Value::as_f64)
        .unwrap_or(30.0);
    assert!(
        termination_grace > drain_grace,
        "{}: terminationGracePeriodSeconds {termination_grace} must exceed --drain-grace {drain_grace}",
        name(workers)
    );
}

#[test]
fn the_compose_file_needs_no_secret_to_be_read() {
    // `${VAR:?message}` makes every compose command (ps, down, config) fail when VAR is unset.
    let text = std::fs::read_to_string(deploy_dir().join("docker-compose.yml"))
        .expect("deploy/docker-compose.yml");
    assert!(
        !text.contains(":?"),
        "deploy/docker-compose.yml requires a variable with ${{VAR:?}}: ps/down fail without it"
    );
    let compose = &documents(&deploy_dir().join("docker-compose.yml"))[0];
    let coordinator = items(compose, &["services", "coordinator", "command"]);
    // A fixed --output makes every run replace the last one's results.
    assert!(
        !coordinator
            .iter()
            .filter_map(Value::as_str)
            .any(|arg| arg.starts_with("--output")),
        "the coordinator's results must be named per run (no fixed --output)"
    );
}

#[test]
fn the_compose_file_leaves_the_run_settings_and_their_defaults_to_the_coordinator() {
    // A default written here (the Block Dude task file, its budget) is wrong for every other
    // domain: the five run settings go to the coordinator as variables it reads itself
    // (`cursus coordinator --help`), with no value, so one unset in the shell is unset in the
    // container and the coordinator's own per-domain default applies.
    let compose = &documents(&deploy_dir().join("docker-compose.yml"))[0];
    let coordinator = at(compose, &["services", "coordinator"]).expect("a coordinator service");
    for arg in items(coordinator, &["command"])
        .iter()
        .filter_map(Value::as_str)
    {
        for flag in ["--domain", "--tasks", "--seed", "--budget", "--generator"] {
            assert!(
                !arg.starts_with(flag),
                "the coordinator's command sets {flag} ({arg}): leave it to CURSUS_*"
            );
        }
    }
    for variable in [
        "CURSUS_DOMAIN",
        "CURSUS_TASKS",
        "CURSUS_SEED",
        "CURSUS_BUDGET",
        "CURSUS_GENERATOR",
    ] {
        let value = at(coordinator, &["environment", variable]);
        assert!(
            value.is_some_and(Value::is_null),
            "{variable} must be passed on without a value (a default here overrides the coordinator's), found {value:?}"
        );
    }
}
