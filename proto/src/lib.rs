//! The wire contract of Cursus, package `cursus.v1` (generated from `proto/cursus/v1/cursus.proto`),
//! the one place where wire messages and domain types convert into each other ([`convert`]), and
//! where the shared token comes from ([`token`]).

/// Generated messages, client and server of `cursus.v1`: the committed output of `codegen.rs`
/// (`cargo run -p cursus-proto --example generate` rewrites it; the test below fails until the
/// file is what the `.proto` generates).
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod v1 {
    include!("generated/cursus.v1.rs");
}

/// The protocol version this build speaks (`ProtocolVersion::Current`).
pub const PROTOCOL_VERSION: u32 = v1::ProtocolVersion::Current as u32;

pub mod convert;
pub mod token;

/// The largest policy chunk either side sends in one message (1 MiB).
pub const POLICY_CHUNK_BYTES: usize = 1 << 20;

/// Parent policies up to this size travel inside the assignment (`parent_policy_bytes`).
pub const INLINE_POLICY_BYTES: usize = 64 << 10;

/// The request metadata key by which a worker whose slots are all busy asks, on `PollWork` or on
/// `SubmitResult` with `want_next`, for one job to hold *ahead* of them (design.md §10, "A job
/// held ahead"); its value is [`AHEAD_VALUE`]. Metadata rather than a message field, so the
/// messages (and the Python SDK's generated module) stay as they are: a worker that never sends
/// it sees no change.
pub const AHEAD_METADATA: &str = "cursus-ahead";

/// The value of [`AHEAD_METADATA`].
pub const AHEAD_VALUE: &str = "1";

#[cfg(test)]
#[path = "../codegen.rs"]
mod codegen;

#[cfg(test)]
mod generated_code {
    use std::path::Path;

    #[test]
    fn the_committed_code_is_what_the_proto_generates_now() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let fresh = super::codegen::generate(root).expect("generating the code of the .proto");
        let committed = std::fs::read_to_string(root.join(super::codegen::GENERATED))
            .expect("the committed generated code");
        assert!(
            fresh == committed,
            "{} is not what {} generates now: run `cargo run -p cursus-proto --example generate`",
            super::codegen::GENERATED,
            super::codegen::PROTO
        );
    }
}
