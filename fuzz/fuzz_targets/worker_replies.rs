//! Every reply a worker takes from a coordinator, decoded from arbitrary bytes and, when it
//! decodes, put through the conversions the worker runs before it evaluates anything
//! (`worker/src/fetch.rs`, `cursus_proto::convert`): the domain, the settings, the curriculum
//! against the shipped task set, a fetched task file's content, a fetched policy. Nothing may
//! panic; every refusal is a typed error.
//!
//! The first byte picks the message; the rest is its protobuf encoding.
#![no_main]

use cursus_common::agent::codec::decode_policy;
use cursus_common::task_set::TaskSet;
use cursus_fuzz::shipped_of;
use cursus_proto::convert::{curriculum_from_wire, domain_from_wire, settings_from_wire};
use cursus_proto::v1;
use libfuzzer_sys::fuzz_target;
use prost::Message;

/// What the worker checks in an assignment's evaluation before it fetches anything.
fn check_evaluation(evaluation: &v1::Evaluation) {
    let Ok(domain) = domain_from_wire(&evaluation.domain) else {
        return;
    };
    if let Some(settings) = &evaluation.settings {
        let _ = settings_from_wire(settings, domain);
    }
    if domain.domain().evaluated_in_process() {
        let _ = curriculum_from_wire(shipped_of(domain), &evaluation.curriculum);
    }
    let _ = decode_policy(&evaluation.parent_policy_bytes);
}

fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    match kind % 6 {
        0 => {
            let _ = v1::RegisterReply::decode(bytes);
        }
        1 => {
            let _ = v1::HeartbeatReply::decode(bytes);
        }
        2 => {
            if let Ok(reply) = v1::PollWorkReply::decode(bytes) {
                if let Some(evaluation) = reply.assignment.and_then(|a| a.evaluation) {
                    check_evaluation(&evaluation);
                }
            }
        }
        3 => {
            if let Ok(reply) = v1::SubmitResultReply::decode(bytes) {
                if let Some(evaluation) = reply.next_assignment.and_then(|a| a.evaluation) {
                    check_evaluation(&evaluation);
                }
            }
        }
        4 => {
            if let Ok(content) = v1::TaskSetContent::decode(bytes) {
                if let Ok(domain) = domain_from_wire(&content.domain) {
                    let _ = TaskSet::parse(domain, &content.origin, content.content);
                }
            }
        }
        _ => {
            if let Ok(chunk) = v1::PolicyChunk::decode(bytes) {
                let _ = decode_policy(&chunk.data);
            }
        }
    }
});
