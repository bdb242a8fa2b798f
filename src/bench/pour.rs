//! The standard "pour" workload of `shared/bench/` (its RESULTS.md): polydisperse spheres,
//! 2–8 mm with a Fuller-like grading by mass (q = 0.5), fall under gravity into a 100 × 100 mm
//! box (floor and four frictional side walls), linear spring–dashpot with absolute damping,
//! Coulomb friction, no rolling resistance. Units here: g, mm, ms.

use std::path::Path;
use std::time::Instant;

use sha2::{Digest, Sha256};

use crate::dem::vec3::norm2;
use crate::dem::{Body, HookeLaw, NormalLaw, Tangential, VolumeLaw, Wall, World, WorldParams};
use crate::digest::hex;
use crate::geometry::{sphere_slab_volume, sphere_volume};
use crate::rng::Stream;
use crate::{Error, Result};

/// Which normal law the pour uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PourLaw {
    /// The workload's linear spring–dashpot (as LIGGGHTS `hooke/stiffness`).
    Hooke,
    /// The paper's volume law with force scale `k_mpa` and normal damping `gamma_n_per_ms`.
    Volume {
        /// Force scale k, MPa.
        k_mpa: f64,
        /// Normal damping γ⊥, 1/ms.
        gamma_n_per_ms: f64,
    },
}

/// Parameters of the pour; defaults are the workload's values converted to g–mm–ms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PourParams {
    /// Number of particles (when generated). Default 10,000.
    pub n: usize,
    /// Steps. Default 20,000.
    pub steps: u64,
    /// Normal stiffness k_n, N/mm. Default 5 (5000 N/m).
    pub kn_n_per_mm: f64,
    /// Tangential stiffness k_t, N/mm. Default 2/7 k_n.
    pub kt_n_per_mm: f64,
    /// Absolute normal damping c_n, g/ms (= kg/s). Default 0.3.
    pub cn_g_per_ms: f64,
    /// Friction coefficient μ. Default 0.5.
    pub mu: f64,
    /// Time step, ms. Default 9.424e-3 (0.2 √(m_min/k_n)).
    pub dt_ms: f64,
    /// Verlet skin, mm. Default 0.5.
    pub skin_mm: f64,
    /// Box side, mm. Default 100.
    pub box_mm: f64,
    /// Gravity, mm/ms². Default 9.81e-3.
    pub g: f64,
    /// Particle density, g/mm³. Default 2.65e-3.
    pub density: f64,
    /// Seed of the generated initial state. Default 20240601 (the workload's).
    pub seed: u64,
    /// Whether [`run`] returns the final state ([`PourRun::state`]). Default false.
    pub keep_state: bool,
    /// The normal law. Default Hooke.
    pub law: PourLaw,
}

impl Default for PourParams {
    fn default() -> Self {
        Self {
            n: 10_000,
            steps: 20_000,
            kn_n_per_mm: 5.0,
            kt_n_per_mm: 5.0 * 2.0 / 7.0,
            cn_g_per_ms: 0.3,
            mu: 0.5,
            dt_ms: 9.424e-3,
            skin_mm: 0.5,
            box_mm: 100.0,
            g: 9.81e-3,
            density: 2.65e-3,
            seed: 20_240_601,
            keep_state: false,
            law: PourLaw::Hooke,
        }
    }
}

/// Diameters 2 mm to `d_max` (the workload's 8 mm; 16 mm for its size ratio 8) from the
/// workload's mass grading P(d) = (√d − √2)/(√d_max − √2), drawn from its number density
/// ∝ d^−3.5, then positions by random sequential addition (largest first, surface gaps ≥ 0.1 mm)
/// in the box, up to the height that gives a solid fraction of 0.30.
pub fn generate(n: usize, box_mm: f64, d_max: f64, seed: u64) -> Vec<([f64; 3], f64)> {
    let (d_min, q, gap, phi0) = (2.0f64, 0.5f64, 0.1, 0.30);
    let mut rng = Stream::new(seed, "pour-diameters");
    let (a, b) = (libm::pow(d_min, q - 3.0), libm::pow(d_max, q - 3.0));
    let mut d: Vec<f64> =
        (0..n).map(|_| libm::pow(a - rng.uniform_open() * (a - b), 1.0 / (q - 3.0))).collect();
    d.sort_by(|x, y| y.total_cmp(x));
    let volume: f64 = d.iter().map(|&di| crate::geometry::ball_volume(di)).sum();
    let h = volume / (box_mm * box_mm * phi0);
    let cell = d_max + gap;
    let dims = [box_mm, box_mm, h].map(|s| (s / cell) as usize + 1);
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
    let mut rng = Stream::new(seed, "pour-positions");
    let mut placed: Vec<([f64; 3], f64)> = Vec::with_capacity(n);
    for &di in &d {
        let r = 0.5 * di;
        loop {
            let p = [box_mm, box_mm, h].map(|s| r + (s - 2.0 * r) * rng.uniform_open());
            let c = [0, 1, 2].map(|k| ((p[k] / cell) as usize).min(dims[k] - 1));
            let mut ok = true;
            'search: for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(dims[2] - 1) {
                for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(dims[1] - 1) {
                    for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(dims[0] - 1) {
                        for &j in &grid[(cz * dims[1] + cy) * dims[0] + cx] {
                            let (q, rj) = placed[j];
                            let lim = r + rj + gap;
                            let dd = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                            if dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2] < lim * lim {
                                ok = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if ok {
                grid[(c[2] * dims[1] + c[1]) * dims[0] + c[0]].push(placed.len());
                placed.push((p, r));
                break;
            }
        }
    }
    // Shuffle, so that memory order is not sorted by size (as in the workload).
    let mut rng = Stream::new(seed, "pour-shuffle");
    for i in (1..placed.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        placed.swap(i, j);
    }
    placed
}

/// Reads the workload's `data/init_N.txt` (`id diameter x y z`, SI units) into mm, line by line
/// (the text is never held whole).
pub fn read_init(path: &Path) -> Result<Vec<([f64; 3], f64)>> {
    use std::io::BufRead;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let bad =
        |line: usize, message: &str| Error::File { path: path.to_path_buf(), line, message: message.into() };
    let mut out = Vec::new();
    let mut line = String::new();
    let mut reader = std::io::BufReader::new(file);
    let mut k = 0;
    loop {
        line.clear();
        k += 1;
        if reader.read_line(&mut line).map_err(|e| Error::io(path, e))? == 0 {
            break;
        }
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let mut v = [0.0f64; 5];
        let mut count = 0;
        for (slot, word) in v.iter_mut().zip(text.split_whitespace()) {
            *slot = word.parse().map_err(|_| bad(k, "expected numbers `id d x y z`"))?;
            count += 1;
        }
        if count < 5 || v[1].is_nan() || v[1] <= 0.0 {
            return Err(bad(k, "expected `id diameter x y z` in metres with diameter > 0"));
        }
        out.push(([v[2] * 1e3, v[3] * 1e3, v[4] * 1e3], 0.5 * v[1] * 1e3));
    }
    if out.is_empty() {
        return Err(bad(0, "no particles"));
    }
    Ok(out)
}

/// What a pour measured. Definitions of `z95_mm`, `phi_core` and `contacts_per_particle` follow
/// the workload's `postproc.py`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PourReport {
    /// Particles.
    pub n: usize,
    /// Steps.
    pub steps: u64,
    /// Wall-clock time of the stepping loop, s.
    pub loop_s: f64,
    /// The loop's wall-clock time so far after each run of 1,000 steps (the last after the
    /// last step, equal to `loop_s`), s: the cost of each stage of a pour, from free fall to a
    /// settled bed (BENCHMARKS.md, "Against LIGGGHTS").
    pub split_s: Vec<f64>,
    /// n × steps / loop_s.
    pub particle_steps_per_s: f64,
    /// Neighbour-list builds.
    pub rebuilds: u64,
    /// 95th percentile of the particle-centre heights (linear interpolation), mm.
    pub z95_mm: f64,
    /// Exact solid volume in the slab 0.25 z95 < z < 0.75 z95 over the slab volume.
    pub phi_core: f64,
    /// 2 × overlapping particle pairs / n (walls excluded).
    pub contacts_per_particle: f64,
    /// Translational kinetic energy per particle, mJ.
    pub ke_per_particle_mj: f64,
    /// Largest overlap over the smaller radius.
    pub max_rel_overlap: f64,
    /// The 99.9th percentile of overlap over the smaller radius (linear interpolation between
    /// the sorted values, as numpy's default): unlike the largest, stable from one realization
    /// of the same bed to the next (BENCHMARKS.md, "The same physics").
    pub p999_rel_overlap: f64,
    /// SHA-256 of the final positions, velocities and angular velocities (f64 bits, LE, id order).
    pub state_sha256: String,
    /// The process's peak resident set (`VmHWM`) at the end of the stepping loop, before the
    /// measures and the final state are gathered, KiB; 0 where the system does not say.
    pub peak_rss_kib: u64,
}

/// The `q` quantile (0–1) of `v` by linear interpolation between order statistics (numpy's
/// default); 0 for no values. Sorts `v`.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, frac) = (pos.floor() as usize, pos - pos.floor());
    if lo + 1 < v.len() { v[lo] + frac * (v[lo + 1] - v[lo]) } else { v[lo] }
}

/// The metrics of a final state: z95, φ_core, contacts per particle, KE per particle, the
/// largest and the 99.9th-percentile relative overlap, and the state's hash.
fn measure<L: NormalLaw>(w: &World<L>, area: f64) -> (f64, f64, f64, f64, [f64; 2], String) {
    // Views of the world's own arrays: measuring must not copy the particles.
    let view = w.internal();
    let n = view.xr.len();
    let z95 = quantile(&mut view.xr.iter().map(|p| p[2]).collect::<Vec<f64>>(), 0.95);
    let (a, c) = (0.25 * z95, 0.75 * z95);
    let solid: f64 = view.xr.iter().map(|p| sphere_slab_volume(p[3], p[2], a, c)).sum();
    let phi_core = solid / (area * (c - a));
    let mut rel: Vec<f64> = Vec::new();
    w.for_each_contact(|p, q| {
        let dist = norm2([p[0] - q[0], p[1] - q[1], p[2] - q[2]]).sqrt();
        rel.push((p[3] + q[3] - dist) / p[3].min(q[3]));
    });
    let contacts = rel.len();
    let max_rel = rel.iter().copied().fold(0.0, f64::max);
    let p999 = quantile(&mut rel, 0.999);
    let ke: f64 = view.vw.iter().zip(view.mass).map(|([v, _], m)| 0.5 * m[0] * norm2(*v)).sum();
    // The state hash is over id order.
    let mut at = vec![0u32; n];
    for (k, &id) in view.id.iter().enumerate() {
        at[id as usize] = k as u32;
    }
    let mut h = Sha256::new();
    h.update(b"vspec/pour-state/v1\0");
    for &k in &at {
        let (p, [v, om]) = (&view.xr[k as usize], &view.vw[k as usize]);
        for x in p[..3].iter().chain(v).chain(om) {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    (z95, phi_core, 2.0 * contacts as f64 / n as f64, ke / n as f64, [max_rel, p999], hex(&h.finalize()))
}

/// A particle of the final state: its index in the initial state, diameter, centre and velocity,
/// in mm and mm/ms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// Index in the initial state (0-based).
    pub id: u32,
    /// Diameter, mm.
    pub d_mm: f64,
    /// Centre, mm.
    pub x_mm: [f64; 3],
    /// Velocity, mm/ms (= m/s).
    pub v: [f64; 3],
}

/// What [`run`] gives: the report, and the final state when [`PourParams::keep_state`] asks.
#[derive(Debug, Clone)]
pub struct PourRun {
    /// The measures.
    pub report: PourReport,
    /// The final state in id order (empty unless asked for).
    pub state: Vec<Particle>,
}

/// Writes `state` as the workload's text format (`# id diameter x y z vx vy vz`, SI units, ids
/// from 1, 17 significant digits), which the workload's `postproc.py` reads as code `yade`.
pub fn write_state(path: &Path, state: &[Particle]) -> Result<()> {
    use std::io::Write;
    crate::files::write_atomically(path, |file| {
        let mut w = std::io::BufWriter::new(file);
        let io = |e| Error::io(path, e);
        writeln!(w, "# id diameter x y z vx vy vz  [m, m/s]; written by vspec bench pour").map_err(io)?;
        for p in state {
            let x = p.x_mm.map(|c| c * 1e-3);
            writeln!(
                w,
                "{} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e}",
                p.id + 1,
                p.d_mm * 1e-3,
                x[0],
                x[1],
                x[2],
                p.v[0],
                p.v[1],
                p.v[2]
            )
            .map_err(io)?;
        }
        w.flush().map_err(io)
    })
}

/// Runs the pour on `initial` (centre mm, radius mm; consumed, so that it is freed before the
/// run), calling `progress(step)` every 1000 steps.
pub fn run(initial: Vec<([f64; 3], f64)>, p: &PourParams, progress: &mut dyn FnMut(u64)) -> Result<PourRun> {
    let bodies: Vec<Body> = initial
        .into_iter()
        .map(|(x, r)| Body { x, r, m: p.density * sphere_volume(r), ..Default::default() })
        .collect();
    let s = p.box_mm;
    let walls = [
        Wall::plane([0.0; 3], [0.0, 0.0, 1.0]),
        Wall::Prism { vertices: vec![[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]] },
    ];
    let tang = Tangential { kt_n_per_mm: p.kt_n_per_mm, mu: p.mu, ..Default::default() };
    let params =
        WorldParams { dt_ms: p.dt_ms, gravity: [0.0, 0.0, -p.g], skin_mm: p.skin_mm, kappa_new: 0.0 };
    match p.law {
        PourLaw::Hooke => {
            let law = HookeLaw { kn_n_per_mm: p.kn_n_per_mm, cn_g_per_ms: p.cn_g_per_ms };
            drive(World::new(bodies, &walls, law, tang, params)?, p, progress)
        }
        PourLaw::Volume { k_mpa, gamma_n_per_ms } => {
            let law = VolumeLaw { k_mpa, gamma_n_per_ms, s_max: 0.05, ..Default::default() };
            drive(World::new(bodies, &walls, law, tang, params)?, p, progress)
        }
    }
}

fn drive<L: NormalLaw>(mut w: World<L>, p: &PourParams, progress: &mut dyn FnMut(u64)) -> Result<PourRun> {
    let start = Instant::now();
    // In runs of 1000 steps, with the progress and the time so far between them.
    let (mut done, mut split_s) = (0, Vec::new());
    while done < p.steps {
        let run = (p.steps - done).min(1000);
        w.run(run)?;
        done += run;
        split_s.push(start.elapsed().as_secs_f64());
        progress(done);
    }
    // A run of no steps has no split: its loop time is still measured (and its rate 0, not NaN).
    let loop_s = split_s.last().copied().unwrap_or_else(|| start.elapsed().as_secs_f64());
    let peak_rss_kib = memory_kib("VmHWM:").unwrap_or(0);
    let n = w.len();
    let (
        z95_mm,
        phi_core,
        contacts_per_particle,
        ke_per_particle_mj,
        [max_rel_overlap, p999_rel_overlap],
        state_sha256,
    ) = measure(&w, p.box_mm * p.box_mm);
    let state = if p.keep_state { final_state(&w) } else { Vec::new() };
    let report = PourReport {
        n,
        steps: p.steps,
        loop_s,
        split_s,
        particle_steps_per_s: n as f64 * p.steps as f64 / loop_s,
        rebuilds: w.diagnostics().rebuilds,
        z95_mm,
        phi_core,
        contacts_per_particle,
        ke_per_particle_mj,
        max_rel_overlap,
        p999_rel_overlap,
        state_sha256,
        peak_rss_kib,
    };
    Ok(PourRun { report, state })
}

/// The world's particles in id order.
fn final_state<L: NormalLaw>(w: &World<L>) -> Vec<Particle> {
    let view = w.internal();
    let mut out: Vec<Particle> = view
        .id
        .iter()
        .zip(view.xr)
        .zip(view.vw)
        .map(|((&id, p), [v, _])| Particle { id, d_mm: 2.0 * p[3], x_mm: [p[0], p[1], p[2]], v: *v })
        .collect();
    out.sort_by_key(|p| p.id);
    out
}

/// A memory figure of this process from `/proc/self/status` (`VmRSS`, `VmHWM`), KiB; `None`
/// where the system has no such file.
pub fn memory_kib(field: &str) -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_generated_state_follows_the_workload_distribution_without_overlaps() {
        let init = generate(3000, 100.0, 8.0, 1);
        let d: Vec<f64> = init.iter().map(|(_, r)| 2.0 * r).collect();
        assert!(d.iter().all(|&x| (2.0..=8.0).contains(&x)));
        // Number density ∝ d^−3.5 on [2, 8]: mean d = 2.5 (a^−1.5 − b^−1.5)/(1.5 (a^−2.5 − b^−2.5)).
        let (a, b) = (2.0f64, 8.0f64);
        let mean = 2.5 * (a.powf(-1.5) - b.powf(-1.5)) / (1.5 * (a.powf(-2.5) - b.powf(-2.5)));
        let got = d.iter().sum::<f64>() / d.len() as f64;
        assert!((got - mean).abs() < 0.03 * mean, "mean d {got} vs {mean}");
        for i in 0..init.len() {
            for j in i + 1..init.len() {
                let (p, q) = (init[i].0, init[j].0);
                let dist2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                assert!(dist2.sqrt() >= init[i].1 + init[j].1 + 0.1 - 1e-9);
            }
        }
    }

    #[test]
    fn the_workload_file_is_read_in_metres_and_converted_to_mm() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("init.txt");
        std::fs::write(&path, "# id diameter x y z [m]\n1 2.0e-3 0.01 0.02 0.03\n\n2 8e-3 0.05 0.05 0.1\n")
            .unwrap();
        let init = read_init(&path).unwrap();
        assert_eq!(init.len(), 2);
        assert!((init[0].1 - 1.0).abs() < 1e-12 && (init[1].1 - 4.0).abs() < 1e-12);
        assert!((init[0].0[2] - 30.0).abs() < 1e-9);
        std::fs::write(&path, "1 2.0e-3 0.01 0.02\n").unwrap();
        assert!(matches!(read_init(&path), Err(Error::File { line: 1, .. })));
        std::fs::write(&path, "1 -2 0 0 0\n").unwrap();
        assert!(read_init(&path).is_err());
    }
}
