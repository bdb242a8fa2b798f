//! The chain of overlapping segments (paper §2, eqs 9–13) and its Störmer–Verlet integrator with
//! implicit (trapezoidal) damping: one tridiagonal solve per step.
//!
//! State: segment centres `x` (mm, the undeformed left end at 0) and velocities `v` (mm/ms).
//! Bond `b` couples segments `b` and `b+1`; its overlap is `o = x[b] + a − x[b+1]` (λ0·a at rest).
//! An intact bond pushes with `k(o − λ0 a)` (compression positive, so it pulls in tension, eq 9);
//! a broken contact pushes with `k·max(o, 0)`. The dashpot δ acts on intact bonds and on broken
//! contacts while they overlap.

use super::params::{AfterRamp, BondLaw, ChainConstants, Spall1dParams};
use super::tridiagonal;

/// A prescribed velocity history of an end segment: a linear ramp from 0 at t = 0 to
/// `v_mm_per_ms` at `ramp_ms`, then released or held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityProgram {
    /// Final velocity, mm/ms.
    pub v_mm_per_ms: f64,
    /// Ramp duration, ms; 0 is a step at t = 0.
    pub ramp_ms: f64,
    /// What happens after the ramp.
    pub after: AfterRamp,
}

impl VelocityProgram {
    /// The prescribed velocity at time `t_ms`, or `None` once the segment is free.
    pub fn at(&self, t_ms: f64) -> Option<f64> {
        self.within_ramp(t_ms).then(|| self.ramp_velocity(t_ms)).or(match self.after {
            AfterRamp::Release => None,
            AfterRamp::Hold => Some(self.v_mm_per_ms),
        })
    }

    /// The velocity prescribed at the end `t1_ms` of the step that starts at `t0_ms`, or `None`
    /// when the segment moves freely through that step.
    ///
    /// Eqs 10–11 advance the state from t⁰ to t¹. The segment is driven through every step that
    /// starts within the ramp (t⁰ ≤ T): the step that starts at T ends at V, and the first free
    /// step is the one from T + Δt (docs/SPALL1D.md, "The release step"). A ramp of 0 with
    /// release is a kick: the velocity is prescribed at t = 0 only.
    pub fn during(&self, t0_ms: f64, t1_ms: f64) -> Option<f64> {
        let kick = self.ramp_ms == 0.0 && self.after == AfterRamp::Release;
        if self.within_ramp(t0_ms) && !kick { Some(self.ramp_velocity(t1_ms)) } else { self.at(t1_ms) }
    }

    /// Whether `t_ms` lies within the ramp; a relative tolerance keeps the step that starts at
    /// T inside despite the rounding of n·Δt.
    fn within_ramp(&self, t_ms: f64) -> bool {
        t_ms <= self.ramp_ms * (1.0 + 1e-12)
    }

    /// The ramp's velocity at `t_ms`, held at V after it.
    fn ramp_velocity(&self, t_ms: f64) -> f64 {
        if self.ramp_ms > 0.0 { self.v_mm_per_ms * (t_ms / self.ramp_ms).min(1.0) } else { self.v_mm_per_ms }
    }
}

/// A bond that broke: where and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crack {
    /// Bond index, 0-based from the loaded (left) end: bond `b` joins segments `b` and `b+1`.
    pub bond: usize,
    /// Material position of the bond in the undeformed bar, mm from the loaded end.
    pub x_mm: f64,
    /// Time of breaking, ms.
    pub t_ms: f64,
}

/// A piece of the bar held together by intact bonds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fragment {
    /// Index of its first segment (from the loaded end).
    pub first: usize,
    /// Number of segments.
    pub segments: usize,
    /// Velocity of its centre of mass, mm/ms.
    pub velocity_mm_per_ms: f64,
}

/// The chain and its integrator.
#[derive(Debug, Clone)]
pub struct Chain {
    c: ChainConstants,
    delta: f64,
    dt: f64,
    law: BondLaw,
    left: Option<VelocityProgram>,
    right: Option<VelocityProgram>,
    step: u64,
    x: Vec<f64>,
    v: Vec<f64>,
    /// Total force (elastic + damping) at the current state, N.
    f: Vec<f64>,
    intact: Vec<bool>,
    cracks: Vec<Crack>,
    // Work space of the step, kept to avoid allocations.
    f_el: Vec<f64>,
    damp: Vec<f64>,
    lower: Vec<f64>,
    diag: Vec<f64>,
    upper: Vec<f64>,
    scratch: Vec<f64>,
}

impl Chain {
    /// The chain of `params` at rest, loaded at its left end by the ramp of `params`.
    /// `c` must come from `params.validate()`.
    pub fn from_params(params: &Spall1dParams, c: ChainConstants) -> Self {
        let left = VelocityProgram {
            v_mm_per_ms: params.v_mm_per_ms,
            ramp_ms: params.ramp_ms,
            after: params.after_ramp,
        };
        Self::new(c, params.n, params.delta_g_per_ms, params.dt_ms, params.bond_law, Some(left), None)
    }

    /// A chain of `n` segments at rest with the constants `c`, dashpot `delta` (g/ms), step
    /// `dt` (ms), bond law `law` and optional velocity programs for its end segments.
    /// Valid inputs are the caller's duty; [`Spall1dParams::validate`] checks them.
    pub fn new(
        c: ChainConstants,
        n: usize,
        delta: f64,
        dt: f64,
        law: BondLaw,
        left: Option<VelocityProgram>,
        right: Option<VelocityProgram>,
    ) -> Self {
        let x = (0..n).map(|i| c.a_mm / 2.0 + i as f64 * c.s0_mm).collect();
        let mut chain = Self {
            c,
            delta,
            dt,
            law,
            left,
            right,
            step: 0,
            x,
            v: vec![0.0; n],
            f: vec![0.0; n],
            intact: vec![true; n - 1],
            cracks: Vec::new(),
            f_el: vec![0.0; n],
            damp: vec![0.0; n - 1],
            lower: vec![0.0; n],
            diag: vec![0.0; n],
            upper: vec![0.0; n],
            scratch: vec![0.0; n],
        };
        let (l, r) = chain.prescribed(0.0);
        if let Some(v) = l {
            chain.v[0] = v;
        }
        if let Some(v) = r {
            chain.v[n - 1] = v;
        }
        chain.refresh_forces();
        chain
    }

    /// Replaces the velocities (mm/ms), e.g. to apply a kick, and recomputes the forces.
    pub fn set_velocities(&mut self, v: &[f64]) {
        self.v.copy_from_slice(v);
        self.refresh_forces();
    }

    /// The derived constants.
    pub fn constants(&self) -> &ChainConstants {
        &self.c
    }
    /// Number of segments.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Always false: a chain has at least two segments.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Current time, ms.
    pub fn t_ms(&self) -> f64 {
        self.step as f64 * self.dt
    }
    /// Steps taken.
    pub fn steps_done(&self) -> u64 {
        self.step
    }
    /// Segment centres, mm.
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Segment velocities, mm/ms.
    pub fn v(&self) -> &[f64] {
        &self.v
    }
    /// Which bonds are intact.
    pub fn intact(&self) -> &[bool] {
        &self.intact
    }
    /// Bonds broken so far, in time order.
    pub fn cracks(&self) -> &[Crack] {
        &self.cracks
    }

    /// Total momentum Σ m v, g·mm/ms (= N·ms).
    pub fn momentum(&self) -> f64 {
        self.c.m_s_g * self.v.iter().sum::<f64>()
    }

    /// Kinetic plus elastic energy, mJ (N·mm).
    pub fn energy(&self) -> f64 {
        let kinetic: f64 = self.v.iter().map(|v| 0.5 * self.c.m_s_g * v * v).sum();
        let k = self.c.k_n_per_mm;
        let rest = self.c.lambda0 * self.c.a_mm;
        let elastic: f64 = (0..self.intact.len())
            .map(|b| {
                let o = self.overlap(b);
                let stretch = if self.intact[b] { o - rest } else { o.max(0.0) };
                0.5 * k * stretch * stretch
            })
            .sum();
        kinetic + elastic
    }

    /// Overlap of bond `b`, mm.
    fn overlap(&self, b: usize) -> f64 {
        self.x[b] + self.c.a_mm - self.x[b + 1]
    }

    /// Elastic force of bond `b` at overlap `o`, N, compression positive.
    fn bond_force(&self, b: usize, o: f64) -> f64 {
        if self.intact[b] {
            self.c.k_n_per_mm * (o - self.c.lambda0 * self.c.a_mm)
        } else {
            self.c.k_n_per_mm * o.max(0.0)
        }
    }

    /// Tension carried by bond `b` (elastic plus dashpot), N; negative in compression.
    pub fn bond_tension_n(&self, b: usize) -> f64 {
        let o = self.overlap(b);
        let dashpot = if self.intact[b] || o > 0.0 { self.delta } else { 0.0 };
        -self.bond_force(b, o) + dashpot * (self.v[b + 1] - self.v[b])
    }

    /// Axial strain of bond `b` (tension positive): its elastic force over E·A. `None` for a
    /// broken contact that is open.
    pub fn bond_strain(&self, b: usize) -> Option<f64> {
        let o = self.overlap(b);
        if self.intact[b] || o > 0.0 { Some(-self.bond_force(b, o) / self.c.ea_n) } else { None }
    }

    /// Strain of segment `i`: the mean strain of its bonds that carry force (0 if none do).
    pub fn segment_strain(&self, i: usize) -> f64 {
        let lo = i.saturating_sub(1);
        let hi = i.min(self.intact.len() - 1);
        let (mut sum, mut count) = (0.0, 0u32);
        for b in lo..=hi {
            if let Some(e) = self.bond_strain(b) {
                sum += e;
                count += 1;
            }
        }
        if count == 0 { 0.0 } else { sum / f64::from(count) }
    }

    /// The pieces held together by intact bonds, from the loaded end.
    pub fn fragments(&self) -> Vec<Fragment> {
        let mut out = Vec::new();
        let mut first = 0;
        for i in 0..self.len() {
            if i + 1 == self.len() || !self.intact[i] {
                let v = &self.v[first..=i];
                out.push(Fragment {
                    first,
                    segments: v.len(),
                    velocity_mm_per_ms: v.iter().sum::<f64>() / v.len() as f64,
                });
                first = i + 1;
            }
        }
        out
    }

    /// Prescribed velocities of the left and right end at `t_ms`.
    fn prescribed(&self, t_ms: f64) -> (Option<f64>, Option<f64>) {
        (self.left.and_then(|p| p.at(t_ms)), self.right.and_then(|p| p.at(t_ms)))
    }

    /// Velocities of the left and right end prescribed through the step from `t0` to `t1`
    /// (see [`VelocityProgram::during`]).
    fn prescribed_during(&self, t0: f64, t1: f64) -> (Option<f64>, Option<f64>) {
        (self.left.and_then(|p| p.during(t0, t1)), self.right.and_then(|p| p.during(t0, t1)))
    }

    /// Material position of bond `b` in the undeformed bar: the middle of its overlap, mm.
    fn bond_position_mm(&self, b: usize) -> f64 {
        (b + 1) as f64 * self.c.s0_mm + 0.5 * self.c.lambda0 * self.c.a_mm
    }

    /// Updates bond states from the current positions and records new cracks at `t_ms`.
    fn update_bonds(&mut self, t_ms: f64) {
        for b in 0..self.intact.len() {
            let o = self.overlap(b);
            let now_intact = match self.law {
                BondLaw::Unbreakable => true,
                BondLaw::BreakOnce => self.intact[b] && o > 0.0,
                BondLaw::Rebond => o > 0.0,
            };
            if self.intact[b] && !now_intact {
                self.cracks.push(Crack { bond: b, x_mm: self.bond_position_mm(b), t_ms });
            }
            self.intact[b] = now_intact;
        }
    }

    /// Elastic forces into `f_el` and dashpot coefficients into `damp`, from the current state.
    fn elastic_forces(&mut self) {
        self.f_el.fill(0.0);
        for b in 0..self.intact.len() {
            let o = self.overlap(b);
            let f = self.bond_force(b, o);
            self.f_el[b] -= f;
            self.f_el[b + 1] += f;
            self.damp[b] = if self.intact[b] || o > 0.0 { self.delta } else { 0.0 };
        }
    }

    /// `f` = elastic forces + dashpot forces at the current velocities.
    fn total_forces(&mut self) {
        self.f.copy_from_slice(&self.f_el);
        for b in 0..self.damp.len() {
            let fd = self.damp[b] * (self.v[b + 1] - self.v[b]);
            self.f[b] += fd;
            self.f[b + 1] -= fd;
        }
    }

    fn refresh_forces(&mut self) {
        self.elastic_forces();
        self.total_forces();
    }

    /// Advances one step Δt with eqs 10–11: positions from the current forces, then the bond
    /// states, then the velocities from the trapezoidal rule with the damping implicit.
    /// A segment whose velocity is prescribed moves with the trapezoid of its old and new
    /// prescribed velocities (exact for a linear ramp).
    pub fn step(&mut self) {
        let n = self.len();
        let dt = self.dt;
        let m = self.c.m_s_g;
        let t1 = (self.step + 1) as f64 * dt;
        let (pl, pr) = self.prescribed_during(self.step as f64 * dt, t1);
        let driven = |i: usize| match (i, pl, pr) {
            (0, Some(v), _) => Some(v),
            (i, _, Some(v)) if i == n - 1 => Some(v),
            _ => None,
        };
        for i in 0..n {
            self.x[i] += match driven(i) {
                Some(vp) => 0.5 * dt * (self.v[i] + vp),
                None => dt * self.v[i] + 0.5 * dt * dt / m * self.f[i],
            };
        }
        self.update_bonds(t1);
        self.elastic_forces();
        // (M + Δt/2·C) v¹ = M v⁰ + Δt/2 (F⁰ + F_el¹), C = KᵀDK with the new bond states.
        let h = 0.5 * dt;
        for i in 0..n {
            if let Some(vp) = driven(i) {
                self.lower[i] = 0.0;
                self.diag[i] = 1.0;
                self.upper[i] = 0.0;
                self.v[i] = vp;
                continue;
            }
            let cl = if i > 0 { self.damp[i - 1] } else { 0.0 };
            let cr = if i + 1 < n { self.damp[i] } else { 0.0 };
            self.lower[i] = -h * cl;
            self.diag[i] = m + h * (cl + cr);
            self.upper[i] = -h * cr;
            self.v[i] = m * self.v[i] + h * (self.f[i] + self.f_el[i]);
        }
        tridiagonal::solve_in_place(&self.lower, &self.diag, &self.upper, &mut self.v, &mut self.scratch);
        self.total_forces();
        self.step += 1;
    }
}
