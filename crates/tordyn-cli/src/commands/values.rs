//! Checked command-line numbers: NaN, infinities and negative magnitudes are refused where they
//! enter (clap then exits with 2 and names the option), not discovered later as a "singular
//! system" or written into results.

use tordyn_core::limits::readable;

fn number(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if !x.is_finite() {
        return Err(format!("{x} is not a finite number"));
    }
    Ok(x)
}

/// A coil current, A: finite, >= 0, at most 1000 A (the damper's own limit is checked
/// against its characteristic).
pub fn current_a(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(0.0..=1e3).contains(&x) {
        return Err(format!(
            "a coil current must lie in 0 to 1000 A, found {} A",
            readable(x)
        ));
    }
    Ok(x)
}

/// A ring-inertia factor: finite, in (0, 1000].
pub fn inertia_factor(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(x > 0.0 && x <= 1e3) {
        return Err(format!(
            "a ring-inertia factor must lie in (0, 1000], found {}",
            readable(x)
        ));
    }
    Ok(x)
}

/// A damper coefficient, N m s/rad: finite, 0 to 1e9.
pub fn damping_nms_per_rad(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(0.0..=1e9).contains(&x) {
        return Err(format!(
            "a damper coefficient must lie in 0 to 1e9 N m s/rad, found {}",
            readable(x)
        ));
    }
    Ok(x)
}

/// A torque amplitude, N m: finite, 0 to 1e9.
pub fn amplitude_nm(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(0.0..=1e9).contains(&x) {
        return Err(format!(
            "an amplitude must lie in 0 to 1e9 N m, found {}",
            readable(x)
        ));
    }
    Ok(x)
}

/// A load (excitation) frequency, Hz: finite, above 0, at most 100 kHz.
pub fn load_frequency_hz(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(x > 0.0 && x <= MAX_FREQUENCY_HZ) {
        return Err(format!(
            "a load frequency must lie above 0 and at most {} Hz, found {} Hz",
            readable(MAX_FREQUENCY_HZ),
            readable(x)
        ));
    }
    Ok(x)
}

/// Longest simulated time of one run, s: a drill string's 0.5 Hz mode needs minutes, not the
/// lab rig's 0.5 s; the work is bounded by the step count, not by this.
pub const MAX_DURATION_S: f64 = 1.0e4;

/// A simulated time, s: above 0, at most [`MAX_DURATION_S`] (the time steps it takes are
/// bounded separately, by `tordyn_core::limits::MAX_TIME_STEPS`).
pub fn duration_s(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(x > 0.0 && x <= MAX_DURATION_S) {
        return Err(format!(
            "a duration must lie above 0 and at most {MAX_DURATION_S:e} s, found {} s",
            readable(x)
        ));
    }
    Ok(x)
}

/// A slip speed, rad/s: above 0, at most 1e6.
pub fn slip_rad_s(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if !(x > 0.0 && x <= 1e6) {
        return Err(format!(
            "a slip speed must lie above 0 and at most 1e6 rad/s, found {}",
            readable(x)
        ));
    }
    Ok(x)
}

/// A measured natural frequency, Hz: above 0, at most 100 kHz.
pub fn natural_frequency_hz(s: &str) -> Result<f64, String> {
    load_frequency_hz(s)
}

/// Highest frequency any command evaluates, Hz: torsional dynamics of drive trains lie far
/// below; beyond it w^2 J overflows the assembled matrices' useful range.
pub const MAX_FREQUENCY_HZ: f64 = 1e5;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_infinite_and_negative_values_are_refused() {
        for bad in ["nan", "NaN", "inf", "-inf", "-1e-300", "-1", "1e308", "x"] {
            assert!(current_a(bad).is_err(), "{bad}");
            assert!(damping_nms_per_rad(bad).is_err(), "{bad}");
        }
        assert_eq!(current_a("1.5"), Ok(1.5));
        assert_eq!(current_a("0"), Ok(0.0));
        assert!(load_frequency_hz("0").is_err());
        assert!(load_frequency_hz("1e6").is_err());
        assert!(duration_s("1e-300").is_ok());
        assert!(duration_s("61").is_ok());
        assert!(duration_s("1.1e4").is_err());
        let message = current_a("1e308").unwrap_err();
        assert!(message.contains("1e308 A"), "{message}");
    }
}
