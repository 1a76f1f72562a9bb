//! The deployment manifests in `deploy/`, checked offline: the Kubernetes manifests of
//! `deploy/k8s/` (parsed as YAML, their kustomizations followed by hand, since `kubectl kustomize`
//! may not be installed) keep the invariants that make a run on a cluster work, end by itself and
//! pass Pod Security "restricted"; the run settings they mount parse and validate as the commands
//! read them; the image's user is the pods' user; and the compose file works without its secrets
//! set. (Schema validation of the same manifests, and of `kubectl kustomize`'s output where kubectl
//! is installed: `.ci/run`, with `kubernetes-validate`. The compose and Slurm deployments are run
//! for real by `deploy/docker/compose-smoke.sh` and `deploy/slurm/slurm-test.sh`.)

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use cursus_common::config_file::ConfigFile;
use cursus_coordinator::grpc::config::{ServerConfig, ServerOptions};
use cursus_coordinator::run_config::{RunConfig, RunOptions};
use cursus_worker::config::{WorkerConfig, WorkerOptions};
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

fn k8s_dir() -> PathBuf {
    deploy_dir().join("k8s")
}

/// The image's user and group (deploy/docker/Dockerfile's `USER`), which every pod runs as.
const IMAGE_UID: u64 = 1000;

/// Where the pods mount the ConfigMap of the run settings.
const CONFIG_DIR: &str = "/etc/cursus";

/// The kustomization.yaml of `dir`.
fn kustomization(dir: &Path) -> Value {
    documents(&dir.join("kustomization.yaml"))
        .into_iter()
        .next()
        .unwrap_or_else(|| panic!("{}: empty kustomization.yaml", dir.display()))
}

/// The resources the kustomization of `dir` lists, read from their files, following listed
/// directories (kustomizations themselves) as kustomize does; names and generators left as written.
fn resources_of(dir: &Path) -> Vec<Value> {
    items(&kustomization(dir), &["resources"])
        .iter()
        .flat_map(|entry| {
            let path = dir.join(entry.as_str().expect("resource path"));
            if path.is_dir() {
                resources_of(&path)
            } else {
                documents(&path)
            }
        })
        .collect()
}

/// The resources `kubectl apply -k deploy/k8s` creates from files (the first search included).
fn kubernetes_resources() -> Vec<Value> {
    resources_of(&k8s_dir())
}

/// The on-demand manifests of `deploy/k8s/tools/`.
fn tool_resources() -> Vec<Value> {
    let tools = k8s_dir().join("tools");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&tools)
        .expect("deploy/k8s/tools")
        .map(|entry| entry.expect("entry").path())
        .filter(|path| {
            path.extension()
                .is_some_and(|extension| extension == "yaml")
        })
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "deploy/k8s/tools/ holds the results reader"
    );
    files.iter().flat_map(|file| documents(file)).collect()
}

/// The YAML files of `dir` other than its kustomization.yaml.
fn manifests_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|error| panic!("{}: {error}", dir.display()))
        .map(|entry| entry.expect("entry").path())
        .filter(|path| {
            path.is_file()
                && path
                    .extension()
                    .is_some_and(|extension| extension == "yaml")
                && !path.ends_with("kustomization.yaml")
        })
        .map(|path| {
            path.file_name()
                .expect("name")
                .to_string_lossy()
                .into_owned()
        })
        .collect()
}

/// The generator entry named `name` of a kustomization's `configMapGenerator` or `secretGenerator`.
fn generator<'a>(kustomization: &'a Value, kind: &str, name: &str) -> &'a Value {
    items(kustomization, &[kind])
        .iter()
        .find(|entry| text(entry, &["name"]) == name)
        .unwrap_or_else(|| panic!("no {kind} entry named {name}"))
}

/// The keys a generator's `files` make (`key=path` or the file's name) with their paths.
fn generated_files(dir: &Path, entry: &Value) -> Vec<(String, PathBuf)> {
    items(entry, &["files"])
        .iter()
        .map(|file| {
            let file = file.as_str().expect("generator file");
            let (key, path) = file.split_once('=').unwrap_or((
                Path::new(file)
                    .file_name()
                    .and_then(|name| name.to_str())
                    .unwrap_or(file),
                file,
            ));
            (key.to_string(), dir.join(path))
        })
        .collect()
}

/// The args of the container running `cursus <subcommand>` in `resources`.
fn container_running<'a>(resources: &'a [Value], subcommand: &str) -> &'a Value {
    let job = job_running(resources, subcommand);
    items(job, &["spec", "template", "spec", "containers"])
        .iter()
        .find(|container| {
            items(container, &["args"])
                .iter()
                .any(|arg| arg.as_str() == Some(subcommand))
        })
        .expect("the container")
}

/// The file of the ConfigMap that `--flag=/etc/cursus/FILE` of `container` names, in `dir`.
fn mounted_setting(dir: &Path, container: &Value, flag: &str) -> PathBuf {
    let args: Vec<&str> = items(container, &["args"])
        .iter()
        .filter_map(Value::as_str)
        .collect();
    let value = args
        .iter()
        .find_map(|arg| arg.strip_prefix(&format!("{flag}=")))
        .unwrap_or_else(|| panic!("container {}: no {flag}=", text(container, &["name"])));
    let file = value
        .strip_prefix(&format!("{CONFIG_DIR}/"))
        .unwrap_or_else(|| panic!("{flag}={value}: not in the ConfigMap's mount {CONFIG_DIR}"));
    dir.join(file)
}

fn read_options<T: ConfigFile>(path: &Path) -> T {
    T::from_file(path).unwrap_or_else(|error| panic!("{}: {error}", path.display()))
}

/// The settings the coordinator and the workers of the first search read, resolved as the
/// commands resolve them (a token given, as the Secret gives one).
fn first_run_settings() -> (RunConfig, ServerConfig, WorkerConfig) {
    let run = k8s_dir().join("run");
    let resources = kubernetes_resources();
    let coordinator = container_running(&resources, "coordinator");
    let worker = container_running(&resources, "worker");
    let token = Some("0123456789abcdef0123456789abcdef".to_string());
    let run_config = RunConfig::resolve(read_options::<RunOptions>(&mounted_setting(
        &run,
        coordinator,
        "--config",
    )))
    .expect("run.toml resolves");
    let server = ServerConfig::resolve(
        read_options::<ServerOptions>(&mounted_setting(&run, coordinator, "--server-config")),
        token.clone(),
    )
    .expect("server.toml resolves");
    let worker = WorkerConfig::resolve(
        read_options::<WorkerOptions>(&mounted_setting(&run, worker, "--config")),
        token,
    )
    .expect("worker.toml resolves");
    (run_config, server, worker)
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

/// Every container of a pod spec, init containers included.
fn all_containers(spec: &Value) -> impl Iterator<Item = &Value> {
    items(spec, &["initContainers"])
        .iter()
        .chain(items(spec, &["containers"]))
}

#[test]
fn kustomization_lists_every_manifest_and_each_exists() {
    // deploy/k8s (what every search shares, and the first search) and deploy/k8s/run (the search):
    // each lists exactly the manifests beside it (on-demand ones go in tools/), and every directory
    // it lists is a kustomization (run/ in deploy/k8s; next-run/ and a user's copies of it, say
    // run-2/, are applied on their own).
    for dir in [k8s_dir(), k8s_dir().join("run")] {
        let kustomization = kustomization(&dir);
        let listed: Vec<&str> = items(&kustomization, &["resources"])
            .iter()
            .map(|file| file.as_str().expect("resource path"))
            .collect();
        assert!(!listed.is_empty(), "{}: lists no resources", dir.display());
        let (directories, files): (Vec<&str>, Vec<&str>) =
            listed.iter().partition(|entry| dir.join(entry).is_dir());
        assert_eq!(
            files
                .into_iter()
                .map(str::to_string)
                .collect::<BTreeSet<_>>(),
            manifests_in(&dir),
            "{}/kustomization.yaml must list exactly the manifests beside it",
            dir.display()
        );
        for directory in directories {
            assert!(
                dir.join(directory).join("kustomization.yaml").is_file(),
                "{}: {directory} is not a kustomization",
                dir.display()
            );
        }
    }
    assert!(
        items(&kustomization(&k8s_dir()), &["resources"])
            .iter()
            .any(|entry| entry.as_str() == Some("run")),
        "deploy/k8s/kustomization.yaml includes the first search, run/"
    );
    // The image every cursus container uses is the one run/kustomization.yaml's `images:` rewrites
    // (the first search and next-run/ both build on run/).
    let images: BTreeSet<String> = items(&kustomization(&k8s_dir().join("run")), &["images"])
        .iter()
        .map(|image| text(image, &["name"]).to_string())
        .collect();
    for (pod, spec) in pod_specs(&kubernetes_resources()) {
        for container in all_containers(spec) {
            let image = text(container, &["image"]);
            let repository = image.split(':').next().unwrap_or("");
            assert!(
                images.contains(repository),
                "{pod}: image {image} is not set by run/kustomization.yaml's images"
            );
        }
    }
}

#[test]
fn the_token_secret_is_generated_from_a_file_git_ignores() {
    let top = kustomization(&k8s_dir());
    let secret = generator(&top, "secretGenerator", "cursus-token");
    let files = generated_files(&k8s_dir(), secret);
    assert_eq!(
        files
            .iter()
            .map(|(key, _)| key.as_str())
            .collect::<Vec<_>>(),
        ["token"],
        "the Secret cursus-token has one key, token, from one file"
    );
    // next-run/ refers to the Secret from another kustomization, where kustomize cannot rewrite a
    // hashed name: the name must stay as written.
    assert_eq!(
        at(secret, &["options", "disableNameSuffixHash"]).and_then(Value::as_bool),
        Some(true),
        "secretGenerator cursus-token: disableNameSuffixHash must be true"
    );
    // The token file is the user's secret: git must ignore it.
    let file = files[0]
        .1
        .strip_prefix(Path::new(env!("CARGO_MANIFEST_DIR")))
        .expect("the token file is in the repository's tree")
        .to_string_lossy()
        .into_owned();
    let ignored = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(".gitignore"))
        .expect(".gitignore");
    assert!(
        ignored
            .lines()
            .any(|line| line.trim_start_matches('/') == file),
        ".gitignore must list {file}, the token the Secret is generated from"
    );
    // Every reference to a Secret, in every pod of the first and the next search, is this one.
    let mut references = 0;
    for (pod, spec) in pod_specs(&kubernetes_resources()) {
        for container in all_containers(spec) {
            for variable in items(container, &["env"]) {
                if let Some(reference) = at(variable, &["valueFrom", "secretKeyRef"]) {
                    references += 1;
                    assert_eq!(
                        (text(reference, &["name"]), text(reference, &["key"])),
                        ("cursus-token", "token"),
                        "{pod}: {} refers to a Secret key the kustomization does not generate",
                        text(variable, &["name"])
                    );
                }
            }
        }
    }
    assert!(
        references >= 2,
        "the coordinator and the workers read the token from the Secret"
    );
}

#[test]
fn run_settings_are_a_config_map_the_commands_read() {
    let run = k8s_dir().join("run");
    let run_kustomization = kustomization(&run);
    let config_map = generator(&run_kustomization, "configMapGenerator", "cursus-run");
    let keys: BTreeSet<String> = generated_files(&run, config_map)
        .into_iter()
        .map(|(key, path)| {
            assert!(
                path.is_file(),
                "configMapGenerator cursus-run: no file {}",
                path.display()
            );
            key
        })
        .collect();
    let resources = kubernetes_resources();
    for subcommand in ["coordinator", "worker"] {
        let job = job_running(&resources, subcommand);
        let spec = at(job, &["spec", "template", "spec"]).expect("pod spec");
        let volume = items(spec, &["volumes"])
            .iter()
            .find(|volume| text(volume, &["configMap", "name"]) == "cursus-run")
            .unwrap_or_else(|| panic!("{}: no volume of the ConfigMap cursus-run", name(job)));
        let container = container_running(&resources, subcommand);
        assert!(
            items(container, &["volumeMounts"]).iter().any(|mount| {
                text(mount, &["name"]) == text(volume, &["name"])
                    && text(mount, &["mountPath"]) == CONFIG_DIR
            }),
            "{}: the ConfigMap cursus-run must be mounted at {CONFIG_DIR}",
            name(job)
        );
        let flags: &[&str] = if subcommand == "coordinator" {
            &["--config", "--server-config"]
        } else {
            &["--config"]
        };
        for flag in flags {
            let file = mounted_setting(&run, container, flag);
            let key = file
                .file_name()
                .expect("file")
                .to_string_lossy()
                .into_owned();
            assert!(
                keys.contains(&key),
                "{}: {flag} names {key}, not a key of cursus-run",
                name(job)
            );
        }
    }
    // The files resolve as the commands resolve them, and say what the manifests rely on.
    let (run_config, server, worker) = first_run_settings();
    let service = resources
        .iter()
        .find(|resource| text(resource, &["kind"]) == "Service")
        .expect("the coordinator's Service");
    let service_port = items(service, &["spec", "ports"])[0]
        .get("port")
        .and_then(Value::as_u64)
        .expect("the Service's port");
    assert_eq!(
        u64::from(server.listen.port()),
        at(&items(service, &["spec", "ports"])[0], &["targetPort"])
            .and_then(Value::as_u64)
            .expect("targetPort"),
        "server.toml's listen port is the Service's targetPort"
    );
    assert!(
        server.listen.ip().is_unspecified(),
        "server.toml must listen on every address, not {}",
        server.listen
    );
    assert_eq!(
        worker.coordinator,
        format!(
            "http://{}:{service_port}",
            text(service, &["metadata", "name"])
        ),
        "worker.toml's coordinator is the Service"
    );
    assert!(run_config.budget.is_some(), "run.toml's budget is finite");
}

#[test]
fn the_next_search_is_the_same_jobs_under_other_names() {
    let next = k8s_dir().join("next-run");
    let overlay = kustomization(&next);
    // Only the search (run/): not the volume, the Service or the Secret, which it shares.
    assert_eq!(
        items(&overlay, &["resources"])
            .iter()
            .filter_map(Value::as_str)
            .collect::<Vec<_>>(),
        ["../run"],
        "next-run/ builds on ../run only"
    );
    let suffix = text(&overlay, &["nameSuffix"]);
    assert!(
        !suffix.is_empty(),
        "next-run/: a nameSuffix (a Job's pod template cannot change)"
    );
    let jobs_of_run = resources_of(&k8s_dir().join("run"));
    let names: Vec<String> = jobs(&jobs_of_run)
        .into_iter()
        .map(|job| format!("{}{suffix}", text(job, &["metadata", "name"])))
        .collect();
    let first: Vec<String> = jobs(&kubernetes_resources())
        .into_iter()
        .map(|job| text(job, &["metadata", "name"]).to_string())
        .collect();
    assert!(
        names.iter().all(|name| !first.contains(name)),
        "next-run/'s Jobs {names:?} must not be named as the first search's {first:?}"
    );
    // Its settings replace run.toml, and resolve.
    let config_map = generator(&overlay, "configMapGenerator", "cursus-run");
    assert_eq!(
        text(config_map, &["behavior"]),
        "merge",
        "next-run/: cursus-run is merged, not a new ConfigMap"
    );
    let files = generated_files(&next, config_map);
    assert!(
        files.iter().any(|(key, _)| key == "run.toml"),
        "next-run/ has its own run.toml"
    );
    for (key, path) in &files {
        assert!(path.is_file(), "next-run/: no file {}", path.display());
        if key == "run.toml" {
            let next_run = RunConfig::resolve(read_options::<RunOptions>(path))
                .expect("next-run/run.toml resolves");
            let (first_run, _, _) = first_run_settings();
            assert_ne!(
                (next_run.seed, next_run.budget),
                (first_run.seed, first_run.budget),
                "next-run/run.toml's example is another search (another seed or budget)"
            );
        }
    }
}

#[test]
fn every_pod_meets_pod_security_restricted() {
    let resources = kubernetes_resources();
    let tools = tool_resources();
    let mut pods = 0;
    for (pod, spec) in pod_specs(&resources).into_iter().chain(pod_specs(&tools)) {
        pods += 1;
        let security = |path: &[&str]| at(spec, &[&["securityContext"], path].concat()).cloned();
        assert_eq!(
            security(&["runAsNonRoot"]).and_then(|v| v.as_bool()),
            Some(true),
            "{pod}: runAsNonRoot"
        );
        assert_eq!(
            security(&["runAsUser"]).and_then(|v| v.as_u64()),
            Some(IMAGE_UID),
            "{pod}: runAsUser must be the image's user (deploy/docker/Dockerfile)"
        );
        assert_eq!(
            security(&["seccompProfile", "type"])
                .and_then(|v| v.as_str().map(str::to_string))
                .as_deref(),
            Some("RuntimeDefault"),
            "{pod}: seccompProfile RuntimeDefault"
        );
        for host in ["hostNetwork", "hostPID", "hostIPC"] {
            assert_ne!(
                spec.get(host).and_then(Value::as_bool),
                Some(true),
                "{pod}: {host}"
            );
        }
        if !items(spec, &["volumes"]).is_empty() {
            assert!(
                security(&["fsGroup"]).is_some(),
                "{pod}: mounts a volume without fsGroup: the non-root user cannot write the cache"
            );
        }
        for container in all_containers(spec) {
            let container_name = text(container, &["name"]);
            let context = |path: &[&str]| at(container, &[&["securityContext"], path].concat());
            assert_eq!(
                context(&["allowPrivilegeEscalation"]).and_then(Value::as_bool),
                Some(false),
                "{pod}, container {container_name}: allowPrivilegeEscalation false"
            );
            assert!(
                context(&["capabilities", "drop"])
                    .and_then(Value::as_sequence)
                    .is_some_and(|drop| drop
                        .iter()
                        .any(|capability| capability.as_str() == Some("ALL"))),
                "{pod}, container {container_name}: capabilities drop ALL"
            );
            assert!(
                context(&["capabilities", "add"]).is_none(),
                "{pod}, container {container_name}: adds capabilities"
            );
            assert_eq!(
                context(&["readOnlyRootFilesystem"]).and_then(Value::as_bool),
                Some(true),
                "{pod}, container {container_name}: readOnlyRootFilesystem"
            );
            assert_ne!(
                context(&["privileged"]).and_then(Value::as_bool),
                Some(true),
                "{pod}: privileged"
            );
            assert_ne!(
                context(&["runAsNonRoot"]).and_then(Value::as_bool),
                Some(false),
                "{pod}: runAsNonRoot overridden"
            );
            assert!(
                context(&["runAsUser"]).is_none_or(|user| user.as_u64() == Some(IMAGE_UID)),
                "{pod}, container {container_name}: runAsUser overridden"
            );
        }
    }
    assert!(
        pods >= 3,
        "the coordinator, the workers and the results reader"
    );
    // With the root file system read-only, what cursus writes has a volume: the coordinator's
    // cache and results in its working directory (the data volume), anything temporary in /tmp.
    for subcommand in ["coordinator", "worker"] {
        let job = job_running(&resources, subcommand);
        let spec = at(job, &["spec", "template", "spec"]).expect("pod spec");
        let container = container_running(&resources, subcommand);
        let volume_of = |path: &str| {
            items(container, &["volumeMounts"])
                .iter()
                .find(|mount| {
                    text(mount, &["mountPath"]) == path
                        && mount.get("readOnly").and_then(Value::as_bool) != Some(true)
                })
                .and_then(|mount| {
                    items(spec, &["volumes"])
                        .iter()
                        .find(|volume| text(volume, &["name"]) == text(mount, &["name"]))
                })
        };
        assert!(
            volume_of("/tmp").is_some_and(|volume| volume.get("emptyDir").is_some()),
            "{}: /tmp must be a writable emptyDir",
            name(job)
        );
        if subcommand == "coordinator" {
            let working = text(container, &["workingDir"]);
            assert!(
                volume_of(working)
                    .is_some_and(|volume| volume.get("persistentVolumeClaim").is_some()),
                "{}: the working directory {working:?} (cache and results) must be the data volume",
                name(job)
            );
        }
    }
}

#[test]
fn the_image_runs_as_the_pods_user_and_is_labelled() {
    let dockerfile = std::fs::read_to_string(deploy_dir().join("docker").join("Dockerfile"))
        .expect("deploy/docker/Dockerfile");
    // The last USER of the final stage, numeric so that runAsNonRoot can check it.
    let user = dockerfile
        .lines()
        .filter_map(|line| line.trim().strip_prefix("USER "))
        .next_back()
        .expect("the Dockerfile sets a USER")
        .trim();
    assert_eq!(
        user,
        format!("{IMAGE_UID}:{IMAGE_UID}"),
        "the Dockerfile's USER is numeric and the pods' runAsUser:runAsGroup"
    );
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
            .expect("Cargo.toml");
    let field = |key: &str| {
        manifest
            .lines()
            .find_map(|line| line.strip_prefix(&format!("{key} = ")))
            .map(|value| value.trim_matches('"').to_string())
            .unwrap_or_else(|| panic!("Cargo.toml: no workspace {key}"))
    };
    for label in [
        "title",
        "description",
        "version",
        "revision",
        "source",
        "licenses",
    ] {
        assert!(
            dockerfile.contains(&format!("org.opencontainers.image.{label}=")),
            "the Dockerfile has no OCI label org.opencontainers.image.{label}"
        );
    }
    let license = field("license");
    assert!(
        dockerfile.contains(&format!("org.opencontainers.image.licenses=\"{license}\"")),
        "the image's license label is Cargo.toml's {license}"
    );
    let version = field("version");
    assert!(
        dockerfile.contains(&format!("ARG VERSION={version}\n")),
        "the Dockerfile's VERSION is Cargo.toml's {version}"
    );
    // The image CI and the compose file use is built by build-image.sh: the same user and labels.
    let script = std::fs::read_to_string(deploy_dir().join("docker").join("build-image.sh"))
        .expect("deploy/docker/build-image.sh");
    assert!(
        script.contains(&format!("USER {IMAGE_UID}:{IMAGE_UID}")),
        "build-image.sh must set the same USER as the Dockerfile"
    );
    for label in ["title", "description", "version", "revision", "licenses"] {
        assert!(
            script.contains(&format!("LABEL org.opencontainers.image.{label}=")),
            "build-image.sh has no OCI label org.opencontainers.image.{label}"
        );
    }
    assert!(
        script.contains(&format!("org.opencontainers.image.licenses=\"{license}\"")),
        "build-image.sh's license label is Cargo.toml's {license}"
    );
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
    let (_, server, _) = first_run_settings();
    for probe in ["livenessProbe", "readinessProbe"] {
        assert_eq!(
            at(container, &[probe, "grpc", "port"]).and_then(Value::as_u64),
            Some(u64::from(server.listen.port())),
            "{}: {probe} on the gRPC health service (the port server.toml listens on)",
            name(coordinator)
        );
    }
    // Worker pods may wait minutes for a node: the default 60 s with no live worker is too short.
    // (server.toml's no_worker_grace, unless a flag overrides it.)
    let grace = flag_value(items(container, &["args"]), "--no-worker-grace")
        .unwrap_or(server.no_worker_grace.as_secs_f64());
    assert!(
        grace >= 300.0,
        "{}: no_worker_grace must be at least 300 s, is {grace}",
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
    let (_, _, worker) = first_run_settings();
    // The worker's own default give_up_after is 300 s; a smaller value would make workers leave
    // while a coordinator pod is being rescheduled. (worker.toml's, unless a flag overrides it.)
    let give_up = flag_value(args, "--give-up-after").unwrap_or(worker.give_up_after.as_secs_f64());
    assert!(
        give_up >= 300.0,
        "{}: give_up_after {give_up} s is below 300 s",
        name(workers)
    );
    let drain_grace = flag_value(args, "--drain-grace").unwrap_or(worker.drain_grace.as_secs_f64());
    let termination_grace = at(spec, &["terminationGracePeriodSeconds"])
        .and_then(Value::as_f64)
        .unwrap_or(30.0);
    assert!(
        termination_grace > drain_grace,
        "{}: terminationGracePeriodSeconds {termination_grace} must exceed drain_grace {drain_grace}",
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

#[test]
fn prometheus_finds_the_coordinators_metrics_where_server_toml_serves_them() {
    let (_, server, _) = first_run_settings();
    let metrics = server
        .metrics_listen
        .expect("server.toml sets metrics_listen");
    assert!(
        metrics.ip().is_unspecified(),
        "the metrics endpoint must listen on every address, not {metrics}"
    );
    assert_ne!(metrics.port(), server.listen.port());
    let port = metrics.port().to_string();
    // The annotations of the usual kubernetes_sd relabelling, on the pod and on the Service.
    let assert_annotated = |what: &str, metadata: &Value| {
        for (key, value) in [
            ("prometheus.io/scrape", "true"),
            ("prometheus.io/port", port.as_str()),
            ("prometheus.io/path", "/metrics"),
        ] {
            assert_eq!(
                text(metadata, &["annotations", key]),
                value,
                "{what}: annotation {key}"
            );
        }
    };
    let resources = kubernetes_resources();
    let job = job_running(&resources, "coordinator");
    assert_annotated(
        &name(job),
        at(job, &["spec", "template", "metadata"]).expect("the pod's metadata"),
    );
    let container = container_running(&resources, "coordinator");
    let named_port = |ports: &[Value], key: &str| {
        ports
            .iter()
            .find(|entry| text(entry, &["name"]) == "metrics")
            .and_then(|entry| at(entry, &[key]))
            .and_then(Value::as_u64)
    };
    assert_eq!(
        named_port(items(container, &["ports"]), "containerPort"),
        Some(u64::from(metrics.port())),
        "the coordinator container's port `metrics`"
    );
    let service = resources
        .iter()
        .find(|resource| text(resource, &["kind"]) == "Service")
        .expect("the coordinator's Service");
    assert_annotated(
        &name(service),
        at(service, &["metadata"]).expect("metadata"),
    );
    assert_eq!(
        named_port(items(service, &["spec", "ports"]), "targetPort"),
        Some(u64::from(metrics.port())),
        "the Service's port `metrics`"
    );
    // Compose serves it too, published on the host's loopback only (the endpoint has no token).
    let compose = &documents(&deploy_dir().join("docker-compose.yml"))[0];
    let coordinator = at(compose, &["services", "coordinator"]).expect("a coordinator service");
    let listen = items(coordinator, &["command"])
        .iter()
        .filter_map(Value::as_str)
        .find_map(|arg| arg.strip_prefix("--metrics-listen="))
        .expect("the compose coordinator serves metrics");
    let listen: std::net::SocketAddr = listen.parse().expect("an address");
    let published: Vec<&str> = items(coordinator, &["ports"])
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(published, [format!("127.0.0.1::{}", listen.port())]);
}
