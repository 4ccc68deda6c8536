//! The `[serve]` section of the control file: the fail-safe of `tordyn serve` (issue 14
//! item 4; docs/control-file.md).

use std::collections::HashSet;

use super::schema::{RawSafeCurrent, RawServe};
use super::{quoted, Parser, Res};
use crate::model::schema::S;
use crate::model::ModelErrorKind as Kind;

/// The name `[serve] safe_current_a` takes for the open-loop optimum of eq. (5.1).
pub const OPEN_LOOP_OPTIMUM: &str = "open-loop-optimum";

/// Default number of silent sampling periods after which the server commands the safe
/// current.
pub const DEFAULT_SILENT_PERIODS: u32 = 10;

/// The fail-safe settings of `tordyn serve`.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeSection {
    /// Current every damper gets when the controller cannot trust its input, A: 0 (the
    /// default) is the passive train; the open-loop optimum of eq. (5.1) is `tordyn optimize`'s
    /// current. Checked admissible against the model when the server starts.
    pub safe_current_a: f64,
    /// `safe_current_a = "open-loop-optimum"`: the server computes the open-loop optimum of
    /// eq. (5.1) (`tordyn optimize`'s current per damper) at start-up and uses it instead of
    /// `safe_current_a` (then 0).
    pub open_loop_optimum: bool,
    /// After this many sampling periods without a measurement the server commands the safe
    /// current (and says so in the status).
    pub silent_periods: u32,
    /// Declared range `[min, max]` per loop sensor (in the order of `[loop] sensors`; the
    /// whole real line when not declared): a reading outside, or NaN, gives the safe current.
    pub ranges: Vec<(f64, f64)>,
    /// `file:line:column` of `safe_current_a` (for the model's admissibility message).
    pub safe_current_at: Option<super::Place>,
}

impl Parser<'_> {
    pub(super) fn serve(&self, raw: Option<&S<RawServe>>, sensors: &[String]) -> Res<ServeSection> {
        let mut s = ServeSection {
            safe_current_a: 0.0,
            open_loop_optimum: false,
            silent_periods: DEFAULT_SILENT_PERIODS,
            ranges: vec![(f64::NEG_INFINITY, f64::INFINITY); sensors.len()],
            safe_current_at: None,
        };
        let Some(raw) = raw else { return Ok(s) };
        let r = raw.get_ref();
        if let Some(v) = &r.safe_current_a {
            match v.get_ref() {
                RawSafeCurrent::Amperes(x) => {
                    let x = S::new(v.span(), *x);
                    s.safe_current_a = self.number("safe_current_a", &x, true)?;
                }
                RawSafeCurrent::Named(name) if name == OPEN_LOOP_OPTIMUM => {
                    s.open_loop_optimum = true;
                }
                RawSafeCurrent::Named(name) => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        v.span(),
                        format!("safe_current_a = \"{name}\" is not a current"),
                        "a finite number >= 0 (A), or \"open-loop-optimum\"",
                    ))
                }
            }
            s.safe_current_at = Some(self.place(v.span()));
        }
        if let Some(v) = &r.silent_periods {
            let n = *v.get_ref();
            s.silent_periods = u32::try_from(n)
                .ok()
                .filter(|n| (1..=1_000_000).contains(n))
                .ok_or_else(|| {
                    self.err(
                        Kind::OutOfRange,
                        v.span(),
                        format!("silent_periods = {n} is out of range"),
                        "an integer in [1, 1000000]",
                    )
                })?;
        }
        let mut seen = HashSet::new();
        for range in &r.range {
            let g = range.get_ref();
            let name = g.sensor.get_ref();
            let Some(k) = sensors.iter().position(|x| x == name) else {
                return Err(self.err(
                    Kind::UnknownReference,
                    g.sensor.span(),
                    format!("range of `{name}`, which is not one of [loop] sensors"),
                    &quoted(sensors.iter().map(String::as_str)),
                ));
            };
            if !seen.insert(k) {
                return Err(self.err(
                    Kind::Duplicate,
                    g.sensor.span(),
                    format!("a second range of `{name}`"),
                    "one [[serve.range]] per sensor",
                ));
            }
            let (lo, hi) = (*g.min.get_ref(), *g.max.get_ref());
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(self.err(
                    Kind::OutOfRange,
                    g.max.span(),
                    format!("range of `{name}` is [{lo}, {hi}]"),
                    "finite min < max, in the sensor's unit",
                ));
            }
            s.ranges[k] = (lo, hi);
        }
        Ok(s)
    }
}
