//! The DEM world: particles, walls, a contact law, and velocity-Verlet stepping, in parallel
//! and bit-for-bit deterministic for any thread count (docs/ARCHITECTURE.md, "Determinism", §5).
//!
//! Each step: (1) half kick and drift of every particle; (2) if some particle moved more than
//! half the skin since the last build, rebuild the neighbour list, carrying tangential history
//! and κ over; (3) every listed pair computes its force once, summed straight into the two
//! particles' sums (on several threads, one segment of rows a thread, `segments.rs`), or, where
//! a side is deferred (listed by a row of an earlier segment), into its own slot, which (4)
//! each deferred particle then gathers (+ as row owner, − as partner) in the same fixed order; (5) the
//! particles in the wall list add their wall contacts; (6) the second half kick. Wall forces
//! are summed over fixed chunks of particles, then over chunks in order. No atomics, no
//! thread-dependent reductions. [`World::run`] takes (6) of one step and (1) of the next in one
//! pass, with the same bits as single steps. On one thread, (3), (5) and (6) run chunk by
//! chunk, each chunk's walls and kick right after its pair rows.

use rayon::prelude::*;

use super::contact::{RowSorter, Slot};
use super::law::{ContactGeom, NormalLaw, Tangential, VolumeLaw};
use super::neighbours::NeighbourList;
use super::vec3::{Vec3, dot, norm2, sub};
use super::walls::{Face, Wall};
use crate::{Error, Result};

mod bonds;
mod contacts;
mod driven;
mod rebuild;
mod row_pass;
mod segments;
mod snapshots;
mod step;
mod wall_pass;

pub use snapshots::Snapshot;

use contacts::touching_contacts;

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
    /// Snapshots for ParaView, if recording ([`World::record_every`]).
    #[serde(skip)]
    recorder: Option<snapshots::Recorder>,
    /// The listed pairs' bond terms, kept between steps (`bonds`).
    #[serde(skip)]
    bonds: bonds::BondTerms,
    /// Particles from which the pair passes prefetch their partners' positions (see
    /// `row_pass::prefetch_ahead`); a field so that tests can compare both ways.
    #[serde(skip, default = "row_pass::prefetch_from")]
    prefetch_from: usize,
    /// The parallel pass's segments of the current list (`segments`).
    #[serde(skip)]
    segments: segments::Segments,
    /// The pair passes' row sorters, one a segment (the serial pass uses the first), kept
    /// between steps so that their buffers are not grown anew at every step.
    #[serde(skip)]
    sorters: Vec<RowSorter>,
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
        let track_history = tang.kt_n_per_mm > 0.0 || tang.kt_ratio > 0.0;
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
            recorder: None,
            bonds: Default::default(),
            prefetch_from: row_pass::prefetch_from(),
            segments: Default::default(),
            sorters: Vec::new(),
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
        self.check_spring("wall kt", &t)?;
        self.wall_tang = t;
        Ok(())
    }

    /// Sets the tangential law of particle pairs (curing rearranges the packing without
    /// friction before the bonds form). Tangential history is kept only if the world was made
    /// with a spring. Refuses a spring stiffer than the time step allows.
    pub fn set_tangential(&mut self, t: Tangential) -> Result<()> {
        self.check_spring("kt", &t)?;
        self.tang = t;
        self.bonds.invalidate();
        Ok(())
    }

    /// Refuses (naming `field`) a tangential spring `t` stiffer than the time step allows.
    fn check_spring(&self, field: &str, t: &Tangential) -> Result<()> {
        let dt_max = stable_dt(&self.law, t, self.xr.iter().zip(&self.mass).map(|(p, m)| (p[3], m[0])));
        if self.params.dt_ms > dt_max {
            return Err(Error::invalid(
                field,
                format!("{} N/mm + {} k_b", t.kt_n_per_mm, t.kt_ratio),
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
        self.bonds.invalidate();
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
    let worst = particles
        .map(|(r, m)| m / law.max_stiffness(r).max(tang.kt(law.bond_stiffness(r, r))))
        .fold(f64::INFINITY, f64::min);
    DT_SAFETY * worst.sqrt()
}

/// The time step of the volume law `law` and `tang` for diameters `d` and masses `m` (the
/// cure's `CureParams::dt_ms` and the pour's): the stable step, capped at 0.25 over the largest
/// damping rate c/m_eff of a contact between equal spheres.
pub fn material_dt(law: &VolumeLaw, tang: &Tangential, d: &[f64], m: &[f64]) -> f64 {
    let stable = stable_dt(law, tang, d.iter().zip(m).map(|(&d, &m)| (d / 2.0, m)));
    let rate = d
        .iter()
        .zip(m)
        .map(|(&d, &m)| {
            let omega = (2.0 * law.bond_stiffness(d / 2.0, d / 2.0) / m).sqrt();
            law.gamma_n_per_ms + tang.gamma_t_per_ms + 2.0 * (law.zeta_n + tang.zeta_t) * omega
        })
        .fold(0.0, f64::max);
    stable.min(0.25 / rate.max(1e-300))
}

/// Whether two particles (centre and radius) overlap.
#[inline(always)]
fn touches(a: &[f64; 4], b: &[f64; 4]) -> bool {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cut = a[3] + b[3];
    norm2(d) < cut * cut
}
