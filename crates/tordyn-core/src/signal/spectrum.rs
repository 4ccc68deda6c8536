//! Amplitude of a periodic signal at a known frequency.

/// Samples per block of [`amplitude_at`]: the phasor is re-seeded from `sin_cos` at each
/// block start, so its recurrence drifts over at most this many rotations, and the block
/// sums are added separately (a two-level sum).
const BLOCK: usize = 64;

/// Amplitude at the fundamental of `samples` spanning an integer number of periods exactly
/// (uniform sampling, no window needed): `2 |X_k| / n` of the DFT bin `k = periods`. One
/// bin is summed directly, O(n) and without allocation (the FFT of all bins is not
/// needed): the twiddles come from a rotation recurrence re-seeded exactly every [`BLOCK`]
/// samples, so the rounding stays at `O((BLOCK + n / BLOCK) eps) sum |x|`, that of an FFT.
pub fn amplitude_at(samples: &[f64], periods: usize) -> f64 {
    phasor_at(samples, periods).norm()
}

/// The complex amplitude `2 X_k / n` whose modulus is [`amplitude_at`] (NaN where that is): the
/// fundamental's magnitude and phase (relative to a cosine starting at the first sample), so
/// that successive periods' phasors show how a transient still decays.
pub fn phasor_at(samples: &[f64], periods: usize) -> num_complex::Complex64 {
    let n = samples.len();
    if n < 2 || periods == 0 || periods >= n / 2 {
        return num_complex::Complex64::new(f64::NAN, f64::NAN);
    }
    let turn = -std::f64::consts::TAU / n as f64;
    let (step_im, step_re) = (turn * periods as f64).sin_cos();
    let (mut total_re, mut total_im) = (0.0, 0.0);
    for (b, chunk) in samples.chunks(BLOCK).enumerate() {
        // Exact phase of the block's first sample: the index product reduced mod n first
        // (u128: no overflow for any slice length).
        let m = (periods as u128 * (b * BLOCK) as u128 % n as u128) as f64;
        let (mut im, mut re) = (turn * m).sin_cos();
        let (mut sum_re, mut sum_im) = (0.0, 0.0);
        for &x in chunk {
            sum_re += x * re;
            sum_im += x * im;
            (re, im) = (re * step_re - im * step_im, re * step_im + im * step_re);
        }
        total_re += sum_re;
        total_im += sum_im;
    }
    num_complex::Complex64::new(total_re, total_im) * (2.0 / n as f64)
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
    fn the_single_bin_sum_agrees_with_the_fft_on_random_signals() {
        use realfft::RealFftPlanner;
        // A fixed-seed LCG: reproducible uniform samples in [-1, 1) with a 5.0 offset.
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            5.0 + (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        for n in [7, 64, 400, 1001, 4096, 12_289] {
            let x: Vec<f64> = (0..n).map(|_| next()).collect();
            let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
            let mut spectrum = fft.make_output_vec();
            fft.process(&mut x.clone(), &mut spectrum).unwrap();
            let sum_abs: f64 = x.iter().map(|v| v.abs()).sum();
            // Reason: each bin's rounding in either method is at most a few
            // (BLOCK + n / BLOCK + log2 n) eps times sum |x| (scaled by 2 / n here).
            let ops = (BLOCK + n / BLOCK) as f64 + (n as f64).log2();
            let tol = 4.0 * ops * f64::EPSILON * 2.0 * sum_abs / n as f64;
            for (k, bin) in spectrum.iter().enumerate().take(n / 2).skip(1) {
                let direct = amplitude_at(&x, k);
                let reference = 2.0 * bin.norm() / n as f64;
                assert!(
                    (direct - reference).abs() <= tol,
                    "n {n} bin {k}: {direct:e} vs {reference:e} (tol {tol:e})"
                );
            }
        }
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
