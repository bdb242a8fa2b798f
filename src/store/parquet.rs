//! Writing columnar tables to Parquet, atomically: the file is written under a temporary name
//! beside its destination, synced, then renamed, so a reader never sees half a file.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;

use crate::{Error, Result};

/// The values of one column.
#[derive(Debug, Clone, Copy)]
pub enum ColumnData<'a> {
    /// 64-bit floats.
    F64(&'a [f64]),
    /// Unsigned 32-bit integers.
    U32(&'a [u32]),
}

/// One named column; the name should carry the unit (`t_ms`, `x_mm`).
#[derive(Debug, Clone, Copy)]
pub struct Column<'a> {
    /// Column name.
    pub name: &'a str,
    /// Column values.
    pub data: ColumnData<'a>,
}

impl ColumnData<'_> {
    fn data_type(&self) -> DataType {
        match self {
            Self::F64(_) => DataType::Float64,
            Self::U32(_) => DataType::UInt32,
        }
    }

    fn array(&self) -> ArrayRef {
        match self {
            Self::F64(v) => Arc::new(Float64Array::from(v.to_vec())),
            Self::U32(v) => Arc::new(UInt32Array::from(v.to_vec())),
        }
    }
}

/// Writes `columns` (all of equal length, none nullable) as one Parquet table at `path`.
pub fn write_table(path: &Path, columns: &[Column<'_>]) -> Result<()> {
    let parquet_err =
        |e: &dyn std::fmt::Display| Error::Parquet { path: path.to_path_buf(), message: e.to_string() };
    let schema = Arc::new(Schema::new(
        columns.iter().map(|c| Field::new(c.name, c.data.data_type(), false)).collect::<Vec<_>>(),
    ));
    let arrays = columns.iter().map(|c| c.data.array()).collect::<Vec<_>>();
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| parquet_err(&e))?;
    let props = WriterProperties::builder().set_compression(Compression::SNAPPY).build();
    let tmp = path.with_extension("parquet.tmp");
    let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    let write = || -> Result<()> {
        let mut writer =
            ArrowWriter::try_new(file.try_clone().map_err(|e| Error::io(&tmp, e))?, schema, Some(props))
                .map_err(|e| parquet_err(&e))?;
        writer.write(&batch).map_err(|e| parquet_err(&e))?;
        writer.close().map_err(|e| parquet_err(&e))?;
        file.sync_all().map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    };
    let result = write();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
