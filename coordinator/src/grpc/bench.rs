//! Benchmarks of the distributed layer (filled in below).
