//! The stored form of a calibrated material: table `params` (`field`, `value`: the contact
//! parameters, the targets and what was achieved), table `trials` (one row per trial: `k_mpa`,
//! `kappa`, `e_mpa`, `fct_mpa`, `specimen`, `tension`) and its metadata ([`MaterialMeta`]).
//! `vspec cure --material` takes its `params` (docs/MATERIALS.md, "Calibration").

use serde::{Deserialize, Serialize};

use super::to_meta;
use crate::calibrate::{Target, Trial};
use crate::cure::CureParams;
use crate::material::Material;
use crate::store::NewObject;
use crate::store::parquet::ColumnBuf;

/// The layout tag of a stored material.
pub const MATERIAL_LAYOUT: &str = "vspec/material/v1";

/// What the calibrated specimen gave. Stresses in MPa, strains plain numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Achieved {
    /// E from the gauges in direct tension (the calibrated modulus).
    pub e_mpa: f64,
    /// Direct tensile strength.
    pub fct_mpa: f64,
    /// Compressive strength (uniaxial, lubricated platens).
    pub fc_mpa: f64,
    /// E from the gauges in compression.
    pub e_compression_mpa: f64,
    /// Poisson's ratio in compression (gauges).
    pub poisson_ratio: f64,
    /// Strain at the compressive peak (gauges).
    pub strain_at_peak: f64,
    /// Strain at the tensile peak (gauges).
    pub strain_at_peak_tension: f64,
}

/// A trial as stored: its parameters, what it gave, and its objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// The parameters and the measured E and f_ct.
    pub trial: Trial,
    /// The cured specimen's id.
    pub specimen: String,
    /// The tension result's id.
    pub tension: String,
}

/// A calibrated material's catalog metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MaterialMeta {
    /// The target material (its name and class values).
    pub material: Material,
    /// The targets and tolerances.
    pub target: Target,
    /// The curing protocol with the calibrated k and κ: what `cure --material` uses.
    pub params: CureParams,
    /// The packing stiffness of the calibration specimen, MPa.
    pub pack_k_mpa: f64,
    /// The stiffness at which its bonds formed, MPa.
    pub bond_k_mpa: f64,
    /// What the calibrated specimen gave.
    pub achieved: Achieved,
    /// Every trial, in order; the last one is the calibrated one.
    pub trials: Vec<TrialRecord>,
    /// The packed specimen the trials were cured from.
    pub packed: String,
    /// The calibrated cured specimen.
    pub specimen: String,
    /// Its tension result.
    pub tension: String,
    /// Its compression result.
    pub compression: String,
    /// The specimen: grading, cut, formwork and sphere count, in words.
    pub specimen_summary: String,
}

/// The stored form of `meta`.
pub fn material_object(meta: &MaterialMeta) -> NewObject {
    let (p, a, t) = (&meta.params, &meta.achieved, &meta.target);
    let fields: Vec<(&str, f64)> = vec![
        ("k_mpa", p.k_mpa),
        ("kappa", p.kappa),
        ("kt_ratio", p.kt_ratio),
        ("mu", p.mu),
        ("damping_ratio", p.damping_ratio),
        ("pack_k_mpa", meta.pack_k_mpa),
        ("bond_k_mpa", meta.bond_k_mpa),
        ("target_e_mpa", t.e_mpa),
        ("target_fct_mpa", t.fct_mpa),
        ("target_fc_mpa", t.fc_mpa),
        ("e_mpa", a.e_mpa),
        ("fct_mpa", a.fct_mpa),
        ("fc_mpa", a.fc_mpa),
        ("e_compression_mpa", a.e_compression_mpa),
        ("poisson_ratio", a.poisson_ratio),
        ("strain_at_peak", a.strain_at_peak),
        ("strain_at_peak_tension", a.strain_at_peak_tension),
    ];
    let col = |f: fn(&TrialRecord) -> f64| ColumnBuf::F64(meta.trials.iter().map(f).collect());
    let ids =
        |f: fn(&TrialRecord) -> &String| ColumnBuf::Str(meta.trials.iter().map(|r| f(r).clone()).collect());
    let summary = format!(
        "material {} calibrated on {}: k {:.4e} MPa, κ {:.4e}; E {:.0} MPa, f_ct {:.2} MPa, f_c {:.1} MPa ({} trials)",
        meta.material.name,
        meta.specimen_summary,
        p.k_mpa,
        p.kappa,
        a.e_mpa,
        a.fct_mpa,
        a.fc_mpa,
        meta.trials.len()
    );
    NewObject {
        kind: "material",
        layout: MATERIAL_LAYOUT,
        tables: vec![
            (
                "params",
                vec![
                    ("material", ColumnBuf::Str(vec![meta.material.name.clone(); fields.len()])),
                    ("field", ColumnBuf::Str(fields.iter().map(|f| f.0.to_string()).collect())),
                    ("value", ColumnBuf::F64(fields.iter().map(|f| f.1).collect())),
                ],
            ),
            (
                "trials",
                vec![
                    ("k_mpa", col(|r| r.trial.k_mpa)),
                    ("kappa", col(|r| r.trial.kappa)),
                    ("e_mpa", col(|r| r.trial.e_mpa)),
                    ("fct_mpa", col(|r| r.trial.fct_mpa)),
                    ("specimen", ids(|r| &r.specimen)),
                    ("tension", ids(|r| &r.tension)),
                ],
            ),
        ],
        summary,
        meta: to_meta(meta),
    }
}
