//! The root search behind event location ([`super::events`]): where, as a fraction of a step,
//! a ring's event function (its slip, or M_F less its holding torque) reaches zero.
//!
//! Hand-written rather than [`crate::numeric::brent_root`] or a crate's Brent: every trial is a
//! sub-step of the whole train (a factorization and a solve), so the search is built to stop at
//! the event function's rounding noise instead of a fixed tolerance (see [`NOISE_BRACKET`]),
//! and it tells the caller whether its last trial is the sub-step to the root, which the caller
//! then keeps instead of repeating it.

/// Bracket on theta (fraction of the step) below which a trial that did not halve the event
/// function ends the search of [`event_root`]: 1e-7 of the step is four orders below the O(h^2)
/// error of the located time (tests/stick_slip_analytic.rs: 19-45 h^2 / s, 3e-3 of the step
/// on the lab rig), and the ring's slip (or its holding torque's excess over M_F) left at the
/// event is then at most 1e-7 of its change over the step. (1e-9 took 25 % more trials on
/// the lab rig with the machines: a stuck ring's holding torque carries ~1e-9 N m of noise.)
pub(super) const NOISE_BRACKET: f64 = 1e-7;

/// Fraction theta in (0, 1] of a step at which an event function `g` goes from `g_start > 0`
/// (its value at theta = 0) to `g_end < 0` (at theta = 1) through zero, and whether the last
/// call of `g` was at exactly that theta. `g(theta)` takes a trial sub-step of length
/// theta h; `None` from it (a failed sub-step) ends the search with `None`. An end where g
/// is already within the tolerance (below) is the root, found without a trial: theta = 1e-9
/// (the least sub-step) at the start, 1 at the end.
///
/// Safeguarded inverse quadratic interpolation (Brent's idea), regula falsi when the parabola
/// leaves the bracket, bisection after a trial that did not halve the event function (so the
/// bracket always shrinks): the event function is smooth in theta, so three or four trials
/// usually find the root to 1e-11 of the step where plain Illinois needed eight to ten. Stops
/// when the bracket is below 1e-12 or the event function below 1e-11 of its change over the
/// step (theta then known to ~1e-11), or when a trial inside a bracket below
/// [`NOISE_BRACKET`] did not halve the event function: it is then at its rounding noise (a FEM
/// train turning at speed stores angles of ~1e2 rad, so a stuck ring's holding torque carries
/// ~1e-10 N m of noise from `K q`), the root is no better defined than the bracket already is,
/// and further bisections were half the trials of a run. The root returned is then the
/// bracket's end past the event (the event function there has already changed sign).
pub(super) fn event_root(
    mut g: impl FnMut(f64) -> Option<f64>,
    g_start: f64,
    g_end: f64,
) -> Option<(f64, bool)> {
    let (mut a, mut b) = (0.0, 1.0);
    let (mut ga, mut gb) = (g_start, g_end);
    let tolerance = 1e-11 * (ga - gb);
    // An end already within the tolerance is the root (a search would bisect towards it,
    // regula falsi rounding onto it, until the bracket is below 1e-12: 40 trials).
    if ga <= tolerance {
        return Some((1e-9, false));
    }
    if -gb <= tolerance {
        return Some((1.0, false));
    }
    // The latest point not kept as an end of the bracket (for the parabola).
    let mut older: Option<(f64, f64)> = None;
    let mut last = f64::NAN;
    let (mut stalled, mut previous) = (false, ga.max(-gb));
    for _ in 0..60 {
        let falsi = (a * gb - b * ga) / (gb - ga);
        let parabola = older.and_then(|(d, gd)| {
            // Inverse quadratic through (a, ga), (b, gb), (d, gd): theta as a function of g at 0.
            let (ab, ad, bd) = (ga - gb, ga - gd, gb - gd);
            let c = a * gb * gd / (ab * ad) - b * ga * gd / (ab * bd) + d * ga * gb / (ad * bd);
            (c.is_finite() && c > a && c < b).then_some(c)
        });
        let c = match parabola {
            _ if stalled => 0.5 * (a + b),
            Some(c) => c,
            None if falsi.is_finite() && falsi > a && falsi < b => falsi,
            None => 0.5 * (a + b),
        };
        let gc = g(c)?;
        last = c;
        if gc.abs() <= tolerance {
            return Some((c.max(1e-9), c >= 1e-9));
        }
        // A trial that did not halve the event function (rounding noise near the root, a
        // kink) is followed by a bisection: the bracket keeps shrinking.
        stalled = gc.abs() > 0.5 * previous;
        previous = gc.abs();
        if gc > 0.0 {
            older = Some((a, ga));
            (a, ga) = (c, gc);
        } else {
            older = Some((b, gb));
            (b, gb) = (c, gc);
        }
        if b - a < 1e-12 || (stalled && b - a < NOISE_BRACKET) {
            break;
        }
    }
    let theta = b.max(1e-9);
    Some((theta, theta == last))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search on `g`, with every trial point it took.
    fn search(g: impl Fn(f64) -> f64) -> (f64, bool, Vec<f64>) {
        let mut trials = Vec::new();
        let (theta, reused) = event_root(
            |theta| {
                trials.push(theta);
                Some(g(theta))
            },
            g(0.0),
            g(1.0),
        )
        .expect("no trial fails");
        (theta, reused, trials)
    }

    /// Deterministic noise in [-1, 1] from the bits of theta (a FEM holding torque's rounding).
    fn noise(theta: f64) -> f64 {
        let bits = theta.to_bits().wrapping_mul(0x9E37_79B9_7F4A_7C15);
        2.0 * ((bits >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    /// A smooth or kinked event function, its root and the least |g'| near the root.
    struct Case {
        name: &'static str,
        g: fn(f64) -> f64,
        root: f64,
        least_slope: f64,
        /// Trials the search takes (each one a sub-step of the whole train in a run).
        trials: usize,
    }

    fn cases() -> Vec<Case> {
        vec![
            // Falsi overshoots where g flattens towards theta = 1, then the parabola.
            Case {
                name: "quadratic",
                g: |t| 0.3 - t + 0.5 * t * t,
                root: 1.0 - 0.4f64.sqrt(),
                least_slope: 0.6,
                trials: 7,
            },
            // g(0) far smaller than -g(1): the first trial's halving is judged against -g(1).
            Case {
                name: "steep start",
                g: |t| 0.01 - t - 3.0 * t * t,
                root: ((1.0f64 + 0.12).sqrt() - 1.0) / 6.0,
                least_slope: 1.0,
                trials: 5,
            },
            // Regula falsi stalls on the flat tail: the stall rule bisects.
            Case {
                name: "exponential",
                g: |t| (-20.0 * t).exp() - 0.01,
                root: 100f64.ln() / 20.0,
                least_slope: 0.19,
                trials: 10,
            },
            // A kink at the root (a slope 1e4 times smaller past it).
            Case {
                name: "kink",
                g: |t| if t < 0.6 { 0.6 - t } else { 1e-4 * (0.6 - t) },
                root: 0.6,
                least_slope: 1e-4,
                trials: 3,
            },
            // Linear only within 1e-6 of the root, flat beyond: bisected into the linear part,
            // where a parabola rounding onto the bracket's end must not be taken (3 trials more).
            Case {
                name: "narrow ramp",
                g: |t| (1e3 * (0.999 - t)).clamp(-1e-3, 1e-3),
                root: 0.999,
                least_slope: 1e3,
                trials: 23,
            },
            // Linear: the first falsi point is the root.
            Case {
                name: "linear, late",
                g: |t| 1.0 - 1e-6 - t,
                root: 1.0 - 1e-6,
                least_slope: 1.0,
                trials: 1,
            },
        ]
    }

    /// The search stops with |g| within 1e-11 of g's change over the step (theta then within
    /// that over the least slope) or with a bracket below 1e-12, in no more trials than its
    /// safeguards take on each shape; the last trial is the root, which the caller reuses.
    #[test]
    fn smooth_and_kinked_event_functions_are_located_to_the_tolerance() {
        for case in cases() {
            let (theta, reused, trials) = search(case.g);
            let tolerance = 1e-11 * ((case.g)(0.0) - (case.g)(1.0)) / case.least_slope;
            assert!(
                (theta - case.root).abs() <= tolerance.max(1e-12),
                "{}: theta {theta:e}, root {:e}, bound {tolerance:.1e}",
                case.name,
                case.root
            );
            assert!(
                trials.len() <= case.trials,
                "{}: {} trials ({:?}), the search takes {}",
                case.name,
                trials.len(),
                trials,
                case.trials
            );
            assert!(reused && trials.last() == Some(&theta), "{}", case.name);
        }
    }

    /// The event function's units (N m for a holding torque, rad/s for a slip) do not change
    /// the search: on `2^20 g` and `2^-20 g` (exact scalings) it takes the same trials to the
    /// same theta, its tolerance being relative to g's change over the step.
    #[test]
    fn the_search_does_not_depend_on_the_event_function_s_units() {
        for case in cases() {
            let (theta, _, trials) = search(case.g);
            for scale in [1048576.0, 1.0 / 1048576.0] {
                let scaled = search(|t| scale * (case.g)(t));
                assert_eq!(
                    (scaled.0, &scaled.2),
                    (theta, &trials),
                    "{} x {scale:e}",
                    case.name
                );
            }
        }
    }

    /// With rounding noise of 1e-9 on the event function (tolerance 1e-11) the search cannot
    /// meet its tolerance: it stops at the first stalled trial inside a bracket below
    /// NOISE_BRACKET, at the bracket's end past the event (g < 0 there: the mode switch is due).
    #[test]
    fn a_noisy_event_function_ends_the_search_at_the_noise_bracket() {
        for (amplitude, most_trials) in [(1e-9, 7), (1e-8, 7), (3e-8, 2), (1e-6, 4)] {
            let name = format!("noise {amplitude:e}");
            let g = move |t: f64| 0.3 - t + amplitude * noise(t);
            stops_past_the_event(&name, g, NOISE_BRACKET + amplitude, most_trials);
        }
    }

    /// The search on `g` (root 0.3, where the search cannot meet its tolerance) ends past the
    /// event (g < 0 there: the mode switch is due) within `width` of it, in at most
    /// `most_trials` trials, and says rightly whether its last trial is the theta it returns.
    fn stops_past_the_event(name: &str, g: impl Fn(f64) -> f64, width: f64, most_trials: usize) {
        let (theta, reused, trials) = search(&g);
        assert!(g(theta) < 0.0, "{name}: theta {theta} before the event");
        assert!((theta - 0.3).abs() <= width, "{name}: theta {theta}");
        assert!(
            trials.len() <= most_trials,
            "{name}: {} trials {trials:?}, the search takes {most_trials}",
            trials.len()
        );
        assert_eq!(reused, trials.last() == Some(&theta), "{name}: {trials:?}");
    }

    /// A step that ends with the event function within the tolerance of zero (at either end)
    /// takes no trial: the event is at theta = 1e-9 (the least sub-step) or at 1, and no trial
    /// sub-step is there to reuse. Inside the step, a root within 1e-9 of its start is put at
    /// 1e-9 too, and the trial at the root is then not the sub-step returned.
    #[test]
    fn an_event_at_an_end_of_the_step_takes_no_trial() {
        for (g_start, g_end, theta) in [(0.0, -1.0, 1e-9), (1e-12, -1.0, 1e-9), (1.0, -1e-12, 1.0)]
        {
            let mut calls = 0;
            let found = event_root(
                |_| {
                    calls += 1;
                    Some(-1.0)
                },
                g_start,
                g_end,
            );
            assert_eq!(
                (found, calls),
                (Some((theta, false)), 0),
                "g from {g_start} to {g_end}"
            );
        }
        let (theta, reused, trials) = search(|t| 2e-11 - t);
        assert_eq!(
            (theta, reused, trials.len()),
            (1e-9, false, 1),
            "{trials:?}"
        );
    }

    /// A jump of the event function through zero (a holding torque jumping with a current
    /// step) and cliffs too steep for the tolerance to be met at any float (slope 1e6 over a
    /// change of 2: |g| >= 2.5e-11 at both floats beside the root, the tolerance 2e-11) are
    /// bisected to the noise bracket or below: theta is past the event, within NOISE_BRACKET
    /// of it.
    #[test]
    fn discontinuous_event_functions_are_bisected_to_the_noise_bracket() {
        type Shape = (&'static str, fn(f64) -> f64, usize);
        let cases: [Shape; 4] = [
            (
                "jump from 2e-11",
                |t| if t < 0.3 { 2e-11 } else { -1.0 },
                31,
            ),
            ("jump to -2e-11", |t| if t < 0.3 { 1.0 } else { -2e-11 }, 31),
            ("cliff", |t| (1e6 * (0.3 - t) + 3e-11).clamp(-1.0, 1.0), 23),
            // Ended by the bracket's width below 1e-12 (a trial next to the root that halved
            // |g|, 5.5e-13 per float against a tolerance of 2e-14): one trial fewer than by
            // the noise rule after it.
            (
                "low cliff",
                |t| (1e4 * (0.3 - t) + 1e-13).clamp(-1e-3, 1e-3),
                26,
            ),
        ];
        for (name, g, most_trials) in cases {
            stops_past_the_event(name, g, NOISE_BRACKET, most_trials);
        }
    }

    /// A failed trial sub-step ends the search with no root.
    #[test]
    fn a_failed_trial_ends_the_search() {
        assert_eq!(event_root(|_| None, 1.0, -1.0), None);
    }
}
