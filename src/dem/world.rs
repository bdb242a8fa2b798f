//! The DEM world: particles, walls, a contact law, and velocity-Verlet stepping, in parallel
//! and bit-for-bit deterministic for any thread count (DESIGN.md §3, §5).
//!
//! Each step: (1) half kick and drift of every particle; (2) if some particle moved more than
//! half the skin since the last build, rebuild the neighbour list, carrying tangential history
//! and κ over; (3) every listed pair computes its force once, in parallel, into its own slot;
//! (4) every particle gathers its slots (+ as row owner, − as partner) in a fixed order, adds
//! gravity and its wall contacts, and takes the second half kick. Wall forces are summed over
//! fixed chunks of particles, then over chunks in order. No atomics, no thread-dependent
//! reductions.

use rayon::prelude::*;

use super::contact::{Slot, contact_force, end_contact, pair_kernel};
use super::law::{ContactGeom, NormalLaw, Tangential};
use super::neighbours::{self, NeighbourList};
use super::slices::{permute_in_place, split_blocks};
use super::vec3::{Vec3, add, cross, dot, norm2, scale, sub};
use super::walls::{Face, Wall};
use crate::{Error, Result};

/// Particles per chunk in per-particle passes and fixed-order reductions.
const CHUNK: usize = 1024;

/// Safety factor C of the time-step limit Δt_max = C·√(m_min/k_max). A particle pressed between
/// two contacts of stiffness k oscillates at ω = √(2k/m); C = 0.3 keeps ωΔt ≤ 0.43, a fifth of
/// Verlet's limit of 2, which leaves room for many simultaneous contacts and for damping.
pub const DT_SAFETY: f64 = 0.3;

/// The dynamic state of one particle. The fields a pair needs come first, so that a pair that
/// does not touch reads one cache line of its partner.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Body {
    /// Centre, mm.
    pub x: Vec3,
    /// Radius, mm.
    pub r: f64,
    /// Velocity, mm/ms.
    pub v: Vec3,
    /// Angular velocity, rad/ms.
    pub w: Vec3,
    /// 1/m, set by the world.
    pub(crate) inv_m: f64,
    /// Mass, g.
    pub m: f64,
    /// 1/I, set by the world.
    pub(crate) inv_i: f64,
    /// Force at the last step, N.
    pub f: Vec3,
    /// Torque at the last step, N·mm.
    pub t: Vec3,
}

impl Body {
    /// Moment of inertia of a solid sphere, I = m d²/10 = 2/5 m r², g·mm².
    pub fn inertia(&self) -> f64 {
        0.4 * self.m * self.r * self.r
    }
}

/// Engine parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldParams {
    /// Time step Δt, ms. Must not exceed [`World::dt_max`].
    pub dt_ms: f64,
    /// Gravity, mm/ms² (Earth: [0, 0, −9.81e-3]).
    pub gravity: Vec3,
    /// Verlet skin, mm: pairs closer than r_i + r_j + skin are listed; the list is rebuilt when
    /// a particle has moved more than skin/2.
    pub skin_mm: f64,
    /// κ of contacts that form (eq 20). Default 0.
    pub kappa_new: f64,
}

/// Running diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Steps taken.
    pub steps: u64,
    /// Neighbour-list builds (the first included).
    pub rebuilds: u64,
    /// Largest speed at the last step, mm/ms.
    pub v_max: f64,
}

/// A chunk of particles for the gather pass: its index, bodies and wall histories.
type Work<'a> = (usize, &'a mut [Body], Option<&'a mut [Vec3]>, &'a mut [u32]);

/// The world.
pub struct World<L: NormalLaw> {
    /// Parameters.
    pub params: WorldParams,
    law: L,
    tang: Tangential,
    /// Particles in internal (space-filling-curve) order; `id[k]` is the id of internal k.
    bodies: Vec<Body>,
    id: Vec<u32>,
    x_ref: Vec<Vec3>,
    faces: Vec<Face>,
    face_wall: Vec<usize>,
    walls: usize,
    wall_hist: Vec<Vec3>,
    wall_force: Vec<Vec3>,
    list: NeighbourList,
    hist: Vec<Vec3>,
    kappa: Vec<f64>,
    slots: Vec<Slot>,
    /// Per-particle force and n × F sums of the serial pass.
    acc: Vec<[Vec3; 2]>,
    /// 1 where the slot's pair touched at the last force computation.
    touch: Vec<u8>,
    /// Per particle, bit k set while it touches face k < 32 (its wall history is live).
    wall_touch: Vec<u32>,
    /// Per particle, bit k set if face k < 32 was within r + skin at the last rebuild or moves:
    /// only those can touch it before the next rebuild. All ones with more than 32 faces.
    wall_near: Vec<u32>,
    diag: Diagnostics,
    track_history: bool,
    track_kappa: bool,
    r_min: f64,
}

impl<L: NormalLaw> World<L> {
    /// A world of `bodies` (velocities, radii, masses set; forces are computed here) inside
    /// `walls`, with the normal law `law` and tangential law `tang`. Refuses a Δt above
    /// [`World::dt_max`] and invalid walls.
    pub fn new(
        bodies: Vec<Body>,
        walls: &[Wall],
        law: L,
        tang: Tangential,
        params: WorldParams,
    ) -> Result<Self> {
        if bodies.is_empty() {
            return Err(Error::invalid("particles", 0, "at least one particle"));
        }
        for (i, b) in bodies.iter().enumerate() {
            if !(b.r > 0.0 && b.m > 0.0 && b.r.is_finite() && b.m.is_finite()) {
                return Err(Error::invalid_at(
                    "particles",
                    i,
                    format!("r = {} mm, m = {} g", b.r, b.m),
                    "r > 0, m > 0",
                ));
            }
        }
        if !(params.skin_mm.is_finite() && params.skin_mm >= 0.0) {
            return Err(Error::invalid("skin-mm", format!("{} mm", params.skin_mm), "a skin ≥ 0"));
        }
        let mut faces = Vec::new();
        let mut face_wall = Vec::new();
        for (w, wall) in walls.iter().enumerate() {
            for f in wall.faces()? {
                faces.push(f);
                face_wall.push(w);
            }
        }
        let n = bodies.len();
        let mut bodies = bodies;
        for b in &mut bodies {
            b.inv_m = 1.0 / b.m;
            b.inv_i = 1.0 / b.inertia();
        }
        let track_history = tang.kt_n_per_mm > 0.0;
        let r_min = bodies.iter().map(|b| b.r).fold(f64::INFINITY, f64::min);
        // +0.0 for −0.0, so that sums start from the same zeros on every path.
        let params = WorldParams { gravity: params.gravity.map(|g| g + 0.0), ..params };
        let mut world = Self {
            params,
            track_kappa: law.name() == "volume",
            law,
            tang,
            x_ref: bodies.iter().map(|b| b.x).collect(),
            id: (0..n as u32).collect(),
            bodies,
            wall_hist: if track_history { vec![[0.0; 3]; n * faces.len()] } else { Vec::new() },
            wall_force: vec![[0.0; 3]; walls.len()],
            walls: walls.len(),
            faces,
            face_wall,
            list: NeighbourList::default(),
            hist: Vec::new(),
            kappa: Vec::new(),
            slots: Vec::new(),
            touch: Vec::new(),
            acc: Vec::new(),
            wall_touch: vec![0; n],
            wall_near: vec![u32::MAX; n],
            diag: Diagnostics::default(),
            r_min,
            track_history,
        };
        let dt_max = world.dt_max();
        if !(params.dt_ms.is_finite() && params.dt_ms > 0.0 && params.dt_ms <= dt_max) {
            return Err(Error::invalid(
                "dt-ms",
                format!("{} ms", params.dt_ms),
                format!("a step > 0 and at most Δt_max = {DT_SAFETY}·√(m_min/k_max) = {dt_max:.6e} ms"),
            ));
        }
        world.rebuild();
        world.forces_and_kick(0.0);
        Ok(world)
    }

    /// The largest stable step: [`DT_SAFETY`]·√(m_min/k_max), ms.
    pub fn dt_max(&self) -> f64 {
        let m_min = self.bodies.iter().map(|b| b.m).fold(f64::INFINITY, f64::min);
        let r_max = self.bodies.iter().map(|b| b.r).fold(0.0, f64::max);
        let k = self.law.max_stiffness(r_max).max(self.tang.kt_n_per_mm);
        DT_SAFETY * (m_min / k).sqrt()
    }

    /// The particles in the engine's internal (space-filling-curve) order, and the id of each:
    /// a view without a copy, for measurements that do not need id order.
    pub fn bodies_internal(&self) -> (&[Body], &[u32]) {
        (&self.bodies, &self.id)
    }

    /// Calls `f` for every pair of particles that overlaps now (internal order, no allocation).
    pub fn for_each_contact(&self, mut f: impl FnMut(&Body, &Body)) {
        let list = &self.list;
        for i in 0..self.bodies.len() {
            let a = &self.bodies[i];
            for &j in &list.partner[list.row_start[i] as usize..list.row_start[i + 1] as usize] {
                let b = &self.bodies[j as usize];
                let cut = a.r + b.r;
                if norm2(sub(a.x, b.x)) < cut * cut {
                    f(a, b);
                }
            }
        }
    }

    /// The particles, in id order.
    pub fn bodies(&self) -> Vec<Body> {
        let mut out = vec![Body::default(); self.bodies.len()];
        for (k, b) in self.bodies.iter().enumerate() {
            out[self.id[k] as usize] = *b;
        }
        out
    }
    /// The total force on each wall at the last step (the reaction of the particles on it), N.
    pub fn wall_forces(&self) -> &[Vec3] {
        &self.wall_force
    }
    /// Diagnostics.
    pub fn diagnostics(&self) -> Diagnostics {
        self.diag
    }
    /// The neighbour list.
    pub fn neighbours(&self) -> &NeighbourList {
        &self.list
    }
    /// Sets the κ of every listed contact (for curing). No effect for laws without κ.
    pub fn set_kappa_all(&mut self, kappa: f64) {
        self.kappa.iter_mut().for_each(|k| *k = kappa);
        self.params.kappa_new = kappa;
    }

    /// Kinetic energy (translation + rotation), mJ, summed in a fixed order.
    pub fn kinetic_energy(&self) -> f64 {
        let parts: Vec<f64> = self
            .bodies
            .par_chunks(CHUNK)
            .map(|c| c.iter().map(|b| 0.5 * b.m * norm2(b.v) + 0.5 * b.inertia() * norm2(b.w)).sum())
            .collect();
        parts.iter().sum()
    }

    /// Pairs of particles that overlap now, as ids (i, j) with i < j, sorted.
    pub fn contacts(&self) -> Vec<(u32, u32)> {
        let mut out: Vec<(u32, u32)> = self
            .list
            .pairs()
            .into_iter()
            .filter(|&(i, j)| {
                let (a, b) = (&self.bodies[i as usize], &self.bodies[j as usize]);
                let cut = a.r + b.r;
                norm2(sub(a.x, b.x)) < cut * cut
            })
            .map(|(i, j)| {
                let (a, b) = (self.id[i as usize], self.id[j as usize]);
                (a.min(b), a.max(b))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Particle–face contacts now, (particle id, face), sorted.
    pub fn wall_contacts(&self) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for (i, b) in self.bodies().iter().enumerate() {
            for (k, f) in self.faces.iter().enumerate() {
                if f.contact(b.x, b.r).is_some() {
                    out.push((i as u32, k as u32));
                }
            }
        }
        out
    }

    /// Puts the particles in the order of the Morton (Z-order) code of their cell, ties by id,
    /// so that neighbours sit close in memory. Returns, for each new index, the old one.
    fn reorder(&mut self) -> Vec<u32> {
        let cell = 2.0 * self.bodies.iter().map(|b| b.r).fold(0.0, f64::max) + self.params.skin_mm;
        // x_ref is rewritten at the rebuild anyway: use it as scratch for the positions.
        for (x, b) in self.x_ref.iter_mut().zip(&self.bodies) {
            *x = b.x;
        }
        let old = neighbours::morton_order(&self.x_ref, cell, &self.id);
        let nf = self.faces.len();
        permute_in_place(&mut self.bodies, &old, 1);
        permute_in_place(&mut self.id, &old, 1);
        permute_in_place(&mut self.wall_touch, &old, 1);
        if !self.wall_hist.is_empty() && nf > 0 {
            permute_in_place(&mut self.wall_hist, &old, nf);
        }
        old
    }

    /// Marks, per particle, the faces it can reach before the next rebuild: within r + skin now
    /// (a particle moves less than skin/2 between rebuilds), or moving.
    fn update_wall_near(&mut self) {
        let (faces, skin) = (&self.faces, self.params.skin_mm);
        if faces.len() > 32 {
            self.wall_near.iter_mut().for_each(|m| *m = u32::MAX);
            return;
        }
        let moving: u32 = faces
            .iter()
            .enumerate()
            .filter(|(_, f)| matches!(f, Face::Plane(p) if p.velocity != [0.0; 3]))
            .fold(0, |m, (k, _)| m | 1 << k);
        for (near, b) in self.wall_near.iter_mut().zip(&self.bodies) {
            *near = faces
                .iter()
                .enumerate()
                .filter(|(_, f)| f.contact(b.x, b.r + skin).is_some())
                .fold(moving, |m, (k, _)| m | 1 << k);
        }
    }

    fn rebuild(&mut self) {
        // The old slots are recomputed anyway: free them before the new list is made.
        self.slots = Vec::new();
        let came_from = self.reorder();
        self.update_wall_near();
        for (x, b) in self.x_ref.iter_mut().zip(&self.bodies) {
            *x = b.x;
        }
        let r: Vec<f64> = self.bodies.iter().map(|b| b.r).collect();
        let new = neighbours::build(&self.x_ref, &r, self.params.skin_mm);
        drop(r);
        let n = self.bodies.len();
        let old = std::mem::take(&mut self.list);
        let m = new.len();
        let mut hist = if self.track_history { vec![[0.0; 3]; m] } else { Vec::new() };
        let mut kappa = if self.track_kappa { vec![self.params.kappa_new; m] } else { Vec::new() };
        let mut touch = vec![0u8; m];
        if old.row_start.len() == n + 1 {
            for i in 0..n {
                for s in new.row_start[i] as usize..new.row_start[i + 1] as usize {
                    let (a, b) = (came_from[i], came_from[new.partner[s] as usize]);
                    // The history is kept from the row owner's side: it flips with the order.
                    let (row, other, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
                    if let Some(o) = old.slot(row as usize, other) {
                        touch[s] = self.touch[o];
                        if self.track_history {
                            hist[s] = scale(self.hist[o], sign);
                        }
                        if self.track_kappa {
                            kappa[s] = self.kappa[o];
                        }
                    }
                }
            }
        }
        self.hist = hist;
        self.kappa = kappa;
        self.touch = touch;
        self.list = new;
        self.diag.rebuilds += 1;
    }

    /// Pair forces: in parallel into slots, or, on one thread, straight into per-particle sums
    /// in the order the parallel gather uses (partner contributions, then own row), so both
    /// give the same bits.
    fn pair_forces(&mut self, serial: bool) {
        if serial {
            self.pair_forces_serial();
        } else {
            self.pair_forces_parallel();
        }
    }

    fn pair_forces_serial(&mut self) {
        let dt = self.params.dt_ms;
        let g = self.params.gravity;
        let (law, tang, bodies, list) = (&self.law, &self.tang, &self.bodies, &self.list);
        let kappa_new = self.params.kappa_new;
        self.acc.clear();
        self.acc.extend(bodies.iter().map(|b| [scale(g, b.m), [0.0; 3]]));
        let (acc, touch, hist, kappa) = (&mut self.acc, &mut self.touch, &mut self.hist, &self.kappa);
        let mut dummy = [0.0; 3];
        for i in 0..bodies.len() {
            let bi = &bodies[i];
            // Row i's partners are all > i, so acc[i] is complete up to here: sum on locally.
            let [mut fi, mut ti] = acc[i];
            for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
                let j = list.partner[s] as usize;
                let xi = if hist.is_empty() { &mut dummy } else { &mut hist[s] };
                let kap = if kappa.is_empty() { kappa_new } else { kappa[s] };
                match pair_kernel(law, tang, bi, &bodies[j], xi, kap, dt) {
                    Some((f, nxf)) => {
                        touch[s] = 1;
                        acc[j] = [sub(acc[j][0], f), add(acc[j][1], nxf)];
                        fi = add(fi, f);
                        ti = add(ti, nxf);
                    }
                    None => end_contact(touch, None, hist, s),
                }
            }
            acc[i] = [fi, ti];
        }
    }

    fn pair_forces_parallel(&mut self) {
        let dt = self.params.dt_ms;
        let (law, tang, bodies, list) = (&self.law, &self.tang, &self.bodies, &self.list);
        if self.slots.len() != list.len() {
            self.slots = vec![Slot::default(); list.len()];
        }
        let n = bodies.len();
        let blocks: Vec<(usize, usize)> = (0..n).step_by(CHUNK).map(|a| (a, (a + CHUNK).min(n))).collect();
        let lens: Vec<usize> =
            blocks.iter().map(|&(a, b)| (list.row_start[b] - list.row_start[a]) as usize).collect();
        let slot_parts = split_blocks(&mut self.slots, &lens);
        let touch_parts = split_blocks(&mut self.touch, &lens);
        let hist_parts = split_blocks(&mut self.hist, &lens);
        let kappa_parts = split_blocks(&mut self.kappa, &lens);
        let kappa_new = self.params.kappa_new;
        blocks.into_par_iter().zip(slot_parts).zip(touch_parts).zip(hist_parts).zip(kappa_parts).for_each(
            |(((((a, b), slots), touch), hist), kappa)| {
                let base = list.row_start[a] as usize;
                let mut dummy = [0.0; 3];
                for i in a..b {
                    let bi = &bodies[i];
                    for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
                        let k = s - base;
                        let xi = if hist.is_empty() { &mut dummy } else { &mut hist[k] };
                        let kap = if kappa.is_empty() { kappa_new } else { kappa[k] };
                        match pair_kernel(law, tang, bi, &bodies[list.partner[s] as usize], xi, kap, dt) {
                            Some((f, nxf)) => {
                                slots[k] = Slot { f, nxf };
                                touch[k] = 1;
                            }
                            None => end_contact(touch, Some(slots), hist, k),
                        }
                    }
                }
            },
        );
    }

    /// Gathers forces, adds gravity and walls, and kicks velocities by `kick`·Δt.
    fn forces_and_kick(&mut self, kick: f64) {
        let serial = rayon::current_num_threads() == 1;
        self.pair_forces(serial);
        let dt = self.params.dt_ms;
        let g = self.params.gravity;
        let (law, tang, list, slots, faces, face_wall, acc) =
            (&self.law, &self.tang, &self.list, &self.slots, &self.faces, &self.face_wall, &self.acc);
        let nf = faces.len();
        let walls = self.walls;
        let track = self.track_history;
        let mut hist_chunks: Vec<&mut [Vec3]> =
            if track && nf > 0 { self.wall_hist.chunks_mut(CHUNK * nf).collect() } else { Vec::new() };
        let work: Vec<Work<'_>> = self
            .bodies
            .chunks_mut(CHUNK)
            .zip(self.wall_touch.chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (b, wt))| (c, b, hist_chunks.get_mut(c).map(std::mem::take), wt))
            .collect();
        let wall_near = &self.wall_near;
        let partials: Vec<(Vec<Vec3>, f64)> = work
            .into_par_iter()
            .map(|(c, bodies, mut wh, wt)| {
                let mut wall_sum = vec![[0.0; 3]; walls];
                let mut v_max2: f64 = 0.0;
                let mut dummy = [0.0; 3];
                for (k, b) in bodies.iter_mut().enumerate() {
                    let i = c * CHUNK + k;
                    // Gravity, then the pairs where i is the partner, then its own row: the
                    // order of the serial pass.
                    let (mut f, mut tq) = if serial {
                        (acc[i][0], acc[i][1])
                    } else {
                        let (mut f, mut tq) = (scale(g, b.m), [0.0; 3]);
                        for &s in &list.lo_slot[list.lo_start[i] as usize..list.lo_start[i + 1] as usize] {
                            f = sub(f, slots[s as usize].f);
                            tq = add(tq, slots[s as usize].nxf);
                        }
                        for slot in &slots[list.row_start[i] as usize..list.row_start[i + 1] as usize] {
                            f = add(f, slot.f);
                            tq = add(tq, slot.nxf);
                        }
                        (f, tq)
                    };
                    // Torque −r (n × F) for both partners of a pair.
                    tq = scale(tq, -b.r);
                    let near = wall_near[i];
                    for (fi, face) in faces.iter().enumerate() {
                        let bit = if fi < 32 { 1u32 << fi } else { 0 };
                        if bit & near == 0 && bit != 0 {
                            continue; // out of reach until the next rebuild
                        }
                        let Some((h, n, u)) = face.contact(b.x, b.r) else {
                            // End the contact's history, if it had one.
                            if wt[k] & bit != 0 || bit == 0 {
                                wt[k] &= !bit;
                                if let Some(hh) = wh.as_deref_mut() {
                                    hh[k * nf + fi] = [0.0; 3];
                                }
                            }
                            continue;
                        };
                        wt[k] |= bit;
                        let xi = match wh.as_deref_mut() {
                            Some(h) => &mut h[k * nf + fi],
                            None => &mut dummy,
                        };
                        let vrel = sub(b.v, u);
                        let geom = ContactGeom {
                            h,
                            dist: b.r - h,
                            ri: b.r,
                            rj: f64::INFINITY,
                            m_eff: b.m,
                            vn: dot(vrel, n),
                            kappa: 0.0,
                        };
                        let fw = contact_force(law, tang, &geom, n, vrel, scale(b.w, b.r), xi, dt);
                        f = add(f, fw);
                        tq = add(tq, scale(cross(n, fw), -b.r));
                        let w = face_wall[fi];
                        wall_sum[w] = sub(wall_sum[w], fw);
                    }
                    b.f = f;
                    b.t = tq;
                    if kick != 0.0 {
                        b.v = add(b.v, scale(f, kick * dt * b.inv_m));
                        b.w = add(b.w, scale(tq, kick * dt * b.inv_i));
                    }
                    let v2 = norm2(b.v);
                    v_max2 = if v2.is_nan() { f64::INFINITY } else { v_max2.max(v2) };
                }
                (wall_sum, v_max2)
            })
            .collect();
        self.wall_force = vec![[0.0; 3]; walls];
        let mut v_max2: f64 = 0.0;
        for (p, v2) in partials {
            v_max2 = v_max2.max(v2);
            for (w, f) in p.into_iter().enumerate() {
                self.wall_force[w] = add(self.wall_force[w], f);
            }
        }
        self.diag.v_max = v_max2.sqrt();
    }

    /// One velocity-Verlet step. Errors if the state becomes NaN or a particle moves more than
    /// half the smallest radius in one step (an exploding run).
    pub fn step(&mut self) -> Result<()> {
        let dt = self.params.dt_ms;
        let x_ref = &self.x_ref;
        let half = 0.5 * dt;
        let moved: f64 = self
            .bodies
            .par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut worst: f64 = 0.0;
                for (k, b) in chunk.iter_mut().enumerate() {
                    b.v = add(b.v, scale(b.f, half * b.inv_m));
                    b.w = add(b.w, scale(b.t, half * b.inv_i));
                    b.x = add(b.x, scale(b.v, dt));
                    let d2 = norm2(sub(b.x, x_ref[c * CHUNK + k]));
                    // NaN propagates as "moved infinitely far".
                    worst = if d2.is_nan() { f64::INFINITY } else { worst.max(d2) };
                }
                worst
            })
            .reduce(|| 0.0, f64::max);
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
        self.forces_and_kick(0.5);
        self.diag.steps += 1;
        let r_min = self.r_min;
        if self.diag.v_max.is_nan() || self.diag.v_max * dt > 0.5 * r_min {
            return Err(Error::Unstable(format!(
                "step {}: a particle moves {:.3e} mm per step (v = {:.3e} mm/ms), more than half the smallest \
                 radius {r_min} mm: the run is unstable; reduce dt-ms or the stiffness",
                self.diag.steps,
                self.diag.v_max * dt,
                self.diag.v_max
            )));
        }
        Ok(())
    }
}
