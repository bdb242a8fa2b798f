//! Aggregate sets: spherical particles drawn from a grading curve, mass-correctly, class by
//! class, by volume (take-and-place; docs/REFERENCE.md §3.4–3.5), and their virtual sieve analysis.
//!
//! A grading curve gives mass fractions; a generator draws particles. Inside each class the
//! diameters are drawn from the class's *number* distribution until the class's target volume is
//! reached (the last particle overshoots by less than one particle), largest class first. Filling
//! by volume reproduces the mass curve by construction; the particle count per class is random.

use serde::{Deserialize, Serialize};

use crate::grading::{GradingCurve, Within};
use crate::rng::Stream;
use crate::{Error, Result};

use crate::geometry::ball_volume as sphere_volume;

/// The volume an aggregate set is drawn for: `cube:A` (A³), `box:WxDxH` or `cylinder:DxH`
/// (π D² H/4), all in mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fill {
    /// A cube of edge A, mm.
    Cube(f64),
    /// A box W × D × H, mm.
    Box(f64, f64, f64),
    /// A cylinder of diameter D and height H, mm.
    Cylinder(f64, f64),
}

impl Fill {
    /// Parses `cube:A`, `box:WxDxH` or `cylinder:DxH`; errors name `fill`.
    pub fn parse(spec: &str) -> Result<Self> {
        let bad = |what: &str| Error::invalid("fill", spec, what);
        let (shape, dims) =
            spec.split_once(':').ok_or_else(|| bad("cube:A, box:WxDxH or cylinder:DxH (mm)"))?;
        let v: Vec<f64> = dims
            .split(['x', 'X', '×'])
            .map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0))
            .collect::<Option<_>>()
            .ok_or_else(|| bad("sizes that are numbers > 0 mm"))?;
        let fill = match (shape, v.as_slice()) {
            ("cube", [a]) => Self::Cube(*a),
            ("box", [w, d, h]) => Self::Box(*w, *d, *h),
            ("cylinder", [d, h]) => Self::Cylinder(*d, *h),
            ("cube", _) => return Err(bad("cube:A with one size in mm")),
            ("box", _) => return Err(bad("box:WxDxH with three sizes in mm")),
            ("cylinder", _) => return Err(bad("cylinder:DxH with two sizes in mm")),
            _ => return Err(bad("cube:A, box:WxDxH or cylinder:DxH (mm)")),
        };
        let v = fill.volume_mm3();
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(&format!("a volume > 0 that is a finite number of mm³ (this one is {v:e} mm³)")));
        }
        Ok(fill)
    }

    /// The volume, mm³.
    pub fn volume_mm3(&self) -> f64 {
        match *self {
            Self::Cube(a) => a * a * a,
            Self::Box(w, d, h) => w * d * h,
            Self::Cylinder(d, h) => std::f64::consts::PI * d * d / 4.0 * h,
        }
    }
}

/// What φ counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Convention {
    /// φ is the volume fraction of *all* aggregate; the part below the cut goes to the mortar,
    /// so the spheres fill φ·(1 − P(cut)) (docs/REFERENCE.md §3.6 (i)). The default.
    Total,
    /// φ is the volume fraction of the spheres alone: the curve is truncated at the cut and
    /// renormalised (docs/REFERENCE.md §3.6 (ii)).
    Spheres,
}

impl Convention {
    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Total => "total",
            Self::Spheres => "spheres",
        }
    }
}

/// Inputs of one draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AggregateParams {
    /// The grading curve (cumulative % passing by mass).
    pub grading: GradingCurve,
    /// Cut-off d_cut, mm: aggregate below it is not modelled as spheres (it is mortar). Must lie
    /// within the curve's sieve range. Default 2.
    pub cut_mm: f64,
    /// Volume to fill, mm³ (e.g. a 150 mm cube: 3.375e6).
    pub volume_mm3: f64,
    /// Aggregate volume fraction φ, 0 < φ < 1, counted as [`AggregateParams::convention`] says.
    /// Default 0.70.
    pub phi: f64,
    /// What φ counts. Default [`Convention::Total`].
    pub convention: Convention,
    /// The mass shape inside a sieve class. Default [`Within::LogUniform`].
    pub within: Within,
    /// Particle density, g/mm³. Default 2.65e-3.
    pub density_g_per_mm3: f64,
    /// Seed of the `"grading"` random stream.
    pub seed: u64,
}

/// The particles of an aggregate set, in id order (`id` = index).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Particles {
    /// Diameters, mm.
    pub d_mm: Vec<f64>,
    /// Masses, g.
    pub m_g: Vec<f64>,
    /// Sieve class: index j of the curve's sieve interval (`sieves_mm[j−1]`, `sieves_mm[j]`], or 0 for
    /// particles below the first sieve.
    pub class: Vec<u16>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.d_mm.len()
    }
    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.d_mm.is_empty()
    }
}

/// One row of the sieve analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SieveRow {
    /// Sieve opening, mm.
    pub sieve_mm: f64,
    /// % passing by mass on the curve.
    pub target_pct: f64,
    /// % passing by mass achieved: the aggregate below the cut (P(cut), which goes to mortar)
    /// plus the spheres up to this sieve; `None` for sieves below the cut (not modelled).
    pub achieved_pct: Option<f64>,
}

/// One modelled sieve class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassRow {
    /// Class index (see [`Particles::class`]).
    pub class: u16,
    /// Lower and upper bound of the modelled class, mm (the lower one is the cut if it falls
    /// inside the class).
    pub lo_mm: f64,
    /// Upper bound, mm.
    pub hi_mm: f64,
    /// Number of particles.
    pub count: usize,
    /// Sphere volume in the class, mm³.
    pub volume_mm3: f64,
    /// Target volume of the class, mm³.
    pub target_volume_mm3: f64,
}

/// The virtual sieve analysis of a set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SieveAnalysis {
    /// Number of particles.
    pub count: usize,
    /// Achieved and target % passing at every sieve of the curve.
    pub sieve: Vec<SieveRow>,
    /// Count and volume per modelled class, largest first.
    pub classes: Vec<ClassRow>,
    /// Smallest and largest diameter, mm.
    pub d_min_mm: f64,
    /// Largest diameter, mm.
    pub d_max_mm: f64,
    /// Total sphere volume, mm³.
    pub volume_mm3: f64,
    /// Total sphere mass, g.
    pub mass_g: f64,
    /// Sphere volume over the filled volume.
    pub sphere_fraction: f64,
    /// Aggregate below the cut, left to the mortar, as a volume fraction of the filled volume
    /// (0 in the `spheres` convention, where φ counts only spheres).
    pub fines_to_mortar_fraction: f64,
    /// Everything that is not spheres (paste, fines, pores), as a fraction of the filled volume.
    pub mortar_fraction: f64,
    /// % passing at the cut on the curve, P(cut).
    pub passing_at_cut_pct: f64,
}

/// An aggregate set: its particles and sieve analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct Aggregate {
    /// The particles.
    pub particles: Particles,
    /// The sieve analysis.
    pub analysis: SieveAnalysis,
}

impl AggregateParams {
    /// A draw of `grading` cut at `cut_mm` for `volume_mm3`, with `seed`, and the documented
    /// defaults for the rest: φ 0.70 of all aggregate, log-uniform within a class, 2.65e-3
    /// g/mm³ (`vspec aggregate`'s defaults).
    pub fn with_defaults(grading: GradingCurve, cut_mm: f64, volume_mm3: f64, seed: u64) -> Self {
        Self {
            grading,
            cut_mm,
            volume_mm3,
            phi: 0.70,
            convention: Convention::Total,
            within: Within::LogUniform,
            density_g_per_mm3: 2.65e-3,
            seed,
        }
    }

    /// Checks the parameters; errors name the flag.
    pub fn validate(&self) -> Result<()> {
        let g = &self.grading;
        let (lo, hi) = (g.sieves_mm[0], g.d_max_mm());
        if !(self.cut_mm.is_finite() && self.cut_mm >= lo && self.cut_mm < hi) {
            return Err(Error::invalid(
                "cut-mm",
                format!("{} mm", self.cut_mm),
                format!("a cut within the curve's sieves, {lo} mm ≤ cut < {hi} mm"),
            ));
        }
        if !(self.volume_mm3.is_finite() && self.volume_mm3 > 0.0) {
            return Err(Error::invalid("volume-mm3", format!("{} mm³", self.volume_mm3), "a volume > 0"));
        }
        if !(self.phi.is_finite() && self.phi > 0.0 && self.phi < 1.0) {
            return Err(Error::invalid("phi", self.phi, "a volume fraction with 0 < φ < 1"));
        }
        if !(self.density_g_per_mm3.is_finite() && self.density_g_per_mm3 > 0.0) {
            return Err(Error::invalid(
                "density",
                format!("{} g/mm³", self.density_g_per_mm3),
                "a density > 0",
            ));
        }
        if let Within::Fuller { q } = self.within
            && !(q.is_finite() && q > 0.0 && q < 3.0)
        {
            return Err(Error::invalid("within", format!("fuller:{q}"), "an exponent 0 < q < 3"));
        }
        if g.passing_at(self.cut_mm, self.within) >= 100.0 {
            return Err(Error::invalid(
                "cut-mm",
                format!("{} mm", self.cut_mm),
                "a cut below which not all mass lies",
            ));
        }
        crate::resources::check_fits(
            "fill",
            self.expected_count(),
            crate::resources::AGGREGATE_BYTES_PER_PARTICLE,
        )
    }

    /// About how many particles the draw gives: each class's volume over the volume of a
    /// sphere of its geometric-mean diameter.
    pub fn expected_count(&self) -> f64 {
        self.classes().iter().map(|&(_, lo, hi, v)| v / sphere_volume((lo * hi).sqrt())).sum()
    }

    /// The sphere volume the draw aims at, mm³ (each class's target, summed).
    pub fn expected_volume_mm3(&self) -> f64 {
        self.classes().iter().map(|c| c.3).sum()
    }

    /// The modelled classes, largest first: (class index, lo mm, hi mm, target sphere volume mm³).
    fn classes(&self) -> Vec<(u16, f64, f64, f64)> {
        let g = &self.grading;
        let mut out = Vec::new();
        for j in (1..g.sieves_mm.len()).rev() {
            let (a, b) = (g.sieves_mm[j - 1], g.sieves_mm[j]);
            if b <= self.cut_mm {
                break;
            }
            let lo = a.max(self.cut_mm);
            let mass_fraction = (g.passing_pct[j] - g.passing_at(lo, self.within)) / 100.0;
            out.push((j as u16, lo, b, mass_fraction));
        }
        // Total: the classes carry their share of all aggregate; spheres: renormalised.
        let scale = match self.convention {
            Convention::Total => self.phi * self.volume_mm3,
            Convention::Spheres => self.phi * self.volume_mm3 / out.iter().map(|c| c.3).sum::<f64>(),
        };
        out.iter_mut().for_each(|c| c.3 *= scale);
        out
    }
}

/// Draws the set: class by class, largest first, by volume.
pub fn draw(params: &AggregateParams) -> Result<Aggregate> {
    params.validate()?;
    let mut rng = Stream::new(params.seed, "grading");
    let mut p = Particles::default();
    for (j, lo, hi, target) in params.classes() {
        let mut volume = 0.0;
        while volume < target {
            let d = params.within.sample(lo, hi, rng.uniform_open());
            let v = sphere_volume(d);
            volume += v;
            p.d_mm.push(d);
            p.m_g.push(v * params.density_g_per_mm3);
            p.class.push(j);
        }
    }
    let analysis = analyse(&p, params);
    Ok(Aggregate { particles: p, analysis })
}

/// Checks a perturbation size, %: 0 < PCT < 100.
pub fn check_perturb(pct: f64) -> Result<()> {
    if pct.is_finite() && pct > 0.0 && pct < 100.0 {
        Ok(())
    } else {
        Err(Error::invalid("perturb", format!("{pct} %"), "a percentage with 0 < PCT < 100"))
    }
}

/// A slightly modified size distribution of `parent` (paper §1): every diameter is scaled by
/// (1 + pct/100·u), u uniform in [−1, 1) from the `"perturb"` stream of `seed`; the masses follow
/// at the parent's density and the classes are re-assigned on `params.grading`'s sieves.
/// `params` are the parent's parameters, used for the analysis.
pub fn perturb(parent: &Particles, params: &AggregateParams, pct: f64, seed: u64) -> Result<Aggregate> {
    check_perturb(pct)?;
    let mut rng = Stream::new(seed, "perturb");
    let sieves = &params.grading.sieves_mm;
    let mut p = Particles::default();
    for &d0 in &parent.d_mm {
        let d = d0 * (1.0 + pct / 100.0 * rng.symmetric());
        p.d_mm.push(d);
        p.m_g.push(sphere_volume(d) * params.density_g_per_mm3);
        p.class.push(sieves.partition_point(|&s| s < d).min(sieves.len() - 1) as u16);
    }
    let analysis = analyse(&p, params);
    Ok(Aggregate { particles: p, analysis })
}

/// The sieve analysis of `p` against the curve and class targets of `params`.
pub fn analyse(p: &Particles, params: &AggregateParams) -> SieveAnalysis {
    let g = &params.grading;
    let volumes: Vec<f64> = p.d_mm.iter().map(|&d| sphere_volume(d)).collect();
    let total: f64 = volumes.iter().sum();
    let p_cut = g.passing_at(params.cut_mm, params.within);
    let sieve = g
        .sieves_mm
        .iter()
        .zip(&g.passing_pct)
        .map(|(&s, &target)| {
            let achieved = (s >= params.cut_mm).then(|| {
                let below: f64 = p.d_mm.iter().zip(&volumes).filter(|(d, _)| **d <= s).map(|(_, v)| v).sum();
                p_cut + (100.0 - p_cut) * below / total
            });
            SieveRow { sieve_mm: s, target_pct: target, achieved_pct: achieved }
        })
        .collect();
    let classes = params
        .classes()
        .into_iter()
        .map(|(j, lo, hi, target)| {
            let (mut count, mut volume) = (0, 0.0);
            for (k, &v) in volumes.iter().enumerate() {
                if p.class[k] == j {
                    count += 1;
                    volume += v;
                }
            }
            ClassRow { class: j, lo_mm: lo, hi_mm: hi, count, volume_mm3: volume, target_volume_mm3: target }
        })
        .collect();
    let sphere_fraction = total / params.volume_mm3;
    let fines = match params.convention {
        Convention::Total => params.phi * p_cut / 100.0,
        Convention::Spheres => 0.0,
    };
    SieveAnalysis {
        count: p.len(),
        sieve,
        classes,
        d_min_mm: p.d_mm.iter().copied().fold(f64::INFINITY, f64::min),
        d_max_mm: p.d_mm.iter().copied().fold(0.0, f64::max),
        volume_mm3: total,
        mass_g: p.m_g.iter().sum(),
        sphere_fraction,
        fines_to_mortar_fraction: fines,
        mortar_fraction: 1.0 - sphere_fraction,
        passing_at_cut_pct: p_cut,
    }
}

#[cfg(test)]
mod tests;
