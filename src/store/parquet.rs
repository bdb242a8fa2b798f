//! Columnar tables in Parquet, written atomically: the file is written under a temporary name
//! beside its destination, synced, then renamed, so a reader never sees half a file.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt16Array, UInt32Array,
    UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::files::write_atomically;
use crate::{Error, Result};

/// The values of one column, borrowed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColumnData<'a> {
    /// 64-bit floats.
    F64(&'a [f64]),
    /// Unsigned 32-bit integers.
    U32(&'a [u32]),
    /// Unsigned 16-bit integers.
    U16(&'a [u16]),
    /// UTF-8 strings (result tables: ids, names).
    Str(&'a [String]),
    /// 64-bit floats that may be missing (null: a value that does not apply).
    OptF64(&'a [Option<f64>]),
    /// Unsigned 64-bit integers that may be missing.
    OptU64(&'a [Option<u64>]),
    /// UTF-8 strings that may be missing.
    OptStr(&'a [Option<String>]),
    /// Flags that may be missing.
    OptBool(&'a [Option<bool>]),
}

/// The values of one column, owned (as read back from a file).
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnBuf {
    /// 64-bit floats.
    F64(Vec<f64>),
    /// Unsigned 32-bit integers.
    U32(Vec<u32>),
    /// Unsigned 16-bit integers.
    U16(Vec<u16>),
    /// UTF-8 strings.
    Str(Vec<String>),
}

impl ColumnBuf {
    /// A borrowed view.
    pub fn as_data(&self) -> ColumnData<'_> {
        match self {
            Self::F64(v) => ColumnData::F64(v),
            Self::U32(v) => ColumnData::U32(v),
            Self::U16(v) => ColumnData::U16(v),
            Self::Str(v) => ColumnData::Str(v),
        }
    }
}

/// One named column; the name should carry the unit (`t_ms`, `d_mm`).
#[derive(Debug, Clone, Copy)]
pub struct Column<'a> {
    /// Column name.
    pub name: &'a str,
    /// Column values.
    pub data: ColumnData<'a>,
}

impl ColumnData<'_> {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Self::F64(v) => v.len(),
            Self::U32(v) => v.len(),
            Self::U16(v) => v.len(),
            Self::Str(v) => v.len(),
            Self::OptF64(v) => v.len(),
            Self::OptU64(v) => v.len(),
            Self::OptStr(v) => v.len(),
            Self::OptBool(v) => v.len(),
        }
    }

    /// True if there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value at `row` as text (a form that reads back exactly; empty for a null).
    pub fn display(&self, row: usize) -> String {
        match self {
            Self::F64(v) => format!("{}", v[row]),
            Self::U32(v) => v[row].to_string(),
            Self::U16(v) => v[row].to_string(),
            Self::Str(v) => v[row].clone(),
            Self::OptF64(v) => v[row].map(|x| format!("{x:?}")).unwrap_or_default(),
            Self::OptU64(v) => v[row].map(|x| x.to_string()).unwrap_or_default(),
            Self::OptStr(v) => v[row].clone().unwrap_or_default(),
            Self::OptBool(v) => v[row].map(|x| x.to_string()).unwrap_or_default(),
        }
    }

    /// Whether the column may hold nulls.
    fn nullable(&self) -> bool {
        matches!(self, Self::OptF64(_) | Self::OptU64(_) | Self::OptStr(_) | Self::OptBool(_))
    }

    fn data_type(&self) -> DataType {
        match self {
            Self::F64(_) => DataType::Float64,
            Self::U32(_) => DataType::UInt32,
            Self::U16(_) => DataType::UInt16,
            Self::Str(_) => DataType::Utf8,
            Self::OptF64(_) => DataType::Float64,
            Self::OptU64(_) => DataType::UInt64,
            Self::OptStr(_) => DataType::Utf8,
            Self::OptBool(_) => DataType::Boolean,
        }
    }

    fn array(&self) -> ArrayRef {
        match self {
            Self::F64(v) => Arc::new(Float64Array::from(v.to_vec())),
            Self::U32(v) => Arc::new(UInt32Array::from(v.to_vec())),
            Self::U16(v) => Arc::new(UInt16Array::from(v.to_vec())),
            Self::Str(v) => Arc::new(StringArray::from(v.to_vec())),
            Self::OptF64(v) => Arc::new(Float64Array::from(v.to_vec())),
            Self::OptU64(v) => Arc::new(UInt64Array::from(v.to_vec())),
            Self::OptStr(v) => Arc::new(StringArray::from(v.to_vec())),
            Self::OptBool(v) => Arc::new(BooleanArray::from(v.to_vec())),
        }
    }
}

fn parquet_err(path: &Path, e: &dyn std::fmt::Display) -> Error {
    Error::Parquet { path: path.to_path_buf(), message: e.to_string() }
}

/// Writes `columns` (all of equal length; only the `Opt` kinds nullable) as one Parquet table at `path`, with
/// `metadata` as the file's key–value metadata. The data reach the disk (fsync) before the rename.
pub fn write_table(path: &Path, columns: &[Column<'_>], metadata: &[(&str, &str)]) -> Result<()> {
    // The metadata go both into the Arrow schema (embedded by the writer; pyarrow's
    // `schema.metadata`) and into the file's key–value metadata (DuckDB, `parquet-tools`).
    let schema = Arc::new(Schema::new_with_metadata(
        columns.iter().map(|c| Field::new(c.name, c.data.data_type(), c.data.nullable())).collect::<Vec<_>>(),
        metadata
            .iter()
            .map(|(k, v)| ((*k).to_string(), (*v).to_string()))
            .collect::<std::collections::HashMap<_, _>>(),
    ));
    let arrays = columns.iter().map(|c| c.data.array()).collect::<Vec<_>>();
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| parquet_err(path, &e))?;
    let kv = metadata.iter().map(|(k, v)| KeyValue::new((*k).to_string(), (*v).to_string())).collect();
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_key_value_metadata(Some(kv))
        .build();
    write_atomically(path, |file| {
        let mut writer =
            ArrowWriter::try_new(file, schema, Some(props)).map_err(|e| parquet_err(path, &e))?;
        writer.write(&batch).map_err(|e| parquet_err(path, &e))?;
        writer.close().map_err(|e| parquet_err(path, &e))?;
        Ok(())
    })
}

/// A table read back: its columns in file order and the file's key–value metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct TableBuf {
    /// (name, values) in the file's column order.
    pub columns: Vec<(String, ColumnBuf)>,
    /// Key–value metadata.
    pub metadata: Vec<(String, String)>,
}

impl TableBuf {
    /// The metadata value of `key`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<&ColumnBuf> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }
}

/// Reads a whole table written by [`write_table`].
pub fn read_table(path: &Path) -> Result<TableBuf> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| parquet_err(path, &e))?;
    let schema = builder.schema().clone();
    let mut metadata: Vec<(String, String)> =
        schema.metadata().iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    for e in builder.metadata().file_metadata().key_value_metadata().into_iter().flatten() {
        if e.key != "ARROW:schema" && !metadata.iter().any(|(k, _)| *k == e.key) {
            metadata.push((e.key.clone(), e.value.clone().unwrap_or_default()));
        }
    }
    metadata.sort();
    let mut columns: Vec<(String, ColumnBuf)> = schema
        .fields()
        .iter()
        .map(|f| {
            let buf = match f.data_type() {
                DataType::Float64 => Ok(ColumnBuf::F64(Vec::new())),
                DataType::UInt32 => Ok(ColumnBuf::U32(Vec::new())),
                DataType::UInt16 => Ok(ColumnBuf::U16(Vec::new())),
                DataType::Utf8 => Ok(ColumnBuf::Str(Vec::new())),
                other => Err(parquet_err(path, &format!("column {}: unsupported type {other}", f.name()))),
            }?;
            Ok((f.name().clone(), buf))
        })
        .collect::<Result<_>>()?;
    let reader = builder.build().map_err(|e| parquet_err(path, &e))?;
    for batch in reader {
        let batch = batch.map_err(|e| parquet_err(path, &e))?;
        for (i, (name, buf)) in columns.iter_mut().enumerate() {
            let array = batch.column(i);
            if array.null_count() > 0 {
                return Err(parquet_err(path, &format!("column {name} has nulls")));
            }
            let any = array.as_any();
            let ok = match buf {
                ColumnBuf::F64(v) => {
                    any.downcast_ref::<Float64Array>().map(|a| v.extend_from_slice(a.values()))
                }
                ColumnBuf::U32(v) => {
                    any.downcast_ref::<UInt32Array>().map(|a| v.extend_from_slice(a.values()))
                }
                ColumnBuf::U16(v) => {
                    any.downcast_ref::<UInt16Array>().map(|a| v.extend_from_slice(a.values()))
                }
                ColumnBuf::Str(v) => any
                    .downcast_ref::<StringArray>()
                    .map(|a| v.extend(a.iter().map(|s| s.unwrap_or("").to_string()))),
            };
            ok.ok_or_else(|| parquet_err(path, &format!("column {name}: unexpected array type")))?;
        }
    }
    Ok(TableBuf { columns, metadata })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optional_columns_are_nullable_and_their_nulls_are_nulls_in_the_file() {
        use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("n.parquet");
        let (x, n) = ([Some(1.5), None, Some(-0.0)], [None, Some(3u64), Some(u64::MAX)]);
        let t = [Some("a".to_string()), Some(String::new()), None];
        let b = [Some(true), None, Some(false)];
        let cols = [
            Column { name: "x", data: ColumnData::OptF64(&x) },
            Column { name: "n", data: ColumnData::OptU64(&n) },
            Column { name: "t", data: ColumnData::OptStr(&t) },
            Column { name: "b", data: ColumnData::OptBool(&b) },
        ];
        write_table(&path, &cols, &[]).unwrap();
        let file = std::fs::File::open(&path).unwrap();
        let batch =
            ParquetRecordBatchReaderBuilder::try_new(file).unwrap().build().unwrap().next().unwrap().unwrap();
        let xs = batch.column(0).as_any().downcast_ref::<Float64Array>().unwrap();
        let ns = batch.column(1).as_any().downcast_ref::<UInt64Array>().unwrap();
        assert!(batch.schema().field(0).is_nullable() && batch.schema().field(1).is_nullable());
        assert_eq!(xs.iter().collect::<Vec<_>>(), x.to_vec());
        assert_eq!(ns.iter().collect::<Vec<_>>(), n.to_vec());
        let ts = batch.column(2).as_any().downcast_ref::<StringArray>().unwrap();
        assert_eq!(ts.iter().collect::<Vec<_>>(), [Some("a"), Some(""), None]);
        let bs = batch.column(3).as_any().downcast_ref::<BooleanArray>().unwrap();
        assert_eq!(bs.iter().collect::<Vec<_>>(), b.to_vec());
        assert_eq!((cols[0].data.display(1), cols[1].data.display(0)), (String::new(), String::new()));
    }

    #[test]
    fn a_table_round_trips_bit_for_bit_with_its_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parquet");
        let d = [1.0, f64::MIN_POSITIVE, -0.0, 1e300, std::f64::consts::PI];
        let id = [0u32, 1, 2, 3, u32::MAX];
        let class = [1u16, 2, 3, 4, u16::MAX];
        let labels: Vec<String> = ["a", "", "ü,\"x\"", "4", "fünf"].iter().map(|s| s.to_string()).collect();
        let cols = [
            Column { name: "id", data: ColumnData::U32(&id) },
            Column { name: "d_mm", data: ColumnData::F64(&d) },
            Column { name: "class", data: ColumnData::U16(&class) },
            Column { name: "name", data: ColumnData::Str(&labels) },
        ];
        write_table(&path, &cols, &[("vspec.layout", "vspec/test/v1")]).unwrap();
        let t = read_table(&path).unwrap();
        assert_eq!(t.meta("vspec.layout"), Some("vspec/test/v1"));
        let names: Vec<&str> = t.columns.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["id", "d_mm", "class", "name"]);
        match t.column("d_mm") {
            Some(ColumnBuf::F64(v)) => assert!(v.iter().zip(&d).all(|(a, b)| a.to_bits() == b.to_bits())),
            other => panic!("{other:?}"),
        }
        assert_eq!(t.column("id"), Some(&ColumnBuf::U32(id.to_vec())));
        assert_eq!(t.column("class"), Some(&ColumnBuf::U16(class.to_vec())));
        assert_eq!(t.column("name"), Some(&ColumnBuf::Str(labels.clone())));
        assert!(!crate::files::temporary_for(&path).exists());
    }
}
