//! The DEM world: particles, walls, a contact law, and velocity-Verlet stepping, in parallel
//! and bit-for-bit deterministic for any thread count (DESIGN.md §3, §5).
//!
//! Each step: (1) half kick and drift of every particle; (2) if some particle moved more than
//! half the skin since the last build, rebuild the neighbour list, carrying tangential history
//! and κ over; (3) every listed pair computes its force once: on one thread summed straight
//! into the two particles' sums, on several in parallel into its own slot, which (4) every
//! particle then gathers (+ as row owner, − as partner) in the same fixed order; (5) the
//! particles in the wall list add their wall contacts; (6) the second half kick. Wall forces
//! are summed over fixed chunks of particles, then over chunks in order. No atomics, no
//! thread-dependent reductions. [`World::run`] takes (6) of one step and (1) of the next in one
//! pass, with the same bits as single steps. On one thread, (3), (5) and (6) run chunk by
//! chunk, each chunk's walls and kick right after its pair rows.

use rayon::prelude::*;

use super::contact::{
    Modes, RowSorter, Runtime, Side, Slot, SpringOnly, contact_force, end_contacts, pair_kernel,
};
use super::law::{ContactGeom, NormalLaw, Tangential};
use super::neighbours::{self, NeighbourList};
use super::slices::{make_room, permute_in_place, refill, split_blocks};
use super::vec3::{Vec3, add, cross, dot, norm2, scale, sub};
use super::walls::{Face, Wall};
use crate::{Error, Result};

/// Particles per chunk in per-particle passes and fixed-order reductions.
const CHUNK: usize = 1024;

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
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Diagnostics {
    /// Steps taken.
    pub steps: u64,
    /// Neighbour-list builds (the first included).
    pub rebuilds: u64,
    /// Largest speed at the last step, mm/ms.
    pub v_max: f64,
    /// Bonds (contacts with κ > 0) that have come apart so far: each breaks for good, since a
    /// contact that forms anew gets [`WorldParams::kappa_new`].
    pub broken: u64,
}

/// The state of one touching contact, as stored with a cured specimen so that a later run
/// restarts from it: the particle ids (`i` < `j`), κ, and the tangential spring seen from `i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactState {
    /// The lower particle id.
    pub i: u32,
    /// The higher particle id.
    pub j: u32,
    /// κ of eq 20 (0: an unbonded, purely repulsive contact).
    pub kappa: f64,
    /// The tangential spring displacement, mm, seen from particle `i` (zero without a spring).
    pub spring: Vec3,
}

/// A view of the particles in the engine's internal (space-filling-curve) order, without a copy.
#[derive(Debug, Clone, Copy)]
pub struct Internal<'a> {
    /// Centre and radius [x, y, z, r], mm.
    pub xr: &'a [[f64; 4]],
    /// Velocity (mm/ms) and angular velocity (rad/ms).
    pub vw: &'a [[Vec3; 2]],
    /// Mass, 1/m and 1/I (g, 1/g, 1/(g·mm²)).
    pub mass: &'a [[f64; 3]],
    /// The id (input index) of each particle.
    pub id: &'a [u32],
}

/// A contact that touched at the last force pass, carried over a rebuild by the ids of its two
/// particles (lower id first): its tangential spring (seen from the lower id) and, in
/// `Carried::kappa` order, κ.
#[derive(Clone, Copy)]
struct Carried {
    ids: (u32, u32),
    hist: Vec3,
}

/// The world. It serialises whole, bit for bit (checkpoints).
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(bound = "L: serde::Serialize + serde::de::DeserializeOwned")]
pub struct World<L: NormalLaw> {
    /// Parameters.
    pub params: WorldParams,
    law: L,
    tang: Tangential,
    /// The tangential law against walls (by default `tang`).
    wall_tang: Tangential,
    /// Particles in internal (space-filling-curve) order, one array per quantity: centre and
    /// radius, velocity and angular velocity, force and torque, and [m, 1/m, 1/I]. `id[k]` is
    /// the id of internal k. The serial pass sums pair forces straight into `ft`.
    xr: Vec<[f64; 4]>,
    vw: Vec<[Vec3; 2]>,
    ft: Vec<[Vec3; 2]>,
    mass: Vec<[f64; 3]>,
    id: Vec<u32>,
    /// Centres at the last rebuild, in f32: only displacements of the order of the skin are
    /// read from it (resolution ~1e-5 mm at 300 mm), and it halves the array.
    x_ref: Vec<[f32; 3]>,
    faces: Vec<Face>,
    face_wall: Vec<usize>,
    walls: usize,
    wall_force: Vec<Vec3>,
    /// The wall list, built with the neighbour list: particle i may touch faces
    /// `wall_face[wall_start[i]..wall_start[i+1]]` (ascending) before the next rebuild, those
    /// within r + skin at the build and every moving face; `wall_hist` holds their tangential
    /// springs (empty without a spring).
    wall_start: Vec<u32>,
    wall_face: Vec<u32>,
    wall_hist: Vec<Vec3>,
    /// The particles with at least one wall-list entry, ascending: the walls pass visits only
    /// these.
    wall_owner: Vec<u32>,
    list: NeighbourList,
    hist: Vec<Vec3>,
    kappa: Vec<f64>,
    slots: Vec<Slot>,
    /// 1 where the slot's pair touched at the last force computation.
    touch: Vec<u8>,
    diag: Diagnostics,
    /// True when `ft` holds just gravity (set by the drift, which has used the forces).
    ft_is_gravity: bool,
    track_history: bool,
    track_kappa: bool,
    r_min: f64,
    /// Prescribed z velocities (NaN: free), internal order; empty when none is driven axially.
    axial: Vec<f64>,
    /// Scratch of the rebuilds: the contacts carried over (and their κ), kept between rebuilds
    /// so that its allocation is reused (see `neighbours::build_into`).
    #[serde(skip)]
    carry: (Vec<Carried>, Vec<f64>),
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
        check_bodies(&bodies)?;
        if !(params.skin_mm.is_finite() && params.skin_mm >= 0.0) {
            return Err(Error::invalid("skin-mm", format!("{} mm", params.skin_mm), "a skin ≥ 0"));
        }
        let (faces, face_wall) = faces_of(walls)?;
        let n = bodies.len();
        let track_history = tang.kt_n_per_mm > 0.0;
        let r_min = bodies.iter().map(|b| b.r).fold(f64::INFINITY, f64::min);
        // +0.0 for −0.0, so that sums start from the same zeros on every path.
        let params = WorldParams { gravity: params.gravity.map(|g| g + 0.0), ..params };
        let mut world = Self {
            params,
            track_kappa: law.name() == "volume",
            law,
            tang,
            wall_tang: tang,
            x_ref: bodies.iter().map(|b| b.x.map(|c| c as f32)).collect(),
            xr: bodies.iter().map(|b| [b.x[0], b.x[1], b.x[2], b.r]).collect(),
            vw: bodies.iter().map(|b| [b.v, b.w]).collect(),
            ft: vec![[[0.0; 3]; 2]; n],
            mass: bodies.iter().map(|b| [b.m, 1.0 / b.m, 1.0 / b.inertia()]).collect(),
            id: (0..n as u32).collect(),
            wall_force: vec![[0.0; 3]; walls.len()],
            walls: walls.len(),
            faces,
            face_wall,
            wall_start: Vec::new(),
            wall_face: Vec::new(),
            wall_hist: Vec::new(),
            wall_owner: Vec::new(),
            list: NeighbourList::default(),
            hist: Vec::new(),
            kappa: Vec::new(),
            slots: Vec::new(),
            touch: Vec::new(),
            diag: Diagnostics::default(),
            ft_is_gravity: false,
            r_min,
            track_history,
            axial: Vec::new(),
            carry: Default::default(),
        };
        drop(bodies);
        let dt_max = world.dt_max();
        if !(params.dt_ms.is_finite() && params.dt_ms > 0.0 && params.dt_ms <= dt_max) {
            return Err(Error::invalid(
                "dt-ms",
                format!("{} ms", params.dt_ms),
                format!("a step > 0 and at most Δt_max = {DT_SAFETY}·√(m_min/k_max) = {dt_max:.6e} ms"),
            ));
        }
        world.rebuild();
        world.forces_and_kick(0.0, false);
        Ok(world)
    }

    /// The largest stable step: [`DT_SAFETY`]·min over particles of √(m_i/k_i), ms, with k_i
    /// the stiffest contact particle i can have ([`NormalLaw::max_stiffness`] at its radius, or
    /// the tangential spring if stiffer). For Hooke k_i is one constant and this is
    /// C·√(m_min/k); for the volume law k_i grows with r_i, so small particles set the step.
    pub fn dt_max(&self) -> f64 {
        stable_dt(&self.law, &self.tang, self.xr.iter().zip(&self.mass).map(|(p, m)| (p[3], m[0])))
    }

    /// Adds particles (new ids follow the existing ones, in order) and rebuilds the neighbour
    /// list at once. Refuses invalid particles and any that would make Δt unstable.
    pub fn add_bodies(&mut self, bodies: &[Body]) -> Result<()> {
        check_bodies(bodies)?;
        let dt_max = stable_dt(
            &self.law,
            &self.tang,
            self.xr
                .iter()
                .zip(&self.mass)
                .map(|(p, m)| (p[3], m[0]))
                .chain(bodies.iter().map(|b| (b.r, b.m))),
        );
        if self.params.dt_ms > dt_max {
            return Err(Error::invalid(
                "dt-ms",
                format!("{} ms", self.params.dt_ms),
                format!("at most Δt_max = {dt_max:.6e} ms with the added particles"),
            ));
        }
        let first = self.len() as u32;
        for (k, b) in bodies.iter().enumerate() {
            self.xr.push([b.x[0], b.x[1], b.x[2], b.r]);
            self.vw.push([b.v, b.w]);
            self.ft.push([[0.0; 3]; 2]);
            self.mass.push([b.m, 1.0 / b.m, 1.0 / b.inertia()]);
            self.x_ref.push(b.x.map(|c| c as f32));
            self.id.push(first + k as u32);
            if !self.axial.is_empty() {
                self.axial.push(f64::NAN);
            }
            self.r_min = self.r_min.min(b.r);
        }
        self.rebuild();
        self.forces_and_kick(0.0, false);
        Ok(())
    }

    /// The number of particles.
    pub fn len(&self) -> usize {
        self.xr.len()
    }

    /// Always false: a world has at least one particle.
    pub fn is_empty(&self) -> bool {
        self.xr.is_empty()
    }

    /// The particles in the engine's internal (space-filling-curve) order, and the id of each:
    /// a view without a copy, for measurements that do not need id order.
    pub fn internal(&self) -> Internal<'_> {
        Internal { xr: &self.xr, vw: &self.vw, mass: &self.mass, id: &self.id }
    }

    /// Calls `f` with the centre and radius of both particles of every pair that overlaps now
    /// (internal order, no allocation).
    pub fn for_each_contact(&self, mut f: impl FnMut(&[f64; 4], &[f64; 4])) {
        let list = &self.list;
        for (i, a) in self.xr.iter().enumerate() {
            for &j in &list.partner[list.row_start[i] as usize..list.row_start[i + 1] as usize] {
                let b = &self.xr[j as usize];
                if touches(a, b) {
                    f(a, b);
                }
            }
        }
    }

    /// The particles, in id order.
    pub fn bodies(&self) -> Vec<Body> {
        let mut out = vec![Body::default(); self.len()];
        for k in 0..self.len() {
            let (p, [v, w], [f, t], [m, inv_m, inv_i]) = (self.xr[k], self.vw[k], self.ft[k], self.mass[k]);
            out[self.id[k] as usize] = Body { x: [p[0], p[1], p[2]], r: p[3], v, w, inv_m, m, inv_i, f, t };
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
    /// Sets the tangential law of particle–wall contacts (e.g. an oiled, frictionless
    /// formwork); pairs keep theirs. Refuses a spring stiffer than the time step allows.
    pub fn set_wall_tangential(&mut self, t: Tangential) -> Result<()> {
        let old = self.wall_tang;
        self.wall_tang = t;
        let dt_max = stable_dt(&self.law, &t, self.xr.iter().zip(&self.mass).map(|(p, m)| (p[3], m[0])));
        if self.params.dt_ms > dt_max {
            self.wall_tang = old;
            return Err(Error::invalid(
                "wall kt",
                t.kt_n_per_mm,
                format!("a spring that keeps Δt ≤ {dt_max:.3e} ms"),
            ));
        }
        Ok(())
    }

    /// Sets the κ of every listed contact (for curing). No effect for laws without κ.
    pub fn set_kappa_all(&mut self, kappa: f64) {
        self.kappa.iter_mut().for_each(|k| *k = kappa);
        self.params.kappa_new = kappa;
    }

    /// Replaces the normal law (curing brings the packing stiffness to the material's). Refuses
    /// a law too stiff for the time step, keeping the old one.
    pub fn set_law(&mut self, law: L) -> Result<()> {
        let dt_max = stable_dt(&law, &self.tang, self.xr.iter().zip(&self.mass).map(|(p, m)| (p[3], m[0])));
        if self.params.dt_ms > dt_max {
            return Err(Error::invalid(
                "law",
                law.name(),
                format!(
                    "a stiffness that keeps Δt = {} ms ≤ Δt_max (it gives {dt_max:.6e} ms)",
                    self.params.dt_ms
                ),
            ));
        }
        self.law = law;
        Ok(())
    }

    /// The normal law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// Replaces the walls (stripping the formwork; setting up load plates). Wall springs are
    /// dropped; the forces of the last step are kept for the next half kick, so the change acts
    /// between two steps.
    pub fn set_walls(&mut self, walls: &[Wall]) -> Result<()> {
        let (faces, face_wall) = faces_of(walls)?;
        self.faces = faces;
        self.face_wall = face_wall;
        self.walls = walls.len();
        self.wall_force = vec![[0.0; 3]; walls.len()];
        self.wall_start = Vec::new();
        self.wall_face = Vec::new();
        self.wall_hist = Vec::new();
        let same: Vec<u32> = (0..self.len() as u32).collect();
        self.rebuild_wall_list(&same);
        Ok(())
    }

    /// Sets the velocity of a moving plane wall (load plates), mm/ms. Refuses a wall that is
    /// not a plane.
    pub fn set_wall_velocity(&mut self, wall: usize, velocity: Vec3) -> Result<()> {
        let (mut found, mut was_moving) = (false, false);
        for (f, &w) in self.faces.iter_mut().zip(&self.face_wall) {
            if let (true, Face::Plane(p)) = (w == wall, f) {
                was_moving |= p.velocity != [0.0; 3];
                p.velocity = velocity;
                found = true;
            }
        }
        if !found {
            return Err(Error::invalid("wall", wall, "the index of a plane wall"));
        }
        // A plane that starts moving must be in every particle's wall list; one that moved
        // already is (a servo changes the speed every step without a rebuild).
        if !was_moving && velocity != [0.0; 3] {
            let same: Vec<u32> = (0..self.len() as u32).collect();
            self.rebuild_wall_list(&same);
        }
        Ok(())
    }

    /// The faces of the walls now (a moving plane's point has moved with it).
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// Drives the particles with ids in `group` (`group[id]` true) at the velocity `v` (mm/ms),
    /// without rotation, whatever the forces on them: they become the grips of a load case.
    /// Calling it again changes the velocity.
    pub fn drive(&mut self, group: &[bool], v: Vec3) {
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                self.mass[k][1] = 0.0;
                self.mass[k][2] = 0.0;
                self.vw[k] = [v, [0.0; 3]];
            }
        }
    }

    /// Stops every free particle: velocity and angular velocity zero, except what is prescribed
    /// (driven particles keep their velocity, axially driven ones their z velocity). Kinetic
    /// damping calls it at each peak of the kinetic energy to bring a specimen to rest.
    pub fn stop_free_particles(&mut self) {
        for k in 0..self.len() {
            if self.mass[k][1] == 0.0 {
                continue;
            }
            let vz = self.axial.get(k).copied().filter(|v| !v.is_nan()).unwrap_or(0.0);
            self.vw[k] = [[0.0, 0.0, vz], [0.0; 3]];
        }
    }

    /// Stops all rotation: ω = 0 and 1/I = 0 from now on (the paper's model has no rotations).
    /// Tangential springs then act between the particle centres, so a particle held by one or
    /// two bonds cannot roll around its partners.
    pub fn freeze_rotations(&mut self) {
        for (m, vw) in self.mass.iter_mut().zip(&mut self.vw) {
            m[2] = 0.0;
            vw[1] = [0.0; 3];
        }
    }

    /// Prescribes the z velocity `vz` (mm/ms) of the particles with `group[id]` true, leaving
    /// x and y free: lubricated, bonded platens. Calling it again changes the velocity.
    pub fn drive_axial(&mut self, group: &[bool], vz: f64) {
        if self.axial.is_empty() {
            self.axial = vec![f64::NAN; self.len()];
        }
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                self.axial[k] = vz;
                self.vw[k][0][2] = vz;
            }
        }
    }

    /// Frees driven particles with `group[id]` true again: they keep their velocity and move
    /// under their forces from now on (rotating only with `rotations`).
    pub fn release(&mut self, group: &[bool], rotations: bool) {
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                let (m, r) = (self.mass[k][0], self.xr[k][3]);
                self.mass[k][1] = 1.0 / m;
                self.mass[k][2] = if rotations { 1.0 / (0.4 * m * r * r) } else { 0.0 };
                if !self.axial.is_empty() {
                    self.axial[k] = f64::NAN;
                }
            }
        }
    }

    /// Calls `f` with the centre and radius of both particles of every pair that touches now
    /// and the normal force of the law on the first (N, along the line of centres; tangential
    /// forces left out), in internal order.
    pub fn for_each_normal_force(&self, mut f: impl FnMut(&[f64; 4], &[f64; 4], Vec3)) {
        let list = &self.list;
        for (i, a) in self.xr.iter().enumerate() {
            for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
                let j = list.partner[s] as usize;
                let b = &self.xr[j];
                if !touches(a, b) {
                    continue;
                }
                let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                let dist = norm2(d).sqrt();
                let n = scale(d, 1.0 / dist);
                let vrel = sub(self.vw[i][0], self.vw[j][0]);
                let inv = self.mass[i][1] + self.mass[j][1];
                let g = ContactGeom {
                    h: a[3] + b[3] - dist,
                    dist,
                    ri: a[3],
                    rj: b[3],
                    m_eff: if inv > 0.0 { 1.0 / inv } else { 0.0 },
                    vn: dot(vrel, n),
                    kappa: if self.kappa.is_empty() { self.params.kappa_new } else { self.kappa[s] },
                };
                f(a, b, scale(n, self.law.force(&g)));
            }
        }
    }

    /// The force the other particles and the walls exert on the particles with `group[id]`
    /// true at the last step (gravity excluded), N; summed in internal order.
    pub fn force_on(&self, group: &[bool]) -> Vec3 {
        let g = self.params.gravity;
        let mut f = [0.0; 3];
        for k in 0..self.len() {
            if group.get(self.id[k] as usize).copied().unwrap_or(false) {
                f = add(f, sub(self.ft[k][0], scale(g, self.mass[k][0])));
            }
        }
        f
    }

    /// The contacts that touch now, with κ and spring, sorted by ids.
    pub fn contact_states(&self) -> Vec<ContactState> {
        let mut touching = Default::default();
        touching_contacts(&self.list, &self.touch, &self.hist, &self.kappa, &self.id, &mut touching);
        let (carried, kappa) = touching;
        let mut states: Vec<ContactState> = carried
            .iter()
            .enumerate()
            .map(|(k, c)| ContactState {
                i: c.ids.0,
                j: c.ids.1,
                kappa: kappa.get(k).copied().unwrap_or(0.0),
                spring: c.hist,
            })
            .collect();
        // Each pair is listed once, so the order is total.
        states.sort_unstable_by_key(|c| (c.i, c.j));
        states
    }

    /// Bonds (touching contacts with κ > 0) now.
    pub fn bonds(&self) -> usize {
        if !self.track_kappa {
            return 0;
        }
        self.touch.iter().zip(&self.kappa).filter(|(t, k)| **t != 0 && **k > 0.0).count()
    }

    /// Restores stored contact states (see [`World::contact_states`]): the listed pairs that
    /// touch get their κ and spring (a pair given twice: the later one); the forces are
    /// recomputed. Refuses ids out of range.
    pub fn restore_contacts(&mut self, states: &[ContactState]) -> Result<()> {
        let n = self.len() as u32;
        let mut carried = Vec::with_capacity(states.len());
        let mut kappa = Vec::with_capacity(states.len());
        for (k, c) in states.iter().enumerate() {
            if !(c.i < c.j && c.j < n) {
                return Err(Error::invalid_at(
                    "contacts",
                    k,
                    format!("({}, {})", c.i, c.j),
                    format!("ids i < j < {n}"),
                ));
            }
            carried.push(Carried { ids: (c.i, c.j), hist: c.spring });
            kappa.push(c.kappa);
        }
        self.rebuild_from(Some((carried, kappa)));
        self.forces_and_kick(0.0, false);
        Ok(())
    }

    /// Kinetic energy (translation + rotation), mJ, summed in a fixed order.
    pub fn kinetic_energy(&self) -> f64 {
        let parts: Vec<f64> =
            (self.xr.par_chunks(CHUNK), self.vw.par_chunks(CHUNK), self.mass.par_chunks(CHUNK))
                .into_par_iter()
                .map(|(xr, vw, mass)| {
                    let mut e = 0.0;
                    for ((p, [v, w]), m) in xr.iter().zip(vw).zip(mass) {
                        e += 0.5 * m[0] * norm2(*v) + 0.5 * (0.4 * m[0] * p[3] * p[3]) * norm2(*w);
                    }
                    e
                })
                .collect();
        parts.iter().sum()
    }

    /// Pairs of particles that overlap now, as ids (i, j) with i < j, sorted.
    pub fn contacts(&self) -> Vec<(u32, u32)> {
        let mut out: Vec<(u32, u32)> = self
            .list
            .pairs()
            .into_iter()
            .filter(|&(i, j)| touches(&self.xr[i as usize], &self.xr[j as usize]))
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

    /// The largest particle–wall overlap now over the particle's diameter (0 without wall
    /// contacts).
    pub fn max_wall_overlap_rel(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for p in &self.xr {
            for f in &self.faces {
                if let Some((h, _, _)) = f.contact([p[0], p[1], p[2]], p[3]) {
                    worst = worst.max(h / (2.0 * p[3]));
                }
            }
        }
        worst
    }

    /// Puts the particles in the order of the Morton (Z-order) code of their cell, ties by id,
    /// so that neighbours sit close in memory. Returns, for each new index, the old one.
    fn reorder(&mut self) -> Vec<u32> {
        let cell = 2.0 * self.xr.iter().map(|p| p[3]).fold(0.0, f64::max) + self.params.skin_mm;
        let old = neighbours::morton_order(&self.xr, cell, &self.id);
        permute_in_place(&mut self.xr, &old, 1);
        permute_in_place(&mut self.vw, &old, 1);
        permute_in_place(&mut self.mass, &old, 1);
        permute_in_place(&mut self.id, &old, 1);
        if !self.axial.is_empty() {
            permute_in_place(&mut self.axial, &old, 1);
        }
        // Forces are recomputed after every rebuild: ft needs no permutation.
        old
    }

    /// Rebuilds the wall list in the new order: per particle, the faces within r + skin now (a
    /// particle moves less than skin/2 between rebuilds) and every moving face, carrying the
    /// springs of faces that stay listed.
    fn rebuild_wall_list(&mut self, came_from: &[u32]) {
        let (faces, skin) = (&self.faces, self.params.skin_mm);
        let moving = |f: &Face| matches!(f, Face::Plane(p) if p.velocity != [0.0; 3]);
        let n = self.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut face_of = Vec::new();
        let mut hist = Vec::new();
        let mut owner = Vec::new();
        start.push(0u32);
        for (i, p) in self.xr.iter().enumerate() {
            let (x, r) = ([p[0], p[1], p[2]], p[3]);
            let old = came_from[i] as usize;
            let old_faces = match self.wall_start.get(old + 1) {
                Some(&end) => self.wall_start[old] as usize..end as usize,
                None => 0..0,
            };
            for (k, f) in faces.iter().enumerate() {
                if !(moving(f) || f.contact(x, r + skin).is_some()) {
                    continue;
                }
                face_of.push(k as u32);
                if self.track_history {
                    let was = old_faces.clone().find(|&e| self.wall_face[e] == k as u32);
                    hist.push(was.map_or([0.0; 3], |e| self.wall_hist[e]));
                }
            }
            if face_of.len() as u32 > *start.last().unwrap_or(&0) {
                owner.push(i as u32);
            }
            start.push(face_of.len() as u32);
        }
        self.wall_owner = owner;
        self.wall_start = start;
        self.wall_face = face_of;
        self.wall_hist = hist;
    }

    /// Rebuilds the lists, carrying over the contacts that touch.
    fn rebuild(&mut self) {
        self.rebuild_from(None);
    }

    /// Rebuilds the lists. The pairs in `given` (contacts by ids in any order, a repeated
    /// pair's later entry winning, and their κ when κ is tracked) get their state; without it,
    /// the contacts that touch in the old list keep theirs.
    fn rebuild_from(&mut self, given: Option<(Vec<Carried>, Vec<f64>)>) {
        let came_from = self.reorder();
        self.ft_is_gravity = false;
        self.rebuild_wall_list(&came_from);
        // The ids in the old order, for reading the old list after the reorder.
        let mut old_id = Vec::new();
        if given.is_none() {
            old_id = vec![0u32; came_from.len()];
            for (&o, &id) in came_from.iter().zip(&self.id) {
                old_id[o as usize] = id;
            }
        }
        drop(came_from);
        for (x, p) in self.x_ref.iter_mut().zip(&self.xr) {
            *x = [p[0] as f32, p[1] as f32, p[2] as f32];
        }
        // The per-slot arrays are refilled in place: the same allocations serve every rebuild
        // (see `neighbours::build_into`). The old list's touching contacts are taken after the
        // search, when its grids are gone (a rebuild's peak of memory).
        let (old_touch, old_hist, old_kappa, carry) = (&self.touch, &self.hist, &self.kappa, &mut self.carry);
        neighbours::build_into(&self.xr, self.params.skin_mm, &mut self.list, |old| {
            if given.is_none() {
                touching_contacts(old, old_touch, old_hist, old_kappa, &old_id, carry);
            }
        });
        drop(old_id);
        let (carried, carried_kappa) = match &given {
            Some((c, k)) => (c, k),
            None => (&self.carry.0, &self.carry.1),
        };
        let (new, m, n) = (&self.list, self.list.len(), self.xr.len());
        let (hist, kappa, touch) = (&mut self.hist, &mut self.kappa, &mut self.touch);
        refill(hist, if self.track_history { m } else { 0 }, [0.0; 3]);
        refill(kappa, if self.track_kappa { m } else { 0 }, self.params.kappa_new);
        refill(touch, m, 0);
        self.slots.clear();
        if !carried.is_empty() {
            // Each carried pair finds its slot in the short row of its lower internal index.
            let mut at = vec![0u32; n];
            for (k, &id) in self.id.iter().enumerate() {
                at[id as usize] = k as u32;
            }
            for (k, c) in carried.iter().enumerate() {
                let (a, b) = (at[c.ids.0 as usize], at[c.ids.1 as usize]);
                // The spring is kept from the lower id's side: it flips when that is the partner.
                let (row, other, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
                let Some(s) = new.slot(row as usize, other) else { continue };
                touch[s] = 1;
                if self.track_history {
                    hist[s] = scale(c.hist, sign);
                }
                if self.track_kappa {
                    kappa[s] = carried_kappa[k];
                }
            }
        }
        self.diag.rebuilds += 1;
    }

    /// The force pass and kick on one thread, chunk by chunk: the pair rows of a chunk, then its
    /// wall contacts, then its kick (and drift), while the chunk's particles are still in cache.
    /// This is valid because pair forces are summed straight into `ft` (+ for the row owner i,
    /// − for the partner j > i): once the rows up to i are done, no later row reads or adds to
    /// particle i. The sums run in the order of the parallel gather (gravity, the pairs where i
    /// is the partner, its own row) and the walls' over the same chunks, so both paths give the
    /// same bits. Returns what [`World::kick`] returns.
    fn step_serial<M: Modes>(&mut self, k: Kick) -> (f64, f64) {
        let g = self.params.gravity;
        // The drift leaves gravity in `ft` (saving a pass), unless a rebuild reordered since.
        if !self.ft_is_gravity {
            for (a, m) in self.ft.iter_mut().zip(&self.mass) {
                *a = [scale(g, m[0]), [0.0; 3]];
            }
        }
        // This pass does not keep the parallel pass's slots up to date: a later one starts them anew.
        self.slots.clear();
        let n = self.xr.len();
        let mut rows = RowSorter::default();
        let mut wall_force = vec![[0.0; 3]; self.walls];
        let mut peaks = (0.0, 0.0);
        for a in (0..n).step_by(CHUNK) {
            let b = (a + CHUNK).min(n);
            self.pair_rows_serial::<M>(a..b, &mut rows);
            let at = wall_pass!(self);
            let (ws, we) = (self.wall_start[a] as usize, self.wall_start[b] as usize);
            let wh = if self.wall_hist.is_empty() { &mut [][..] } else { &mut self.wall_hist[ws..we] };
            let (xr, mass, vw) = (&self.xr, &self.mass, &self.vw);
            for (w, f) in wall_force.iter_mut().zip(at.chunk(a, &mut self.ft[a..b], wh, xr, mass, vw)) {
                *w = add(*w, f);
            }
            let axial = if self.axial.is_empty() { &[][..] } else { &self.axial[a..b] };
            let (v2, d2) = k.chunks(KickSlices {
                xr: &mut self.xr[a..b],
                vw: &mut self.vw[a..b],
                ft: &mut self.ft[a..b],
                mass: &self.mass[a..b],
                x_ref: &self.x_ref[a..b],
                axial,
            });
            peaks = (f64::max(peaks.0, v2), f64::max(peaks.1, d2));
        }
        self.wall_force = wall_force;
        self.ft_is_gravity = k.drift;
        peaks
    }

    /// The pair rows `rows_of` on one thread, summed into `ft` (see [`World::step_serial`]).
    fn pair_rows_serial<M: Modes>(&mut self, rows_of: std::ops::Range<usize>, rows: &mut RowSorter) {
        let dt = self.params.dt_ms;
        let (law, tang, list) = (&self.law, &self.tang, &self.list);
        let (xr, vw, mass) = (&self.xr, &self.vw, &self.mass);
        let kappa_new = self.params.kappa_new;
        let (acc, touch, hist, kappa) = (&mut self.ft, &mut self.touch, &mut self.hist, &mut self.kappa);
        let mut dummy = [0.0; 3];
        let mut broken = 0;
        for i in rows_of {
            let bi = Side { xr: &xr[i], vw: &vw[i], inv_m: mass[i][1] };
            let row = list.row_start[i] as usize..list.row_start[i + 1] as usize;
            let (hits, dist, ended) =
                rows.sort(&xr[i], xr, row.start, &list.partner[row.clone()], &mut touch[row]);
            broken += end_contacts(ended, None, hist, kappa, kappa_new);
            let [mut fi, mut ti] = acc[i];
            for (&s, &dist) in hits.iter().zip(dist) {
                let s = s as usize;
                let j = list.partner[s] as usize;
                let xi = if M::spring(tang) { &mut hist[s] } else { &mut dummy };
                let kap = if kappa.is_empty() { kappa_new } else { kappa[s] };
                let bj = Side { xr: &xr[j], vw: &vw[j], inv_m: mass[j][1] };
                let (f, nxf) = pair_kernel::<L, M>(law, tang, bi, bj, dist, xi, kap, dt);
                acc[j] = [sub(acc[j][0], f), add(acc[j][1], nxf)];
                fi = add(fi, f);
                ti = add(ti, nxf);
            }
            // Torque −r (n × F) for both partners of a pair.
            acc[i] = [fi, scale(ti, -xr[i][3])];
        }
        self.diag.broken += broken;
    }

    fn pair_forces_parallel<M: Modes>(&mut self) {
        let dt = self.params.dt_ms;
        self.list.index_partners();
        let (law, tang, list) = (&self.law, &self.tang, &self.list);
        let (xr, vw, mass) = (&self.xr, &self.vw, &self.mass);
        if self.slots.len() != list.len() {
            refill(&mut self.slots, list.len(), Slot::default());
        }
        let n = xr.len();
        let blocks: Vec<(usize, usize)> = (0..n).step_by(CHUNK).map(|a| (a, (a + CHUNK).min(n))).collect();
        let lens: Vec<usize> =
            blocks.iter().map(|&(a, b)| (list.row_start[b] - list.row_start[a]) as usize).collect();
        let slot_parts = split_blocks(&mut self.slots, &lens);
        let touch_parts = split_blocks(&mut self.touch, &lens);
        let hist_parts = split_blocks(&mut self.hist, &lens);
        let kappa_parts = split_blocks(&mut self.kappa, &lens);
        let kappa_new = self.params.kappa_new;
        let broken: u64 = blocks
            .into_par_iter()
            .zip(slot_parts)
            .zip(touch_parts)
            .zip(hist_parts)
            .zip(kappa_parts)
            .map(|(((((a, b), slots), touch), hist), kappa)| {
                let base = list.row_start[a] as usize;
                let mut dummy = [0.0; 3];
                let mut rows = RowSorter::default();
                let mut broken = 0;
                for i in a..b {
                    let bi = Side { xr: &xr[i], vw: &vw[i], inv_m: mass[i][1] };
                    let row = list.row_start[i] as usize..list.row_start[i + 1] as usize;
                    let local = row.start - base..row.end - base;
                    let (hits, dist, ended) =
                        rows.sort(&xr[i], xr, local.start, &list.partner[row], &mut touch[local]);
                    broken += end_contacts(ended, Some(slots), hist, kappa, kappa_new);
                    for (&k, &dist) in hits.iter().zip(dist) {
                        let k = k as usize;
                        let j = list.partner[k + base] as usize;
                        let xi = if M::spring(tang) { &mut hist[k] } else { &mut dummy };
                        let kap = if kappa.is_empty() { kappa_new } else { kappa[k] };
                        let bj = Side { xr: &xr[j], vw: &vw[j], inv_m: mass[j][1] };
                        let (f, nxf) = pair_kernel::<L, M>(law, tang, bi, bj, dist, xi, kap, dt);
                        slots[k] = Slot { f, nxf };
                    }
                }
                broken
            })
            .sum();
        self.diag.broken += broken;
    }

    /// Computes the forces (pairs, gravity, walls) and kicks velocities by `kick`·Δt; with
    /// `drift`, goes on to the next step's half kick and drift (see [`World::run`]) and returns
    /// the largest squared displacement since the last rebuild (0 without).
    fn forces_and_kick(&mut self, kick: f64, drift: bool) -> f64 {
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
                self.gather_and_walls();
                self.kick(k)
            }
        };
        self.diag.v_max = v_max2.sqrt();
        moved
    }

    /// Completes every particle's force and torque in `ft` after the parallel pair pass: it
    /// gathers the pair slots (gravity, then the pairs where i is the partner, then its own row:
    /// the order in which the serial pass sums). Then it adds the wall contacts of the particles
    /// in the wall list and records the total force on each wall (summed over fixed chunks of
    /// particles, then over chunks in order).
    fn gather_and_walls(&mut self) {
        let g = self.params.gravity;
        let at = wall_pass!(self);
        let (list, slots, xr, mass, vw) = (&self.list, &self.slots, &self.xr, &self.mass, &self.vw);
        let wall_start = &self.wall_start;
        let walls = self.walls;
        let n = xr.len();
        let wall_lens: Vec<usize> = (0..n)
            .step_by(CHUNK)
            .map(|a| (wall_start[(a + CHUNK).min(n)] - wall_start[a]) as usize)
            .collect();
        let hist_parts = split_blocks(&mut self.wall_hist, &wall_lens);
        let work: Vec<_> = self
            .ft
            .chunks_mut(CHUNK)
            .zip(hist_parts)
            .enumerate()
            .map(|(c, (ft, wh))| (c * CHUNK, ft, wh))
            .collect();
        let partials: Vec<Vec<Vec3>> = work
            .into_par_iter()
            .map(|(a, ft, wh): (usize, &mut [[Vec3; 2]], &mut [Vec3])| {
                for (k, ftk) in ft.iter_mut().enumerate() {
                    let i = a + k;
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
                    *ftk = [f, scale(tq, -xr[i][3])];
                }
                at.chunk(a, ft, wh, xr, mass, vw)
            })
            .collect();
        self.wall_force = vec![[0.0; 3]; walls];
        for p in partials {
            for (w, f) in p.into_iter().enumerate() {
                self.wall_force[w] = add(self.wall_force[w], f);
            }
        }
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
        Ok(())
    }
}

/// Fills `out` with the contacts of `list` that touched at the last force pass (`touch`), by
/// particle ids (`ids[i]`: the id of internal i when the list was built), in slot order, with
/// their springs seen from the lower id (none where `hist` is empty) and their κ (in the second
/// vector; empty where `kappa` is): what a rebuild carries over (a listed pair that does not
/// touch has no history to keep).
fn touching_contacts(
    list: &NeighbourList,
    touch: &[u8],
    hist: &[Vec3],
    kappa: &[f64],
    ids: &[u32],
    (out, out_kappa): &mut (Vec<Carried>, Vec<f64>),
) {
    // Counted first: this is made while the old list is still there (the peak of a rebuild).
    let touching = touch.iter().filter(|&&t| t != 0).count();
    make_room(out, touching);
    make_room(out_kappa, if kappa.is_empty() { 0 } else { touching });
    // Rows of the particles the list was built for (particles added since have none).
    for i in 0..list.row_start.len().saturating_sub(1) {
        for s in list.row_start[i] as usize..list.row_start[i + 1] as usize {
            if touch[s] == 0 {
                continue;
            }
            let (a, b) = (ids[i], ids[list.partner[s] as usize]);
            let h = hist.get(s).copied().unwrap_or([0.0; 3]);
            // The history is kept from the lower id's side: it flips with the order.
            let (ids, h) = if a < b { ((a, b), h) } else { ((b, a), scale(h, -1.0)) };
            out.push(Carried { ids, hist: h });
            if let Some(&k) = kappa.get(s) {
                out_kappa.push(k);
            }
        }
    }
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
    /// squared speed and squared displacement (∞ if any is NaN).
    #[inline(always)]
    fn chunk<const AXIAL: bool, const KICK: bool, const DRIFT: bool>(&self, p: KickSlices<'_>) -> (f64, f64) {
        let KickSlices { xr, vw, ft, mass, x_ref, axial } = p;
        let (mut v_max2, mut moved, mut nan) = (0.0, 0.0, false);
        let (kick, drift) = if AXIAL { (self.kick_dt != 0.0, self.drift) } else { (KICK, DRIFT) };
        for (j, ((((p, vwk), ftk), m), x0)) in xr.iter_mut().zip(vw).zip(ft).zip(mass).zip(x_ref).enumerate()
        {
            let fixed = if AXIAL && !axial.is_empty() { axial[j] } else { f64::NAN };
            let (v2, d2) = self.one::<AXIAL>(kick, drift, p, vwk, ftk, m, x0, fixed);
            // A comparison skips a NaN; the flag remembers it.
            nan |= v2.is_nan() | d2.is_nan();
            if v2 > v_max2 {
                v_max2 = v2;
            }
            if d2 > moved {
                moved = d2;
            }
        }
        if nan { (f64::INFINITY, f64::INFINITY) } else { (v_max2, moved) }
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

/// What the wall contacts read besides the particles: the wall law, the faces and the wall list.
struct WallPass<'a, L> {
    law: &'a L,
    tang: &'a Tangential,
    faces: &'a [Face],
    face_wall: &'a [usize],
    walls: usize,
    start: &'a [u32],
    face: &'a [u32],
    owners: &'a [u32],
    dt: f64,
}

impl<L: NormalLaw> WallPass<'_, L> {
    /// Adds the wall contacts of the particles `a..a + ft.len()` to their forces and torques
    /// `ft` (`wh`: the springs of their wall-list entries, empty without a spring); returns the
    /// chunk's force on each wall.
    fn chunk(
        &self,
        a: usize,
        ft: &mut [[Vec3; 2]],
        wh: &mut [Vec3],
        xr: &[[f64; 4]],
        mass: &[[f64; 3]],
        vw: &[[Vec3; 2]],
    ) -> Vec<Vec3> {
        let (law, tang, faces, start, dt) = (self.law, self.tang, self.faces, self.start, self.dt);
        let mut wall_sum = vec![[0.0; 3]; self.walls];
        let wall_base = start[a] as usize;
        let first = self.owners.partition_point(|&o| (o as usize) < a);
        let last = self.owners.partition_point(|&o| (o as usize) < a + ft.len());
        let mut dummy = [0.0; 3];
        for &o in &self.owners[first..last] {
            let i = o as usize;
            let (p, m, [v, w]) = (xr[i], mass[i][0], vw[i]);
            let (x, r) = ([p[0], p[1], p[2]], p[3]);
            let [mut f, mut tq] = ft[i - a];
            for e in start[i] as usize..start[i + 1] as usize {
                let fi = self.face[e] as usize;
                let xi = if wh.is_empty() { &mut dummy } else { &mut wh[e - wall_base] };
                let Some((h, nrm, u)) = faces[fi].contact(x, r) else {
                    // The contact ended (or never began): no history.
                    *xi = [0.0; 3];
                    continue;
                };
                let vrel = sub(v, u);
                let geom = ContactGeom {
                    h,
                    dist: r - h,
                    ri: r,
                    rj: f64::INFINITY,
                    m_eff: m,
                    vn: dot(vrel, nrm),
                    kappa: 0.0,
                };
                let fw = contact_force::<L, Runtime>(law, tang, &geom, nrm, vrel, scale(w, r), xi, dt);
                f = add(f, fw);
                tq = add(tq, scale(cross(nrm, fw), -r));
                let wi = self.face_wall[fi];
                wall_sum[wi] = sub(wall_sum[wi], fw);
            }
            ft[i - a] = [f, tq];
        }
        wall_sum
    }
}

/// The faces of `walls` and the wall each belongs to; checks the geometry.
fn faces_of(walls: &[Wall]) -> Result<(Vec<Face>, Vec<usize>)> {
    let mut faces = Vec::new();
    let mut face_wall = Vec::new();
    for (w, wall) in walls.iter().enumerate() {
        for f in wall.faces()? {
            faces.push(f);
            face_wall.push(w);
        }
    }
    Ok((faces, face_wall))
}

/// Refuses particles without a positive finite radius and mass or with a non-finite state.
fn check_bodies(bodies: &[Body]) -> Result<()> {
    for (i, b) in bodies.iter().enumerate() {
        let finite = b.x.iter().chain(&b.v).chain(&b.w).all(|v| v.is_finite());
        if !(b.r > 0.0 && b.m > 0.0 && b.r.is_finite() && b.m.is_finite() && finite) {
            return Err(Error::invalid_at(
                "particles",
                i,
                format!("r = {} mm, m = {} g, x = {:?} mm", b.r, b.m, b.x),
                "r > 0, m > 0 and a finite position and velocity",
            ));
        }
    }
    Ok(())
}

/// [`DT_SAFETY`]·min √(m_i/k_i) over (radius, mass) pairs, ms (see [`World::dt_max`]).
pub fn stable_dt<L: NormalLaw>(
    law: &L,
    tang: &Tangential,
    particles: impl Iterator<Item = (f64, f64)>,
) -> f64 {
    let worst =
        particles.map(|(r, m)| m / law.max_stiffness(r).max(tang.kt_n_per_mm)).fold(f64::INFINITY, f64::min);
    DT_SAFETY * worst.sqrt()
}

/// Whether two particles (centre and radius) overlap.
#[inline(always)]
fn touches(a: &[f64; 4], b: &[f64; 4]) -> bool {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cut = a[3] + b[3];
    norm2(d) < cut * cut
}
