//! The one default band of every command with a frequency band or grid (`frf --f`,
//! `optimize --band`, `optimize --per-frequency --f`, `sweep --f`, the study): from the model's
//! modes, [`tordyn_core::modal::band::band_of_interest`], on a step chosen per use. The rule is
//! described for users in docs/tutorial.md ("Frequency band").

use tordyn_core::modal::band::{band_of_interest, BandError, BandOfInterest, BAND_STEP_HZ};
use tordyn_core::Model;

use super::grid::Range;
use super::values::MAX_FREQUENCY_HZ;
use crate::InputError;

/// What a default frequency grid is for: the step follows the cost of one point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridUse {
    /// A nonlinear steady state per point (`sweep`, `optimize --per-frequency`, the study's
    /// sweep and FRF surface): [`BAND_STEP_HZ`], at most [`MAX_SWEEP_POINTS`] points.
    Sweep,
    /// A linear solve per point (`frf`): a fifth of [`BAND_STEP_HZ`] (the resonance peaks of
    /// lightly damped modes are sharp), at most [`MAX_FRF_POINTS`] points.
    Frf,
}

/// Most load frequencies of a default sweep: the step is widened beyond (by whole multiples,
/// so the grid stays on the 0.5 Hz one).
pub const MAX_SWEEP_POINTS: f64 = 600.0;
/// Most frequencies of a default FRF grid.
pub const MAX_FRF_POINTS: f64 = 1500.0;

/// The model's band of interest, errors as every command reports them (`command` names the
/// command in the message).
pub fn of_model(model: &Model, command: &str) -> anyhow::Result<BandOfInterest> {
    band_of_interest(model).map_err(|e| match e {
        BandError::Modal(e) => super::modal_error(e),
        e => InputError(format!("{command}: {e}")).into(),
    })
}

/// The band a command uses by default, Hz: the band of interest, capped at the highest
/// frequency any command admits.
pub fn default_band_hz(band: &BandOfInterest) -> [f64; 2] {
    let [f0, f1] = band.band_hz;
    [f0, f1.min(MAX_FREQUENCY_HZ)]
}

/// The step of a default grid over `band_hz` for `use_`, Hz: the base step, widened by a
/// whole factor when the band would have more points than the use admits.
pub fn default_step_hz(band_hz: [f64; 2], use_: GridUse) -> f64 {
    let (base, max_points) = match use_ {
        GridUse::Sweep => (BAND_STEP_HZ, MAX_SWEEP_POINTS),
        GridUse::Frf => (BAND_STEP_HZ / 5.0, MAX_FRF_POINTS),
    };
    let widen = ((band_hz[1] - band_hz[0]) / (max_points * base))
        .ceil()
        .max(1.0);
    base * widen
}

/// The default grid `A:B:STEP` of a command: the default band on the step of its use.
pub fn default_grid(band: &BandOfInterest, use_: GridUse) -> Range {
    let band_hz = default_band_hz(band);
    Range {
        start: band_hz[0],
        end: band_hz[1],
        step: default_step_hz(band_hz, use_),
        // The band's ends and both base steps have one decimal.
        decimals: Some(1),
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
    fn steps_stay_on_the_half_hertz_grid_and_bound_the_points() {
        // The lab rig's band: the study's 0.5 Hz sweep and a 0.1 Hz FRF.
        assert_eq!(default_step_hz([0.5, 150.5], GridUse::Sweep), 0.5);
        assert_eq!(default_step_hz([0.5, 150.5], GridUse::Frf), 0.1);
        // A 291 Hz band: 0.2 Hz for the FRF (1451 points), 0.5 Hz for the sweep (581).
        assert_eq!(default_step_hz([0.5, 291.0], GridUse::Sweep), 0.5);
        assert_eq!(default_step_hz([0.5, 291.0], GridUse::Frf), 0.2);
        // A wide band: widened by whole factors, never more than the points admitted.
        for (top, use_, max) in [
            (2000.5, GridUse::Sweep, MAX_SWEEP_POINTS),
            (2000.5, GridUse::Frf, MAX_FRF_POINTS),
        ] {
            let step = default_step_hz([0.5, top], use_);
            let base = if use_ == GridUse::Sweep { 0.5 } else { 0.1 };
            let k = step / base;
            assert!((k - k.round()).abs() < 1e-12, "{step}");
            assert!((top - 0.5) / step + 1.0 <= max + 1.0, "{step}");
        }
    }
}
