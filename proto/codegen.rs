//! Generates the Rust code of `cursus/v1/cursus.proto`: its messages (prost) and its gRPC client
//! and server (tonic), with protox as the compiler (pure Rust: no system `protoc`).
//!
//! The output is committed as `src/generated/cursus.v1.rs`, so that building Cursus compiles no
//! protobuf compiler (protox, prost-reflect, logos, regex, miette, prettyplease, prost-build and
//! their dependencies: 41 crates, 39 CPU-seconds of a fresh release build, docs/benchmarks.md
//! "Build times"). Shared by `examples/generate.rs`, which rewrites the committed file, and the
//! unit test that fails when the committed file is not what the `.proto` generates now (the same
//! pattern as the Python SDK's `tools/generate_stubs.py --check`).

use std::path::Path;

/// The `.proto` file, relative to the crate's root.
pub const PROTO: &str = "cursus/v1/cursus.proto";

/// The committed output, relative to the crate's root.
pub const GENERATED: &str = "src/generated/cursus.v1.rs";

/// The code generated from [`PROTO`] now (the crate's root is `crate_root`).
pub fn generate(crate_root: &Path) -> Result<String, Box<dyn std::error::Error>> {
    let descriptors = protox::compile([PROTO], [crate_root])?;
    let out = tempfile::tempdir()?;
    tonic_prost_build::configure()
        .build_client(true)
        .build_server(true)
        .out_dir(out.path())
        .compile_fds(descriptors)?;
    let code = std::fs::read_to_string(out.path().join("cursus.v1.rs"))?;
    Ok(format!("{HEADER}{code}"))
}

/// The first lines of the committed file.
const HEADER: &str = "// Generated from proto/cursus/v1/cursus.proto by tonic-prost-build (protox as the compiler);\n\
// do not edit. After a change to the .proto, rewrite it with\n\
// `cargo run -p cursus-proto --example generate`; a unit test of cursus-proto fails until then.\n\n";
