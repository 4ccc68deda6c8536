//! Tick positions and labels of every figure: labels with as many decimals as the axis needs
//! (so no two ticks read alike), never "-0", and logarithmic axes with labelled 1-2-5 ticks
//! between the decades when the range is short enough to read a value off it.

/// A linear-axis tick label for an axis spanning `span`: decimals from the span (one more than
/// a twelfth of it needs, so 0.25 steps keep their second decimal), trailing zeros dropped, a
/// value within 1e-9 of the span of zero written "0" (no "-0.0" from rounding), and scientific
/// notation outside 1e-3..1e5.
pub fn linear_label(v: f64, span: f64) -> String {
    let span = if span.is_finite() && span > 0.0 {
        span
    } else {
        v.abs().max(1.0)
    };
    if v.abs() <= 1e-9 * span {
        return "0".into();
    }
    let magnitude = v.abs().max(span);
    if !(1e-3..1e5).contains(&magnitude) {
        return scientific(v, span);
    }
    let decimals = ((-(span / 12.0).log10()).ceil().max(0.0) as usize + 1).min(10);
    trim(&format!("{v:.decimals$}"))
}

/// Scientific label with enough mantissa digits for ticks `span` apart.
fn scientific(v: f64, span: f64) -> String {
    let digits = ((v.abs() / span * 12.0).log10().ceil().max(0.0) as usize).min(8);
    let s = format!("{v:.digits$e}");
    match s.split_once('e') {
        Some((m, e)) => format!("{}e{e}", trim(m)),
        None => s,
    }
}

/// A logarithmic-axis tick label: two significant digits at most (1-2-5 ticks need one,
/// 2.5 two), trailing zeros dropped.
pub fn log_label(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    if !(1e-3..1e5).contains(&v) {
        let s = format!("{v:.1e}");
        return match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m)),
            None => s,
        };
    }
    let decimals = (1 - v.log10().floor() as i32).max(0) as usize;
    trim(&format!("{v:.decimals$}"))
}

/// Drop trailing zeros after a decimal point (and the point itself).
fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// Tick positions of a logarithmic axis over `lo..hi` (both > 0): 1, 2 and 5 times each power
/// of ten within a range of up to three decades, 1 and 3 up to six, the decades beyond.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let decades = (hi / lo).log10();
    let mantissas: &[f64] = if decades <= 3.0 {
        &[1.0, 2.0, 5.0]
    } else if decades <= 6.0 {
        &[1.0, 3.0]
    } else {
        &[1.0]
    };
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mut out = Vec::new();
    for e in first..=last {
        for m in mantissas {
            // From the decimal string, so that 0.2 is the double nearest 0.2.
            let v: f64 = format!("{m}e{e}").parse().unwrap_or(f64::NAN);
            if v >= lo * (1.0 - 1e-12) && v <= hi * (1.0 + 1e-12) {
                out.push(v);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_negative_zero_and_no_duplicates_on_a_linear_axis() {
        // A shape's axis from -1.15 to 1.15 with rounding noise at 0.
        assert_eq!(linear_label(-1.0e-17, 2.3), "0");
        assert_eq!(linear_label(-0.0, 2.3), "0");
        assert_eq!(linear_label(-0.2, 2.3), "-0.2");
        let labels: Vec<String> = (0..=8)
            .map(|k| linear_label(0.25 * k as f64, 2.0))
            .collect();
        assert_eq!(
            labels,
            ["0", "0.25", "0.5", "0.75", "1", "1.25", "1.5", "1.75", "2"]
        );
        // A narrow band around 54.4 Hz keeps its decimals apart.
        let narrow: Vec<String> = (0..5)
            .map(|k| linear_label(54.40 + 0.01 * k as f64, 0.04))
            .collect();
        let mut unique = narrow.clone();
        unique.dedup();
        assert_eq!(unique.len(), 5, "{narrow:?}");
        assert_eq!(linear_label(150.0, 300.0), "150");
        assert_eq!(linear_label(2.0e5, 1.0e6), "2e5");
    }

    #[test]
    fn log_axes_label_the_values_between_the_decades() {
        assert_eq!(
            log_ticks(0.05, 40.0),
            [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
        );
        assert_eq!(
            log_ticks(0.05, 400.0),
            [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0]
        );
        // 7.7 lies between labelled 5 and 10 on a range of under three decades.
        let t = log_ticks(0.3, 9.0);
        assert!(t.contains(&5.0) && t.contains(&2.0), "{t:?}");
        let wide = log_ticks(1e-9, 1.0);
        assert_eq!((wide.len(), wide[0], wide[9]), (10, 1e-9, 1.0));
        let labels: Vec<String> = [0.05, 0.2, 1.0, 2.5, 50.0, 2e6]
            .iter()
            .map(|v| log_label(*v))
            .collect();
        assert_eq!(labels, ["0.05", "0.2", "1", "2.5", "50", "2e6"]);
    }
}
