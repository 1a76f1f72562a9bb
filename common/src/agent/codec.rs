//! The policy byte format (placeholder while the learners are tested).
