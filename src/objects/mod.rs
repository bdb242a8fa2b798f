//! The stored form of each object kind, in one place each: its layout tag, its tables and its
//! catalog metadata. Only the runner and the read-only commands use these (docs/ARCHITECTURE.md).

pub mod specimen;
