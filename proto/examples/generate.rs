//! Rewrites `proto/src/generated/cursus.v1.rs` from `proto/cursus/v1/cursus.proto`:
//!
//! ```text
//! cargo run -p cursus-proto --example generate
//! ```
//!
//! Run it after changing the `.proto` (and regenerate the Python SDK's module too,
//! `python python/tools/generate_stubs.py`).

// A developer's tool: it reports what it wrote on stdout.
#![allow(clippy::print_stdout)]

#[path = "../codegen.rs"]
mod codegen;

use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let code = codegen::generate(root)?;
    let path = root.join(codegen::GENERATED);
    std::fs::write(&path, code)?;
    println!("wrote {}", path.display());
    Ok(())
}
