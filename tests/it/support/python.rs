//! The Python SDK's side of the integration tests: a virtualenv with `python/` installed (made
//! on first use, reused across runs while `python/` is unchanged), `cursus-worker`
//! processes with their logs captured, and the venv's interpreter for the SDK's own checks.
//!
//! The venv lives in `<target>/tmp/python-venv` and holds `pip install ./python[examples,dev]`
//! (grpcio, protobuf, gymnasium, minigrid, numpy, grpcio-tools); a stamp file beside it records
//! a hash of every file under `python/`, so a rerun with nothing changed starts at once and a
//! changed SDK is installed again. Nothing has to be installed by hand, but `python3` (3.11 or
//! later, with `venv`) and PyPI must be reachable: if either is missing the tests fail, naming it.

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use super::{Process, TOKEN};

/// The repository root.
pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The SDK's folder, `python/`.
pub fn sdk() -> PathBuf {
    repo().join("python")
}

/// An example's folder, `python/examples/<name>`.
pub fn example(name: &str) -> PathBuf {
    sdk().join("examples").join(name)
}

/// The virtualenv with the SDK installed (made or refreshed on first use; see the module docs).
pub fn venv() -> &'static Path {
    static VENV: OnceLock<PathBuf> = OnceLock::new();
    VENV.get_or_init(|| {
        let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("python-venv");
        let stamp = venv.join("cursus-sdk.stamp");
        let wanted = sdk_hash();
        if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str()) {
            return venv;
        }
        if !venv.join("bin/python").exists() {
            run_setup(
                Command::new("python3").args(["-m", "venv"]).arg(&venv),
                "python3 -m venv (is python3 >= 3.11 with venv installed?)",
            );
        }
        // setuptools builds in the source folder: a file left there by an older build would be
        // installed again.
        for stale in ["build", "cursus.egg-info"] {
            let _ = std::fs::remove_dir_all(sdk().join(stale));
        }
        let pip = venv.join("bin/pip");
        let quiet = ["--quiet", "--disable-pip-version-check"];
        run_setup(
            Command::new(&pip)
                .arg("install")
                .args(quiet)
                .arg(format!("{}[examples,dev]", sdk().display())),
            "pip install ./python[examples,dev] (is PyPI reachable?)",
        );
        // The same version number as before: reinstall the package itself so that the changed
        // files are the ones installed.
        run_setup(
            Command::new(&pip)
                .args(["install", "--no-deps", "--force-reinstall"])
                .args(quiet)
                .arg(sdk()),
            "pip install --force-reinstall ./python",
        );
        std::fs::write(&stamp, &wanted).expect("write the venv stamp");
        venv
    })
}

/// The venv's interpreter.
pub fn python() -> PathBuf {
    venv().join("bin/python")
}

fn run_setup(command: &mut Command, what: &str) {
    let output = command
        .current_dir(repo())
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|error| panic!("{what}: cannot start: {error}"));
    assert!(
        output.status.success(),
        "{what} failed ({}):\n{}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// A hash of every file under `python/` (paths and contents; caches, dot files and build output
/// left out).
fn sdk_hash() -> String {
    fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap_or_else(|error| panic!("{}: {error}", dir.display()))
            .map(|entry| entry.unwrap().path())
            .collect();
        entries.sort();
        for path in entries {
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with('.')
                || name == "__pycache__"
                || name == "build"
                || name.ends_with(".egg-info")
            {
                continue;
            }
            if path.is_dir() {
                walk(&path, files);
            } else {
                files.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(&sdk(), &mut files);
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    for file in files {
        file.strip_prefix(sdk()).unwrap().hash(&mut hasher);
        std::fs::read(&file).unwrap().hash(&mut hasher);
    }
    format!("{:016x}\n", hasher.finish())
}

/// Starts `cursus-worker` named `name` for the coordinator on `port`, serving `class`
/// (`module:Class`) with `module_dirs` on its Python path, the shared token in `CURSUS_TOKEN`
/// (unless `extra_env` sets it), then the flags `extra`.
pub fn python_worker(
    dir: &Path,
    port: u16,
    name: &str,
    module_dirs: &[&Path],
    class: &str,
    extra: &[&str],
    extra_env: &[(&str, &str)],
) -> Process {
    let url = format!("http://127.0.0.1:{port}");
    let mut command = Command::new(venv().join("bin/cursus-worker"));
    command
        .args(["--coordinator", &url, "--name", name])
        .args(extra)
        .arg(class)
        .current_dir(dir)
        .env("CURSUS_TOKEN", TOKEN)
        .env(
            "PYTHONPATH",
            std::env::join_paths(module_dirs).expect("module folders join"),
        )
        .env("PYTHONUNBUFFERED", "1");
    for (key, value) in extra_env {
        command.env(key, value);
    }
    Process::spawn_command(name, command)
}

/// Runs the venv's Python on `args` in `dir`; returns (success, stdout, stderr).
pub fn run_python(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let output = Command::new(python())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("the venv's python starts");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}
