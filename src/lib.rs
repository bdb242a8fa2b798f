//! vspec makes *virtual concrete specimens* and keeps them in a reproducible database.
//!
//! The physics follows Reischl & Curbach, *Virtual concrete specimens: discrete element
//! simulations of the quasistatic and dynamic material behavior and failure mechanisms of
//! concrete and mortar*. Units are the paper's throughout: g, mm, ms, so that force is N,
//! stress is MPa (N/mm²), energy is mJ (N·mm) and velocity is mm/ms (= m/s).
//!
//! # Determinism contract
//! The same inputs and seed give byte-identical results on every run, on every machine and for
//! any thread count. Only IEEE-exact operations (+ − × ÷ sqrt) are used in the hot paths; there is
//! no clock, no unseeded randomness and no hash-map iteration order in anything stored.
//!
//! # Layout
//! The library does all the work; the `vspec` binary only parses arguments and prints. The
//! library never prints.

pub mod aggregate;
pub mod bench;
pub mod calibrate;
pub mod campaign;
pub mod cavalieri;
pub mod checkpoint;
pub mod cure;
pub mod dem;
pub mod digest;
pub mod error;
pub mod files;
#[cfg(test)]
mod fuzz;
pub mod geometry;
pub mod grading;
pub mod load;
pub mod material;
pub mod objects;
pub mod pack;
pub mod report;
pub mod resources;
pub mod rng;
pub mod runner;
pub mod spall1d;
pub mod specimen;
pub mod store;
pub mod study;

pub use error::{Error, Result};
