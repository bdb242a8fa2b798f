//! One step and many: the force pass (one thread chunk by chunk, or one segment of rows a thread
//! and a fixed-order gather of the deferred particles, `segments.rs`; the rows themselves in
//! `row_pass.rs`), the wall contacts (`wall_pass.rs`) and the kick and drift.

use rayon::prelude::*;

use super::row_pass::{RowState, row_pass};
use super::wall_pass::WallPass;
use super::*;
use crate::Result;
use crate::dem::contact::{Modes, RowSorter, Runtime, Slot, SpringOnly};
use crate::dem::lanes::Lane;
use crate::dem::law::NormalLaw;
use crate::dem::slices::{refill, split_blocks};
use crate::dem::vec3::{Vec3, add, norm2, scale, sub};

/// The [`WallPass`] of a world, borrowing its fields one by one (so that its particles' arrays
/// stay free to borrow mutably).
macro_rules! wall_pass {
    ($w:expr) => {
        WallPass {
            law: &$w.law,
            tang: &$w.wall_tang,
            faces: &$w.faces,
            face_wall: &$w.face_wall,
            walls: $w.walls,
            start: &$w.wall_start,
            face: &$w.wall_face,
            owners: &$w.wall_owner,
            dt: $w.params.dt_ms,
        }
    };
}

impl<L: NormalLaw> World<L> {
    /// Whether the pairs' terms are kept now (`src/dem/world/bonds.rs`; tests).
    #[cfg(test)]
    pub(crate) fn terms_kept(&self) -> bool {
        self.bonds.kept()
    }

    /// Prefetches the partners' positions in worlds of at least `n` particles (tests compare
    /// both ways on small worlds).
    #[cfg(test)]
    pub(crate) fn set_prefetch_from(&mut self, n: usize) {
        self.prefetch_from = n;
    }

    /// The force pass and kick on one thread, chunk by chunk: the pair rows of a chunk, then its
    /// wall contacts, then its kick (and drift), while the chunk's particles are still in cache.
    /// This is valid because pair forces are summed straight into `ft` (+ for the row owner i,
    /// − for the partner j > i): once the rows up to i are done, no later row reads or adds to
    /// particle i. The sums run in the order of the parallel gather (gravity, the pairs where i
    /// is the partner, its own row) and the walls' over the same chunks, so both paths give the
    /// same bits. Returns what [`World::kick`] returns.
    fn step_serial<M: Modes>(&mut self, k: Kick) -> (f64, f64) {
        // The drift leaves the weights in `ft` (saving a pass), unless a rebuild reordered since.
        if !self.ft_is_gravity {
            set_weights(&mut self.ft, &self.mass, self.params.gravity);
        }
        // This pass does not keep the parallel pass's slots up to date: a later one starts them anew.
        self.slots.clear();
        let n = self.xr.len();
        let mut sorters = std::mem::take(&mut self.sorters);
        sorters.resize_with(sorters.len().max(1), RowSorter::default);
        let sorter = &mut sorters[0];
        let mut wall_force = vec![[0.0; 3]; self.walls];
        let mut peaks = (0.0, 0.0);
        let mut bonds = std::mem::take(&mut self.bonds);
        let terms = bonds.for_step(&self.law, &self.tang, &self.list, &self.xr, &self.mass);
        let lanes = Lane::choose(&self.law, &self.tang, terms.is_some(), self.params.dt_ms);
        let mut broken = 0;
        for a in (0..n).step_by(CHUNK) {
            let b = (a + CHUNK).min(n);
            let pass = row_pass!(self, terms, &lanes);
            let mut at = RowState {
                first: 0,
                touch: &mut self.touch,
                hist: &mut self.hist,
                kappa: &mut self.kappa,
                slots: &mut [],
            };
            broken += pass.rows::<M, false>(a..b, sorter, &mut at, &mut self.ft, 0, &[]);
            let at = wall_pass!(self);
            let (ws, we) = (self.wall_start[a] as usize, self.wall_start[b] as usize);
            let wh = if self.wall_hist.is_empty() { &mut [][..] } else { &mut self.wall_hist[ws..we] };
            let (xr, vw, ft) = (&mut self.xr[a..b], &mut self.vw[a..b], &mut self.ft[a..b]);
            let (wall, (v2, d2)) =
                walls_and_kick(&at, &k, a, ft, wh, xr, vw, &self.mass, &self.x_ref, &self.axial);
            for (w, f) in wall_force.iter_mut().zip(wall) {
                *w = add(*w, f);
            }
            peaks = (f64::max(peaks.0, v2), f64::max(peaks.1, d2));
        }
        self.bonds = bonds;
        self.sorters = sorters;
        self.diag.broken += broken;
        self.wall_force = wall_force;
        self.ft_is_gravity = k.drift;
        peaks
    }

    /// The parallel pair pass: one segment of rows a thread (`src/dem/world/segments.rs`), each
    /// summing into its own particles as the one-thread pass does, the pairs with a deferred
    /// side into their slots for [`World::gather_walls_and_kick`].
    fn pair_forces_parallel<M: Modes>(&mut self) {
        self.list.index_partners();
        let n = self.xr.len();
        let count = rayon::current_num_threads();
        let remade = !self.segments.made_for(count, n);
        if remade {
            self.segments.make(&self.list, n, count);
        }
        // New segments, a new list or a one-thread step since: every slot a gather reads is
        // then written this pass or zero.
        if remade || self.slots.len() != self.list.len() {
            refill(&mut self.slots, self.list.len(), Slot::default());
        }
        // Each segment sets its particles' forces to their weights where the drift has not.
        let (reset, g, mass) = (!self.ft_is_gravity, self.params.gravity, &self.mass);
        let mut bonds = std::mem::take(&mut self.bonds);
        let terms = bonds.for_step(&self.law, &self.tang, &self.list, &self.xr, &self.mass);
        let lanes = Lane::choose(&self.law, &self.tang, terms.is_some(), self.params.dt_ms);
        let (bounds, deferred) = (&self.segments.bounds, &self.segments.deferred[..]);
        let row_start = &self.list.row_start;
        let spans: Vec<(usize, usize)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();
        let particles: Vec<usize> = spans.iter().map(|&(a, b)| b - a).collect();
        let lens: Vec<usize> = spans.iter().map(|&(a, b)| (row_start[b] - row_start[a]) as usize).collect();
        let ft_parts = split_blocks(&mut self.ft, &particles);
        let slot_parts = split_blocks(&mut self.slots, &lens);
        let touch_parts = split_blocks(&mut self.touch, &lens);
        let hist_parts = split_blocks(&mut self.hist, &lens);
        let kappa_parts = split_blocks(&mut self.kappa, &lens);
        let pass = row_pass!(self, terms, &lanes);
        let mut sorters = std::mem::take(&mut self.sorters);
        sorters.resize_with(sorters.len().max(spans.len()), RowSorter::default);
        let broken: u64 = spans
            .into_par_iter()
            .zip(&mut sorters[..])
            .zip(ft_parts)
            .zip(slot_parts)
            .zip(touch_parts)
            .zip(hist_parts)
            .zip(kappa_parts)
            .map(|(((((((a, b), sorter), ft), slots), touch), hist), kappa)| {
                if reset {
                    set_weights(ft, &mass[a..b], g);
                }
                let mut at = RowState { first: row_start[a] as usize, touch, hist, kappa, slots };
                pass.rows::<M, true>(a..b, sorter, &mut at, ft, a, deferred)
            })
            .sum();
        self.bonds = bonds;
        self.sorters = sorters;
        self.diag.broken += broken;
    }

    /// Computes the forces (pairs, gravity, walls) and kicks velocities by `kick`·Δt; with
    /// `drift`, goes on to the next step's half kick and drift (see [`World::run`]) and returns
    /// the largest squared displacement since the last rebuild (0 without).
    pub(super) fn forces_and_kick(&mut self, kick: f64, drift: bool) -> f64 {
        let dt = self.params.dt_ms;
        let k = Kick { kick_dt: kick * dt, half: 0.5 * dt, dt, g: self.params.gravity, drift };
        let serial = rayon::current_num_threads() == 1;
        let (v_max2, moved) = match (serial, SpringOnly::matches(&self.law, &self.tang)) {
            (true, true) => self.step_serial::<SpringOnly>(k),
            (true, false) => self.step_serial::<Runtime>(k),
            (false, spring_only) => {
                if spring_only {
                    self.pair_forces_parallel::<SpringOnly>();
                } else {
                    self.pair_forces_parallel::<Runtime>();
                }
                self.gather_walls_and_kick(k)
            }
        };
        self.diag.v_max = v_max2.sqrt();
        moved
    }

    /// Completes every particle's force and torque in `ft` after the parallel pair pass and
    /// kicks it, chunk by chunk in parallel: each deferred particle gathers its pair slots
    /// (gravity, then the pairs where it is the partner, then its own row: the order in which
    /// the serial pass sums; the others' sums are complete), adds
    /// the wall contacts of the chunk's particles in the wall list, and kicks (and drifts) them
    /// as [`World::kick`] does, while the chunk is in cache; nothing outside a chunk reads what
    /// its kick changes. Records the total force on each wall (summed over fixed chunks of
    /// particles, then over chunks in order) and returns what [`World::kick`] returns.
    fn gather_walls_and_kick(&mut self, k: Kick) -> (f64, f64) {
        let g = self.params.gravity;
        let at = wall_pass!(self);
        let (list, slots, mass, x_ref, axial) =
            (&self.list, &self.slots, &self.mass, &self.x_ref, &self.axial);
        let deferred = &self.segments.deferred;
        let wall_start = &self.wall_start;
        let walls = self.walls;
        let n = self.xr.len();
        let wall_lens: Vec<usize> = (0..n)
            .step_by(CHUNK)
            .map(|a| (wall_start[(a + CHUNK).min(n)] - wall_start[a]) as usize)
            .collect();
        let hist_parts = split_blocks(&mut self.wall_hist, &wall_lens);
        let work: Vec<_> = self
            .ft
            .chunks_mut(CHUNK)
            .zip(self.xr.chunks_mut(CHUNK))
            .zip(self.vw.chunks_mut(CHUNK))
            .zip(hist_parts)
            .enumerate()
            .map(|(c, (((ft, xr), vw), wh))| (c * CHUNK, ft, xr, vw, wh))
            .collect();
        type Work<'a> = (usize, &'a mut [[Vec3; 2]], &'a mut [[f64; 4]], &'a mut [[Vec3; 2]], &'a mut [Vec3]);
        let partials: Vec<(Vec<Vec3>, (f64, f64))> = work
            .into_par_iter()
            .map(|(a, ft, xr, vw, wh): Work<'_>| {
                for (k, ftk) in ft.iter_mut().enumerate() {
                    let i = a + k;
                    if !deferred[i] {
                        continue;
                    }
                    let (mut f, mut tq) = (scale(g, mass[i][0]), [0.0; 3]);
                    for &s in &list.lo_slot[list.lo_start[i] as usize..list.lo_start[i + 1] as usize] {
                        f = sub(f, slots[s as usize].f);
                        tq = add(tq, slots[s as usize].nxf);
                    }
                    for slot in &slots[list.row_start[i] as usize..list.row_start[i + 1] as usize] {
                        f = add(f, slot.f);
                        tq = add(tq, slot.nxf);
                    }
                    // Torque −r (n × F) for both partners of a pair.
                    *ftk = [f, scale(tq, -xr[k][3])];
                }
                walls_and_kick(&at, &k, a, ft, wh, xr, vw, mass, x_ref, axial)
            })
            .collect();
        self.wall_force = vec![[0.0; 3]; walls];
        let mut peaks = (0.0, 0.0);
        for (p, (v2, d2)) in partials {
            for (w, f) in p.into_iter().enumerate() {
                self.wall_force[w] = add(self.wall_force[w], f);
            }
            peaks = (f64::max(peaks.0, v2), f64::max(peaks.1, d2));
        }
        self.ft_is_gravity = k.drift;
        peaks
    }

    /// The kick (and drift) of [`Kick::one`] for every particle, in parallel over chunks.
    /// Returns the largest squared speed and squared displacement since the last rebuild.
    fn kick(&mut self, k: Kick) -> (f64, f64) {
        let axial = &self.axial;
        let res = (
            self.xr.par_chunks_mut(CHUNK),
            self.vw.par_chunks_mut(CHUNK),
            self.ft.par_chunks_mut(CHUNK),
            self.mass.par_chunks(CHUNK),
            self.x_ref.par_chunks(CHUNK),
        )
            .into_par_iter()
            .enumerate()
            .map(|(c, (xr, vw, ft, mass, x_ref))| {
                let axial = if axial.is_empty() { &[][..] } else { &axial[c * CHUNK..c * CHUNK + xr.len()] };
                k.chunks(KickSlices { xr, vw, ft, mass, x_ref, axial })
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        self.ft_is_gravity = k.drift;
        res
    }

    /// The first half kick and the drift of every particle; returns the largest squared
    /// displacement since the last rebuild (∞ for a NaN).
    fn drift(&mut self) -> f64 {
        let dt = self.params.dt_ms;
        let k = Kick { kick_dt: 0.0, half: 0.5 * dt, dt, g: self.params.gravity, drift: true };
        self.kick(k).1
    }

    /// One velocity-Verlet step. Errors if the state becomes NaN or a particle moves more than
    /// half the smallest radius in one step (an exploding run).
    pub fn step(&mut self) -> Result<()> {
        self.run(1)
    }

    /// `steps` velocity-Verlet steps, the same bits as as many calls of [`World::step`]: between
    /// two steps of the run the second half kick of one and the first half kick and drift of
    /// the next are taken in one pass over the particles. After an error the state is that of
    /// the failing step, possibly drifted on.
    pub fn run(&mut self, steps: u64) -> Result<()> {
        if steps == 0 {
            return Ok(());
        }
        let mut moved = self.drift();
        for s in 1..=steps {
            let dt = self.params.dt_ms;
            for f in &mut self.faces {
                f.advance(dt);
            }
            if !moved.is_finite() {
                return Err(Error::Unstable(format!(
                    "step {}: the state became NaN or infinite",
                    self.diag.steps + 1
                )));
            }
            let skin = self.params.skin_mm;
            if moved > 0.25 * skin * skin || skin == 0.0 {
                self.rebuild();
            }
            moved = self.forces_and_kick(0.5, s < steps);
            self.diag.steps += 1;
            let r_min = self.r_min;
            if self.diag.v_max.is_nan() || self.diag.v_max * dt > 0.5 * r_min {
                return Err(Error::Unstable(format!(
                    "step {}: a particle moves {:.3e} mm per step (v = {:.3e} mm/ms), more than half the \
                     smallest radius {r_min} mm: the run is unstable; reduce dt-ms or the stiffness",
                    self.diag.steps,
                    self.diag.v_max * dt,
                    self.diag.v_max
                )));
            }
        }
        if self.recorder.is_some() {
            self.snapshot_if_due(steps);
        }
        Ok(())
    }
}

/// Sets each force in `ft` to its particle's weight under gravity `g` and each torque to 0
/// (`mass`: the same particles'), where the pair sums start.
fn set_weights(ft: &mut [[Vec3; 2]], mass: &[[f64; 3]], g: Vec3) {
    for (a, m) in ft.iter_mut().zip(mass) {
        *a = [scale(g, m[0]), [0.0; 3]];
    }
}

/// The wall contacts of the chunk of particles from `a` (their forces and torques `ft`, wall
/// springs `wh`, records `xr` and `vw`), then their kick (and drift) by `k`, as both force
/// passes take a chunk once its pair forces are complete; `mass`, `x_ref` and `axial` are the
/// world's whole arrays (`axial` empty when no particle is driven). Returns the chunk's force
/// on each wall and what [`Kick::chunks`] returns.
#[allow(clippy::too_many_arguments)]
fn walls_and_kick<L: NormalLaw>(
    at: &WallPass<'_, L>,
    k: &Kick,
    a: usize,
    ft: &mut [[Vec3; 2]],
    wh: &mut [Vec3],
    xr: &mut [[f64; 4]],
    vw: &mut [[Vec3; 2]],
    mass: &[[f64; 3]],
    x_ref: &[[f32; 3]],
    axial: &[f64],
) -> (Vec<Vec3>, (f64, f64)) {
    let b = a + ft.len();
    let (mass, x_ref) = (&mass[a..b], &x_ref[a..b]);
    let wall = at.chunk(a, ft, wh, xr, mass, vw);
    let axial = if axial.is_empty() { &[][..] } else { &axial[a..b] };
    (wall, k.chunks(KickSlices { xr, vw, ft, mass, x_ref, axial }))
}

/// What a particle's kick and drift need besides its own state.
#[derive(Clone, Copy)]
struct Kick {
    /// The kick's share of the step times Δt (Δt/2 for the second half kick, 0 for none), ms.
    kick_dt: f64,
    /// Δt/2 and Δt, ms.
    half: f64,
    dt: f64,
    /// Gravity, mm/ms².
    g: Vec3,
    /// Whether the next step's half kick and drift follow the kick.
    drift: bool,
}

/// The particles of one chunk, as a kick reads and writes them (`axial`: empty when no particle
/// is driven axially).
struct KickSlices<'a> {
    xr: &'a mut [[f64; 4]],
    vw: &'a mut [[Vec3; 2]],
    ft: &'a mut [[Vec3; 2]],
    mass: &'a [[f64; 3]],
    x_ref: &'a [[f32; 3]],
    axial: &'a [f64],
}

impl Kick {
    /// [`Kick::chunk`] with the choices of this kick made at compile time where they are uniform.
    fn chunks(&self, p: KickSlices<'_>) -> (f64, f64) {
        // Each uniform choice its own loop, so that the loop bodies have no branch.
        match (p.axial.is_empty(), self.kick_dt != 0.0, self.drift) {
            (true, true, true) => self.chunk::<false, true, true>(p),
            (true, true, false) => self.chunk::<false, true, false>(p),
            (true, false, true) => self.chunk::<false, false, true>(p),
            _ => self.chunk::<true, true, true>(p),
        }
    }

    /// [`Kick::one`] over a chunk of particles, with the choices made at compile time: `AXIAL`
    /// (read prescribed axial velocities from `axial`), `KICK` (`kick_dt` ≠ 0) and `DRIFT`;
    /// the general case `<true, true, true>` reads them at run time. Returns the largest
    /// squared speed and squared displacement (∞ for both if any is NaN or infinite, or if
    /// their sum over the chunk overflows).
    #[inline(always)]
    fn chunk<const AXIAL: bool, const KICK: bool, const DRIFT: bool>(&self, p: KickSlices<'_>) -> (f64, f64) {
        let KickSlices { xr, vw, ft, mass, x_ref, axial } = p;
        let (mut v_max2, mut moved, mut sum) = (0.0, 0.0, [0.0; 2]);
        let (kick, drift) = if AXIAL { (self.kick_dt != 0.0, self.drift) } else { (KICK, DRIFT) };
        for (j, ((((p, vwk), ftk), m), x0)) in xr.iter_mut().zip(vw).zip(ft).zip(mass).zip(x_ref).enumerate()
        {
            let fixed = if AXIAL && !axial.is_empty() { axial[j] } else { f64::NAN };
            let (v2, d2) = self.one::<AXIAL>(kick, drift, p, vwk, ftk, m, x0, fixed);
            // A comparison skips a NaN; the sums keep it (and an infinity).
            sum = [sum[0] + v2, sum[1] + d2];
            if v2 > v_max2 {
                v_max2 = v2;
            }
            if d2 > moved {
                moved = d2;
            }
        }
        if (sum[0] + sum[1]).is_finite() { (v_max2, moved) } else { (f64::INFINITY, f64::INFINITY) }
    }

    /// One particle: with `kick`, v += F/m·`kick_dt`, ω += T/I·`kick_dt` (a prescribed axial
    /// velocity `fixed` wins, NaN: free); with `drift`, then v += F/m·Δt/2, ω += T/I·Δt/2, x += vΔt and
    /// `ft` reset to gravity for the next force pass. Returns |v|² after the kick and the
    /// squared displacement from the rebuild reference `x0` (0 without `drift`). Works on
    /// copies and stores each record once. `AXIAL`: whether `fixed` may be a number; `kick`:
    /// whether `kick_dt` ≠ 0.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn one<const AXIAL: bool>(
        &self,
        kick: bool,
        drift: bool,
        p: &mut [f64; 4],
        vwk: &mut [Vec3; 2],
        ftk: &mut [Vec3; 2],
        m: &[f64; 3],
        x0: &[f32; 3],
        fixed: f64,
    ) -> (f64, f64) {
        let [mut v, mut w] = *vwk;
        let [f, t] = *ftk;
        if kick {
            (v, w) = (add(v, scale(f, self.kick_dt * m[1])), add(w, scale(t, self.kick_dt * m[2])));
            if AXIAL && !fixed.is_nan() {
                v[2] = fixed;
            }
        }
        let v2 = norm2(v);
        let mut d2 = 0.0;
        if drift {
            v = add(v, scale(f, self.half * m[1]));
            if AXIAL && !fixed.is_nan() {
                v[2] = fixed;
            }
            w = add(w, scale(t, self.half * m[2]));
            *ftk = [scale(self.g, m[0]), [0.0; 3]];
            let x = add([p[0], p[1], p[2]], scale(v, self.dt));
            *p = [x[0], x[1], x[2], p[3]];
            d2 = norm2(sub(x, x0.map(f64::from)));
        }
        *vwk = [v, w];
        (v2, d2)
    }
}
