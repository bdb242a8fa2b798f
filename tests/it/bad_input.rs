//! Malformed input, table-driven: every entry must fail with one line on stderr that names the
//! field, a non-zero exit, no panic, and an unchanged store.

use std::collections::BTreeMap;
use std::path::Path;

use crate::{cube30_packed, tempdir, vspec, vspec_json};

/// The store's state as a user could notice it: the catalog listing and every file under
/// objects/, pictures/ and tmp/ with its bytes' length and content.
fn snapshot(dir: &Path) -> (String, BTreeMap<String, Vec<u8>>) {
    let cat = String::from_utf8(vspec(dir, &["catalog", "--json"]).stdout).unwrap();
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.join("specimens")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                stack.push(p);
            } else if !name.starts_with("catalog.sqlite") {
                files.insert(
                    p.strip_prefix(dir).unwrap().to_string_lossy().to_string(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    (cat, files)
}

#[test]
fn forty_odd_malformed_inputs_fail_in_one_line_and_leave_the_store_unchanged() {
    let dir = tempdir();
    let d = dir.path();
    let (agg, packed) = cube30_packed(d);
    let cured = vspec_json(d, &["cure", &packed])["id"].as_str().unwrap().to_string();
    let write = |name: &str, text: &[u8]| std::fs::write(d.join(name), text).unwrap();
    write("empty.csv", b"");
    write("words.csv", b"sieve_mm,passing_pct\n1,abc\n2,100\n");
    write("falling.csv", b"1,50\n2,40\n4,100\n");
    write("nan.csv", b"1,NaN\n2,100\n");
    write("negative.csv", b"-1,10\n2,100\n");
    write("binary.csv", &[0xff, 0xfe, 0x00, 0x01]);
    write("big.csv", &vec![b'1'; 17 << 20]);
    write("extra.toml", b"sieves_mm = [1, 2]\npassing_pct = [0, 100]\ncolour = \"red\"\n");
    write("empty.toml", b"");
    write("kind.toml", b"kind = \"torsion\"\n");
    write("key.toml", b"kind = \"compression\"\nrate = 1\n");
    write("zero.toml", b"kind = \"compression\"\nstrain_rate_per_ms = 0\n");
    write("text.toml", b"kind = \"compression\"\nstrain_rate_per_ms = \"fast\"\n");
    write("inf.toml", b"kind = \"tension\"\nmax_strain = inf\n");
    write("nanrate.toml", b"kind = \"tension\"\nstrain_rate_per_ms = nan\n");
    write("negdrop.toml", b"kind = \"drop\"\nheight_mm = -100\n");
    write("gauge.toml", b"kind = \"spall\"\ngauges_mm = [5000]\n");
    write("amps.toml", b"kind = \"cyclic\"\namplitudes = []\n");
    write("conf.toml", b"kind = \"triaxial\"\nconfining_mpa = [-1]\n");
    write("syntax.toml", b"kind = \"compression\n");
    write("plates.toml", b"kind = \"tension\"\nloading = \"plates\"\n");
    write("nospec.toml", b"[[cases]]\nkind = \"compression\"\n");
    write("badid.toml", b"specimens = [\"zz\"]\n[[cases]]\nkind = \"compression\"\n");
    write("nocases.toml", format!("specimens = [\"{cured}\"]\n").as_bytes());
    write("comp.toml", b"kind = \"compression\"\n");
    write("c_key.toml", b"colour = 1\n");
    write("c_nan.toml", b"length-mm = nan\n");
    write("c_text.toml", b"length-mm = \"long\"\n");
    write("c_huge.toml", b"n = 100000000000\n");
    let s = |x: &str| x.to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        // aggregate: CLI values
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--cut-mm"), s("NaN"), s("--fill"), s("cube:50")],
            "cut-mm",
        ),
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--cut-mm"), s("inf"), s("--fill"), s("cube:50")],
            "cut-mm",
        ),
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--cut-mm"), s("-2"), s("--fill"), s("cube:50")],
            "cut-mm",
        ),
        (vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:-5")], "fill"),
        (vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:0")], "fill"),
        (vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("sphere:5")], "fill"),
        (vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("box:1e4x1e4x1e4")], "particles"),
        (
            vec![
                s("aggregate"),
                s("--grading"),
                s("B8"),
                s("--cut-mm"),
                s("0.25"),
                s("--fill"),
                s("cube:600"),
            ],
            "memory",
        ),
        (vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:50"), s("--phi"), s("2")], "phi"),
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:50"), s("--phi"), s("NaN")],
            "phi",
        ),
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:50"), s("--seed"), s("-1")],
            "seed",
        ),
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:50"), s("--seed"), s("1e99")],
            "seed",
        ),
        (vec![s("aggregate"), s("--grading"), s("B99"), s("--fill"), s("cube:50")], "B99"),
        (
            vec![s("aggregate"), s("--grading"), s("B8"), s("--fill"), s("cube:50"), s("--density"), s("-1")],
            "density",
        ),
        // aggregate: curve files
        (vec![s("aggregate"), s("--grading"), s("nosuch.csv"), s("--fill"), s("cube:50")], "nosuch.csv"),
        (vec![s("aggregate"), s("--grading"), s("empty.csv"), s("--fill"), s("cube:50")], "sieves"),
        (vec![s("aggregate"), s("--grading"), s("words.csv"), s("--fill"), s("cube:50")], "words.csv:"),
        (vec![s("aggregate"), s("--grading"), s("falling.csv"), s("--fill"), s("cube:50")], "passing"),
        (vec![s("aggregate"), s("--grading"), s("nan.csv"), s("--fill"), s("cube:50")], "passing"),
        (vec![s("aggregate"), s("--grading"), s("negative.csv"), s("--fill"), s("cube:50")], "sieves"),
        (vec![s("aggregate"), s("--grading"), s("binary.csv"), s("--fill"), s("cube:50")], "UTF-8"),
        (vec![s("aggregate"), s("--grading"), s("big.csv"), s("--fill"), s("cube:50")], "at most"),
        (vec![s("aggregate"), s("--grading"), s("extra.toml"), s("--fill"), s("cube:50")], "colour"),
        // ids and paths
        (vec![s("show"), s("../../etc/passwd")], "id"),
        (vec![s("show"), s("'; DROP TABLE objects; --")], "id"),
        (vec![s("show"), s("0000000000")], "no object"),
        (vec![s("pack"), s("--aggregate"), s("zz"), s("--formwork"), s("cube:30")], "id"),
        (vec![s("pack"), s("--aggregate"), packed.clone(), s("--formwork"), s("cube:30")], "aggregate"),
        (vec![s("pack"), s("--aggregate"), agg.clone(), s("--formwork"), s("cube:-1")], "formwork"),
        (vec![s("pack"), s("--grading"), s("B8"), s("--formwork"), s("cylinder:40")], "height-mm"),
        (
            vec![
                s("pack"),
                s("--grading"),
                s("B8"),
                s("--formwork"),
                s("cube:40"),
                s("--height-mm"),
                s("-5"),
            ],
            "height-mm",
        ),
        (vec![s("pack"), s("--grading"), s("Q9"), s("--formwork"), s("cube:40")], "Q9"),
        (
            vec![s("pack"), s("--grading"), s("B8"), s("--cut-mm"), s("99"), s("--formwork"), s("cube:40")],
            "cut",
        ),
        (
            vec![
                s("pack"),
                s("--aggregate"),
                agg.clone(),
                s("--formwork"),
                s("cube:30"),
                s("--k-mpa"),
                s("0"),
            ],
            "k-mpa",
        ),
        (vec![s("cure"), agg.clone()], "packed"),
        (vec![s("cure"), cured.clone()], "packed"),
        (vec![s("cure"), packed.clone(), s("--kappa"), s("-1")], "kappa"),
        (vec![s("cure"), packed.clone(), s("--ramp-ms"), s("NaN")], "ramp"),
        (vec![s("export"), agg.clone(), s("--csv"), s("no/such/dir/a.csv")], "a.csv"),
        // load cases
        (vec![s("load"), packed.clone(), s("--case"), s("comp.toml")], "cured"),
        (vec![s("load"), cured.clone(), s("--case"), s("nosuch.toml")], "nosuch.toml"),
        (vec![s("load"), cured.clone(), s("--case"), s("empty.toml")], "kind"),
        (vec![s("load"), cured.clone(), s("--case"), s("kind.toml")], "torsion"),
        (vec![s("load"), cured.clone(), s("--case"), s("key.toml")], "rate"),
        (vec![s("load"), cured.clone(), s("--case"), s("zero.toml")], "strain_rate_per_ms"),
        (vec![s("load"), cured.clone(), s("--case"), s("text.toml")], "strain_rate_per_ms"),
        (vec![s("load"), cured.clone(), s("--case"), s("inf.toml")], "max_strain"),
        (vec![s("load"), cured.clone(), s("--case"), s("nanrate.toml")], "strain_rate_per_ms"),
        (vec![s("load"), cured.clone(), s("--case"), s("negdrop.toml")], "height_mm"),
        (vec![s("load"), cured.clone(), s("--case"), s("gauge.toml")], "gauges_mm"),
        (vec![s("load"), cured.clone(), s("--case"), s("amps.toml")], "amplitudes"),
        (vec![s("load"), cured.clone(), s("--case"), s("conf.toml")], "confining_mpa"),
        (vec![s("load"), cured.clone(), s("--case"), s("syntax.toml")], "syntax.toml"),
        (vec![s("load"), cured.clone(), s("--case"), s("plates.toml")], "loading"),
        // campaigns
        (vec![s("campaign"), s("nosuch.toml")], "nosuch.toml"),
        (vec![s("campaign"), s("nospec.toml")], "specimens"),
        (vec![s("campaign"), s("badid.toml")], "id"),
        (vec![s("campaign"), s("nocases.toml")], "cases"),
        // CLI values elsewhere
        (vec![s("spall1d"), s("--config"), s("nosuch.toml")], "nosuch.toml"),
        (vec![s("spall1d"), s("--config"), s("c_key.toml")], "colour"),
        (vec![s("spall1d"), s("--config"), s("c_nan.toml")], "length-mm"),
        (vec![s("spall1d"), s("--config"), s("c_text.toml")], "length-mm"),
        (vec![s("spall1d"), s("--config"), s("c_huge.toml")], "particles"),
        (
            vec![s("spall1d"), s("--t-end-ms"), s("1e30")],
            "t-end-ms = 1e30 ms: expected a run that can finish",
        ),
        (vec![s("spall1d"), s("--n"), s("1"), s("--json")], "n"),
        (
            vec![s("plot"), s("nosuch.csv"), s("--x"), s("a"), s("--y"), s("b"), s("--png"), s("p.png")],
            "nosuch.csv",
        ),
    ];
    assert!(cases.len() >= 40);
    let before = snapshot(d);
    let mut failures = Vec::new();
    for (args, needle) in &cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = vspec(d, &refs);
        // Under --json the error is one JSON object on stdout, else one line on stderr; the
        // exit code is 2 (docs/STORE.md, "Exit codes").
        let json = refs.contains(&"--json");
        let (err, other) = if json { (&out.stdout, &out.stderr) } else { (&out.stderr, &out.stdout) };
        let err = String::from_utf8_lossy(err).to_string();
        let one_line = err.trim_end().lines().count() == 1;
        let parsed =
            !json || serde_json::from_str::<serde_json::Value>(&err).is_ok_and(|v| v["error"].is_object());
        let ok = out.status.code() == Some(2)
            && one_line
            && parsed
            && err.contains(needle)
            && !err.contains("panicked")
            && other.is_empty();
        if !ok {
            failures
                .push(format!("{refs:?}: exit {:?}, stderr {err:?} (wanted {needle:?})", out.status.code()));
        }
        assert!(snapshot(d) == before, "{refs:?} changed the store");
    }
    assert!(
        failures.is_empty(),
        "{} of {} inputs misbehaved:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
