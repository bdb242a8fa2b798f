//! Property tests of the parsers of outside input: grading curves (CSV and TOML), load cases,
//! campaigns and the fill and formwork specs. Thousands of seeded mutations of valid inputs
//! (bytes deleted, inserted, repeated, truncated; hostile tokens such as `nan`, `1e999`,
//! unbalanced quotes) must give `Ok` or `Err`, never a panic; whatever parses must be sound
//! (curves are monotone and finite; cases are resolved and read back the same when written out).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use crate::rng::Stream;

const TOKENS: [&str; 24] = [
    "=",
    "[",
    "]",
    "\"",
    "'",
    ",",
    ";",
    "\n",
    "#",
    "-",
    ".",
    "e",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "0",
    "-0",
    "1e-320",
    "kind",
    "[[cases]]",
    "compression",
    "\u{00e9}",
    "\t",
];

/// A mutation of `seed` drawn from `rng`.
fn mutate(seed: &str, rng: &mut Stream) -> String {
    let mut s: Vec<char> = seed.chars().collect();
    let edits = 1 + (rng.next_u64() % 4) as usize;
    for _ in 0..edits {
        let at = if s.is_empty() { 0 } else { (rng.next_u64() % (s.len() as u64 + 1)) as usize };
        match rng.next_u64() % 5 {
            0 if !s.is_empty() => {
                let n = (1 + rng.next_u64() % 6) as usize;
                let end = (at + n).min(s.len());
                s.drain(at.min(end)..end);
            }
            1 => {
                let t = TOKENS[(rng.next_u64() % TOKENS.len() as u64) as usize];
                s.splice(at..at, t.chars());
            }
            2 => {
                let c = char::from_u32((rng.next_u64() % 0x80) as u32).unwrap_or('x');
                s.insert(at, c);
            }
            3 => {
                let end = (at + (rng.next_u64() % 20) as usize).min(s.len());
                let piece: Vec<char> = s[at.min(end)..end].to_vec();
                s.splice(at..at, piece);
            }
            _ => s.truncate(at),
        }
    }
    s.into_iter().collect()
}

/// Runs `parse` on `n` mutations of each seed; fails on the first panic, quoting the input.
fn no_panics(name: &str, seeds: &[&str], n: usize, mut parse: impl FnMut(&str)) {
    let mut rng = Stream::new(1, name);
    for k in 0..n {
        let seed = seeds[k % seeds.len()];
        let input = mutate(seed, &mut rng);
        let r = catch_unwind(AssertUnwindSafe(|| parse(&input)));
        assert!(r.is_ok(), "{name}: the parser panicked on {input:?}");
    }
}

#[test]
fn curve_parsers_never_panic_and_what_they_accept_is_a_valid_curve() {
    let csv =
        ["sieve_mm,passing_pct\n0.25,2\n0.5,5\n1,12\n2,25\n4,50\n8,100\n", "# B8\n1;10\n2;30\n4;60\n8;100\n"];
    for path in ["c.csv", "c.toml"] {
        let seeds: Vec<&str> = if path.ends_with("csv") {
            csv.to_vec()
        } else {
            vec!["name = \"x\"\nsieves_mm = [0.25, 1, 2, 4, 8]\npassing_pct = [2, 12, 25, 50, 100]\n"]
        };
        no_panics(path, &seeds, 4000, |text| {
            if let Ok(c) = crate::grading::parse_file(text, Path::new(path)) {
                assert!(c.sieves_mm.windows(2).all(|w| w[0] < w[1]), "{text:?} gave {c:?}");
                assert!(c.passing_pct.windows(2).all(|w| w[0] <= w[1]), "{text:?} gave {c:?}");
                assert!(c.sieves_mm.iter().chain(&c.passing_pct).all(|x| x.is_finite()), "{text:?}");
            }
        });
    }
}

#[test]
fn case_and_campaign_parsers_never_panic_and_accept_only_valid_cases() {
    let seeds = [
        "kind = \"compression\"\nstrain_rate_per_ms = 1e-3\nloading = \"plates\"\nmu_plate = 0.2\n",
        "kind = \"tension\"\nmax_strain = 0.01\nstop_fraction = 0.5\n",
        "kind = \"spall\"\nramp_ms = 0.35\nv_mm_per_ms = 1\ngauges_mm = [10, 20]\nrelease = true\n",
        "kind = \"cyclic\"\namplitudes = [0.005, 0.01]\n",
        "kind = \"triaxial\"\nconfining_mpa = [0, 0.05]\n",
        "kind = \"drop\"\nheight_mm = 100\n",
    ];
    no_panics("case", &seeds, 6000, |text| {
        if let Ok(c) = crate::load::Case::parse(text, Path::new("c.toml")) {
            // Written out with its defaults, it reads back as the same case.
            let back = crate::load::Case::from_json(&c.to_json());
            assert_eq!(back.ok(), Some(c), "{text:?}");
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("camp.toml");
    let seeds = [
        "specimens = [\"ab12\"]\nclones_of = []\n[[cases]]\nkind = \"compression\"\nname = \"c\"\n[[cases]]\nkind = \"tension\"\n",
    ];
    no_panics("campaign", &seeds, 1500, |text| {
        std::fs::write(&path, text).unwrap();
        let _ = crate::campaign::Campaign::read(&path);
    });
}

#[test]
fn fill_and_formwork_specs_never_panic() {
    no_panics("fill", &["cube:50", "box:50x50x60", "cylinder:50x200"], 4000, |t| {
        if let Ok(f) = crate::aggregate::Fill::parse(t) {
            assert!(f.volume_mm3().is_finite() && f.volume_mm3() > 0.0, "{t:?}");
        }
    });
    no_panics(
        "formwork",
        &["cube:50", "cylinder:50:200", "prism:poly:0,0;50,0;25,40", "prism:regular:3:60", "box:50x60"],
        4000,
        |t| {
            if let Ok(f) = crate::geometry::formwork::Formwork::parse(t) {
                assert!(f.area_mm2().is_finite() && f.area_mm2() > 0.0, "{t:?}: area {}", f.area_mm2());
                assert!(f.height_mm.is_none_or(|h| h.is_finite() && h > 0.0), "{t:?}");
            }
        },
    );
}
