//! Whole-workload benchmarks (`vspec bench …`).

pub mod grid;
pub mod pour;
