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
