//! The modes an MR damper can act on, and the frequency band that covers them: the default
//! band of the FRF optimum (eq. 5.1) and of the amplitude characteristics for any model.
//!
//! A viscous ring (eq. 3.2) moves a mode from its free-ring frequency (d = 0) to its
//! locked-ring frequency (d -> infinity); in between it damps it. The root locus of such a mode
//! runs roughly along a half circle between the two poles on the imaginary axis, so the largest
//! damping ratio any current can give it is about `(f_free - f_locked) / (f_free + f_locked)`:
//! a mode that the rings hardly move is out of the damper's reach whatever the current. The
//! modes of interest are the first run of consecutive modes the rings move by at least
//! [`MIN_DAMPER_SHIFT`] ([`mark_modes_of_interest`]); the band
//! runs from one grid step to [`BAND_MARGIN`] times the highest of them (free rings, the
//! higher frequency), on a grid whose step follows the lowest elastic mode
//! ([`band_step_hz`]: 0.5 Hz for a first mode of 50-100 Hz, 2 mHz for a drill string's 0.5 Hz).

use serde::Serialize;

use super::{analyze_modes, ModalError, ModeOptions, StructuralModel};
use crate::assembly::RingState;
use crate::model::Model;

/// Smallest relative free-to-locked frequency shift, `(f_free - f_locked) / f_free`, of a mode
/// the damper acts on: 5 % (a damping ratio of at most about 2.6 % from any current).
pub const MIN_DAMPER_SHIFT: f64 = 0.05;
/// The band ends this factor above the highest mode of interest: one third, so that the
/// resonance's upper flank is inside (a peak with 10 % damping is down to 1/3 of its height
/// 1/3 above resonance).
pub const BAND_MARGIN: f64 = 4.0 / 3.0;
/// The lowest elastic mode spans at least this many steps of the band's grid: the grid
/// resolves its lower flank, and the band's lower end (one step, above 0: the steady state of a
/// time-domain sweep needs a period) lies far below it.
pub const STEPS_BELOW_LOWEST_MODE: f64 = 100.0;

/// The step of the band's grid, Hz: the largest round step (1, 2 or 5 times a power of ten) at
/// most `lowest_mode_hz / STEPS_BELOW_LOWEST_MODE`. It follows the train's scale: 0.5 Hz for the
/// lab rig (54.4 Hz), 0.1 Hz for a turbine-generator (15.7 Hz), 2 mHz for a drill string.
pub fn band_step_hz(lowest_mode_hz: f64) -> f64 {
    let raw = lowest_mode_hz / STEPS_BELOW_LOWEST_MODE;
    if !(raw.is_finite() && raw > 0.0) {
        return 0.5;
    }
    round_down_125(raw)
}

/// `x` (> 0) rounded down to 1, 2 or 5 times a power of ten (to within 1e-9 relative, so that
/// a round value stays itself); other values unchanged.
pub fn round_down_125(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let decade = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * decade)
        .find(|s| *s <= x * (1.0 + 1e-9))
        .unwrap_or(decade)
}

/// One elastic mode (free rings) and how far locking the rings would move it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModePair {
    /// Elastic mode number (1 = lowest), as in every command.
    pub mode: usize,
    /// Natural frequency with the rings free, Hz.
    pub free_hz: f64,
    /// Natural frequency of the mode of the same number with the rings locked, Hz.
    pub locked_hz: f64,
    /// `(free_hz - locked_hz) / free_hz`.
    pub shift: f64,
    /// Whether the band is built on it (see [`mark_modes_of_interest`]).
    pub of_interest: bool,
}

/// The default band of a model and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandOfInterest {
    /// Every elastic mode analysed, lowest first.
    pub modes: Vec<ModePair>,
    /// The highest mode the band was built on (of interest, or the lowest elastic mode when
    /// the damper acts on none), free rings, Hz.
    pub top_mode_hz: f64,
    /// Whether any mode is of interest (false: the band covers the lowest elastic mode only).
    pub damper_acts: bool,
    /// `[step_hz, top]`, Hz, `top >= BAND_MARGIN * top_mode_hz` on the grid.
    pub band_hz: [f64; 2],
    /// The band's grid step ([`band_step_hz`] of the lowest elastic mode), Hz: the base step
    /// of every default frequency grid over the band.
    pub step_hz: f64,
}

/// The highest frequency a time-domain run of `model` resolves by default, Hz: the top of its
/// band of interest (the damper's modes with margin, [`band_of_interest`]), where the lab rig's
/// 150 Hz was once written for every train. Its modal models keep the modes below 1.5 times it,
/// and the scenarios' step resolves it ([`crate::control::scenario::default_dt_s`]).
pub fn time_domain_top_hz(model: &Model) -> Result<f64, BandError> {
    band_of_interest(model).map(|b| b.band_hz[1])
}

/// Why no band could be chosen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BandError {
    #[error(transparent)]
    Modal(#[from] ModalError),
    #[error("the model has no elastic mode: nothing to build a frequency band on")]
    NoElasticMode,
}

/// The band upper end on the grid of `step_hz`: the smallest `step_hz + k step_hz` (k >= 1)
/// at or above `BAND_MARGIN * top_mode_hz`.
pub fn band_top_hz(top_mode_hz: f64, step_hz: f64) -> f64 {
    let k = ((BAND_MARGIN * top_mode_hz - step_hz) / step_hz - 1e-9).ceil();
    // Rounded to the step's decimals, so that it prints as the grid value it is (25.4, not
    // 25.400000000000002): the steps are round, of one significant digit.
    let scale = 10f64.powf((-step_hz.log10().floor()).max(0.0));
    (step_hz * (1.0 + k.max(1.0)) * scale).round() / scale
}

/// Mark the modes of interest in `pairs` (lowest first) and return the highest: the first
/// run of consecutive modes the damper acts on (the lowest acted mode and the acted modes
/// right above it). The run ends at the first mode out of the damper's reach above it; acted
/// modes further up are local modes of stiff parts (a damper rotor between stiff shafts: kHz
/// on the lab rig), far above the train's own modes.
pub fn mark_modes_of_interest(pairs: &mut [ModePair]) -> Option<f64> {
    let mut top: Option<f64> = None;
    for p in pairs.iter_mut() {
        let acted = p.shift >= MIN_DAMPER_SHIFT;
        if !acted && top.is_some() {
            break;
        }
        p.of_interest = acted;
        if acted {
            top = Some(p.free_hz);
        }
    }
    top
}

/// The damper's modes of interest and the band that covers them, from the exact (hybrid)
/// modes with free and with locked rings, paired by number (the modes of interest lie low,
/// where locking the rings does not reorder the modes).
pub fn band_of_interest(model: &Model) -> Result<BandOfInterest, BandError> {
    let count = model.stations.len() + model.dampers.len() + 1;
    let modes = |rings| {
        analyze_modes(
            model,
            &ModeOptions {
                structure: StructuralModel::Hybrid,
                count,
                rings,
                mesh: None,
                damped: false,
            },
        )
        .map(|a| {
            a.modes
                .into_iter()
                .filter(|m| !m.rigid)
                .map(|m| m.frequency_hz)
                .collect::<Vec<f64>>()
        })
    };
    let (free, locked) = (modes(RingState::Free)?, modes(RingState::Locked)?);
    let mut pairs: Vec<ModePair> = free
        .iter()
        .zip(&locked)
        .enumerate()
        .map(|(k, (&f, &l))| ModePair {
            mode: k + 1,
            free_hz: f,
            locked_hz: l,
            shift: (f - l) / f,
            of_interest: false,
        })
        .collect();
    let lowest = pairs.first().ok_or(BandError::NoElasticMode)?.free_hz;
    let top = mark_modes_of_interest(&mut pairs);
    let top_mode_hz = top.unwrap_or(lowest);
    let step_hz = band_step_hz(lowest);
    Ok(BandOfInterest {
        damper_acts: top.is_some(),
        top_mode_hz,
        band_hz: [step_hz, band_top_hz(top_mode_hz, step_hz)],
        step_hz,
        modes: pairs,
    })
}

/// Default coil currents of a study: from `lowest_a` to `highest_a` (the range every damper
/// admits) in steps of a round size (1, 2, 2.5 or 5 times a power of ten) giving 4 to 6
/// currents; `highest_a` itself is always the last.
pub fn current_steps_a(lowest_a: f64, highest_a: f64) -> Vec<f64> {
    let span = highest_a - lowest_a;
    if !(span.is_finite() && span > 0.0 && lowest_a >= 0.0) {
        return vec![lowest_a.max(0.0)];
    }
    let raw = span / 4.0;
    let decade = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * decade)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * decade);
    let mut out: Vec<f64> = (0..)
        .map(|k| lowest_a + k as f64 * step)
        .take_while(|i| *i < highest_a - 1e-9 * span)
        .collect();
    out.push(highest_a);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two disks on a massless spring, the ring at the second: free rings
    /// `w^2 = k (1/J1 + 1/J2)`, locked `w^2 = k (1/J1 + 1/(J2 + Jr))`.
    fn two_disk(ring_kg_m2: f64) -> Model {
        let text = format!(
            r#"
[[station]]
name = "a"
[[station]]
name = "b"
[[rigid_body]]
name = "A"
station = "a"
inertia_kg_m2 = 0.02
[[rigid_body]]
name = "B"
station = "b"
inertia_kg_m2 = 0.01
[[coupling]]
name = "k"
from = "a"
to = "b"
stiffness_nm_per_rad = 2000.0
[[characteristic]]
name = "c"
current_a = [0.0, 1.0]
friction_torque_nm = [0.0, 1.0]
viscous_damping_nms_per_rad = [0.1, 1.0]
[[damper]]
name = "d"
station = "b"
ring_inertia_kg_m2 = {ring_kg_m2}
characteristic = "c"
"#
        );
        crate::parse_model(&text, "two-disk.toml").expect("test model")
    }

    fn closed_form_hz(ring: f64) -> (f64, f64) {
        let w = |j2: f64| (2000.0 * (1.0 / 0.02 + 1.0 / j2)).sqrt() / (2.0 * std::f64::consts::PI);
        (w(0.01), w(0.01 + ring))
    }

    #[test]
    fn the_band_covers_the_mode_the_ring_moves_with_the_stated_margin() {
        let b = band_of_interest(&two_disk(0.005)).unwrap();
        let (free, locked) = closed_form_hz(0.005);
        let p = &b.modes[0];
        // reason: the hybrid model's modes of a spring train are exact up to the root solver
        // (observed 4.9e-16 free and 3.7e-16 locked, relative); 1e-8 leaves room for the solver
        assert!(
            (p.free_hz - free).abs() < 1e-8 * free,
            "{} vs {free}",
            p.free_hz
        );
        assert!(
            (p.locked_hz - locked).abs() < 1e-8 * locked,
            "{} vs {locked}",
            p.locked_hz
        );
        assert!(p.of_interest && b.damper_acts);
        assert_eq!(b.top_mode_hz, p.free_hz);
        let top = b.band_hz[1];
        assert!(top >= BAND_MARGIN * free && top < BAND_MARGIN * free + b.step_hz);
        // 62.9 Hz: 100 steps of 0.5 Hz fit below it, not of 1 Hz.
        assert_eq!((b.band_hz[0], b.step_hz), (0.5, 0.5));
    }

    #[test]
    fn a_ring_too_light_to_move_any_mode_falls_back_to_the_lowest_mode() {
        // ring 1e-5 of 0.01: shift ~ 1/3 x 1e-3, far below 5 %.
        let b = band_of_interest(&two_disk(1e-5)).unwrap();
        assert!(!b.damper_acts && !b.modes[0].of_interest);
        assert_eq!(b.top_mode_hz, b.modes[0].free_hz);
    }

    fn pair(mode: usize, free_hz: f64, shift: f64) -> ModePair {
        ModePair {
            mode,
            free_hz,
            locked_hz: free_hz * (1.0 - shift),
            shift,
            of_interest: false,
        }
    }

    #[test]
    fn modes_of_interest_are_the_first_run_of_acted_modes() {
        // The lab rig's pattern: two acted modes, one the rings hardly move, a local kHz mode.
        let mut p = vec![
            pair(1, 54.4, 0.099),
            pair(2, 112.7, 0.246),
            pair(3, 238.4, 0.041),
            pair(4, 1147.0, 0.36),
        ];
        assert_eq!(mark_modes_of_interest(&mut p), Some(112.7));
        let marks: Vec<bool> = p.iter().map(|m| m.of_interest).collect();
        assert_eq!(marks, [true, true, false, false]);
        // A first mode out of reach does not hide the next one.
        let mut p = vec![pair(1, 66.1, 0.002), pair(2, 217.9, 0.21)];
        assert_eq!(mark_modes_of_interest(&mut p), Some(217.9));
        // The run ends at the first mode out of reach above it.
        let mut p = vec![pair(1, 50.0, 0.1), pair(2, 70.0, 0.01), pair(3, 95.0, 0.2)];
        assert_eq!(mark_modes_of_interest(&mut p), Some(50.0));
        assert!(!p[2].of_interest);
    }

    #[test]
    fn the_band_end_is_on_the_grid() {
        // 112.67 x 4/3 = 150.23 -> 150.5; exact grid values stay.
        assert_eq!(band_top_hz(112.67, 0.5), 150.5);
        assert_eq!(band_top_hz(28.125, 0.5), 37.5);
        assert_eq!(band_top_hz(0.492, 0.002), 0.656);
        assert_eq!(band_top_hz(0.4925, 0.002), 0.658);
        assert_eq!(band_top_hz(18.985, 0.1), 25.4);
    }

    #[test]
    fn the_step_follows_the_lowest_mode() {
        for (lowest, step) in [
            (54.4, 0.5),
            (66.1, 0.5),
            (100.0, 1.0),
            (15.71, 0.1),
            (41.0, 0.2),
            (0.492, 0.002),
            (4500.0, 20.0),
        ] {
            let s = band_step_hz(lowest);
            assert!((s - step).abs() < 1e-12 * step, "{lowest}: {s}");
            assert!(lowest / s >= STEPS_BELOW_LOWEST_MODE * (1.0 - 1e-9));
            assert!(lowest / s < 2.5 * STEPS_BELOW_LOWEST_MODE);
        }
    }

    #[test]
    fn currents_span_the_range_in_round_steps() {
        assert_eq!(current_steps_a(0.0, 2.0), vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        assert_eq!(current_steps_a(0.0, 1.5), vec![0.0, 0.5, 1.0, 1.5]);
        assert_eq!(current_steps_a(0.0, 1.0), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(current_steps_a(0.0, 3.0), vec![0.0, 1.0, 2.0, 3.0]);
        let c = current_steps_a(0.0, 0.7);
        assert_eq!((c[1], *c.last().unwrap()), (0.2, 0.7));
        assert!((4..=6).contains(&c.len()), "{c:?}");
        // A table from 0.2 A: the steps start there.
        let c = current_steps_a(0.2, 1.2);
        let want = [0.2, 0.45, 0.7, 0.95, 1.2];
        assert_eq!(c.len(), want.len(), "{c:?}");
        // reason: 0.2 + k 0.25 rounds in the last bit
        assert!(
            c.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-15),
            "{c:?}"
        );
    }
}
