//! `vspec store merge` (docs/STORE.md, "Merging stores"): the union of shard stores by content
//! id, each file verified first; idempotent, safe against kills, concurrent merges and a full
//! disk; bad shards and conflicting recipes refused loudly.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use crate::{catalog_ids as ids, spawn, tempdir, tmpfs_namespace, vspec, vspec_json};

/// Draws the small B8 aggregate of `seed` (about 200 spheres) into the store `store`: its JSON.
fn draw_json(dir: &Path, store: &str, seed: u32) -> Value {
    let seed = seed.to_string();
    let fill = ["--grading", "B8", "--cut-mm", "4", "--fill", "box:30x30x100", "--seed", &seed];
    vspec_json(dir, &[&["--store", store, "aggregate"][..], &fill].concat())
}

/// [`draw_json`]'s id.
fn draw(dir: &Path, store: &str, seed: u32) -> String {
    draw_json(dir, store, seed)["id"].as_str().unwrap().to_string()
}

fn consistent(dir: &Path, store: &str) -> Value {
    let v = vspec_json(dir, &["--store", store, "verify"]);
    assert_eq!(v["consistent"], true, "{store} does not verify: {v}");
    v
}

#[test]
fn merging_shards_gives_their_union_and_merging_again_adds_nothing() {
    let dir = tempdir();
    let d = dir.path();
    let a = [draw(d, "a", 1), draw(d, "a", 2)];
    let b = [draw(d, "b", 2), draw(d, "b", 3)];
    assert_eq!(a[1], b[0], "seed 2 gives one id in both shards");
    let r = vspec_json(d, &["store", "merge", "a", "b", "--into", "all"]);
    assert_eq!((r["merged"].as_u64(), r["already_present"].as_u64()), (Some(3), Some(1)), "{r}");
    assert_eq!(r["conflicts"], serde_json::json!([]));
    assert!(r["bytes"].as_u64().unwrap() > 10_000, "{r}");
    let mut want = vec![a[0].clone(), a[1].clone(), b[1].clone()];
    want.sort();
    assert_eq!(ids(d, "all"), want);
    assert_eq!(consistent(d, "all")["clean"], true);
    // The memo comes along: drawing seed 3 in the merged store finds it stored.
    let again = draw_json(d, "all", 3);
    assert_eq!(again["already_stored"], true);
    let r = vspec_json(d, &["store", "merge", "a", "b", "--into", "all"]);
    assert_eq!(
        (r["merged"].as_u64(), r["already_present"].as_u64(), r["bytes"].as_u64()),
        (Some(0), Some(4), Some(0))
    );
    // --into defaults to --store.
    let r = vspec_json(d, &["--store", "all2", "store", "merge", "all"]);
    assert_eq!(r["merged"].as_u64(), Some(3));
    assert_eq!(ids(d, "all2"), want);
}

#[test]
fn a_bad_shard_is_refused_by_name_and_the_rest_is_merged() {
    let dir = tempdir();
    let d = dir.path();
    let good = draw(d, "good", 1);
    let flipped = [draw(d, "flipped", 2), draw(d, "flipped", 3)];
    std::fs::create_dir_all(d.join("empty")).unwrap();
    std::fs::create_dir_all(d.join("garbage")).unwrap();
    std::fs::write(d.join("garbage/catalog.sqlite"), vec![0x5a; 4096]).unwrap();
    // One byte of one table file of the second object flipped.
    let file = vspec_json(d, &["--store", "flipped", "show", &flipped[1]])["tables"][0]["file"]
        .as_str()
        .unwrap()
        .to_string();
    let path = d.join("flipped").join(&file);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[100] ^= 0x04;
    std::fs::write(&path, bytes).unwrap();
    let out = vspec(d, &["store", "merge", "good", "empty", "garbage", "flipped", "--into", "dst", "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["merged"].as_u64(), Some(2), "{r}");
    let refused = r["refused"].as_array().unwrap();
    assert_eq!(refused.len(), 3, "{r}");
    assert_eq!((refused[0]["source"].as_str(), refused[0]["id"].is_null()), (Some("empty"), true));
    assert!(refused[0]["reason"].as_str().unwrap().contains("no catalog.sqlite"), "{r}");
    assert_eq!(refused[1]["source"], "garbage");
    assert_eq!(refused[2]["id"].as_str(), Some(flipped[1].as_str()));
    assert!(refused[2]["reason"].as_str().unwrap().contains(&file), "the file is named: {r}");
    let mut want = vec![good, flipped[0].clone()];
    want.sort();
    assert_eq!(ids(d, "dst"), want);
    assert_eq!(consistent(d, "dst")["clean"], true);
    // Without --json: one line per refusal on stderr, naming the object.
    let out = vspec(d, &["store", "merge", "flipped", "--into", "dst"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.lines().count() == 1 && err.contains(&flipped[1]) && err.contains("bytes changed"), "{err}");
}

#[test]
fn a_recipe_with_two_results_is_a_loud_conflict_and_is_not_merged() {
    let dir = tempdir();
    let d = dir.path();
    let right = draw(d, "dst", 1);
    let (one, two) = (draw(d, "src", 1), draw(d, "src", 2));
    assert_eq!(one, right);
    // Make the source's recipe of seed 1 name seed 2's object (as a nondeterministic run would).
    let db = rusqlite::Connection::open(d.join("src/catalog.sqlite")).unwrap();
    let key: String =
        db.query_row("SELECT key FROM recipes WHERE object_id = ?1", [&one], |r| r.get(0)).unwrap();
    db.execute("UPDATE recipes SET object_id = ?1 WHERE key = ?2", [&two, &key]).unwrap();
    drop(db);
    let out = vspec(d, &["store", "merge", "src", "--into", "dst", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        r["conflicts"],
        serde_json::json!([{"source": "src", "recipe_key": key, "src_id": two, "dst_id": right}])
    );
    let shown = vspec_json(d, &["--store", "dst", "show", &right]);
    assert_eq!(shown["recipes"].as_array().unwrap().len(), 1, "the destination's recipe stands");
    let out = vspec(d, &["store", "merge", "src", "--into", "dst"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("CONFLICT") && err.contains(&key) && err.contains("not deterministic"), "{err}");
}

#[test]
fn a_merge_killed_at_any_point_leaves_a_store_that_verifies_and_a_rerun_completes_it() {
    let dir = tempdir();
    let d = dir.path();
    for seed in 1..=3 {
        draw(d, "shard", seed);
    }
    draw(d, "base", 9);
    let reference = {
        vspec_json(d, &["store", "merge", "base", "shard", "--into", "reference"]);
        ids(d, "reference")
    };
    for point in ["merge-after-object", "merge-before-commit"] {
        let dst = format!("dst-{point}");
        vspec_json(d, &["store", "merge", "base", "--into", &dst]);
        let before = ids(d, &dst);
        let out = spawn(d, &["store", "merge", "shard", "--into", &dst], &[("VSPEC_TEST_ABORT", point)])
            .wait_with_output()
            .unwrap();
        assert!(!out.status.success(), "{point}: the merge was not killed");
        assert_eq!(ids(d, &dst), before, "{point}: a killed merge adds no row");
        consistent(d, &dst);
        let r = vspec_json(d, &["store", "merge", "shard", "--into", &dst]);
        assert_eq!(r["merged"].as_u64(), Some(3), "{point}: {r}");
        assert_eq!(ids(d, &dst), reference, "{point}");
        assert_eq!(consistent(d, &dst)["clean"], true, "{point}: the rerun overwrote the orphans");
    }
}

#[test]
fn concurrent_merges_into_one_store_lose_nothing() {
    let dir = tempdir();
    let d = dir.path();
    let mut want = Vec::new();
    for s in 0..4u32 {
        let shard = format!("s{s}");
        want.push(draw(d, &shard, 10 + s));
        want.push(draw(d, &shard, 20 + s));
        want.push(draw(d, &shard, 1)); // one object in every shard
    }
    want.sort();
    want.dedup();
    let mut children: Vec<_> =
        (0..4).map(|s| spawn(d, &["store", "merge", &format!("s{s}"), "--into", "dst"], &[])).collect();
    children.push(spawn(d, &["store", "merge", "s0", "--into", "dst"], &[]));
    for c in children {
        let out = c.wait_with_output().unwrap();
        assert!(out.status.success(), "a merge failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(ids(d, "dst"), want);
    assert_eq!(consistent(d, "dst")["clean"], true);
}

#[test]
fn a_full_disk_during_a_merge_leaves_the_store_as_it_was() {
    let dir = tempdir();
    let d = dir.path();
    let Some(flags) = tmpfs_namespace(d) else {
        return;
    };
    // A shard of three small objects and one big one (a few MB of particles), merged into a
    // store on a 300 kB disk: the small ones fit, the big one does not.
    for seed in 1..=3 {
        draw(d, "shard", seed);
    }
    let big = [
        "--store",
        "shard",
        "aggregate",
        "--grading",
        "B16",
        "--cut-mm",
        "1",
        "--fill",
        "cube:150",
        "--seed",
        "2",
    ];
    vspec_json(d, &big);
    let bin = env!("CARGO_BIN_EXE_vspec");
    let shard = d.join("shard");
    let script = format!(
        "set -e; mkdir -p disk; mount -t tmpfs -o size=300k tmpfs disk
         {bin} --store disk/dst aggregate --grading B8 --cut-mm 4 --fill box:30x30x100 --seed 7 > /dev/null
         {bin} --store disk/dst catalog --json > before.json
         set +e; {bin} store merge {} --into disk/dst > merge.out 2> merge.err; echo $? > merge.rc; set -e
         {bin} --store disk/dst catalog --json > after.json
         {bin} --store disk/dst verify --json > verify.json
         find disk -type f | sort > files.txt",
        shard.display()
    );
    let out = Command::new("unshare").args([flags, "sh", "-c", &script]).current_dir(d).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let read = |f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read("merge.rc").trim(), "2", "the merge must fail");
    let err = read("merge.err");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains("disk is full") && err.contains("the store is as it was"), "{err}");
    assert_eq!(read("before.json"), read("after.json"), "the catalog is unchanged");
    let v: Value = serde_json::from_str(&read("verify.json")).unwrap();
    assert_eq!(v["clean"], true, "no orphan, no temporary file: {v}\n{}", read("files.txt"));
}
