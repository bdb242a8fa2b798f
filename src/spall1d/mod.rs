//! The paper's 1D discrete-element model of spall fracture (§2, eqs 1–13, Table 1).
//!
//! A bar of length L0 is a chain of N overlapping segments. The leftmost segment is driven by a
//! prescribed linear velocity ramp (to 3 mm/ms within 0.355 ms by default) and then released;
//! the tension waves that follow break bonds, and the bar flies apart in fragments.

mod chain;
mod params;
mod tridiagonal;

pub use chain::{Chain, Crack, Fragment, VelocityProgram};
pub use params::{AfterRamp, BondLaw, ChainConstants, Spall1dParams};

use crate::Result;

/// The state of the whole chain sampled at regular times, one row per segment and sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Sample time, ms.
    pub t_ms: Vec<f64>,
    /// Segment index, 0-based from the loaded end.
    pub segment: Vec<u32>,
    /// Segment centre, mm (the undeformed bar spans 0..L0).
    pub x_mm: Vec<f64>,
    /// Segment velocity, mm/ms.
    pub v_mm_per_ms: Vec<f64>,
    /// Segment strain, tension positive (see [`Chain::segment_strain`]).
    pub strain: Vec<f64>,
}

impl Series {
    fn record(&mut self, chain: &Chain) {
        let t = chain.t_ms();
        for i in 0..chain.len() {
            self.t_ms.push(t);
            self.segment.push(i as u32);
            self.x_mm.push(chain.x()[i]);
            self.v_mm_per_ms.push(chain.v()[i]);
            self.strain.push(chain.segment_strain(i));
        }
    }

    /// Number of samples (time levels).
    pub fn samples(&self, segments: usize) -> usize {
        self.t_ms.len() / segments.max(1)
    }
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Spall1dResult {
    /// The derived constants.
    pub constants: ChainConstants,
    /// Steps taken.
    pub steps: u64,
    /// End time, ms.
    pub t_end_ms: f64,
    /// Fragments at the end time, from the loaded end.
    pub fragments: Vec<Fragment>,
    /// Bonds broken, in time order.
    pub cracks: Vec<Crack>,
    /// Total momentum at the end, g·mm/ms.
    pub momentum_end: f64,
    /// Kinetic plus elastic energy at the end, mJ.
    pub energy_end_mj: f64,
    /// The sampled series, when asked for.
    pub series: Option<Series>,
}

impl Spall1dResult {
    /// Number of fragments with at least 5 % of the segments (at least one segment): the
    /// "large" pieces, as opposed to single-segment debris.
    pub fn large_fragments(&self) -> usize {
        let total: usize = self.fragments.iter().map(|f| f.segments).sum();
        let min = total.div_ceil(20).max(1);
        self.fragments.iter().filter(|f| f.segments >= min).count()
    }
}

/// Runs the model. With `every_ms` the chain's state is sampled at t = 0 and then every
/// `every_ms` (rounded to a whole number of steps, at least one).
pub fn simulate(params: &Spall1dParams, every_ms: Option<f64>) -> Result<Spall1dResult> {
    let c = params.validate()?;
    if let Some(every) = every_ms
        && !(every.is_finite() && every > 0.0)
    {
        return Err(crate::Error::invalid("every-ms", format!("{every} ms"), "a finite number > 0"));
    }
    let mut chain = Chain::from_params(params, c);
    let steps = params.steps();
    let stride = every_ms.map(|e| ((e / params.dt_ms).round() as u64).max(1));
    let mut series = stride.map(|_| Series::default());
    if let Some(s) = series.as_mut() {
        s.record(&chain);
    }
    for k in 1..=steps {
        chain.step();
        if let (Some(s), Some(stride)) = (series.as_mut(), stride)
            && k % stride == 0
        {
            s.record(&chain);
        }
    }
    Ok(Spall1dResult {
        constants: c,
        steps,
        t_end_ms: chain.t_ms(),
        fragments: chain.fragments(),
        cracks: chain.cracks().to_vec(),
        momentum_end: chain.momentum(),
        energy_end_mj: chain.energy(),
        series,
    })
}

#[cfg(test)]
mod tests;
