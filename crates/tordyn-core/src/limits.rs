//! Bounds on the work and memory of one analysis, checked before it starts.
//!
//! Every analysis estimates its size from the model and the request (finite elements, exact
//! pieces of the hybrid model, frequency points, time steps, output rows) and refuses, with the
//! numbers, what would exceed these limits, instead of hanging, exhausting memory or overflowing
//! an index. The limits are generous for drive-train work (the lab rig needs a few hundred
//! elements and 10^5 steps) and each can be raised where the caller exposes an option.

use std::fmt;

/// Largest number of finite elements (all shaft segments together) in the FEM mesh: 2 x 10^6.
/// Each element costs a few hundred bytes through the tridiagonal matrices, the mode shapes and
/// their output, so this bounds a modal analysis to about a gigabyte.
pub const MAX_MESH_ELEMENTS: usize = 2_000_000;

/// Largest number of nodes of the hybrid model cut into exact pieces for a frequency band
/// (see [`crate::assembly::hybrid::HybridModel::resolving`]): 10^5. A piece spans at most a
/// quarter wave at the band's top, so this admits bands up to ~10^4 times the first
/// clamped-clamped frequency of the longest segment.
pub const MAX_HYBRID_NODES: usize = 100_000;

/// Largest number of frequency points of one FRF evaluation (frequencies x damper values):
/// 10^8 tridiagonal solves, minutes on two cores.
pub const MAX_FRF_POINTS: usize = 100_000_000;

/// Largest number of (frequency, d) values written to a surface file: 10^7 (a ~400 MB CSV).
pub const MAX_SURFACE_OUTPUT_POINTS: usize = 10_000_000;

/// Largest number of time steps of one simulation: 5 x 10^7 (about a minute per run).
pub const MAX_TIME_STEPS: u64 = 50_000_000;

/// Largest number of samples kept in a time history written to a file: 2 x 10^6 per run.
pub const MAX_OUTPUT_SAMPLES: u64 = 2_000_000;

/// Largest work of one command's time integration: time steps x structural degrees of freedom,
/// summed over its runs: 3 x 10^8. A step costs up to ~0.6 us per degree of freedom (the lab
/// rig's 14 take 2 us a step, its modal model for a 54 kHz load 94 and 60 us), so this is a
/// few minutes; beyond, such a model runs for hours and writes gigabytes.
pub const MAX_STEP_DOFS: f64 = 3e8;

/// The size of a command's time runs, checked before the first one starts: the steps of one
/// run ([`MAX_TIME_STEPS`]), of all of them, their work ([`MAX_STEP_DOFS`]) and the samples
/// written to one file ([`MAX_OUTPUT_SAMPLES`]). `remedy` says what the command can change.
pub fn check_time_runs(
    runs: usize,
    steps_per_run: f64,
    dofs: usize,
    samples_written: f64,
    remedy: &str,
) -> Result<(), LimitExceeded> {
    let total = steps_per_run * runs as f64;
    check(
        "the time steps of one run",
        steps_per_run,
        MAX_TIME_STEPS as f64,
        remedy,
    )?;
    check(
        &format!("the time steps of all {runs} runs"),
        total,
        MAX_TIME_STEPS as f64,
        remedy,
    )?;
    check(
        &format!(
            "the work of {runs} runs of {} steps x {dofs} degrees of freedom",
            readable(steps_per_run)
        ),
        total * dofs as f64,
        MAX_STEP_DOFS,
        remedy,
    )?;
    check(
        "the samples written (recorded time steps of all runs)",
        samples_written,
        MAX_OUTPUT_SAMPLES as f64,
        remedy,
    )
}

/// Largest number of states of an exported (dense) state space: 2000. A is then 32 MB (4 x
/// 10^6 numbers), its JSON ~80 MB, and the FEM export's assembly a few hundred MB; beyond, the
/// dense matrices grow as n^2 (3390 states: 1.1 GB, 20,000: aborts).
pub const MAX_STATE_SPACE_STATES: usize = 2000;

/// Longest name (of a model's station, element, damper, load, sensor...; of a control file's
/// strategy, scenario or sensor), in characters: 64. Names end up in file names, table
/// columns, figure labels and messages; a longer one is refused where it is written.
pub const MAX_NAME_CHARS: usize = 64;

/// A request beyond one of the limits: what, how much it needs, the limit, and how to raise it
/// or shrink the request.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitExceeded {
    /// What is counted (e.g. "finite elements").
    pub what: String,
    /// The estimated need.
    pub needed: f64,
    /// The limit.
    pub limit: f64,
    /// What the user can change.
    pub remedy: String,
}

impl fmt::Display for LimitExceeded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} would be {}, above the limit of {}; {}",
            self.what,
            readable(self.needed),
            readable(self.limit),
            self.remedy
        )
    }
}

impl std::error::Error for LimitExceeded {}

/// Check `needed <= limit` (a NaN need fails).
pub fn check(
    what: &str,
    needed: f64,
    limit: f64,
    remedy: impl Into<String>,
) -> Result<(), LimitExceeded> {
    if needed <= limit {
        Ok(())
    } else {
        Err(LimitExceeded {
            what: what.to_string(),
            needed,
            limit,
            remedy: remedy.into(),
        })
    }
}

/// A number for a message: up to 6 significant digits, scientific beyond 1e6 or below 1e-4, never
/// the 309 digits of `{}` on 1e308, and no `0.30000000000000004`.
pub fn readable(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".to_string();
    }
    let a = x.abs();
    if !(1e-4..1e6).contains(&a) {
        let s = format!("{x:.5e}");
        // 1.50000e8 -> 1.5e8
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        return format!("{mantissa}e{exponent}");
    }
    let digits = (5 - a.log10().floor() as i32).clamp(0, 10) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readable_numbers_are_short_and_exact_enough() {
        assert_eq!(readable(1e308), "1e308");
        assert_eq!(readable(0.1 + 0.2), "0.3");
        assert_eq!(readable(1.5), "1.5");
        assert_eq!(readable(-1e-300), "-1e-300");
        assert_eq!(readable(5e-324), "4.94066e-324");
        assert_eq!(readable(123456.0), "123456");
        assert_eq!(readable(2_000_000.0), "2e6");
        assert_eq!(readable(0.000123456789), "0.000123457");
        assert_eq!(readable(f64::NAN), "NaN");
    }

    #[test]
    fn a_need_above_the_limit_or_nan_is_refused_with_the_numbers() {
        assert!(check("steps", 10.0, 10.0, "").is_ok());
        let e = check("time steps", 1.3e8, 5e7, "shorten --duration").unwrap_err();
        assert_eq!(
            e.to_string(),
            "time steps would be 1.3e8, above the limit of 5e7; shorten --duration"
        );
        assert!(check("x", f64::NAN, 1.0, "").is_err());
    }
}
