//! A study on a Slurm cluster (docs/cluster.md): the sbatch scripts of its missing cells, one
//! array job per stage (pours, cures, load cases) chained by job dependencies and ending in a
//! merge job; their submission; and the states of their tasks, for `vspec study status`.
//!
//! Each array task runs `vspec study task` for its share of one stage into a shard store on
//! node-local scratch and merges the shard into the study's store. The stages depend on each
//! other with `afterany`, not `afterok`: a failed task does not hold the rest of the study
//! back; the next stage skips the cells it left out, and a rerun submits them again. vspec
//! starts no server: the tasks share nothing but the study's folder.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use super::task::Stage;
use super::{Study, plan::Plan};
use crate::{Error, Result};

/// The most tasks in one array job (Slurm's default `MaxArraySize` is 1001): a bigger stage
/// puts more cells into each task.
pub const MAX_TASKS: usize = 1000;

/// How the scripts ask for resources.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// The partition (`#SBATCH --partition`); `None`: the cluster's default.
    pub partition: Option<String>,
    /// At most this many tasks of one array run at once (`--array=…%N`); `None`: no limit.
    pub max_parallel: Option<usize>,
    /// Node-local scratch for the shard stores; `None`: `$TMPDIR`, else `/tmp`, on the node.
    pub scratch: Option<PathBuf>,
    /// Distinct computations per task (default 1; more where the stage has over
    /// [`MAX_TASKS`]).
    pub cells_per_task: usize,
    /// Cores per task (`--cpus-per-task`, and vspec's `--threads`; default 1).
    pub cpus_per_task: usize,
    /// More `#SBATCH` lines, verbatim (`--time=2:00:00`, `--account=…`).
    pub sbatch_args: Vec<String>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            partition: None,
            max_parallel: None,
            scratch: None,
            cells_per_task: 1,
            cpus_per_task: 1,
            sbatch_args: Vec::new(),
        }
    }
}

/// One stage's share-out: its tasks, each a list of cells (one per distinct computation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTasks {
    /// `pack`, `cure` or `load`.
    pub stage: String,
    /// Each task's cells.
    pub tasks: Vec<Vec<usize>>,
    /// For every cell of the study, the task that computes its stage (`None`: stored, or not
    /// in this submission).
    pub cell_task: Vec<Option<usize>>,
}

/// The share-out of every stage that has work to do, from a plan of the study on its store.
/// A stage's distinct computations (cells with equal stage keys share one) are dealt out in
/// the study's order, `per_task` to a task (more if that gives over [`MAX_TASKS`] tasks).
pub fn share_out(plan: &Plan, per_task: usize) -> Vec<StageTasks> {
    let n = plan.cells.len();
    let mut out = Vec::new();
    for stage in Stage::ALL {
        // The distinct computations, each the cells sharing it.
        let mut units: Vec<Vec<usize>> = Vec::new();
        let mut unit_of: HashMap<&str, usize> = HashMap::new();
        for (k, c) in plan.cells.iter().enumerate() {
            if stage.done(c) {
                continue;
            }
            let u = *unit_of.entry(stage.key(c)).or_insert_with(|| {
                units.push(Vec::new());
                units.len() - 1
            });
            units[u].push(k);
        }
        if units.is_empty() {
            continue;
        }
        let per = per_task.max(1).max(units.len().div_ceil(MAX_TASKS));
        let mut tasks: Vec<Vec<usize>> = Vec::new();
        let mut cell_task = vec![None; n];
        for (u, cells) in units.iter().enumerate() {
            if u % per == 0 {
                tasks.push(Vec::new());
            }
            let t = tasks.len() - 1;
            tasks[t].push(cells[0]);
            for &c in cells {
                cell_task[c] = Some(t);
            }
        }
        out.push(StageTasks { stage: stage.name().into(), tasks, cell_task });
    }
    out
}

/// Where a study's scripts go: `<study folder>/slurm`.
pub fn folder(out: &Path) -> PathBuf {
    out.join("slurm")
}

/// Single-quotes `s` for bash.
fn quoted(s: &Path) -> String {
    format!("'{}'", s.display().to_string().replace('\'', r"'\''"))
}

/// The lines every script starts with.
fn header(name: &str, log: &str, dir: &Path, opts: &Options) -> String {
    let mut h =
        format!("#!/bin/bash\n#SBATCH --job-name={name}\n#SBATCH --output={}/logs/{log}\n", dir.display());
    if let Some(p) = &opts.partition {
        h += &format!("#SBATCH --partition={p}\n");
    }
    h += &format!("#SBATCH --cpus-per-task={}\n", opts.cpus_per_task.max(1));
    for a in &opts.sbatch_args {
        h += &format!("#SBATCH {a}\n");
    }
    h
}

/// What every script sets before it runs vspec.
fn setup(dir: &Path, vspec: &Path, store: &Path, file: &Path) -> String {
    format!(
        "set -uo pipefail\n\
         # Your cluster's environment (module load …), if you write one:\n\
         if [ -f {setup} ]; then source {setup}; fi\n\
         VSPEC=${{VSPEC:-{vspec}}}\n\
         STORE={store}\n\
         STUDY={file}\n",
        setup = quoted(&dir.join("setup.sh")),
        vspec = quoted(vspec),
        store = quoted(store),
        file = quoted(file),
    )
}

/// Writes the scripts of `shares` into `dir` (the study's `slurm` folder): `N-<stage>.sbatch`
/// for each stage with work, `merge.sbatch`, and `submit.sh`, which submits them in order.
/// `vspec`, `store` and `file` are absolute paths the cluster's nodes see.
pub fn write_scripts(
    dir: &Path,
    study: &Study,
    shares: &[StageTasks],
    opts: &Options,
    (vspec, store, file): (&Path, &Path, &Path),
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir.join("logs")).map_err(|e| Error::io(dir, e))?;
    let scratch = opts.scratch.as_ref().map_or_else(|| "${TMPDIR:-/tmp}".to_string(), |s| quoted(s));
    let mut files = Vec::new();
    let mut submit = String::from(
        "#!/bin/bash\n# Submits the study's jobs, each stage after the one before (afterany: a failed task\n\
         # holds nothing back; `vspec study run --slurm` again submits what is missing).\n\
         set -euo pipefail\ncd \"$(dirname \"$0\")\"\ndep=()\n",
    );
    for (k, s) in shares.iter().enumerate() {
        let name = format!("{}-{}.sbatch", k + 1, s.stage);
        let mut text = header(
            &format!("vspec-{}-{}", study.name, s.stage),
            &format!("{}-%A_%a.out", s.stage),
            dir,
            opts,
        );
        let throttle = opts.max_parallel.map_or(String::new(), |m| format!("%{m}"));
        text += &format!("#SBATCH --array=0-{}{throttle}\n", s.tasks.len() - 1);
        let cells: Vec<String> =
            s.tasks.iter().map(|t| t.iter().map(usize::to_string).collect::<Vec<_>>().join(",")).collect();
        text += &format!(
            "# Written by `vspec study run --slurm`: the {stage} stage of study {name}, {n} tasks.\n\
             {setup}SCRATCH={scratch}\n\
             CELLS=({cells})\n\
             SHARD=\"$SCRATCH/vspec-shard-${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n\
             rm -rf \"$SHARD\"\n\
             \"$VSPEC\" --store \"$SHARD\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" study task \"$STUDY\" \\\n  \
             --stage {stage} --cells \"${{CELLS[$SLURM_ARRAY_TASK_ID]}}\" --inputs \"$STORE\"\n\
             status=$?\n\
             if [ -f \"$SHARD/catalog.sqlite\" ]; then\n  \
             \"$VSPEC\" store merge \"$SHARD\" --into \"$STORE\"\n  \
             merged=$?\n  \
             # A merge that failed (not one that refused a bad object) leaves the shard for the merge job.\n  \
             if [ $merged -eq 2 ]; then mkdir -p {left} && cp -r \"$SHARD\" {left}/; fi\n  \
             if [ $merged -ne 0 ]; then status=1; fi\n\
             fi\n\
             rm -rf \"$SHARD\"\n\
             exit $status\n",
            stage = s.stage,
            name = study.name,
            n = s.tasks.len(),
            setup = setup(dir, vspec, store, file),
            cells = cells.join(" "),
            left = quoted(&dir.join("shards")),
        );
        write_script(&dir.join(&name), &text)?;
        files.push(dir.join(&name));
        submit += &format!(
            "j=$(sbatch --parsable \"${{dep[@]}}\" {name}); j=${{j%%;*}}; echo \"{} $j\"; dep=(--dependency=afterany:$j)\n",
            s.stage
        );
    }
    let mut merge = header(&format!("vspec-{}-merge", study.name), "merge-%j.out", dir, opts);
    merge += &format!(
        "# Written by `vspec study run --slurm`: merges the shards whose task could not, and writes\n\
         # the study's tables.\n\
         {setup}status=0\n\
         for s in {left}/*/; do\n  \
         [ -d \"$s\" ] || continue\n  \
         if \"$VSPEC\" store merge \"$s\" --into \"$STORE\"; then rm -rf \"$s\"; else status=1; fi\n\
         done\n\
         \"$VSPEC\" --store \"$STORE\" study run \"$STUDY\" --tables-only || status=1\n\
         exit $status\n",
        setup = setup(dir, vspec, store, file),
        left = quoted(&dir.join("shards")),
    );
    write_script(&dir.join("merge.sbatch"), &merge)?;
    files.push(dir.join("merge.sbatch"));
    submit += "j=$(sbatch --parsable \"${dep[@]}\" merge.sbatch); j=${j%%;*}; echo \"merge $j\"\n";
    write_script(&dir.join("submit.sh"), &submit)?;
    files.push(dir.join("submit.sh"));
    Ok(files)
}

fn write_script(path: &Path, text: &str) -> Result<()> {
    crate::files::write_atomically(path, |f| {
        use std::io::Write;
        f.write_all(text.as_bytes()).map_err(|e| Error::io(path, e))
    })?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| Error::io(path, e))?;
    }
    Ok(())
}

/// Whether `program` is an executable file on `PATH`.
pub fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

/// An error unless Slurm's `sbatch` is on `PATH`.
pub fn require_sbatch() -> Result<()> {
    if on_path("sbatch") {
        return Ok(());
    }
    Err(Error::Cluster(
        "sbatch is not on PATH: --slurm submits with Slurm's sbatch; run this on the cluster's login \
         node (on one machine: `sudo scripts/slurm-local.sh up`), or add --dry-run to only write the scripts"
            .into(),
    ))
}

/// A submission: each stage's job id and share-out, and the merge job's id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Jobs {
    /// When it was submitted (UTC, ISO 8601).
    pub submitted_utc: String,
    /// The stages' array jobs: (job id, share-out).
    pub stages: Vec<(String, StageTasks)>,
    /// The merge job's id.
    pub merge: String,
}

/// Submits the scripts in `dir` with `submit.sh` (sbatch must be on `PATH`) and records the
/// jobs in `dir/jobs.json`.
pub fn submit(dir: &Path, shares: &[StageTasks]) -> Result<Jobs> {
    require_sbatch()?;
    let out = Command::new("bash")
        .arg(dir.join("submit.sh"))
        .output()
        .map_err(|e| Error::io(dir.join("submit.sh"), e))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let ids: HashMap<&str, &str> = stdout.lines().filter_map(|l| l.split_once(' ')).collect();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let line = err.lines().find(|l| !l.trim().is_empty()).unwrap_or("no message");
        let submitted: Vec<String> = ids.iter().map(|(s, j)| format!("{s} {j}")).collect();
        return Err(Error::Cluster(format!(
            "sbatch failed: {}; submitted before it: [{}] (scancel them before trying again)",
            line.trim(),
            submitted.join(", ")
        )));
    }
    let stages = shares
        .iter()
        .map(|s| {
            let id = ids.get(s.stage.as_str()).ok_or_else(|| {
                Error::Cluster(format!("submit.sh printed no job id for the {} stage: {stdout}", s.stage))
            })?;
            Ok((id.to_string(), s.clone()))
        })
        .collect::<Result<Vec<_>>>()?;
    let merge = ids
        .get("merge")
        .ok_or_else(|| Error::Cluster(format!("submit.sh printed no merge job id: {stdout}")))?;
    let jobs = Jobs { submitted_utc: utc_now(), stages, merge: merge.to_string() };
    let path = dir.join("jobs.json");
    let text = serde_json::to_string_pretty(&jobs).map_err(|e| Error::Store(format!("jobs.json: {e}")))?;
    crate::files::write_atomically(&path, |f| {
        use std::io::Write;
        f.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e))
    })?;
    Ok(jobs)
}

/// Now, UTC, as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_now() -> String {
    utc(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()))
}

/// `secs` after 1970-01-01T00:00:00Z as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc(secs: u64) -> String {
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// The last submission recorded in `dir`, if any.
pub fn read_jobs(dir: &Path) -> Result<Option<Jobs>> {
    let path = dir.join("jobs.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = crate::files::read_text(&path, "jobs.json")?;
    serde_json::from_str(&text).map(Some).map_err(|e| Error::File {
        path,
        line: e.line(),
        message: e.to_string(),
    })
}

/// A task's state as Slurm gives it (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, …), by
/// (job id, task index); tasks Slurm no longer knows are absent. Asks `scontrol` (recent jobs)
/// and then `sacct` (the accounting history, where the cluster keeps one).
pub fn task_states(jobs: &Jobs) -> HashMap<(String, usize), String> {
    let mut states = HashMap::new();
    for (id, _) in &jobs.stages {
        let scontrol = Command::new("scontrol").args(["show", "job", "-o", id]).output();
        let text = scontrol
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).to_string());
        let found = text.as_deref().map(|t| parse_scontrol(t, &mut states, id)).unwrap_or(0);
        if found > 0 {
            continue;
        }
        let sacct = Command::new("sacct").args(["-n", "-P", "-X", "-j", id, "--format=JobID,State"]).output();
        if let Some(o) = sacct.ok().filter(|o| o.status.success()) {
            for line in String::from_utf8_lossy(&o.stdout).lines() {
                let Some((job, state)) = line.split_once('|') else { continue };
                let Some((_, tasks)) = job.split_once('_') else { continue };
                let state = state.split_whitespace().next().unwrap_or("").to_string();
                for t in task_ids(tasks) {
                    states.insert((id.clone(), t), state.clone());
                }
            }
        }
    }
    states
}

/// Reads `scontrol show job -o` lines of array job `id` into `states`; returns the tasks found.
fn parse_scontrol(text: &str, states: &mut HashMap<(String, usize), String>, id: &str) -> usize {
    let mut found = 0;
    for line in text.lines() {
        let field = |name: &str| {
            line.split_whitespace().find_map(|w| w.strip_prefix(name).and_then(|v| v.strip_prefix('=')))
        };
        let (Some(tasks), Some(state)) = (field("ArrayTaskId"), field("JobState")) else { continue };
        for t in task_ids(tasks) {
            states.insert((id.to_string(), t), state.to_string());
            found += 1;
        }
    }
    found
}

/// The task indices of Slurm's notation: `3`, `0-4`, `[1,3-5%2]`.
pub fn task_ids(text: &str) -> Vec<usize> {
    let text = text.trim_matches(|c| c == '[' || c == ']');
    let text = text.split('%').next().unwrap_or("");
    let mut ids = Vec::new();
    for part in text.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    ids.extend(a..=b.min(a + 1_000_000));
                }
            }
            None => ids.extend(part.parse::<usize>().ok()),
        }
    }
    ids
}

/// A cell's state on the cluster: `done`, `running`, `failed` or `pending`.
pub fn cell_state(
    jobs: Option<&Jobs>,
    states: &HashMap<(String, usize), String>,
    next: Option<&str>,
    cell: usize,
) -> &'static str {
    let Some(stage) = next.and_then(Stage::of_next) else { return "done" };
    let Some(jobs) = jobs else { return "pending" };
    let task = jobs.stages.iter().find_map(|(id, s)| {
        (s.stage == stage.name())
            .then(|| s.cell_task.get(cell).copied().flatten().map(|t| (id.clone(), t)))?
    });
    let Some(key) = task else {
        // Not in the last submission (the grid grew since): waiting for the next.
        return "pending";
    };
    match states.get(&key).map(|s| phase(s)) {
        Some(Phase::Queued) => "pending",
        Some(Phase::Running) => "running",
        // Ended without its result (COMPLETED but skipped, FAILED, CANCELLED, TIMEOUT, …), or
        // no longer known to Slurm.
        _ => "failed",
    }
}

/// Where a Slurm job state stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting to start (or to start again).
    Queued,
    /// Running, or finishing.
    Running,
    /// Ended, whichever way.
    Ended,
}

/// The phase of Slurm's job state `state` (`PENDING`, `RUNNING`, `COMPLETED`, …).
fn phase(state: &str) -> Phase {
    match state {
        "PENDING" | "CONFIGURING" | "REQUEUED" | "REQUEUE_HOLD" | "RESIZING" | "SUSPENDED" => Phase::Queued,
        "RUNNING" | "COMPLETING" | "STAGE_OUT" => Phase::Running,
        _ => Phase::Ended,
    }
}

/// The jobs of `states` ([`task_states`]) with a task still queued or running, sorted.
pub fn active(states: &HashMap<(String, usize), String>) -> Vec<String> {
    let mut ids: Vec<String> =
        states.iter().filter(|(_, s)| phase(s) != Phase::Ended).map(|((id, _), _)| id.clone()).collect();
    ids.sort();
    ids.dedup();
    ids
}

#[cfg(test)]
mod tests;
