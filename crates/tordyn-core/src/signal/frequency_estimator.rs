//! Online estimate of the dominant excitation frequency from a sampled torque, for the
//! `scheduled` strategy (physics-notes §6: i0(f) scheduled "by tracking the dominant excitation
//! frequency"; the map is [`crate::control::schedule`]).
//!
//! Method: a band-pass pre-filter (2nd-order Butterworth high-pass at `f_lo / 2` and low-pass
//! at `1.5 f_hi`, bilinear with prewarping), then the upward zero crossings of its output with
//! hysteresis, each placed by linear interpolation between the two samples around it, and the
//! frequency as whole periods over the time they span: `f = N / (t_k - t_{k-N})`.
//!
//! Why this and not an adaptive notch filter (Regalia) or a PLL:
//! - its error and lag have closed forms. The span telescopes, so only the two end crossings'
//!   timing jitter enters: with band-passed noise of RMS `s` on a tone of amplitude `A`, each
//!   crossing moves by `s / (A w)`, and the estimate by about `f sqrt(2) s / (A w T_w)`,
//!   `T_w = N / f`. For a linear chirp the mean frequency over the window is exactly the
//!   frequency at its middle, so the estimate at a crossing lags the input by
//!   [`FrequencyEstimator::tracking_lag_s`] `= tau_g(f) + N / (2 f)` (`tau_g` the pre-filter's
//!   group delay).
//! - a second, weaker tone (amplitude ratio `r < 1` after the filter) adds to the phase of the
//!   sum a term `arg(1 + r e^{i dw t})` bounded by `arcsin r`, and the envelope never vanishes,
//!   so the crossings are those of the stronger tone's phase up to that term: the estimate
//!   locks to the stronger tone f1, with an error at most `f1 2 arcsin r / (2 pi N - 2 arcsin r)`
//!   (about `arcsin(r) / (pi T_w)`) and none on average (the beating the paper reports near the
//!   first resonance). Equal tones (r = 1) have no stronger one: the envelope vanishes once per
//!   beat and the estimate wanders between them.
//! - no loop gain to tune against the signal's amplitude (an adaptive notch's or a PLL's
//!   convergence rate scales with the amplitude squared unless normalized).
//!
//! The price is the window: the lag `N / (2 f)` and an estimate held between crossings (the
//! time-frequency trade-off any estimator pays). The mean torque (~10 N m on the rig) is
//! removed by the high-pass, whose state starts as if the first sample had always been there.
//!
//! Settling time ([`FrequencyEstimator::settling_time_s`]): after an abrupt change of the
//! excitation, the pre-filter's transient decays below 1 % within `ln(100) / sigma_min`
//! (`sigma_min` the slowest decay rate of its poles), the first crossing of the new signal
//! follows within a period, and N more periods refill the window:
//! `t_s(f) = ln(100) / sigma_min + (N + 1) / f`.
//!
//! Per sample: two biquads, a comparison, and at a crossing an O(N) pass over a fixed ring
//! buffer; no allocation.

use num_complex::Complex64;

/// Most periods the window can hold.
pub const MAX_PERIODS: usize = 64;

/// Parameters of [`FrequencyEstimator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSettings {
    /// Sampling period of the loop, s (1-20 kHz sampling: 5e-5 to 1e-3 s).
    pub sample_period_s: f64,
    /// Band of the excitation frequencies to track, Hz: the high-pass sits at `band_hz.0 / 2`,
    /// the low-pass at `1.5 band_hz.1`.
    pub band_hz: (f64, f64),
    /// Periods N in the window (1 to [`MAX_PERIODS`]): the noise error falls as 1/N, the lag
    /// grows as N.
    pub periods: usize,
    /// Hysteresis of the crossing detector as a fraction of the tracked amplitude (0 to 1): a
    /// crossing counts only after the signal went below `-hysteresis * amplitude`, so noise
    /// near zero does not count twice.
    pub hysteresis: f64,
    /// Largest spread of the window's periods, `(max - min) / mean`, for [`FrequencyEstimator::locked`].
    pub lock_spread: f64,
    /// Smallest tracked amplitude for [`FrequencyEstimator::locked`], in the signal's unit
    /// (N m for a torque).
    pub min_amplitude: f64,
}

impl EstimatorSettings {
    /// Defaults for `band_hz` at `sample_period_s`: 6 periods, hysteresis 0.1, lock spread
    /// 0.25, no amplitude floor.
    pub fn new(sample_period_s: f64, band_hz: (f64, f64)) -> Self {
        EstimatorSettings {
            sample_period_s,
            band_hz,
            periods: 6,
            hysteresis: 0.1,
            lock_spread: 0.25,
            min_amplitude: 0.0,
        }
    }
}

/// Why settings are refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    #[error("the sampling period must be positive and finite, found {0} s")]
    SamplePeriod(f64),
    #[error("the band must satisfy 0 < low < high (finite), found {0} to {1} Hz")]
    Band(f64, f64),
    #[error("the low-pass at 1.5 x {high_hz} Hz must lie below 0.45 x the sampling rate {rate_hz} Hz: sample faster or lower the band")]
    Nyquist { high_hz: f64, rate_hz: f64 },
    #[error("the window holds 1 to {MAX_PERIODS} periods, found {0}")]
    Periods(usize),
    #[error("hysteresis is a fraction of the amplitude in [0, 1), found {0}")]
    Hysteresis(f64),
    #[error(
        "the lock spread must be positive and the amplitude floor non-negative (found {0}, {1})"
    )]
    Lock(f64, f64),
}

/// A second-order section in transposed direct form II.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    /// `a1`, `a2` of `1 + a1 z^-1 + a2 z^-2`.
    a: [f64; 2],
    s: [f64; 2],
}

impl Biquad {
    /// Butterworth (Q = 1/sqrt 2) low- or high-pass at `cutoff_hz`, bilinear transform with
    /// the cutoff prewarped (the RBJ cookbook forms).
    fn butterworth(high_pass: bool, cutoff_hz: f64, h: f64) -> Self {
        let w0 = std::f64::consts::TAU * cutoff_hz * h;
        let (sin, cos) = w0.sin_cos();
        let alpha = sin / std::f64::consts::SQRT_2;
        let a0 = 1.0 + alpha;
        let b = if high_pass {
            [(1.0 + cos) / 2.0, -(1.0 + cos), (1.0 + cos) / 2.0]
        } else {
            [(1.0 - cos) / 2.0, 1.0 - cos, (1.0 - cos) / 2.0]
        };
        Biquad {
            b: b.map(|v| v / a0),
            a: [-2.0 * cos / a0, (1.0 - alpha) / a0],
            s: [0.0; 2],
        }
    }

    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s[0];
        self.s[0] = self.b[1] * x - self.a[0] * y + self.s[1];
        self.s[1] = self.b[2] * x - self.a[1] * y;
        y
    }

    /// The state of a constant input `x` applied forever (output at its DC gain times x).
    fn settle_at(&mut self, x: f64) {
        let gain = (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1]);
        let y = gain * x;
        self.s[1] = self.b[2] * x - self.a[1] * y;
        self.s[0] = y - self.b[0] * x;
    }

    fn polynomials(&self, theta: f64) -> (Complex64, Complex64, Complex64, Complex64) {
        let z1 = Complex64::from_polar(1.0, -theta);
        let z2 = z1 * z1;
        let num = self.b[0] + self.b[1] * z1 + self.b[2] * z2;
        let den = 1.0 + self.a[0] * z1 + self.a[1] * z2;
        let num_k = self.b[1] * z1 + 2.0 * self.b[2] * z2;
        let den_k = self.a[0] * z1 + 2.0 * self.a[1] * z2;
        (num, den, num_k, den_k)
    }

    /// Response at `theta = w h`.
    fn response(&self, theta: f64) -> Complex64 {
        let (num, den, _, _) = self.polynomials(theta);
        num / den
    }

    /// Group delay at `theta = w h`, samples: `Re(sum k b_k z^-k / B) - Re(sum k a_k z^-k / A)`
    /// on the unit circle (minus the derivative of the phase).
    fn group_delay_samples(&self, theta: f64) -> f64 {
        let (num, den, num_k, den_k) = self.polynomials(theta);
        (num_k / num).re - (den_k / den).re
    }

    /// Decay rate of the complex pole pair, 1/s: `|z|^2 = a2`.
    fn decay_rate(&self, h: f64) -> f64 {
        -self.a[1].ln() / (2.0 * h)
    }
}

/// The online dominant-frequency estimator (see the module documentation).
#[derive(Debug, Clone)]
pub struct FrequencyEstimator {
    settings: EstimatorSettings,
    high_pass: Biquad,
    low_pass: Biquad,
    started: bool,
    /// Samples taken (the time is `samples * h`).
    samples: u64,
    previous: f64,
    filtered: f64,
    mean_square: f64,
    /// Smoothing factor of the mean square per sample (time constant `2 / f_lo`).
    mean_square_alpha: f64,
    armed: bool,
    /// Ring buffer of the last `periods + 1` crossing times, s.
    crossings: [f64; MAX_PERIODS + 1],
    stored: usize,
    next: usize,
    estimate_hz: f64,
    spread: f64,
}

impl FrequencyEstimator {
    /// An estimator with `settings`, refused with the reason when they are not usable.
    pub fn new(settings: EstimatorSettings) -> Result<Self, EstimatorError> {
        let h = settings.sample_period_s;
        if !(h > 0.0 && h.is_finite()) {
            return Err(EstimatorError::SamplePeriod(h));
        }
        let (lo, hi) = settings.band_hz;
        if !(lo > 0.0 && hi > lo && hi.is_finite()) {
            return Err(EstimatorError::Band(lo, hi));
        }
        if 1.5 * hi >= 0.45 / h {
            return Err(EstimatorError::Nyquist {
                high_hz: hi,
                rate_hz: 1.0 / h,
            });
        }
        if !(1..=MAX_PERIODS).contains(&settings.periods) {
            return Err(EstimatorError::Periods(settings.periods));
        }
        if !(0.0..1.0).contains(&settings.hysteresis) {
            return Err(EstimatorError::Hysteresis(settings.hysteresis));
        }
        if !(settings.lock_spread > 0.0 && settings.min_amplitude >= 0.0) {
            return Err(EstimatorError::Lock(
                settings.lock_spread,
                settings.min_amplitude,
            ));
        }
        Ok(FrequencyEstimator {
            settings,
            high_pass: Biquad::butterworth(true, 0.5 * lo, h),
            low_pass: Biquad::butterworth(false, 1.5 * hi, h),
            started: false,
            samples: 0,
            previous: 0.0,
            filtered: 0.0,
            mean_square: 0.0,
            mean_square_alpha: 1.0 - (-h * lo / 2.0).exp(),
            armed: false,
            crossings: [0.0; MAX_PERIODS + 1],
            stored: 0,
            next: 0,
            estimate_hz: f64::NAN,
            spread: f64::NAN,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &EstimatorSettings {
        &self.settings
    }

    /// Forget everything (as new).
    pub fn reset(&mut self) {
        *self = FrequencyEstimator::new(self.settings).expect("settings were accepted");
    }

    /// Take the next sample (e.g. a torque, N m) and return the estimate, Hz: NaN until two
    /// crossings were seen, then the mean over the periods seen (up to N), held between
    /// crossings. A non-finite sample (a dropout) is skipped: time advances, nothing else.
    pub fn update(&mut self, sample: f64) -> f64 {
        let h = self.settings.sample_period_s;
        self.samples += 1;
        if !sample.is_finite() {
            return self.estimate_hz;
        }
        if !self.started {
            // The mean is there from the start: no step transient through the high-pass.
            self.high_pass.settle_at(sample);
            self.low_pass.settle_at(0.0);
            self.started = true;
        }
        let x = self.low_pass.step(self.high_pass.step(sample));
        self.filtered = x;
        self.mean_square += self.mean_square_alpha * (x * x - self.mean_square);
        let threshold = self.settings.hysteresis * self.amplitude();
        if x < -threshold {
            self.armed = true;
        }
        if self.armed && self.previous < 0.0 && x >= 0.0 {
            // Linear interpolation between the samples at t - h and t.
            let t = (self.samples - 1) as f64 * h;
            let crossing = t - h + h * (-self.previous) / (x - self.previous);
            self.push_crossing(crossing);
            self.armed = false;
        }
        self.previous = x;
        self.estimate_hz
    }

    fn push_crossing(&mut self, t_s: f64) {
        let size = self.settings.periods + 1;
        self.crossings[self.next] = t_s;
        self.next = (self.next + 1) % size;
        self.stored = (self.stored + 1).min(size);
        if self.stored < 2 {
            return;
        }
        // Oldest first: the slot after the newest, or slot 0 while the buffer is filling.
        let oldest = if self.stored == size { self.next } else { 0 };
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        let mut before = self.crossings[oldest];
        for k in 1..self.stored {
            let t = self.crossings[(oldest + k) % size];
            let period = t - before;
            lo = lo.min(period);
            hi = hi.max(period);
            before = t;
        }
        let span = t_s - self.crossings[oldest];
        let periods = (self.stored - 1) as f64;
        self.estimate_hz = periods / span;
        self.spread = (hi - lo) / (span / periods);
    }

    /// Whether the filters' and the amplitude tracker's states are finite (the estimate is NaN
    /// until the first lock, by design).
    pub fn is_finite(&self) -> bool {
        [self.previous, self.filtered, self.mean_square]
            .iter()
            .chain(&self.high_pass.s)
            .chain(&self.low_pass.s)
            .all(|v| v.is_finite())
    }

    /// The present estimate, Hz (as [`Self::update`] returned it last).
    pub fn estimate_hz(&self) -> f64 {
        self.estimate_hz
    }

    /// Whether the estimate can be used: the window is full, its periods agree within
    /// `lock_spread`, the amplitude is at least `min_amplitude`, and the last crossing is at
    /// most two estimated periods old (a signal that stopped or froze unlocks).
    pub fn locked(&self) -> bool {
        let age = self.now_s() - self.last_crossing_s();
        self.stored == self.settings.periods + 1
            && self.spread <= self.settings.lock_spread
            && self.amplitude() >= self.settings.min_amplitude
            && age <= 2.0 / self.estimate_hz
    }

    /// Spread of the window's periods, `(max - min) / mean` (a confidence measure: 0 for a
    /// clean tone; NaN before two crossings).
    pub fn spread(&self) -> f64 {
        self.spread
    }

    /// Tracked amplitude of the filtered signal, `sqrt(2 x mean square)`, signal unit.
    pub fn amplitude(&self) -> f64 {
        (2.0 * self.mean_square).sqrt()
    }

    /// The last filtered sample (band-passed, mean removed), signal unit.
    pub fn filtered(&self) -> f64 {
        self.filtered
    }

    /// Time of the last sample, s (the first sample is at t = 0).
    pub fn now_s(&self) -> f64 {
        self.samples.saturating_sub(1) as f64 * self.settings.sample_period_s
    }

    /// Time of the last crossing (the first sample at t = 0), s; NaN before any.
    pub fn last_crossing_s(&self) -> f64 {
        if self.stored == 0 {
            return f64::NAN;
        }
        let size = self.settings.periods + 1;
        self.crossings[(self.next + size - 1) % size]
    }

    /// Magnitude of the pre-filter at `frequency_hz`.
    pub fn prefilter_gain(&self, frequency_hz: f64) -> f64 {
        let theta = std::f64::consts::TAU * frequency_hz * self.settings.sample_period_s;
        (self.high_pass.response(theta) * self.low_pass.response(theta)).norm()
    }

    /// Group delay of the pre-filter at `frequency_hz`, s (exact for the discrete filter).
    pub fn group_delay_s(&self, frequency_hz: f64) -> f64 {
        let h = self.settings.sample_period_s;
        let theta = std::f64::consts::TAU * frequency_hz * h;
        h * (self.high_pass.group_delay_samples(theta) + self.low_pass.group_delay_samples(theta))
    }

    /// Lag of the estimate at a crossing behind the input's instantaneous frequency, s:
    /// `tau_g(f) + N / (2 f)` (exact for a linear chirp up to the filter's second-order phase
    /// terms; between crossings the held estimate ages by up to one more period).
    pub fn tracking_lag_s(&self, frequency_hz: f64) -> f64 {
        self.group_delay_s(frequency_hz) + self.settings.periods as f64 / (2.0 * frequency_hz)
    }

    /// Settling time after an abrupt change of the excitation to `frequency_hz`, s:
    /// `ln(100) / sigma_min + (N + 1) / f` (module documentation).
    pub fn settling_time_s(&self, frequency_hz: f64) -> f64 {
        let h = self.settings.sample_period_s;
        let sigma = self
            .high_pass
            .decay_rate(h)
            .min(self.low_pass.decay_rate(h));
        100f64.ln() / sigma + (self.settings.periods as f64 + 1.0) / frequency_hz
    }
}
