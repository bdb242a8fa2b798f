//! Whole-workload benchmarks (`vspec bench …`).

pub mod pour;
