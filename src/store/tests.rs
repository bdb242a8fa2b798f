//! The store: round trips, memoization, prefixes, verification and crash leftovers.

use super::*;
use crate::store::canonical::RecipeValue;

fn object(values: &[f64]) -> NewObject {
    NewObject {
        kind: "aggregate",
        layout: "vspec/test/v1",
        tables: vec![(
            "particles",
            vec![
                ("id", ColumnBuf::U32((0..values.len() as u32).collect())),
                ("d_mm", ColumnBuf::F64(values.to_vec())),
            ],
        )],
        summary: format!("{} values", values.len()),
        meta: serde_json::json!({"n": values.len()}),
    }
}

fn recipe(seed: u64) -> Recipe {
    Recipe::new("test", 1).with("seed", RecipeValue::U64(seed))
}

#[test]
fn an_object_round_trips_and_its_file_hashes_to_its_id() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    let obj = object(&[1.0, 2.5, 3.25]);
    let id = store.put(&obj, &recipe(1), &[]).unwrap();
    assert_eq!(id, obj.id());
    assert_eq!(id.len(), 64);
    assert_eq!(store.recipe_object(&recipe(1).key()).unwrap().as_deref(), Some(id.as_str()));
    let rec = store.object(&id).unwrap();
    assert_eq!(rec.summary, "3 values");
    assert_eq!(rec.tables[0].file, format!("objects/{}/{id}.particles.parquet", &id[..2]));
    assert_eq!(rec.tables[0].rows, 3);
    let t = store.read(&id, "particles").unwrap();
    assert_eq!(t.column("d_mm"), Some(&ColumnBuf::F64(vec![1.0, 2.5, 3.25])));
    assert_eq!(t.meta("vspec.id"), Some(id.as_str()));
    let report = store.verify().unwrap();
    assert_eq!(report.ok, vec![id]);
    assert!(report.is_clean());
}

#[test]
fn the_same_content_from_two_recipes_is_one_object_with_two_recipes() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    let a = store.put(&object(&[1.0]), &recipe(1), &[]).unwrap();
    let b = store.put(&object(&[1.0]), &recipe(2), &[]).unwrap();
    assert_eq!(a, b);
    assert_eq!(store.list(None).unwrap().len(), 1);
    assert_eq!(store.object(&a).unwrap().recipes.len(), 2);
    let c = store.put(&object(&[2.0]), &recipe(3), &[("source", &a)]).unwrap();
    assert_ne!(a, c);
    assert_eq!(store.object(&c).unwrap().parents, vec![Parent { role: "source".into(), id: a.clone() }]);
    // Reopening applies no migration twice and keeps everything.
    drop(store);
    let store = Store::open_existing(dir.path()).unwrap();
    assert_eq!(store.list(Some("aggregate")).unwrap().len(), 2);
    assert_eq!(store.list(Some("specimen")).unwrap().len(), 0);
}

#[test]
fn prefixes_resolve_uniquely_or_say_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    let ids: Vec<String> =
        (0..40).map(|i| store.put(&object(&[i as f64]), &recipe(i), &[]).unwrap()).collect();
    let id = &ids[0];
    assert_eq!(&store.resolve(&id[..12]).unwrap(), id);
    assert_eq!(&store.resolve(&id.to_uppercase()).unwrap(), id);
    // 40 ids share some first hex digit: that one-character prefix is ambiguous.
    let mut counts = [0usize; 16];
    ids.iter().for_each(|i| counts[usize::from_str_radix(&i[..1], 16).unwrap()] += 1);
    let digit = counts.iter().position(|&c| c > 1).unwrap();
    let prefix = format!("{digit:x}");
    assert!(matches!(store.resolve(&prefix), Err(Error::Ambiguous { count, .. }) if count == counts[digit]));
    let absent = (0..16).map(|d| format!("{d:x}")).find(|p| !ids.iter().any(|i| i.starts_with(p.as_str())));
    if let Some(p) = absent {
        assert!(matches!(store.resolve(&p), Err(Error::NotFound(_))));
    }
    assert!(matches!(store.resolve("xyz"), Err(Error::InvalidParameter { .. })));
}

#[test]
fn verify_finds_tampered_missing_and_orphan_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    let a = store.put(&object(&[1.0, 2.0]), &recipe(1), &[]).unwrap();
    let b = store.put(&object(&[3.0]), &recipe(2), &[]).unwrap();
    // Tamper: rewrite a's file with other values under the same name.
    let fa = dir.path().join(&store.object(&a).unwrap().tables[0].file);
    let vals = [1.0, 2.0000001];
    let ids = [0u32, 1];
    write_table(
        &fa,
        &[
            parquet::Column { name: "id", data: ColumnData::U32(&ids) },
            parquet::Column { name: "d_mm", data: ColumnData::F64(&vals) },
        ],
        &[],
    )
    .unwrap();
    std::fs::remove_file(dir.path().join(&store.object(&b).unwrap().tables[0].file)).unwrap();
    std::fs::write(dir.path().join("objects/ab.particles.parquet.tmp"), b"half").unwrap();
    let r = store.verify().unwrap();
    assert_eq!(r.mismatch.len(), 1);
    assert_eq!(r.mismatch[0].id, a);
    assert_eq!(
        r.missing,
        vec![Missing { id: b.clone(), file: store.object(&b).unwrap().tables[0].file.clone() }]
    );
    assert_eq!(r.orphan, vec!["objects/ab.particles.parquet.tmp".to_string()]);
    assert!(!r.is_clean());
}

#[test]
fn verify_finds_a_flipped_byte_anywhere_and_a_row_naming_another_objects_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    let a = store.put(&object(&[1.0, 2.0, 3.0]), &recipe(1), &[]).unwrap();
    let b = store.put(&object(&[4.0, 5.0]), &recipe(2), &[]).unwrap();
    let file = dir.path().join(&store.object(&a).unwrap().tables[0].file);
    let good = std::fs::read(&file).unwrap();
    // Every byte of the file, flipped one at a time (in steps, to keep the test short).
    for k in (0..good.len()).step_by(7) {
        let mut bad = good.clone();
        bad[k] ^= 0x20;
        std::fs::write(&file, &bad).unwrap();
        let r = store.verify().unwrap();
        assert_eq!(r.mismatch.len(), 1, "byte {k} of {} flipped: {r:?}", good.len());
        assert_eq!(r.mismatch[0].id, a);
    }
    std::fs::write(&file, &good).unwrap();
    assert!(store.verify().unwrap().is_clean());
    // a's row names b's file.
    let fb = store.object(&b).unwrap().tables[0].file.clone();
    store
        .conn
        .execute("UPDATE object_tables SET file = ?1 WHERE object_id = ?2", params![fb, a])
        .unwrap_err();
    store.conn.execute("DELETE FROM object_tables WHERE object_id = ?1", [&b]).unwrap();
    store.conn.execute("UPDATE object_tables SET file = ?1 WHERE object_id = ?2", params![fb, a]).unwrap();
    let r = store.verify().unwrap();
    assert!(r.mismatch.iter().any(|m| m.id == a && m.found.contains("named for another object")), "{r:?}");
    // (b, left without table rows, no longer gives its id either; a's own file is an orphan.)
    assert!(r.mismatch.iter().any(|m| m.id == b), "{r:?}");
}

#[test]
fn gc_removes_orphans_and_stale_checkpoints_only() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    let a = store.put(&object(&[1.0]), &recipe(1), &[]).unwrap();
    std::fs::write(dir.path().join("objects/ab/half.particles.parquet.tmp"), b"half").unwrap_or_else(|_| {
        std::fs::create_dir_all(dir.path().join("objects/ab")).unwrap();
        std::fs::write(dir.path().join("objects/ab/half.particles.parquet.tmp"), b"half").unwrap();
    });
    // A checkpoint of finished work (stale), one of a run still to resume (kept), and junk that
    // is not a checkpoint (stale once older than the grace time; young here, so kept).
    let done = recipe(1).key();
    let open = recipe(9).key();
    // The runner knows the checkpoint format; here a readable checkpoint is one that says so.
    for key in [&done, &open] {
        std::fs::write(store.checkpoint_path(key).unwrap(), b"checkpoint").unwrap();
    }
    let readable = |p: &std::path::Path| std::fs::read(p).is_ok_and(|b| b == b"checkpoint");
    std::fs::write(dir.path().join("tmp/junk"), b"x").unwrap();
    let dry = store.gc(true, false, &readable).unwrap();
    assert_eq!(dry.orphans, vec!["objects/ab/half.particles.parquet.tmp".to_string()]);
    assert_eq!(dry.checkpoints, vec![format!("tmp/{done}.ckpt")]);
    assert!(dir.path().join("objects/ab/half.particles.parquet.tmp").exists(), "a dry run removes nothing");
    let r = store.gc(false, false, &readable).unwrap();
    assert_eq!(r, dry);
    assert!(r.bytes > 4);
    assert!(store.verify().unwrap().is_clean());
    assert!(store.checkpoint_path(&open).unwrap().exists());
    assert!(dir.path().join("tmp/junk").exists());
    assert_eq!(store.verify().unwrap().ok, vec![a]);
    let all = store.gc(false, true, &readable).unwrap();
    assert_eq!(all.checkpoints.len(), 2, "{all:?}");
    assert!(!store.checkpoint_path(&open).unwrap().exists());
}

#[test]
fn a_failed_write_leaves_the_store_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path()).unwrap();
    store.put(&object(&[1.0]), &recipe(1), &[]).unwrap();
    // A parent that does not exist breaks the lineage's foreign key inside the transaction,
    // after the files were written: they must go again.
    let obj = object(&[2.0, 3.0]);
    let err = store.put(&obj, &recipe(2), &[("source", "ff00")]).unwrap_err();
    assert!(err.to_string().contains("nothing was stored"), "{err}");
    let r = store.verify().unwrap();
    assert!(r.is_clean(), "{r:?}");
    assert_eq!(r.ok.len(), 1);
    assert!(store.recipe_object(&recipe(2).key()).unwrap().is_none());
}

/// A store at `dir` with objects of `values` (recipe = its index + `seed0`), each made from
/// the one before.
fn chain(dir: &Path, seed0: u64, values: &[f64]) -> (Store, Vec<String>) {
    let mut store = Store::open(dir).unwrap();
    let mut ids: Vec<String> = Vec::new();
    for (k, v) in values.iter().enumerate() {
        let parents: Vec<(&str, &str)> = ids.last().map(|p| ("source", p.as_str())).into_iter().collect();
        ids.push(store.put(&object(&[*v, 2.0 * v]), &recipe(seed0 + k as u64), &parents).unwrap());
    }
    (store, ids)
}

/// Every (table, rows) of a store's catalog, for comparing two stores row by row.
fn rows(store: &Store) -> Vec<String> {
    let mut out = Vec::new();
    for sql in [
        "SELECT id || kind || layout || summary || meta_json FROM objects ORDER BY id",
        "SELECT object_id || name || file || rows || sha256 FROM object_tables ORDER BY file",
        "SELECT key || object_id || stage || recipe_json FROM recipes ORDER BY key",
        "SELECT child_id || parent_id || role FROM lineage ORDER BY child_id, parent_id",
    ] {
        let mut stmt = store.conn.prepare(sql).unwrap();
        out.extend(stmt.query_map([], |r| r.get::<_, String>(0)).unwrap().map(|r| r.unwrap()));
    }
    out
}

#[test]
fn a_merge_is_the_union_of_objects_recipes_and_lineage_and_a_rerun_adds_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (a, a_ids) = chain(&dir.path().join("a"), 0, &[1.0, 2.0, 3.0]);
    let (b, b_ids) = chain(&dir.path().join("b"), 0, &[1.0, 2.0, 5.0]);
    let mut dst = Store::open(&dir.path().join("dst")).unwrap();
    let r = dst.merge_from(&a, None).unwrap();
    assert_eq!((r.merged.clone(), r.already_present.len(), r.recipes), (a_ids.clone(), 0, 3));
    assert!(r.bytes > 0 && r.conflicts.is_empty() && r.refused.is_empty());
    assert_eq!(rows(&dst), rows(&a), "a merge into an empty store copies every row");
    // b shares its first two objects (same recipes, same content) and adds its third; its
    // third recipe (seed 2) gives a different object than a's: a conflict, not merged.
    let r = dst.merge_from(&b, None).unwrap();
    assert_eq!(r.merged, vec![b_ids[2].clone()]);
    assert_eq!(r.already_present, b_ids[..2].to_vec());
    assert_eq!(
        r.conflicts,
        vec![Conflict { recipe_key: recipe(2).key(), src_id: b_ids[2].clone(), dst_id: a_ids[2].clone() }]
    );
    assert_eq!(dst.recipe_object(&recipe(2).key()).unwrap(), Some(a_ids[2].clone()));
    assert_eq!(dst.object(&b_ids[2]).unwrap().parents[0].id, b_ids[1], "lineage comes along");
    let before = rows(&dst);
    for s in [&a, &b] {
        let again = dst.merge_from(s, None).unwrap();
        assert!(again.merged.is_empty() && again.recipes == 0 && again.bytes == 0, "{again:?}");
    }
    assert_eq!(rows(&dst), before, "merging again changes nothing");
    let v = dst.verify().unwrap();
    assert!(v.is_clean() && v.ok.len() == 4, "{v:?}");
}

#[test]
fn a_flipped_byte_refuses_that_object_and_its_children_and_merges_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let (src, ids) = chain(&dir.path().join("src"), 0, &[1.0, 2.0, 3.0]);
    let (_, other) = chain(&dir.path().join("src"), 10, &[7.0]);
    let file = dir.path().join("src").join(&src.object(&ids[1]).unwrap().tables[0].file);
    let mut bytes = std::fs::read(&file).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 1;
    std::fs::write(&file, &bytes).unwrap();
    let mut dst = Store::open(&dir.path().join("dst")).unwrap();
    let r = dst.merge_from(&src, None).unwrap();
    assert_eq!(r.merged, vec![ids[0].clone(), other[0].clone()]);
    assert_eq!(r.refused.len(), 2, "{r:?}");
    assert_eq!(r.refused[0].id, ids[1]);
    assert!(r.refused[0].reason.contains("bytes changed"), "{}", r.refused[0].reason);
    assert_eq!(r.refused[1].id, ids[2]);
    assert!(r.refused[1].reason.contains("was not merged"), "{}", r.refused[1].reason);
    assert_eq!(dst.recipe_object(&recipe(1).key()).unwrap(), None, "no recipe names a refused object");
    assert!(dst.verify().unwrap().is_clean(), "nothing of the refused objects is left");
    // Content that does not give its id (a file rewritten, its recorded hash updated to match).
    let (bad, bad_ids) = chain(&dir.path().join("bad"), 20, &[4.0]);
    let rel = bad.object(&bad_ids[0]).unwrap().tables[0].file.clone();
    let (vals, idx) = ([4.0, 8.5], [0u32, 1]);
    let data = [
        parquet::Column { name: "id", data: ColumnData::U32(&idx) },
        parquet::Column { name: "d_mm", data: ColumnData::F64(&vals) },
    ];
    write_table(&dir.path().join("bad").join(&rel), &data, &[]).unwrap();
    let sha = file_sha256(&dir.path().join("bad").join(&rel)).unwrap();
    bad.conn.execute("UPDATE object_tables SET sha256 = ?1", [&sha]).unwrap();
    let r = dst.merge_from(&bad, None).unwrap();
    assert!(r.merged.is_empty() && r.refused.len() == 1, "{r:?}");
    assert!(r.refused[0].reason.contains("give the id"), "{}", r.refused[0].reason);
    assert!(dst.verify().unwrap().is_clean());
}

#[test]
fn a_selection_brings_its_objects_with_their_ancestors() {
    let dir = tempfile::tempdir().unwrap();
    let (src, ids) = chain(&dir.path().join("src"), 0, &[1.0, 2.0, 3.0, 4.0]);
    let only = src.with_ancestors(&[ids[2].clone()]).unwrap();
    assert_eq!(only, ids[..3].iter().cloned().collect());
    let mut dst = Store::open(&dir.path().join("dst")).unwrap();
    let r = dst.merge_from(&src, Some(&only)).unwrap();
    assert_eq!(r.merged, ids[..3].to_vec());
    assert_eq!(dst.recipe_object(&recipe(2).key()).unwrap(), Some(ids[2].clone()));
    assert_eq!(dst.recipe_object(&recipe(3).key()).unwrap(), None);
}
