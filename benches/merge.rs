//! The merge of a shard into a big store (docs/cluster.md, "Merging"): a shard of 1,000 small
//! objects (one table of 200 rows each, with lineage and recipes, like a cluster task's
//! aggregates) merged into a store of 10,000. Run with `cargo bench --bench merge`; prints the
//! times as JSON. `MERGE_BENCH_BASE` and `MERGE_BENCH_SHARD` change the sizes.

use std::time::Instant;

use vspec::store::canonical::{Recipe, RecipeValue};
use vspec::store::parquet::ColumnBuf;
use vspec::store::{NewObject, Store};

fn object(k: u64) -> NewObject {
    let n = 200u32;
    NewObject {
        kind: "aggregate",
        layout: "vspec/bench-merge/v1",
        tables: vec![(
            "particles",
            vec![
                ("id", ColumnBuf::U32((0..n).collect())),
                (
                    "d_mm",
                    ColumnBuf::F64((0..n).map(|i| 4.0 + (k * 1000 + u64::from(i)) as f64 * 1e-6).collect()),
                ),
            ],
        )],
        summary: format!("bench object {k}"),
        meta: serde_json::json!({"k": k}),
    }
}

/// Puts objects `range` into `store`, each one's parent the one before (in batches of 1).
fn fill(store: &mut Store, range: std::ops::Range<u64>) {
    let mut parent: Option<String> = None;
    for k in range {
        let recipe = Recipe::new("bench-merge", 1).with("k", RecipeValue::U64(k));
        let parents: Vec<(&str, &str)> = parent.as_deref().map(|p| ("source", p)).into_iter().collect();
        parent = Some(store.put(&object(k), &recipe, &parents).expect("put"));
    }
}

fn size(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    let (base_n, shard_n) = (size("MERGE_BENCH_BASE", 10_000), size("MERGE_BENCH_SHARD", 1_000));
    let dir = tempfile::tempdir().expect("temp dir");
    let (base, shard) = (dir.path().join("base"), dir.path().join("shard"));
    let t = Instant::now();
    fill(&mut Store::open(&base).expect("base"), 0..base_n);
    let fill_s = t.elapsed().as_secs_f64();
    fill(&mut Store::open(&shard).expect("shard"), base_n..base_n + shard_n);
    let src = Store::open_existing(&shard).expect("shard");
    let mut dst = Store::open_existing(&base).expect("base");
    let t = Instant::now();
    let r = dst.merge_from(&src, None).expect("merge");
    let merge_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let again = dst.merge_from(&src, None).expect("merge again");
    let again_s = t.elapsed().as_secs_f64();
    assert_eq!((r.merged.len() as u64, again.already_present.len() as u64), (shard_n, shard_n));
    println!(
        "{}",
        serde_json::json!({
            "workload": format!("merge a shard of {shard_n} objects (200 rows each) into a store of {base_n}"),
            "merge_s": merge_s,
            "merge_again_s": again_s,
            "bytes": r.bytes,
            "fill_base_s": fill_s,
        })
    );
}
