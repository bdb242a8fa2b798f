//! The share-out of a plan into tasks, the scripts' text, Slurm's task notation and the cells'
//! states.

use super::*;
use crate::study::plan::{CellPlan, Stages};

/// A plan of cells with (pack, cure, load) keys; `stored` says which stages are stored.
fn plan(cells: &[([&str; 3], [bool; 3])]) -> Plan {
    let cells = cells
        .iter()
        .map(|(keys, stored)| {
            let id = |on: bool| on.then(|| "ab".repeat(32));
            CellPlan {
                aggregate: id(true),
                packed: id(stored[0]),
                cured: id(stored[1]),
                result: id(stored[2]),
                keys: Stages {
                    aggregates: String::new(),
                    packs: keys[0].into(),
                    cures: keys[1].into(),
                    loads: keys[2].into(),
                },
                ..Default::default()
            }
        })
        .collect();
    Plan { cells, stored: Stages::default(), todo: Stages::default(), estimate_s: 0.0 }
}

#[test]
fn cells_sharing_a_computation_share_a_task_and_stored_stages_get_none() {
    // Two seeds (pours p1, p2) × two cases; seed 1's cure is stored, and its first case too.
    let p = plan(&[
        (["p1", "c1", "l1"], [true, true, true]),
        (["p1", "c1", "l2"], [true, true, false]),
        (["p2", "c2", "l3"], [false, false, false]),
        (["p2", "c2", "l4"], [false, false, false]),
    ]);
    let shares = share_out(&p, 1);
    let stages: Vec<&str> = shares.iter().map(|s| s.stage.as_str()).collect();
    assert_eq!(stages, ["pack", "cure", "load"]);
    assert_eq!(shares[0].tasks, vec![vec![2]], "one pour for cells 2 and 3");
    assert_eq!(shares[0].cell_task, vec![None, None, Some(0), Some(0)]);
    assert_eq!(shares[1].tasks, vec![vec![2]]);
    assert_eq!(shares[2].tasks, vec![vec![1], vec![2], vec![3]]);
    assert_eq!(shares[2].cell_task, vec![None, Some(0), Some(1), Some(2)]);
    // Two computations a task; all stored: nothing to submit.
    assert_eq!(share_out(&p, 2)[2].tasks, vec![vec![1, 2], vec![3]]);
    assert!(share_out(&plan(&[(["p", "c", "l"], [true, true, true])]), 1).is_empty());
}

#[test]
fn a_stage_over_the_array_limit_puts_more_cells_in_a_task() {
    let keys: Vec<String> = (0..2500).map(|k| format!("l{k}")).collect();
    let cells: Vec<([&str; 3], [bool; 3])> =
        keys.iter().map(|k| (["p", "c", k.as_str()], [true, true, false])).collect();
    let shares = share_out(&plan(&cells), 1);
    assert_eq!(shares.len(), 1);
    assert_eq!(shares[0].tasks.len(), 834, "3 a task: ceil(2500 / 1000)");
    assert!(shares[0].tasks.len() <= MAX_TASKS);
    assert_eq!(shares[0].tasks.iter().map(Vec::len).sum::<usize>(), 2500);
}

#[test]
fn slurm_task_notation_and_states_map_to_cells() {
    assert_eq!(task_ids("3"), vec![3]);
    assert_eq!(task_ids("0-4"), vec![0, 1, 2, 3, 4]);
    assert_eq!(task_ids("[1,3-5%2]"), vec![1, 3, 4, 5]);
    assert_eq!(task_ids("x"), Vec::<usize>::new());
    let mut states = HashMap::new();
    let line = "JobId=12 ArrayJobId=11 ArrayTaskId=1 JobName=x JobState=RUNNING Reason=None\n\
                JobId=11 ArrayJobId=11 ArrayTaskId=2-3%2 JobName=x JobState=PENDING Reason=Dependency";
    assert_eq!(parse_scontrol(line, &mut states, "11"), 3);
    assert_eq!(states[&("11".to_string(), 1)], "RUNNING");
    assert_eq!(states[&("11".to_string(), 3)], "PENDING");
    let share = StageTasks {
        stage: "load".into(),
        tasks: vec![vec![0], vec![1], vec![2], vec![3]],
        cell_task: (0..5).map(|k| (k < 4).then_some(k)).collect(),
    };
    let jobs = Jobs { submitted_utc: String::new(), stages: vec![("11".into(), share)], merge: "12".into() };
    states.insert(("11".into(), 0), "CANCELLED".into());
    let state = |next, cell| cell_state(Some(&jobs), &states, next, cell);
    assert_eq!(state(None, 0), "done");
    assert_eq!(state(Some("load"), 0), "failed", "cancelled");
    assert_eq!(state(Some("load"), 1), "running");
    assert_eq!(state(Some("load"), 2), "pending");
    assert_eq!(state(Some("load"), 4), "pending", "not in the submission");
    assert_eq!(state(Some("cure"), 1), "pending", "its stage is not submitted");
    assert_eq!(cell_state(None, &states, Some("load"), 1), "pending", "never submitted");
    assert_eq!(active(&states), vec!["11".to_string()]);
    states.remove(&("11".to_string(), 2));
    assert_eq!(
        cell_state(Some(&jobs), &states, Some("load"), 2),
        "failed",
        "gone from Slurm without its result"
    );
}

#[test]
fn utc_dates_are_civil_dates() {
    // Against Python's datetime: days 0, 11016, 20000 and 20805 after 1970-01-01.
    assert_eq!(utc(0), "1970-01-01T00:00:00Z");
    assert_eq!(utc(11_016 * 86_400 + 3661), "2000-02-29T01:01:01Z");
    assert_eq!(utc(20_000 * 86_400), "2024-10-04T00:00:00Z");
    assert_eq!(utc(20_805 * 86_400 + 86_399), "2026-12-18T23:59:59Z");
}
