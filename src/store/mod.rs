//! Storage of tables and objects. For now: writing columnar tables to Parquet files.

pub mod parquet;
