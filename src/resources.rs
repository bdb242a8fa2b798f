//! What the machine can hold and run: runs that would not fit in memory are refused up front,
//! with the estimate, instead of dying halfway through; a build that uses instructions the
//! processor lacks says so at start.

use crate::{Error, Result};

/// Memory the stages that follow a pack (cure, load) need per particle, bytes: the engine's
/// arrays, about ten neighbour-list pairs with their springs and force slots, the stored state,
/// the Parquet buffers and, for a spall, its 21 frames. Measured peak resident memory per
/// particle on the 5,624-sphere cylinder, with the process's 8 MB included: cure 3.1 kB,
/// compression 4.8 kB, spall 6.1 kB; rounded up, so that a pack that fits is one that can be
/// cured and loaded.
pub const ENGINE_BYTES_PER_PARTICLE: f64 = 8192.0;

/// Memory a drawn aggregate needs per particle while it is drawn, analysed and written, bytes
/// (measured peak: 89 B per particle for 1,065,254 spheres, the process included; rounded up).
pub const AGGREGATE_BYTES_PER_PARTICLE: f64 = 128.0;

/// The memory this machine has available now (`MemAvailable` of /proc/meminfo), bytes; `None`
/// where that is unknown.
pub fn available_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

fn human(bytes: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = bytes;
    let mut k = 0;
    while v >= 1000.0 && k + 1 < units.len() {
        v /= 1000.0;
        k += 1;
    }
    format!("{v:.3} {}", units[k])
}

/// Refuses `count` particles (named `field` in the error) if their ids would not fit in 32
/// bits, or if `count × bytes_per` is more than 80 % of the available memory.
pub fn check_fits(field: &str, count: f64, bytes_per: f64) -> Result<()> {
    if !count.is_finite() || count > u32::MAX as f64 {
        return Err(Error::invalid(
            field,
            format!("about {count:.3e} particles"),
            "at most 4.29e9 particles (particle ids are 32-bit)",
        ));
    }
    let need = count * bytes_per;
    if let Some(avail) = available_bytes()
        && need > 0.8 * avail
    {
        return Err(Error::invalid(
            field,
            format!("about {count:.3e} particles, needing about {} of memory", human(need)),
            format!("a set that fits in the {} this machine has available", human(avail)),
        ));
    }
    Ok(())
}

/// The longest run accepted, s: one year. A run estimated to take longer could never finish
/// on one machine and is refused up front.
pub const LONGEST_RUN_S: f64 = 365.25 * 86_400.0;

/// The engine's fastest measured cost of one particle (or segment) step, s: a lower bound, so
/// that a run refused as too long is too long on any machine this code runs on (measured:
/// 5e-8 s per segment step of the 1D chain, 1.5e-7 s per particle step of a cured specimen on
/// this project's machine).
pub const FASTEST_S_PER_UNIT_STEP: f64 = 1e-8;

/// Refuses a run of `steps` steps of `units` particles (or segments) that would take more than
/// [`LONGEST_RUN_S`] even at [`FASTEST_S_PER_UNIT_STEP`]; `field` and `value` name what asked
/// for it.
pub fn check_duration(field: &str, value: &str, steps: f64, units: f64) -> Result<()> {
    let s = steps * units.max(1.0) * FASTEST_S_PER_UNIT_STEP;
    if steps.is_finite() && steps < 1e15 && s <= LONGEST_RUN_S {
        return Ok(());
    }
    let years = s / (365.25 * 86_400.0);
    Err(Error::invalid(
        field,
        value,
        format!(
            "a run that can finish: this one is {steps:.3e} steps of {units} particles, at least {years:.3e} years at {FASTEST_S_PER_UNIT_STEP:e} s a particle step (the limit is one year)"
        ),
    ))
}

/// Why this build cannot run on this processor, if it cannot: x86-64 builds use AVX
/// (`.cargo/config.toml`), and a processor without it would stop at the first AVX instruction
/// with no word of why. `None` where the processor has what the build uses.
pub fn unsupported_processor() -> Option<&'static str> {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    return avx_missing(std::arch::is_x86_feature_detected!("avx"));
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
    None
}

/// The message of [`unsupported_processor`] for a build with AVX, given whether the processor
/// has it.
#[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx")), allow(dead_code))]
fn avx_missing(has_avx: bool) -> Option<&'static str> {
    (!has_avx).then_some(
        "processor = without AVX: expected one with AVX, which this build of vspec uses (every \
         x86-64 processor since 2011-2013); build the baseline x86-64 build, the same numbers bit \
         for bit, with `RUSTFLAGS= cargo build --release`",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_that_could_never_finish_are_refused_with_the_estimate() {
        assert!(check_duration("t-end-ms", "7 ms", 28_000.0, 200.0).is_ok());
        let e = check_duration("t-end-ms", "1e30 ms", 4e33, 200.0).unwrap_err().to_string();
        assert!(
            e.starts_with("t-end-ms = 1e30 ms: expected a run that can finish: this one is 4.000e33 steps"),
            "{e}"
        );
        // 3.2e17 particle steps at 1e-8 s is 3.2e9 s, about 101 years.
        assert!(check_duration("x", "y", 1.6e12, 2e5).unwrap_err().to_string().contains("1.014e2 years"));
        assert!(check_duration("x", "y", f64::INFINITY, 1.0).is_err());
    }

    #[test]
    fn huge_sets_are_refused_with_the_estimate_and_small_ones_pass() {
        assert!(check_fits("fill", 1e4, ENGINE_BYTES_PER_PARTICLE).is_ok());
        let e = check_fits("fill", 1e10, 8.0).unwrap_err().to_string();
        assert!(e.contains("1.000e10 particles") && e.contains("32-bit"), "{e}");
        if available_bytes().is_some() {
            let e = check_fits("fill", 1e9, ENGINE_BYTES_PER_PARTICLE).unwrap_err().to_string();
            assert!(e.contains("8.192 TB of memory") && e.contains("available"), "{e}");
        }
        assert!(check_fits("fill", f64::NAN, 1.0).is_err());
    }

    #[test]
    fn a_processor_without_avx_is_told_how_to_build_for_it() {
        assert_eq!(avx_missing(true), None);
        let message = avx_missing(false).expect("a message");
        assert!(message.starts_with("processor = without AVX: expected "), "{message}");
        assert!(message.contains("RUSTFLAGS= cargo build --release"), "{message}");
        // This build on this processor (CI's has AVX).
        assert_eq!(unsupported_processor(), None);
    }
}
