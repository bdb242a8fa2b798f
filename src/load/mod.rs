//! Load cases on cured specimens (paper §5.2, Figs 4 and 8–9): one file per case behind the
//! [`LoadCase`] trait, registered by name in [`KINDS`].
//!
//! A case is a TOML table with `kind` and the parameters of that kind. Omitted parameters take
//! the kind's defaults; the resolved case (every parameter) goes into the recipe. The
//! specimen's material law is the one it was cured with, restarted from the stored state:
//! positions, velocities, and every contact's κ and spring.
//!
//! Adding a case: write `src/load/<kind>.rs` with its parameter record, its resolution and
//! checks, its run and its report, and add one line to [`KINDS`] (docs/ARCHITECTURE.md).

mod axial;
mod compare;
mod cyclic;
mod drop;
mod gauge;
mod rig;
pub mod spall;
mod splitting;
mod triaxial;

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::checkpoint::{Checkpoints, Never};
use crate::cure::{CureParams, check};
use crate::dem::vec3::Vec3;
use crate::dem::{VolumeLaw, World, WorldParams};
use crate::specimen::{Mark, State};
use crate::{Error, Result};

pub use axial::{Axial, AxialReport, Loading};
pub use compare::{ResultComparison, ResultRow, compare_results};
pub use cyclic::{Cycle, Cyclic, CyclicReport, Direction};
pub use drop::{Drop, DropReport};
pub use spall::{Spall, SpallCaseReport, SpallReport, SpallRun};
pub use splitting::{Splitting, SplittingReport};
pub use triaxial::{Triaxial, TriaxialReport, TriaxialRun};

/// A kind of load case: its name, one line about it, and how its table is read.
pub struct Kind {
    /// The name in case files (`kind = "…"`).
    pub name: &'static str,
    /// What it does, in one line.
    pub about: &'static str,
    /// Reads the table (without `kind`) into the resolved, checked case; `source` names the
    /// file in errors.
    pub parse: fn(&str, &Path) -> Result<Arc<dyn LoadCase>>,
}

/// Every kind of load case. Adding a case is adding its file and one line here.
pub const KINDS: [Kind; 7] = [
    Kind {
        name: "compression",
        about: "uniaxial compression between platens (lubricated, glued or frictional plates)",
        parse: axial::parse_compression,
    },
    Kind {
        name: "tension",
        about: "uniaxial tension, the end layers glued to grips",
        parse: axial::parse_tension,
    },
    Kind {
        name: "cyclic",
        about: "strain-controlled loading and unloading to a list of amplitudes",
        parse: cyclic::parse,
    },
    Kind {
        name: "triaxial",
        about: "servo-controlled lateral confinement, then axial compression (box sections)",
        parse: triaxial::parse,
    },
    Kind { name: "drop", about: "a fall onto a rigid plate", parse: drop::parse },
    Kind {
        name: "spall",
        about: "a velocity-ramped plate at one end of a free specimen (paper Fig. 4)",
        parse: spall::parse,
    },
    Kind {
        name: "splitting",
        about: "the splitting (Brazilian) test of EN 12390-6: line loads across the diameter",
        parse: splitting::parse,
    },
];

/// The kinds' names, comma-separated, for help texts and errors.
pub fn kind_names() -> String {
    KINDS.iter().map(|k| k.name).collect::<Vec<_>>().join(", ")
}

/// A recipe value of a case parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    /// A number (NaN for an absent optional one).
    F64(f64),
    /// A count or a flag.
    U64(u64),
    /// A list of numbers.
    F64s(Vec<f64>),
}

/// The cured specimen a case runs on.
#[derive(Debug, Clone, Copy)]
pub struct Specimen<'a> {
    /// Its stored state.
    pub state: &'a State,
    /// The cure it had, whose contact law it keeps.
    pub cure: &'a CureParams,
    /// The formwork's cross-section area, mm².
    pub area_mm2: f64,
    /// Take a snapshot of the run every this many ms, for ParaView (none: no snapshots).
    pub record_every_ms: Option<f64>,
}

/// A value as JSON: every serialisable record is one.
pub trait ToJson {
    /// The value as JSON (absent options as null).
    fn to_json(&self) -> Value;
}

impl<T: Serialize> ToJson for T {
    fn to_json(&self) -> Value {
        serde_json::to_value(self).unwrap_or(Value::Null)
    }
}

/// One load case, resolved (every default filled in) and checked. Its JSON ([`ToJson`]) is its
/// parameters; [`Case::to_json`] adds the kind.
pub trait LoadCase: ToJson + std::fmt::Debug + Send + Sync {
    /// The kind's name (its entry in [`KINDS`]).
    fn kind(&self) -> &'static str;
    /// The parameters as (name, value) pairs in a fixed order, for the recipe.
    fn fields(&self) -> Vec<(&'static str, Param)>;
    /// What the result's history plot shows. Default: stress against strain.
    fn history_axes(&self) -> HistoryAxes {
        HistoryAxes { x_label: "strain, per mille", y_label: "stress, MPa", x_is_time: false }
    }
    /// Runs the case on `on`, reporting through `progress` and keeping its place in `ckpt`.
    fn run(
        &self,
        on: &Specimen<'_>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded>;
}

/// The axes of a result's history plot: time (ms) or strain (per mille) against the history's
/// stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HistoryAxes {
    /// The x axis's label, with its unit.
    pub x_label: &'static str,
    /// The y axis's label, with its unit.
    pub y_label: &'static str,
    /// Whether x is the time, ms (else the strain, per mille).
    pub x_is_time: bool,
}

/// A resolved load case of any kind.
#[derive(Debug, Clone)]
pub struct Case(Arc<dyn LoadCase>);

impl PartialEq for Case {
    fn eq(&self, other: &Self) -> bool {
        // The JSON holds the kind and every resolved parameter.
        self.to_json() == other.to_json()
    }
}

impl Serialize for Case {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_json().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Case {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        Case::from_json(&v).map_err(serde::de::Error::custom)
    }
}

impl Case {
    /// Parses a case from TOML text (`source` names it in errors): resolved and checked.
    pub fn parse(text: &str, source: &Path) -> Result<Self> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| crate::files::toml_error(source, text, &e))?;
        let kind = match table.remove("kind") {
            Some(toml::Value::String(k)) => k,
            Some(other) => return Err(Error::invalid("kind", other, format!("one of {}", kind_names()))),
            None => return Err(Error::invalid("kind", "missing", format!("one of {}", kind_names()))),
        };
        let entry = KINDS
            .iter()
            .find(|k| k.name == kind)
            .ok_or_else(|| Error::invalid("kind", &kind, format!("one of {}", kind_names())))?;
        let body = toml::to_string(&table).map_err(|e| Error::invalid("case", e, "a TOML table"))?;
        (entry.parse)(&body, source).map(Case).map_err(|e| at_key_line(e, text))
    }

    /// The case of kind `name` with every default.
    pub fn of_kind(name: &str) -> Result<Self> {
        Self::parse(&format!("kind = {name:?}\n"), Path::new("defaults"))
    }

    /// Reads a case file (at most 1 MiB).
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::files::read_text_at_most(path, "case", 1 << 20)?;
        Self::parse(&text, path)
    }

    /// A case from its JSON form ([`Case::to_json`], as the catalog keeps it).
    pub fn from_json(v: &Value) -> Result<Self> {
        let table: toml::Table = serde_json::from_value(strip_nulls(v.clone()))
            .map_err(|e| Error::Store(format!("case {v}: {e}")))?;
        let text = toml::to_string(&table).map_err(|e| Error::Store(format!("case {v}: {e}")))?;
        Self::parse(&text, Path::new("case"))
    }

    /// The kind's name.
    pub fn kind(&self) -> &'static str {
        self.0.kind()
    }

    /// The resolved parameters in a fixed order, for recipes.
    pub fn fields(&self) -> Vec<(&'static str, Param)> {
        self.0.fields()
    }

    /// The resolved case as JSON, `kind` first (null where an optional value is absent).
    pub fn to_json(&self) -> Value {
        let mut out = serde_json::Map::new();
        out.insert("kind".into(), Value::from(self.kind()));
        if let Value::Object(m) = self.0.to_json() {
            out.extend(m);
        }
        Value::Object(out)
    }

    /// The case itself.
    pub fn get(&self) -> &dyn LoadCase {
        self.0.as_ref()
    }

    /// Runs the case on the cured `state` (cured with `cure`, cross-section `area_mm2`).
    pub fn run(
        &self,
        state: &State,
        cure: &CureParams,
        area_mm2: f64,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Loaded> {
        self.run_with(state, cure, area_mm2, progress, &mut Never)
    }

    /// [`Case::run`], keeping its place in `ckpt` and resuming from its last checkpoint.
    pub fn run_with(
        &self,
        state: &State,
        cure: &CureParams,
        area_mm2: f64,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        self.run_recorded(state, cure, area_mm2, None, progress, ckpt)
    }

    /// [`Case::run_with`], taking a snapshot every `record_every_ms` ms of the run
    /// ([`Loaded::snapshots`]; the rest of the outputs are the same bits).
    pub fn run_recorded(
        &self,
        state: &State,
        cure: &CureParams,
        area_mm2: f64,
        record_every_ms: Option<f64>,
        progress: &mut dyn FnMut(&Progress),
        ckpt: &mut dyn Checkpoints,
    ) -> Result<Loaded> {
        check("area", area_mm2, "mm²", true)?;
        if let Some(e) = record_every_ms {
            check("vtk-every-ms", e, "ms", true)?;
        }
        if state.bonds().is_empty() {
            return Err(Error::invalid("specimen", "no bonds", "a cured specimen (one with bonds)"));
        }
        self.0.run(&Specimen { state, cure, area_mm2, record_every_ms }, progress, ckpt)
    }
}

/// Reads a kind's TOML table as its parameter record: `T` (with `Option`s) resolved by
/// `resolve`, then checked by `validate`.
fn read_table<T: serde::de::DeserializeOwned, C: LoadCase + 'static>(
    body: &str,
    source: &Path,
    resolve: impl FnOnce(T) -> C,
    validate: impl FnOnce(&C) -> Result<()>,
) -> Result<Arc<dyn LoadCase>> {
    let raw: T = toml::from_str(body).map_err(|e| crate::files::toml_error(source, body, &e))?;
    let case = resolve(raw);
    validate(&case)?;
    Ok(Arc::new(case))
}

/// `v` without its null members (absent options), so that it reads back as TOML.
fn strip_nulls(v: Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.into_iter().filter(|(_, x)| !x.is_null()).map(|(k, x)| (k, strip_nulls(x))).collect(),
        ),
        other => other,
    }
}

/// An error in the body of a case table, moved to the line of its key in the original text.
fn at_key_line(e: Error, text: &str) -> Error {
    match e {
        Error::File { path, message, .. } => {
            let key = message.split(':').next().unwrap_or("").trim().to_string();
            let line = text
                .lines()
                .position(|l| l.split_once('=').is_some_and(|(k, _)| k.trim() == key))
                .map_or(0, |i| i + 1);
            Error::File { path, line, message }
        }
        other => other,
    }
}

/// Checks the end of a monotonic run: a strain in (0, 0.5] and a stop fraction in (0, 1).
fn check_end(max_strain: f64, stop_fraction: f64) -> Result<()> {
    if !(max_strain > 0.0 && max_strain <= 0.5) {
        return Err(Error::invalid("max_strain", max_strain, "a strain in (0, 0.5]"));
    }
    if !(stop_fraction > 0.0 && stop_fraction < 1.0) {
        return Err(Error::invalid("stop_fraction", stop_fraction, "a fraction in (0, 1)"));
    }
    Ok(())
}

/// One sample of a load history.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sample {
    /// Time since the start of loading, ms.
    pub t_ms: f64,
    /// Nominal (platen) axial strain Δh/h0 (compression: shortening; tension: elongation);
    /// drop: 0.
    pub strain: f64,
    /// Axial strain of the gauges on the middle third (the same signs as `strain`; NaN without
    /// gauges; drop and spall: 0).
    pub gauge_strain: f64,
    /// Nominal axial stress, plate force over the initial area, MPa (compression: compressive,
    /// tension: tensile, positive); drop: the plate force over the area.
    pub stress_mpa: f64,
    /// Lateral strain of the gauges on the middle third, positive outwards.
    pub lateral_strain: f64,
    /// Bonds broken since the start of loading.
    pub broken: u64,
    /// The cycle (cyclic) or the run (triaxial) the sample belongs to; 0 otherwise.
    pub stage: u32,
}

/// What every case reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Common {
    /// The case's kind.
    pub kind: String,
    /// Particles.
    pub count: usize,
    /// Initial length (height), mm.
    pub h0_mm: f64,
    /// Initial cross-section area, mm².
    pub area_mm2: f64,
    /// Bonds at the start of loading.
    pub bonds_before: usize,
    /// Bonds broken during loading.
    pub broken: u64,
    /// Why the run ended.
    pub ended_by: String,
    /// Simulated time, ms.
    pub t_end_ms: f64,
    /// Time step, ms.
    pub dt_ms: f64,
    /// Steps.
    pub steps: u64,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

/// The peak of a case that has one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Peak stress, MPa.
    pub stress_mpa: f64,
    /// Strain there.
    pub strain: f64,
    /// Young's modulus from the gauges (secant, 10–33 % of the peak), MPa (absent with too few
    /// points).
    pub e_mpa: Option<f64>,
}

/// The report of one case: its own type, seen through what the runner needs.
/// Its JSON ([`ToJson`]) has every key, flat, for the catalog and `--json` (null where a value
/// does not apply).
pub trait Report: ToJson + std::fmt::Debug + Send + Sync {
    /// What every case reports.
    fn common(&self) -> &Common;
    /// One line for listings, about the specimen `of` (a short id and its shape).
    fn summary(&self, of: &str) -> String;
    /// The peak, for cases that load to one.
    fn peak(&self) -> Option<Peak> {
        None
    }
}

/// The outputs of a load case.
#[derive(Debug)]
pub struct Loaded {
    /// The report.
    pub report: Box<dyn Report>,
    /// The history.
    pub series: Vec<Sample>,
    /// Bonds that broke during loading (ids i < j).
    pub broken_pairs: Vec<(u32, u32)>,
    /// The final positions, mm.
    pub x_mm: Vec<Vec3>,
    /// Each particle's mark for the crack picture.
    pub marks: Vec<Mark>,
    /// The spall histories (gauges, stress profile, fragments), for a spall case.
    pub spall: Option<SpallRun>,
    /// The step of the checkpoint the run resumed from, if it did (set by the runner).
    pub resumed_at_step: Option<u64>,
    /// The snapshots of the run, if it recorded ([`Case::run_recorded`]), in the specimen's
    /// axes.
    pub snapshots: Vec<crate::dem::Snapshot>,
}

/// Progress of a load case.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Done, 0–1 (of the longest the run may take).
    pub fraction: f64,
    /// The last sample.
    pub sample: Sample,
    /// The peak stress so far, MPa.
    pub peak_mpa: f64,
}

/// Least-squares line y = a + b x through at least `min` points: (b, R²); NaN with fewer.
pub(crate) fn fit_line(points: &[(f64, f64)], min: usize) -> (f64, f64) {
    let n = points.len() as f64;
    if points.len() < min.max(2) {
        return (f64::NAN, f64::NAN);
    }
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        sxx += (p.0 - mx) * (p.0 - mx);
        sxy += (p.0 - mx) * (p.1 - my);
        syy += (p.1 - my) * (p.1 - my);
    }
    let b = sxy / sxx;
    (b, if syy > 0.0 { sxy * sxy / (sxx * syy) } else { 1.0 })
}

/// `x` if it is a number, else absent (NaN never reaches JSON as a stand-in).
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The platen speed that moves one bond strain of the height in `transits` wave transits:
/// √(2κ/3) c / transits with c the chain wave speed of the specimen's law, mm/ms
/// (docs/LOAD_CASES.md, "Loading rate").
fn scale_free_speed(on: &Specimen<'_>, transits: f64) -> f64 {
    let c = on.cure.wave_speed_mm_per_ms(&on.state.d_mm, &on.state.m_g);
    on.cure.bond_strain() * c / transits
}

/// The world of a cured specimen: its law, its contacts as stored, no walls yet.
fn world_of(state: &State, cure: &CureParams, record_every_ms: Option<f64>) -> Result<World<VolumeLaw>> {
    let d_min = state.d_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let params = WorldParams {
        dt_ms: cure.dt_ms(&state.d_mm, &state.m_g),
        gravity: [0.0, 0.0, -cure.gravity_mm_per_ms2],
        skin_mm: cure.skin_dmin * d_min,
        kappa_new: 0.0,
    };
    let mut world = World::new(state.bodies(), &[], cure.law(), cure.tangential(), params)?;
    world.restore_contacts(&state.contacts)?;
    if !cure.rotations {
        world.freeze_rotations();
    }
    world.record_every(record_every_ms);
    Ok(world)
}

/// Bonds at the start that are not intact at the end.
fn broken_between(before: &[(u32, u32)], world: &World<VolumeLaw>) -> Vec<(u32, u32)> {
    // Contact states come sorted by ids.
    let after: Vec<(u32, u32)> =
        world.contact_states().iter().filter(|c| c.kappa > 0.0).map(|c| (c.i, c.j)).collect();
    before.iter().copied().filter(|b| after.binary_search(b).is_err()).collect()
}

/// The crack picture's marks: particles of broken bonds cracked, `loaded` ones white.
fn marks(n: usize, broken: &[(u32, u32)], loaded: &[bool]) -> Vec<Mark> {
    let mut m = vec![Mark::Intact; n];
    for &(i, j) in broken {
        m[i as usize] = Mark::Cracked;
        m[j as usize] = Mark::Cracked;
    }
    for (k, &l) in loaded.iter().enumerate() {
        if l {
            m[k] = Mark::Loaded;
        }
    }
    m
}

/// The lowest and highest sphere surfaces of `state` along z, mm.
fn z_extent(state: &State) -> (f64, f64) {
    state.extent(2)
}

#[cfg(test)]
mod tests;
