//! The online dominant-frequency estimator (signal/frequency_estimator.rs) on synthetic torques
//! with the rig's mean torque (10 N m) and seeded noise: a steady tone, a frequency step, chirps
//! against the stated lag, and two tones (the beating case).

mod common;

use common::normal::Normal;
use std::f64::consts::TAU;
use tordyn_core::signal::frequency_estimator::{EstimatorSettings, FrequencyEstimator};

const MEAN_NM: f64 = 10.0;
/// The rig's load amplitude: 25 % of the 10 N m nominal torque.
const AMPLITUDE_NM: f64 = 2.5;
const BAND: (f64, f64) = (40.0, 70.0);

fn estimator(rate_hz: f64) -> FrequencyEstimator {
    FrequencyEstimator::new(EstimatorSettings::new(1.0 / rate_hz, BAND)).unwrap()
}

/// Run `signal(t)` through `e` for `duration_s`; per sample (t, estimate, locked).
fn run(
    e: &mut FrequencyEstimator,
    duration_s: f64,
    mut signal: impl FnMut(f64) -> f64,
) -> Vec<(f64, f64, bool)> {
    let h = e.settings().sample_period_s;
    let n = (duration_s / h).round() as usize;
    (0..n)
        .map(|k| {
            let t = k as f64 * h;
            let f = e.update(signal(t));
            (t, f, e.locked())
        })
        .collect()
}

/// RMS of the pre-filter's output for unit white noise: sqrt(sum of its impulse response
/// squared), from a fresh estimator's filter.
fn noise_gain(rate_hz: f64) -> f64 {
    let mut e = estimator(rate_hz);
    e.update(0.0);
    let mut sum = 0.0;
    for k in 0..(rate_hz as usize * 2) {
        e.update(if k == 0 { 1.0 } else { 0.0 });
        sum += e.filtered() * e.filtered();
    }
    sum.sqrt()
}

/// The jitter theory: band-passed noise `s = sigma g` moves a crossing by `s / (A |G| w)`; the
/// estimate `N / (t_k - t_{k-N})` sees two independent end crossings, so its standard
/// deviation is `f sqrt2 s / (A |G| w T_w)`, `T_w = N / f`.
fn jitter_sd(e: &FrequencyEstimator, sigma: f64, f: f64, amplitude: f64) -> f64 {
    let rate = 1.0 / e.settings().sample_period_s;
    let n = e.settings().periods as f64;
    let s = sigma * noise_gain(rate);
    f * 2f64.sqrt() * s / (amplitude * e.prefilter_gain(f) * TAU * f * (n / f))
}

#[test]
fn prefilter_group_delay_is_the_warped_butterworth_closed_form() {
    // 2nd-order Butterworth, analog: tau(w) = sqrt2 (1 + u^2) / (w_c (1 + u^4)), u = w / w_c,
    // for the low- and the high-pass alike (same denominator, constant numerator phase). The
    // bilinear filter is the analog one at W = (2/h) tan(w h / 2) with the cutoff prewarped, so
    // its delay is tau_analog(W) dW/dw = tau_analog(W) / cos^2(w h / 2).
    for rate in [1e3, 5e3, 2e4] {
        let e = estimator(rate);
        let h = 1.0 / rate;
        let warp = |w: f64| 2.0 / h * (w * h / 2.0).tan();
        let tau = |w: f64, fc: f64| {
            let (wa, wc) = (warp(w), warp(TAU * fc));
            let u = wa / wc;
            2f64.sqrt() * (1.0 + u * u) / (wc * (1.0 + u.powi(4))) / (w * h / 2.0).cos().powi(2)
        };
        for f in [40.0, 54.4, 70.0] {
            let w = TAU * f;
            let exact = tau(w, BAND.0 / 2.0) + tau(w, 1.5 * BAND.1);
            let got = e.group_delay_s(f);
            // Reason: the same function by two formulas, rounding only (observed ~1e-14).
            assert!(
                (got - exact).abs() < 1e-11 * exact,
                "{rate} Hz sampling, {f} Hz: {got} vs {exact}"
            );
        }
    }
}

#[test]
fn steady_tone_with_mean_and_noise_is_estimated_within_the_jitter_bound() {
    // 54 Hz, 2.5 N m on 10 N m, white noise of 0.25 N m RMS per sample (10 % of the amplitude).
    let (f0, sigma) = (54.0, 0.25);
    for rate in [1e3, 5e3, 2e4] {
        let mut e = estimator(rate);
        let settle = e.settling_time_s(f0);
        let mut noise = Normal::new(0x5EED_0054 ^ rate as u64);
        let phase = 0.3;
        let samples = run(&mut e, 4.0, |t| {
            MEAN_NM + AMPLITUDE_NM * (TAU * f0 * t + phase).sin() + sigma * noise.sample()
        });
        let n = e.settings().periods as f64;
        let sd = jitter_sd(&e, sigma, f0, AMPLITUDE_NM);
        let after: Vec<f64> = samples
            .iter()
            .filter(|p| p.0 >= settle)
            .map(|p| p.1)
            .collect();
        let worst = after.iter().map(|f| (f - f0).abs()).fold(0.0, f64::max);
        let rms = (after.iter().map(|f| (f - f0).powi(2)).sum::<f64>() / after.len() as f64).sqrt();
        let first_lock = samples.iter().find(|p| p.2).map(|p| p.0).unwrap();
        eprintln!("{rate} Hz sampling: settling bound {settle:.3} s, first locked at {first_lock:.3} s; after it worst error {worst:.4} Hz, RMS {rms:.4} Hz vs jitter theory {sd:.4} Hz");
        // Reason: the maximum of ~200 correlated estimates of a normal error stays below
        // 5 sd (p ~ 1e-4 per independent draw); the RMS agrees with the theory within a factor
        // 2 (the interpolation and hysteresis add nothing at this signal-to-noise ratio).
        assert!(worst < 5.0 * sd, "{worst} vs 5 x {sd}");
        assert!(rms > 0.5 * sd && rms < 2.0 * sd, "RMS {rms} vs theory {sd}");
        assert!(
            samples.iter().filter(|p| p.0 >= settle).all(|p| p.2),
            "unlocked after settling"
        );
        // Locked no later than stated, and not before the window of N periods could fill.
        assert!(
            first_lock <= settle && first_lock >= (n - 1.0) / f0,
            "{first_lock}"
        );
    }
}

#[test]
fn frequency_step_40_to_60_hz_settles_within_the_stated_time() {
    let (f1, f2, t0) = (40.0, 60.0, 1.0);
    // Continuous phase through the step.
    let phase = |t: f64| {
        if t < t0 {
            TAU * f1 * t
        } else {
            TAU * (f1 * t0 + f2 * (t - t0))
        }
    };
    for (seed, sigma) in [(0, 0.0), (0x57E9, 0.25)] {
        let mut e = estimator(5e3);
        let bound = e.settling_time_s(f2);
        let mut noise = Normal::new(seed);
        let samples = run(&mut e, 2.0, |t| {
            MEAN_NM + AMPLITUDE_NM * phase(t).sin() + sigma * noise.sample()
        });
        // Tolerance: 0.05 Hz, what a 1 % filter transient can leave (a crossing shifts by
        // 0.01 / w, the estimate by ~2 x 0.01 / (w T_w) f = 0.03 Hz), plus 5 sd of the noise
        // jitter at 60 Hz (the steady test's bound).
        let tol = 0.05 + 5.0 * jitter_sd(&e, sigma, f2, AMPLITUDE_NM);
        let last_out = samples
            .iter()
            .rposition(|p| (p.1 - f2).abs() > tol)
            .unwrap();
        let measured = samples[last_out + 1].0 - t0;
        eprintln!("noise {sigma}: step to 60 Hz settled to {tol} Hz after {measured:.4} s (bound {bound:.4} s)");
        assert!(measured <= bound, "{measured} > {bound}");
        // The bound is not vacuous: the window of N periods must refill.
        let n = e.settings().periods as f64;
        assert!(measured >= (n - 1.0) / f2, "{measured}");
        assert!(samples.iter().filter(|p| p.0 >= t0 + bound).all(|p| p.2));
    }
}

#[test]
fn chirp_tracking_lag_equals_the_stated_lag() {
    // f(t) = 40 + rate t, phase 2 pi (40 t + rate t^2 / 2), up to 70 Hz.
    for rate in [10.0, 50.0] {
        let mut e = estimator(5e3);
        let duration = 30.0 / rate;
        let f_in = |t: f64| BAND.0 + rate * t;
        let h = e.settings().sample_period_s;
        let n = (duration / h) as usize;
        let mut last = f64::NAN;
        let (mut worst, mut checked, mut mean_lag) = (0.0f64, 0, 0.0);
        for k in 0..n {
            let t = k as f64 * h;
            let f =
                e.update(MEAN_NM + AMPLITUDE_NM * (TAU * (BAND.0 * t + rate * t * t / 2.0)).sin());
            if f != last && t > e.settling_time_s(BAND.0) {
                // At a crossing: the input's frequency then minus the estimate, against
                // rate x (tau_g + N / (2 f)).
                let measured = f_in(e.last_crossing_s()) - f;
                let stated = rate * e.tracking_lag_s(f);
                worst = worst.max((measured - stated).abs() / stated);
                mean_lag += measured;
                checked += 1;
            }
            last = f;
        }
        eprintln!("chirp {rate} Hz/s: {checked} crossings, mean lag {:.4} Hz, worst deviation from the stated lag {worst:.2e} relative", mean_lag / checked as f64);
        // Every crossing after the settling time is checked (30 / rate s of chirp).
        assert!(checked >= (20.0 * 10.0 / rate) as usize, "{checked}");
        // Reason: the window's mean frequency is exactly the middle one for a linear chirp; what
        // is left is the filter's second-order phase term (its group delay changing across the
        // window) and its gain slope (amplitude modulation): observed below 1 %, so 2 %.
        assert!(worst < 0.02, "{worst}");
    }
}

#[test]
fn two_tones_lock_to_the_stronger_within_the_phase_bound() {
    // Beating near the first resonance: 54 and 57.5 Hz, amplitude ratio 0.4, and swapped.
    let (fa, fb) = (54.0, 57.5);
    for (strong, weak, sigma) in [(fa, fb, 0.0), (fb, fa, 0.0), (fa, fb, 0.05), (fb, fa, 0.05)] {
        let mut e = estimator(5e3);
        let r = 0.4;
        let mut noise = Normal::new(0xBEA7);
        let samples = run(&mut e, 6.0, |t| {
            MEAN_NM
                + AMPLITUDE_NM * ((TAU * strong * t).sin() + r * (TAU * weak * t + 1.0).sin())
                + sigma * noise.sample()
        });
        // The weak tone's ratio after the filter, and the bound: N periods of the phase
        // `w1 t + psi`, |psi| <= arcsin r', span T_w = (2 pi N - dpsi) / w1, so the estimate is
        // off by f1 dpsi / (2 pi N - dpsi), at most f1 2 arcsin r' / (2 pi N - 2 arcsin r')
        // (about arcsin(r') / (pi T_w)).
        let rf = r * e.prefilter_gain(weak) / e.prefilter_gain(strong);
        let n = e.settings().periods as f64;
        let bound = strong * 2.0 * rf.asin() / (TAU * n - 2.0 * rf.asin());
        // Noise-free the bound is exact up to the crossings' interpolation (1e-3 of it); the
        // noise (2 % of the amplitude) adds its jitter (5 sd).
        let jitter = 1e-3 * bound + 5.0 * jitter_sd(&e, sigma, strong, AMPLITUDE_NM);
        let settle = e.settling_time_s(strong) + 1.0 / (fb - fa);
        let after: Vec<f64> = samples
            .iter()
            .filter(|p| p.0 >= settle)
            .map(|p| p.1)
            .collect();
        let worst = after.iter().map(|f| (f - strong).abs()).fold(0.0, f64::max);
        // The long-run mean: the phase term is bounded, so it averages out.
        let mean = after.iter().sum::<f64>() / after.len() as f64;
        eprintln!("strong {strong} Hz, weak {weak} Hz (r' = {rf:.3}), noise {sigma}: worst {worst:.3} Hz vs bound {bound:.3} Hz, mean {mean:.4} Hz");
        assert!(worst <= bound + jitter, "{worst} vs {bound} + {jitter}");
        // Reason: the mean over 5 s of a bounded oscillation of amplitude `bound` at the beat
        // frequency: of order bound x (beat period / duration) ~ 0.05 bound.
        assert!((mean - strong).abs() < 0.1 * bound, "{mean}");
    }
}

#[test]
fn a_pure_mean_torque_gives_no_estimate_and_bad_settings_are_refused() {
    let mut e = estimator(5e3);
    let samples = run(&mut e, 1.0, |_| MEAN_NM);
    assert!(samples.iter().all(|p| p.1.is_nan() && !p.2));
    for s in [
        EstimatorSettings::new(0.0, BAND),
        EstimatorSettings::new(1e-3, (70.0, 40.0)),
        EstimatorSettings::new(1e-3, (40.0, 400.0)),
        EstimatorSettings {
            periods: 0,
            ..EstimatorSettings::new(1e-3, BAND)
        },
        EstimatorSettings {
            hysteresis: 1.0,
            ..EstimatorSettings::new(1e-3, BAND)
        },
    ] {
        assert!(FrequencyEstimator::new(s).is_err(), "{s:?}");
    }
}

#[test]
fn a_signal_that_stops_unlocks_within_two_periods() {
    let mut e = estimator(5e3);
    let f0 = 54.0;
    let samples = run(&mut e, 2.0, |t| {
        MEAN_NM
            + if t < 1.0 {
                AMPLITUDE_NM * (TAU * f0 * t).sin()
            } else {
                0.0
            }
    });
    let unlocked = samples
        .iter()
        .filter(|p| p.0 >= 1.0)
        .find(|p| !p.2)
        .unwrap()
        .0
        - 1.0;
    eprintln!("signal stopped: unlocked after {unlocked:.4} s");
    assert!(samples
        .iter()
        .filter(|p| p.0 > 0.5 && p.0 < 1.0)
        .all(|p| p.2));
    assert!(unlocked <= 2.0 / f0 + 1e-3, "{unlocked}");
}
