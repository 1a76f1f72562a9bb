//! Every message a worker sends the coordinator, decoded from arbitrary bytes and, when it
//! decodes, put through the checks the service runs on it before it trusts anything
//! (`coordinator/src/grpc/service.rs`): the worker's name, the served domains, a result header's
//! numbers and the child policy's bytes (decoded, and checked against each domain's learner).
//! Nothing may panic; every refusal is a typed error.
//!
//! The first byte picks the message (one per request of the `Coordinator` service, including the
//! client stream's `ResultChunk`); the rest is its protobuf encoding.
#![no_main]

use cursus_common::domain::policy_check::check_child_policy;
use cursus_fuzz::shipped;
use cursus_proto::convert::{
    result_from_header, served_domains_from_wire, served_version, worker_name_from_wire,
};
use cursus_proto::v1;
use libfuzzer_sys::fuzz_target;
use prost::Message;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    match kind % 8 {
        0 => {
            if let Ok(request) = v1::RegisterRequest::decode(bytes) {
                let _ = worker_name_from_wire(&request.worker_name);
                if let Ok(served) = served_domains_from_wire(&request.domains) {
                    for task_set in shipped() {
                        let _ = served_version(&served, &task_set.served_domain());
                    }
                }
            }
        }
        1 => {
            let _ = v1::HeartbeatRequest::decode(bytes);
        }
        2 => {
            let _ = v1::PollWorkRequest::decode(bytes);
        }
        3 => {
            let _ = v1::FetchTaskSetRequest::decode(bytes);
        }
        4 => {
            let _ = v1::FetchPolicyRequest::decode(bytes);
        }
        5 => {
            if let Ok(chunk) = v1::ResultChunk::decode(bytes) {
                match chunk.part {
                    Some(v1::result_chunk::Part::Header(header)) => {
                        let _ = result_from_header(&header);
                    }
                    Some(v1::result_chunk::Part::PolicyData(policy)) => {
                        // The check a child policy passes before it is kept, for each domain.
                        for task_set in shipped() {
                            let _ = check_child_policy(task_set.tasks.as_ref(), &policy);
                        }
                    }
                    None => {}
                }
            }
        }
        6 => {
            let _ = v1::LeaveRequest::decode(bytes);
        }
        _ => {
            let _ = v1::HandBackRequest::decode(bytes);
        }
    }
});
