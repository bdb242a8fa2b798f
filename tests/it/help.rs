//! The command line's help: every command has its own text, and the load kinds come from the
//! registry (`vspec::load::KINDS`), so a new kind cannot be missing from them.

use crate::{tempdir, vspec};

fn help(args: &[&str]) -> String {
    let dir = tempdir();
    let out = vspec(dir.path(), args);
    assert!(out.status.success(), "{args:?}");
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn load_and_campaign_help_list_every_registered_kind() {
    for cmd in ["load", "campaign"] {
        let text = help(&[cmd, "--help"]);
        for k in vspec::load::KINDS {
            assert!(
                text.contains(k.name) && text.contains(k.about),
                "vspec {cmd} --help lacks {}:\n{text}",
                k.name
            );
        }
    }
}

#[test]
fn every_command_has_its_own_help_line() {
    let top = help(&["--help"]);
    let mut seen = std::collections::BTreeSet::new();
    let commands =
        top.lines().skip_while(|l| !l.starts_with("Commands:")).skip(1).take_while(|l| !l.is_empty());
    for line in commands {
        let (name, about) = line.trim().split_once(' ').unwrap_or((line.trim(), ""));
        assert!(!about.trim().is_empty(), "vspec {name} has no help text");
        assert!(seen.insert(about.trim().to_string()), "vspec {name} shares its help text: {about}");
    }
    assert!(seen.len() >= 15, "{top}");
    assert!(!help(&["pack", "--help"]).starts_with("List the stored objects"));
}

#[test]
fn the_load_case_manual_lists_every_registered_kind_and_its_file() {
    let manual = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/LOAD_CASES.md")).unwrap();
    for k in vspec::load::KINDS {
        let row = manual.lines().find(|l| l.starts_with(&format!("| `{}` |", k.name)));
        let row = row.unwrap_or_else(|| panic!("docs/LOAD_CASES.md has no row for the kind {}", k.name));
        let file = row.rsplit('`').nth(1).unwrap_or("");
        assert!(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file).is_file(), "{row}");
    }
}

#[test]
fn the_command_line_exits_2_on_bad_input_speaks_json_and_survives_a_closed_pipe() {
    let dir = tempdir();
    let d = dir.path();
    // docs/STORE.md, "Exit codes": bad input, usage and other errors exit 2.
    let bad = vspec(d, &["aggregate", "--grading", "B8", "--cut-mm", "-1", "--fill", "cube:50", "--json"]);
    assert_eq!(bad.status.code(), Some(2));
    let e: serde_json::Value = serde_json::from_slice(&bad.stdout).expect("one JSON object on stdout");
    assert_eq!(e["error"]["field"], "cut-mm", "{e}");
    assert_eq!(e["error"]["value"], "-1 mm", "{e}");
    assert!(e["error"]["expected"].as_str().unwrap().contains("cut"), "{e}");
    assert_eq!(vspec(d, &["grading", "lst"]).status.code(), Some(2), "usage");
    assert_eq!(vspec(d, &["--threads", "0", "grading", "list"]).status.code(), Some(2));
    // A read-only command on a store that does not exist says so, and creates nothing.
    let none = vspec(d, &["--store", "typo", "catalog"]);
    assert_eq!(none.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&none.stderr).contains("typo"), "{none:?}");
    assert!(!d.join("typo").exists());
    // `--threads` is global; the results are those of any thread count.
    let one = vspec(d, &["--threads", "1", "spall1d", "--t-end-ms", "0.5", "--json"]);
    let two = vspec(d, &["--threads", "2", "spall1d", "--t-end-ms", "0.5", "--json"]);
    assert!(one.status.success() && one.stdout == two.stdout);
    // A reader that goes away (`vspec … | head`) ends the command quietly.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_vspec"))
        .args(["spall1d", "--json"])
        .current_dir(d)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"), "{out:?}");
    assert_eq!(out.status.code(), Some(0));
    // Completions for the usual shells.
    for shell in ["bash", "zsh", "fish"] {
        let c = vspec(d, &["completions", shell]);
        assert!(c.status.success() && String::from_utf8_lossy(&c.stdout).contains("calibrate"), "{shell}");
    }
}
