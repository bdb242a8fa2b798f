//! Named concretes: the targets a virtual specimen is calibrated to (docs/MATERIALS.md).
//!
//! The built-ins are the strength classes of EN 1992-1-1, Table 3.1, C12/15 … C90/105, computed
//! from the standard's own formulas (below) and checked against its printed values in the tests,
//! plus `paper-1d`, the material of the paper's 1D spall model (Table 1). A user material is a
//! TOML file with the same fields.
//!
//! EN 1992-1-1, Table 3.1, with f_ck the characteristic cylinder strength in MPa:
//! - f_cm = f_ck + 8 MPa (mean cylinder strength);
//! - f_ctm = 0.30 f_ck^(2/3) up to C50/60, 2.12 ln(1 + f_cm/10) above (mean axial tensile strength);
//! - E_cm = 22 (f_cm/10)^0.3 GPa (secant modulus between 0 and 0.4 f_cm);
//! - ε_c1 = 0.7 f_cm^0.31 ‰, at most 2.8 ‰ (strain at the peak stress).
//!
//! Powers and logarithms come from `libm`, so the numbers are the same on every platform.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// A concrete's mechanical properties, the targets of a calibration. Stresses in MPa.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Its name: an EN 1992-1-1 class such as `C30/37`, `paper-1d`, or a user file's stem.
    pub name: String,
    /// Characteristic cylinder compressive strength f_ck, MPa (absent for a material that is
    /// not a strength class).
    pub fck_mpa: Option<f64>,
    /// Mean cylinder compressive strength f_cm, MPa.
    pub fcm_mpa: f64,
    /// Mean axial tensile strength f_ctm, MPa.
    pub fctm_mpa: f64,
    /// Secant modulus of elasticity E_cm, MPa.
    pub ecm_mpa: f64,
    /// Strain at the peak compressive stress ε_c1 (a plain number: 0.0022 is 2.2 ‰).
    pub eps_c1: f64,
    /// Density, g/mm³ (2.4e-3 is 2,400 kg/m³). Default 2.4e-3.
    #[serde(default = "default_density")]
    pub density_g_per_mm3: f64,
}

fn default_density() -> f64 {
    2.4e-3
}

/// The characteristic strengths f_ck of the classes of EN 1992-1-1, Table 3.1, and their cube
/// strengths f_ck,cube (the class name is C f_ck / f_ck,cube), MPa.
pub const CLASSES: [(f64, f64); 14] = [
    (12.0, 15.0),
    (16.0, 20.0),
    (20.0, 25.0),
    (25.0, 30.0),
    (30.0, 37.0),
    (35.0, 45.0),
    (40.0, 50.0),
    (45.0, 55.0),
    (50.0, 60.0),
    (55.0, 67.0),
    (60.0, 75.0),
    (70.0, 85.0),
    (80.0, 95.0),
    (90.0, 105.0),
];

/// The strength class with characteristic cylinder strength `fck` MPa and cube strength
/// `fck_cube` MPa, from the formulas of EN 1992-1-1, Table 3.1.
pub fn strength_class(fck: f64, fck_cube: f64) -> Material {
    let fcm = fck + 8.0;
    let fctm =
        if fck <= 50.0 { 0.30 * libm::pow(fck, 2.0 / 3.0) } else { 2.12 * libm::log(1.0 + fcm / 10.0) };
    Material {
        name: format!("C{fck}/{fck_cube}"),
        fck_mpa: Some(fck),
        fcm_mpa: fcm,
        fctm_mpa: fctm,
        ecm_mpa: 22_000.0 * libm::pow(fcm / 10.0, 0.3),
        eps_c1: (0.7 * libm::pow(fcm, 0.31)).min(2.8) / 1000.0,
        density_g_per_mm3: default_density(),
    }
}

/// The material of the paper's 1D spall model (Table 1): E 37,000 MPa and σ_max 4.1 MPa at
/// ρ 2.4e-3 g/mm³, which are C50/60's E_cm and f_ctm; its compressive figures are C50/60's.
pub fn paper_1d() -> Material {
    let c50 = strength_class(50.0, 60.0);
    Material {
        name: "paper-1d".into(),
        fck_mpa: None,
        ecm_mpa: 37_000.0,
        fctm_mpa: 4.1,
        density_g_per_mm3: 2.4e-3,
        ..c50
    }
}

/// Every built-in material: the classes in order, then `paper-1d`.
pub fn builtins() -> Vec<Material> {
    let mut all: Vec<Material> = CLASSES.iter().map(|&(fck, cube)| strength_class(fck, cube)).collect();
    all.push(paper_1d());
    all
}

/// The built-in material `name` (`C30/37`; case and a `C30` short form are accepted), or a
/// user material from a `.toml` file.
pub fn find(name: &str) -> Result<Material> {
    if name.ends_with(".toml") {
        return read(Path::new(name));
    }
    let want = name.trim().to_ascii_uppercase();
    builtins()
        .into_iter()
        .find(|m| {
            let n = m.name.to_ascii_uppercase();
            n == want || n.split('/').next() == Some(want.as_str())
        })
        .ok_or_else(|| {
            Error::invalid(
                "material",
                name,
                "a class C12/15 … C90/105 (or C30 for C30/37), paper-1d, or a .toml file",
            )
        })
}

/// A calibration shipped with vspec: the contact parameters that `vspec calibrate --target NAME`
/// finds with its defaults (B8, cut 2 mm, `cylinder:36`, fill height 151.2 mm, seed 1, μ 0.4),
/// pinned here bit for bit so that a specimen can be cured as a named concrete without
/// calibrating first (`vspec cure --material NAME`, `vspec quickstart`). `tests/it/calibrate.rs`
/// checks that the default specimen cured with them meets the class (docs/MATERIALS.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shipped {
    /// The material's name.
    pub name: &'static str,
    /// Material stiffness k, MPa.
    pub k_mpa: f64,
    /// κ of eq 20.
    pub kappa: f64,
    /// Interparticle friction μ.
    pub mu: f64,
}

/// The shipped calibrations, each found by `vspec calibrate --target NAME` with its defaults
/// (2026-12-24, with `dem::ENGINE_VERSION` 2, the pour's end that lets 1 % of the particles
/// move and the cure with its stiffening, hold and stand halved, on this project's 2-vCPU
/// machine; docs/MATERIALS.md lists what each gives). A change of the engine's version or of
/// the default specimen's protocols finds them again.
pub const SHIPPED: [Shipped; 4] = [
    Shipped { name: "C20/25", k_mpa: 113459136.44921476, kappa: 7.290932853642094e-08, mu: 0.4 },
    Shipped { name: "C30/37", k_mpa: 101875295.99732034, kappa: 1e-7, mu: 0.4 },
    Shipped { name: "C40/50", k_mpa: 99411537.08660759, kappa: 1.2551591569255288e-07, mu: 0.4 },
    Shipped { name: "C50/60", k_mpa: 88672664.73996133, kappa: 1.6040953018529495e-07, mu: 0.4 },
];

/// The shipped calibration of the material `name` (as [`find`] names it), if there is one.
pub fn shipped(name: &str) -> Option<Shipped> {
    let m = find(name).ok()?;
    SHIPPED.iter().copied().find(|s| s.name == m.name)
}

/// Reads a user material (at most 64 KiB of TOML; `name` defaults to the file's stem).
pub fn read(path: &Path) -> Result<Material> {
    let text = crate::files::read_text_at_most(path, "material", 1 << 16)?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| crate::files::toml_error(path, &text, &e))?;
    if !table.contains_key("name") {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        table.insert("name".into(), toml::Value::String(stem));
    }
    let body = toml::to_string(&table).map_err(|e| Error::invalid("material", e, "a TOML table"))?;
    let m: Material = toml::from_str(&body).map_err(|e| crate::files::toml_error(path, &body, &e))?;
    m.validate()?;
    Ok(m)
}

impl Material {
    /// Checks the figures: every one positive and finite, tension below compression, a strain
    /// at peak in (0, 0.05).
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64, unit: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, v, format!("a number > 0 {unit}")))
            }
        };
        positive("ecm_mpa", self.ecm_mpa, "MPa")?;
        positive("fcm_mpa", self.fcm_mpa, "MPa")?;
        positive("fctm_mpa", self.fctm_mpa, "MPa")?;
        positive("density_g_per_mm3", self.density_g_per_mm3, "g/mm³")?;
        if let Some(fck) = self.fck_mpa {
            positive("fck_mpa", fck, "MPa")?;
        }
        if self.fctm_mpa >= self.fcm_mpa {
            return Err(Error::invalid(
                "fctm_mpa",
                self.fctm_mpa,
                format!("a tensile strength below fcm_mpa = {}", self.fcm_mpa),
            ));
        }
        if !(self.eps_c1 > 0.0 && self.eps_c1 < 0.05) {
            return Err(Error::invalid("eps_c1", self.eps_c1, "a strain in (0, 0.05), e.g. 0.0022"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// EN 1992-1-1, Table 3.1 as printed: f_ck, f_cm, f_ctm (MPa), E_cm (GPa), ε_c1 (‰).
    const PRINTED: [(f64, f64, f64, f64, f64); 14] = [
        (12.0, 20.0, 1.6, 27.0, 1.8),
        (16.0, 24.0, 1.9, 29.0, 1.9),
        (20.0, 28.0, 2.2, 30.0, 2.0),
        (25.0, 33.0, 2.6, 31.0, 2.1),
        (30.0, 38.0, 2.9, 33.0, 2.2),
        (35.0, 43.0, 3.2, 34.0, 2.25),
        (40.0, 48.0, 3.5, 35.0, 2.3),
        (45.0, 53.0, 3.8, 36.0, 2.4),
        (50.0, 58.0, 4.1, 37.0, 2.45),
        (55.0, 63.0, 4.2, 38.0, 2.5),
        (60.0, 68.0, 4.4, 39.0, 2.6),
        (70.0, 78.0, 4.6, 41.0, 2.7),
        (80.0, 88.0, 4.8, 42.0, 2.8),
        (90.0, 98.0, 5.0, 44.0, 2.8),
    ];

    #[test]
    fn the_formulas_give_the_printed_table() {
        let all = builtins();
        for (m, &(fck, fcm, fctm, ecm_gpa, eps_permille)) in all.iter().zip(&PRINTED) {
            assert_eq!(m.fck_mpa, Some(fck), "{}", m.name);
            assert_eq!(m.fcm_mpa, fcm, "{}", m.name);
            // The table rounds f_ctm to 0.1 MPa, E_cm to 1 GPa and ε_c1 to 0.05 ‰.
            assert!(
                (m.fctm_mpa - fctm).abs() <= 0.05 + 1e-9,
                "{}: f_ctm {} against {fctm}",
                m.name,
                m.fctm_mpa
            );
            assert!(
                (m.ecm_mpa / 1000.0 - ecm_gpa).abs() <= 0.5,
                "{}: E_cm {} against {ecm_gpa} GPa",
                m.name,
                m.ecm_mpa
            );
            let eps = 1000.0 * m.eps_c1;
            assert!(
                (eps - eps_permille).abs() <= 0.05 + 1e-9,
                "{}: ε_c1 {eps} ‰ against {eps_permille}",
                m.name
            );
        }
        assert_eq!(all.len(), 15);
        assert_eq!(all[4].name, "C30/37");
    }

    #[test]
    fn names_resolve_and_bad_ones_are_refused() {
        assert_eq!(find("C30/37").unwrap().fcm_mpa, 38.0);
        assert_eq!(find("c30").unwrap().name, "C30/37");
        let p = find("paper-1d").unwrap();
        assert_eq!((p.ecm_mpa, p.fctm_mpa, p.density_g_per_mm3), (37_000.0, 4.1, 2.4e-3));
        assert!(find("C33/40").unwrap_err().to_string().contains("C33/40"));
        let bad = Material { fctm_mpa: 50.0, ..find("C30/37").unwrap() };
        assert!(bad.validate().unwrap_err().to_string().contains("fctm_mpa"));
        let bad = Material { ecm_mpa: 0.0, ..find("C30/37").unwrap() };
        assert!(bad.validate().unwrap_err().to_string().contains("ecm_mpa"));
    }

    #[test]
    fn a_user_material_reads_from_toml_with_its_stem_as_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lab-mix.toml");
        std::fs::write(&path, "fcm_mpa = 41.0\nfctm_mpa = 3.1\necm_mpa = 31500\neps_c1 = 0.0023\n").unwrap();
        let m = read(&path).unwrap();
        assert_eq!((m.name.as_str(), m.fck_mpa, m.density_g_per_mm3), ("lab-mix", None, 2.4e-3));
        std::fs::write(
            &path,
            "fcm_mpa = 41.0\nfctm_mpa = 3.1\necm_mpa = 31500\neps_c1 = 0.0023\nstrength = 1\n",
        )
        .unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("strength"));
        std::fs::write(&path, "fcm_mpa = 3.0\nfctm_mpa = 3.1\necm_mpa = 31500\neps_c1 = 0.0023\n").unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("fctm_mpa"));
    }
}
