//! The magnitudes a control file accepts for each numeric key (docs/control-file.md, "Bounds").
//!
//! As in the model file (`model::validate::ranges`), a value that is finite and of the right
//! sign can still be absurd: a delay of 1e6 s sizes a set-point queue of 16 GB, a quantization
//! step of 5e-324 overflows `y / q` to infinity. Every number is refused where it enters, with
//! its place and the range, before anything is sized from it. The ranges are generous for a
//! test rig or a machine drive train; those that need the model or a scenario's step (a
//! damper's admissible current, whole numbers of steps) are checked before the first run
//! ([`super::ControlFile::check_against`]).

// The model file's interval of a key: with `lo = 0` for a key that must be `> 0`, only the
// sign applies below; a key that may be 0 accepts exactly 0 below `lo`.
use crate::model::validate::ranges::{b, Bounds};

/// Largest torque of a control file (an amplitude, a load step), N m: the model file's bound.
pub const MAX_TORQUE_NM: f64 = 1e9;

/// Largest computation/communication delay of the loop, s. A real loop's delay is a few
/// sampling periods (milliseconds); 1 s at the loop's highest rate is a queue of 40,000
/// set-points. The delay must also be shorter than every scenario.
pub const MAX_DELAY_S: f64 = 1.0;

/// Smallest non-zero quantization step, in the sensor's unit (N m, rad, rad/s). Readings
/// are bounded by the model's 1e9, so `y / q` stays below 1e21, far from overflow; no converter
/// resolves 1e-12 of a unit.
pub const MIN_QUANTIZATION_STEP: f64 = 1e-12;

/// The bounds of a control-file key, or None for a key bounded elsewhere.
pub(super) fn bounds_for(key: &str) -> Option<Bounds> {
    match key {
        "delay_s" => b(0.0, MAX_DELAY_S, "s"),
        "slew_rate_a_per_s" => b(0.0, 1e9, "A/s"),
        "initial_current_a" | "switch_threshold_a" | "current_a" | "low_current_a"
        | "high_current_a" | "fallback_current_a" | "design_current_a" => b(0.0, 1e3, "A"),
        "noise_std" => b(0.0, 1e9, "(the sensor's unit)"),
        "quantization_step" => b(MIN_QUANTIZATION_STEP, 1e9, "(the sensor's unit)"),
        "anti_alias_corner_hz" | "high_pass_corner_hz" => b(1e-3, 1e6, "Hz"),
        "energy_scale_j" => b(1e-12, 1e12, "J"),
        "torque_scale_nm" => b(1e-9, MAX_TORQUE_NM, "N m"),
        "threshold_nm" => b(0.0, MAX_TORQUE_NM, "N m"),
        "amplitude_nm" | "step_nm" | "load_after_nm" => b(0.0, MAX_TORQUE_NM, "N m"),
        "record_hz" => b(1e-3, 1e7, "Hz"),
        "duration_s" => b(1e-6, 1e5, "s"),
        "dt_s" => b(1e-9, 1.0, "s"),
        "metrics_from_s" | "time_s" | "off_s" => b(0.0, 1e5, "s"),
        "ramp_s" | "width_s" => b(1e-9, 1e5, "s"),
        "boost_v" => b(0.0, 1e6, "V"),
        "order" => b(1e-3, 1e3, ""),
        "frequency_hz" | "f0_hz" | "f1_hz" | "f2_hz" => b(0.0, 1e5, "Hz"),
        "rate_hz_per_s" => b(0.0, 1e7, "Hz/s"),
        _ => None,
    }
}

/// Whether `x` (finite, of the right sign) lies in the key's bounds.
pub(super) fn within(key: &str, x: f64, zero_ok: bool) -> bool {
    match bounds_for(key) {
        None => true,
        Some(r) => (zero_ok && x == 0.0) || (x.abs() >= r.lo && x.abs() <= r.hi),
    }
}

/// "lo <= key <= hi unit" (with ", or 0" where 0 is allowed below lo), or `fallback`.
pub(super) fn allowed(key: &str, fallback: &str, zero_ok: bool, signed: bool) -> String {
    use crate::limits::readable;
    let Some(r) = bounds_for(key) else {
        return fallback.to_string();
    };
    let s = if signed {
        format!("-{h} <= {key} <= {h} {}", r.unit, h = readable(r.hi))
    } else if r.lo == 0.0 && !zero_ok {
        format!("0 < {key} <= {} {}", readable(r.hi), r.unit)
    } else {
        r.interval(key, zero_ok)
    };
    let s = s.replace("  ", " ").trim_end().to_string();
    if key == "delay_s" {
        // The queue of set-points in flight is sized from the delay.
        return s + " and below every scenario's duration_s";
    }
    s
}

impl super::Parser<'_> {
    /// Every name the file refers to (loop, measurement, metrics, serve and strategy sensors,
    /// stations, fault targets) within [`crate::limits::MAX_NAME_CHARS`]: a longer one cannot
    /// be a model's name, and is refused at its place before a message repeats it.
    pub(super) fn referenced_names(&self, raw: &super::schema::RawControl) -> super::Res<()> {
        use crate::model::schema::S;
        use crate::model::ModelErrorKind as Kind;
        let max = crate::limits::MAX_NAME_CHARS;
        let mut spans: Vec<(usize, std::ops::Range<usize>)> = Vec::new();
        let mut one = |s: &S<String>| spans.push((s.get_ref().chars().count(), s.span()));
        if let Some(l) = &raw.sampled_loop {
            let l = l.get_ref();
            l.sensors
                .iter()
                .flat_map(|v| v.get_ref())
                .for_each(&mut one);
            l.measurement.iter().for_each(|m| one(&m.get_ref().sensor));
        }
        for s in &raw.sensor {
            one(&s.get_ref().station);
        }
        for s in &raw.strategy {
            let s = s.get_ref();
            s.frequency_sensor.iter().for_each(&mut one);
            s.map_sensor.iter().for_each(&mut one);
        }
        for f in &raw.fault {
            f.get_ref().target.iter().for_each(&mut one);
        }
        if let Some(m) = &raw.metrics {
            let m = m.get_ref();
            m.sensors
                .iter()
                .flat_map(|v| v.get_ref())
                .for_each(&mut one);
            m.reference_sensor.iter().for_each(&mut one);
        }
        if let Some(s) = &raw.serve {
            s.get_ref()
                .range
                .iter()
                .for_each(|r| one(&r.get_ref().sensor));
        }
        // A list of plain strings: its longest entry, at the list.
        for s in &raw.strategy {
            if let Some(v) = &s.get_ref().speed_sensors {
                let longest = v.get_ref().iter().map(|n| n.chars().count()).max();
                spans.push((longest.unwrap_or(0), v.span()));
            }
        }
        match spans.into_iter().find(|(n, _)| *n > max) {
            None => Ok(()),
            Some((n, span)) => Err(self.err(
                Kind::OutOfRange,
                span,
                format!("a name of {n} characters is too long"),
                &format!("a name of at most {max} characters"),
            )),
        }
    }
}
