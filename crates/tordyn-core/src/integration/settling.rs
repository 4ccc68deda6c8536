//! When a forced run has reached its periodic steady state.
//!
//! A period that repeats the one before is not enough near a lightly damped resonance: the
//! start excites the free modes, and a free mode close to the load frequency beats against the
//! forced response with a per-period multiplier `rho = exp((-sigma + i (omega_d - omega)) T)`
//! near 1. Its period-to-period change is then `|1 - rho|` times the change still to come,
//! `1 / (2 pi zeta)` too small at resonance (16x at zeta = 1 %: the lab rig's sweep at 54.5 Hz
//! stopped 0.9 % low after 6 periods where it needs 84). So the load-frequency phasor of each
//! watched sensor is followed from period to period and the change still to come estimated from
//! its last changes as the tail of a linear recurrence (Prony's model, as Aitken's and Shanks'
//! transforms): of one geometric term `rho^k` (a beat or a plain decay), and of two (a slow
//! mode of the machines modulating the amplitude through the dampers' friction, a real
//! oscillation of the phasor that one term cannot follow: 3.4e-3 to go at 112 Hz and 1 A on the
//! lab rig where the one-term tail said 3.5e-4).
//!
//! A slow mode of the machines (the motor's slip mode, a few Hz) cannot be seen in the last few
//! load periods at all: there the amplitude still looks like a clean geometric decay when it is
//! about to turn back (at 112 Hz, 1 A and 40 N m on the lab rig the tails said 5e-4 after 11
//! periods, 3.7e-3 were still to come). So the estimate also holds the phasor against its value
//! at half the run: a run that doubled and moved less than the tolerance has no slow transient
//! left that is longer than the run.

use num_complex::Complex64;

use super::types::TimeHistory;
use crate::signal::spectrum::phasor_at;

/// Below this fraction of the tolerance a period's phasor change is rounding (of the steps,
/// of located events), not a transient: accepted whatever the estimated multiplier (which is
/// then noise). It still bounds the tail of a mode damped down to `zeta ~ 1e-7`.
const ROUNDING_FRACTION: f64 = 1e-6;

/// Relative residual up to which the two-term recurrence is taken to describe the changes.
const FIT_FRACTION: f64 = 1e-2;

/// Phasors kept per sensor: five changes, enough to fit the two-term recurrence by least squares
/// over three equations.
const KEPT: usize = 6;

/// The periodicity test of a steady-state run, with the phasors of its periods.
#[derive(Debug, Clone)]
pub(super) struct Settling {
    /// Per sensor, the load-frequency phasor of every period so far (a few per second of run:
    /// no bound needed beyond the run's own).
    phasors: Vec<Vec<Complex64>>,
    /// Largest relative change still to come found at the last test (NaN before two periods).
    pub remaining: f64,
    /// Per sensor, the scale of its last period (its peak), for [`Self::spread`].
    scales: Vec<f64>,
}

/// Fewest periods [`Settling::spread`] judges a fluctuation over.
pub(super) const SPREAD_PERIODS: usize = 8;

impl Settling {
    pub(super) fn new(sensors: usize) -> Self {
        Settling {
            phasors: vec![Vec::new(); sensors],
            remaining: f64::NAN,
            scales: vec![f64::NAN; sensors],
        }
    }

    /// How far the load-frequency phasor of the watched sensors strayed from its mean over
    /// the last half of the run (at least [`SPREAD_PERIODS`] periods), relative to each
    /// sensor's peak: a bound on the error of the amplitude where the response is not
    /// periodic but its free modes neither decay nor grow (an undamped train's beat, a
    /// sub-harmonic of the friction), so that such a point still carries its own check.
    /// NaN before [`SPREAD_PERIODS`] periods.
    pub(super) fn spread(&self) -> f64 {
        let mut spread = f64::NAN;
        for (c, scale) in self.phasors.iter().zip(&self.scales) {
            let n = c.len();
            if n < SPREAD_PERIODS || !scale.is_finite() {
                continue;
            }
            let window = &c[n - (n / 2).max(SPREAD_PERIODS)..];
            let mean = window.iter().sum::<Complex64>() / window.len() as f64;
            let far = window.iter().fold(0.0f64, |a, z| a.max((z - mean).norm()));
            spread = (far / scale).max(if spread.is_nan() { 0.0 } else { spread });
        }
        spread
    }

    /// Whether the period just recorded (its last `period` samples) is steady: it repeats the
    /// one before within `tolerance` of each watched sensor's peak, and the change still to
    /// come of each watched sensor's load-frequency amplitude (the tails, and the change since
    /// half the run) is within half the tolerance (the other half is the step's warping,
    /// [`super::start::warping_bound`]).
    pub(super) fn settled(
        &mut self,
        history: &TimeHistory,
        watched: &[bool],
        period: usize,
        tolerance: f64,
    ) -> bool {
        let mut remaining = 0.0f64;
        for ((((_, y), &w), c), s) in history
            .sensors
            .iter()
            .zip(watched)
            .zip(&mut self.phasors)
            .zip(&mut self.scales)
        {
            if !w || y.len() < period + 1 {
                continue;
            }
            // The period ends at the last sample; its first sample is the end of the one before.
            let last = &y[y.len() - 1 - period..y.len() - 1];
            // A period of one or two samples has no load-frequency bin: its first sample
            // stands for it (a train at rest, a test's toy period).
            c.push(if period >= 3 {
                phasor_at(last, 1)
            } else {
                Complex64::new(last[0], 0.0)
            });
            if c.len() < 2 {
                remaining = f64::NAN;
                continue;
            }
            let scale = peak(&y[y.len() - period..]);
            *s = scale;
            let newest = c[c.len() - 1];
            let kept = &c[c.len().saturating_sub(KEPT)..];
            let half_run = (newest - c[c.len() / 2]).norm();
            let to_come = tail(kept, ROUNDING_FRACTION * tolerance * scale).max(half_run);
            remaining = remaining.max(to_come / scale);
        }
        self.remaining = remaining;
        periodic(history, watched, period, tolerance) && self.remaining <= 0.5 * tolerance
    }
}

/// The change still to come of the newest phasor of `c` (oldest first, at least two, at most
/// [`KEPT`] used): the two-term recurrence's tail where five changes determine and reproduce
/// it, else the larger of it and the one-term tail (the one-term tail alone from two
/// changes); infinite while a fitted recurrence does not decay, from a single change, or where
/// a phasor is not finite; the last change itself where it is below `rounding`.
fn tail(c: &[Complex64], rounding: f64) -> f64 {
    let c = &c[c.len().saturating_sub(KEPT)..];
    let mut d = [Complex64::new(0.0, 0.0); KEPT - 1];
    let n = c.len().saturating_sub(1);
    for (k, w) in c.windows(2).enumerate() {
        d[k] = w[1] - w[0];
    }
    let d = &d[..n];
    let Some(&last) = d.last() else {
        return f64::INFINITY;
    };
    if !d.iter().all(|z| z.norm().is_finite()) {
        return f64::INFINITY;
    }
    if last.norm() <= rounding {
        return last.norm();
    }
    if n < 2 {
        return f64::INFINITY;
    }
    let one = one_term_tail(d[n - 2], last);
    if n < KEPT - 1 {
        return one;
    }
    match two_term_tail(d) {
        // The two-term recurrence reproduces the changes: its tail is the estimate.
        Some((tail, misfit)) if misfit <= FIT_FRACTION => tail,
        // More than two terms (or noise): the larger of the two models.
        Some((tail, _)) => tail.max(one),
        None => one,
    }
}

/// `sum_{m >= 1} last rho^m` for `rho = last / before`.
fn one_term_tail(before: Complex64, last: Complex64) -> f64 {
    let rho = last / before;
    // (NaN, from a zero change before, counts as not decaying.)
    if rho.norm().is_nan() || rho.norm() >= 1.0 {
        return f64::INFINITY;
    }
    last.norm() * rho.norm() / (1.0 - rho).norm()
}

/// The tail of the changes `d` continued by `d_k = a1 d_{k-1} + a2 d_{k-2}`, the recurrence
/// fitted to them by least squares, and the fit's relative residual; None where the changes
/// determine no two-term recurrence (they are one geometric term, whose tail
/// [`one_term_tail`] gives).
fn two_term_tail(d: &[Complex64]) -> Option<(f64, f64)> {
    // Normal equations of the rows [d_{k-1}, d_{k-2}] -> d_k.
    let (mut g11, mut g12, mut g22) = (0.0, Complex64::new(0.0, 0.0), 0.0);
    let (mut r1, mut r2) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
    for k in 2..d.len() {
        let (x1, x2, y) = (d[k - 1], d[k - 2], d[k]);
        g11 += x1.norm_sqr();
        g22 += x2.norm_sqr();
        g12 += x1.conj() * x2;
        r1 += x1.conj() * y;
        r2 += x2.conj() * y;
    }
    let det = g11 * g22 - g12.norm_sqr();
    // Reason: a single geometric term makes the columns parallel, det = 0 up to rounding.
    if det.is_nan() || det <= 1e-8 * g11 * g22 {
        return None;
    }
    let a1 = (r1 * g22 - g12 * r2) / det;
    let a2 = (r2 * g11 - g12.conj() * r1) / det;
    // Roots of z^2 - a1 z - a2: both inside the unit circle, or the tail does not converge.
    let disc = (a1 * a1 + 4.0 * a2).sqrt();
    let roots = [(a1 + disc) / 2.0, (a1 - disc) / 2.0];
    let (mut misfit, mut size) = (0.0, 0.0);
    for k in 2..d.len() {
        misfit += (d[k] - a1 * d[k - 1] - a2 * d[k - 2]).norm_sqr();
        size += d[k].norm_sqr();
    }
    let misfit = (misfit / size).sqrt();
    if !roots.iter().all(|z| z.norm() < 1.0) {
        return Some((f64::INFINITY, misfit));
    }
    let n = d.len();
    let (last, before) = (d[n - 1], d[n - 2]);
    // S = sum_{m >= 1} d_{n-1+m} solves S = a1 (last + S) + a2 (before + last + S).
    let sum = (a1 * last + a2 * (before + last)) / (1.0 - a1 - a2);
    Some((sum.norm(), misfit))
}

fn peak(y: &[f64]) -> f64 {
    y.iter()
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(f64::MIN_POSITIVE)
}

/// Whether the last `period` samples of every watched sensor repeat the `period` before them.
pub(super) fn periodic(
    history: &TimeHistory,
    watched: &[bool],
    period: usize,
    tolerance: f64,
) -> bool {
    history
        .sensors
        .iter()
        .zip(watched)
        .filter(|(_, w)| **w)
        .all(|((_, y), _)| {
            if y.len() < 2 * period + 1 {
                return false;
            }
            let n = y.len();
            let last = &y[n - period..];
            let before = &y[n - 2 * period..n - period];
            let scale = peak(last);
            last.iter()
                .zip(before)
                .all(|(a, b)| (a - b).abs() <= tolerance * scale)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sequence(at: impl Fn(i32) -> Complex64) -> [Complex64; KEPT] {
        // (the tail takes any slice; the tests give it the most it uses)
        std::array::from_fn(|k| at(k as i32 + 4))
    }

    /// A forced response plus a free mode decaying by `rho` per period: the tail estimate is
    /// the true distance still to go, `|b rho^k|`, to rounding.
    #[test]
    fn the_tail_of_a_geometric_beat_is_the_distance_still_to_go() {
        let steady = Complex64::new(3.0, -1.0);
        let b = Complex64::new(0.2, 0.1);
        for rho in [
            Complex64::from_polar(0.99, 0.01),
            Complex64::from_polar(0.9, 2.0),
            Complex64::from_polar(0.5, -0.3),
        ] {
            let c = sequence(|k| steady + b * rho.powi(k));
            let truth = (c[KEPT - 1] - steady).norm();
            let got = tail(&c, 0.0);
            assert!(
                ((got - truth) / truth).abs() < 1e-9,
                "{rho}: {got} vs {truth}"
            );
        }
    }

    /// An amplitude modulated by a slow decaying oscillation (two conjugate terms): at a
    /// turning point the one-term tail is far too small, the two-term tail is the distance.
    #[test]
    fn a_slowly_modulated_amplitude_is_followed_through_its_turning_points() {
        let steady = Complex64::from_polar(8.88, -0.29);
        let rho = 0.93f64;
        let theta = std::f64::consts::TAU / 45.0;
        for start in 0..40 {
            let at = |k: i32| {
                let k = (k + start) as f64;
                steady * (1.0 + 0.004 * rho.powf(k) * (theta * k + 0.3).cos())
            };
            let c = sequence(at);
            let truth = (c[KEPT - 1] - steady).norm();
            let got = tail(&c, 0.0);
            assert!(
                got >= 0.999 * truth && got <= 1.001 * truth,
                "start {start}: {got} vs {truth}"
            );
        }
    }

    /// A growing or not yet decaying change has no bound; a rounding-level change is steady.
    #[test]
    fn growth_is_unbounded_and_rounding_is_steady() {
        let grow = sequence(|k| Complex64::new(1.1f64.powi(k), 0.0));
        assert_eq!(tail(&grow, 1e-12), f64::INFINITY);
        let flat = sequence(|k| Complex64::new(1.0 + 1e-13 * k as f64, 0.0));
        assert!(tail(&flat, 1e-12) < 1e-12);
    }
}
