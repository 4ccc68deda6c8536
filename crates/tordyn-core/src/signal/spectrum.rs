//! Amplitude of a periodic signal at a known frequency.

use realfft::RealFftPlanner;

/// Amplitude at the fundamental of `samples` spanning an integer number of periods exactly
/// (uniform sampling, no window needed): the FFT bin of that many cycles.
pub fn amplitude_at(samples: &[f64], periods: usize) -> f64 {
    let n = samples.len();
    if n < 2 || periods == 0 || periods >= n / 2 {
        return f64::NAN;
    }
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut input = samples.to_vec();
    let mut spectrum = fft.make_output_vec();
    if fft.process(&mut input, &mut spectrum).is_err() {
        return f64::NAN;
    }
    2.0 * spectrum[periods].norm() / n as f64
}

/// Half the peak-to-peak value.
pub fn half_peak_to_peak(samples: &[f64]) -> f64 {
    let (lo, hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    0.5 * (hi - lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplitude_of_a_sampled_sine_with_offset_and_harmonic() {
        let n = 400;
        let s: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 / n as f64 * 4.0; // 4 periods
                3.0 + 2.5 * (2.0 * std::f64::consts::PI * t + 0.3).sin()
                    + 0.7 * (6.0 * std::f64::consts::PI * t).cos()
            })
            .collect();
        assert!((amplitude_at(&s, 4) - 2.5).abs() < 1e-12);
        assert!((amplitude_at(&s, 12) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn half_peak_to_peak_of_a_sine_with_offset_is_its_amplitude() {
        let (offset, a, n) = (3.0, 2.5, 400);
        let sine = |phase: f64| -> Vec<f64> {
            (0..n)
                .map(|k| {
                    offset + a * (2.0 * std::f64::consts::PI * k as f64 / n as f64 + phase).sin()
                })
                .collect()
        };
        // Peaks on samples (n divisible by 4, phase 0): exact up to rounding of the sine.
        assert!((half_peak_to_peak(&sine(0.0)) - a).abs() < 1e-14);
        // Peaks between samples: the sampled extremes fall short by at most
        // a (1 - cos(pi / n)) each (the nearest sample is within half a step).
        let short = a * (1.0 - (std::f64::consts::PI / n as f64).cos());
        let h = half_peak_to_peak(&sine(0.3 * std::f64::consts::PI / n as f64 * 2.0));
        assert!(h <= a && a - h <= short, "{h} vs {a}, bound {short:e}");
    }
}
