//! The one default band of every command with a frequency band or grid (`frf --f`,
//! `optimize --band`, `optimize --per-frequency --f`, `sweep --f`, the study): from the model's
//! modes, [`tordyn_core::modal::band::band_of_interest`], on a step chosen per use. The rule is
//! described for users in docs/tutorial.md ("Frequency band").

use tordyn_core::modal::band::{band_of_interest, BandError, BandOfInterest};
use tordyn_core::Model;

use super::grid::Range;
use super::values::MAX_FREQUENCY_HZ;
use crate::InputError;

/// What a default frequency grid is for: the step follows the cost of one point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridUse {
    /// A nonlinear steady state per point (`sweep`, `optimize --per-frequency`, the study's
    /// sweep and FRF surface): the band's step, at most [`MAX_SWEEP_POINTS`] points.
    Sweep,
    /// A linear solve per point (`frf`): a fifth of the band's step (the resonance peaks of
    /// lightly damped modes are sharp), at most [`MAX_FRF_POINTS`] points.
    Frf,
}

/// Most load frequencies of a default sweep: the step is widened beyond.
pub const MAX_SWEEP_POINTS: f64 = 600.0;
/// Most frequencies of a default FRF grid: 0.1 Hz up to a band of 300 Hz.
pub const MAX_FRF_POINTS: f64 = 3000.0;

/// The model's band of interest, errors as every command reports them (`command` names the
/// command in the message).
pub fn of_model(model: &Model, command: &str) -> anyhow::Result<BandOfInterest> {
    band_of_interest(model).map_err(|e| match e {
        BandError::Modal(e) => super::modal_error(e),
        // The study reports the band's modes: it cannot run without them.
        e if command == "study" => InputError(format!("{command}: {e}")).into(),
        e => InputError(format!(
            "{command}: {e} (the default band is built on the model's modes); give the band: {}",
            if command == "optimize" {
                "--band A:B"
            } else {
                "--f A:B:STEP"
            }
        ))
        .into(),
    })
}

/// The highest frequency the time-domain runs of a command resolve by default, Hz: the model's
/// band top ([`tordyn_core::modal::band::time_domain_top_hz`]), capped as [`default_band_hz`].
pub fn time_domain_top_hz(model: &Model, command: &str) -> anyhow::Result<f64> {
    match band_of_interest(model) {
        Ok(band) => Ok(default_band_hz(&band)[1]),
        Err(BandError::Modal(e)) => Err(super::modal_error(e)),
        Err(e) => Err(InputError(format!(
            "{command}: {e} (the time step and the modal model follow the model's band)"
        ))
        .into()),
    }
}

/// The band a command uses by default, Hz: the band of interest, capped at the highest
/// frequency any command admits.
pub fn default_band_hz(band: &BandOfInterest) -> [f64; 2] {
    let [f0, f1] = band.band_hz;
    [f0, f1.min(MAX_FREQUENCY_HZ)]
}

/// The step of a default grid over `band_hz` for `use_`, Hz: the base step (from the band's
/// `step_hz`), widened by a whole factor when the band would have more points than the use
/// admits.
pub fn default_step_hz(band_hz: [f64; 2], step_hz: f64, use_: GridUse) -> f64 {
    let (base, max_points) = match use_ {
        GridUse::Sweep => (step_hz, MAX_SWEEP_POINTS),
        GridUse::Frf => (step_hz / 5.0, MAX_FRF_POINTS),
    };
    let widen = ((band_hz[1] - band_hz[0]) / (max_points * base) - 1e-9)
        .ceil()
        .max(1.0);
    base * widen
}

/// The default grid `A:B:STEP` of a command: the default band on the step of its use. The
/// base steps divide the band (its ends are on the band's grid); a widened step may not, and
/// then the grid ends at the first point at or above the band's end, so it still covers it.
pub fn default_grid(band: &BandOfInterest, use_: GridUse) -> Range {
    let [f0, f1] = default_band_hz(band);
    let step = default_step_hz([f0, f1], band.step_hz, use_);
    let intervals = ((f1 - f0) / step - 1e-9).ceil();
    Range {
        start: f0,
        end: f0 + step * intervals,
        step,
        // The band's ends are on its grid, round steps of one significant digit: the decimals
        // of the finer (FRF) step print every point exactly.
        decimals: Some((-(band.step_hz / 5.0).log10().floor()).max(0.0) as usize),
    }
}

/// `--f`/`--band` as given, else the model's default grid.
pub fn grid_or_default(
    given: Option<Range>,
    model: &Model,
    command: &str,
    use_: GridUse,
) -> anyhow::Result<Range> {
    match given {
        Some(r) => Ok(r),
        None => Ok(default_grid(&of_model(model, command)?, use_)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_stay_on_the_base_grid_and_bound_the_points() {
        // The lab rig's band: the study's 0.5 Hz sweep and a 0.1 Hz FRF.
        assert_eq!(default_step_hz([0.5, 150.5], 0.5, GridUse::Sweep), 0.5);
        assert_eq!(default_step_hz([0.5, 150.5], 0.5, GridUse::Frf), 0.1);
        // The three-disk train's 291 Hz band keeps both base steps.
        assert_eq!(default_step_hz([0.5, 291.0], 0.5, GridUse::Sweep), 0.5);
        assert_eq!(default_step_hz([0.5, 291.0], 0.5, GridUse::Frf), 0.1);
        // Exactly the most points: not widened.
        assert_eq!(default_step_hz([0.5, 300.0], 0.5, GridUse::Sweep), 0.5);
        // A wide band: widened by whole factors, never more points than admitted.
        for (top, use_, base, max) in [
            (2000.5, GridUse::Sweep, 0.5, MAX_SWEEP_POINTS),
            (2000.5, GridUse::Frf, 0.1, MAX_FRF_POINTS),
            (400.0, GridUse::Sweep, 0.5, MAX_SWEEP_POINTS),
        ] {
            let step = default_step_hz([0.5, top], 0.5, use_);
            let k = step / base;
            assert!(k > 1.5 && (k - k.round()).abs() < 1e-9, "{step}");
            assert!((top - 0.5) / step <= max, "{step}");
        }
    }

    fn band(top_hz: f64) -> BandOfInterest {
        BandOfInterest {
            modes: Vec::new(),
            top_mode_hz: top_hz * 0.75,
            damper_acts: true,
            band_hz: [0.5, top_hz],
            step_hz: 0.5,
        }
    }

    #[test]
    fn a_default_grid_covers_the_band_to_its_end() {
        // Base steps end on the band's end exactly.
        let g = default_grid(&band(291.0), GridUse::Frf);
        assert_eq!((g.start, g.step, g.len()), (0.5, 0.1, 2906));
        assert_eq!(*g.values().last().unwrap(), 291.0);
        // 0.5 to 400 Hz in 1 Hz steps: 399.5 is not on the grid; it ends at 400.5.
        let g = default_grid(&band(400.0), GridUse::Sweep);
        assert_eq!(g.step, 1.0);
        assert_eq!(*g.values().last().unwrap(), 400.5);
    }
}
