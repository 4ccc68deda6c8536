//! Event location inside a step (stick and break-away of the rings).

use super::event_root::event_root;
use super::stepper::{Problem, Ring, State};
use super::trapezoid::{Step, Work};
use super::types::{Event, EventKind, SimError};

impl<'a> Problem<'a> {
    /// Event function of ring k at a state: crosses zero where the ring changes mode; `hold`
    /// the holding torques at the state (when the ring is stuck).
    pub(super) fn event_value(&self, x: &State, k: usize, hold: &[f64]) -> f64 {
        match x.rings[k] {
            Ring::Slipping(sign) => sign * (self.s.at_damper(k, &x.v) - x.w[k]),
            Ring::Stuck => self.mf_d(&x.i, k).0 - hold[k].abs(),
            Ring::Smooth => 1.0,
        }
    }

    /// Mode of a ring whose slip has just reached zero, or which starts from rest relative to
    /// its station: stuck if the holding torque stays within M_F, else slipping the way the
    /// holding torque pushes.
    pub(super) fn settle(
        &self,
        x: &mut State,
        k: usize,
        ws: &mut Work<'a>,
    ) -> Option<Option<EventKind>> {
        x.w[k] = self.s.at_damper(k, &x.v);
        x.rings[k] = Ring::Stuck;
        self.holding_torques(x, ws)?;
        let hold = ws.hold[k];
        if hold.abs() <= self.mf_d(&x.i, k).0 {
            Some(Some(EventKind::Stick))
        } else {
            x.rings[k] = Ring::Slipping(-hold.signum());
            Some(None)
        }
    }

    /// The holding torques at `x` into `ws.hold` when a ring is stuck there (else zeros).
    pub(super) fn holds_at(&self, x: &State, ws: &mut Work<'a>) -> Option<()> {
        if x.rings.contains(&Ring::Stuck) {
            self.holding_torques(x, ws)
        } else {
            ws.hold.fill(0.0);
            Some(())
        }
    }
}

/// Advance `x` to `t_end` by steps of `h_nominal`, splitting a step at the first stick or
/// break-away of a Bingham ring inside it (smooth-law rings have no events); `done` takes
/// every (sub-)step taken, for the energy accounts. `bufs`: the work and two step buffers.
pub(super) fn advance<'a>(
    p: &Problem<'a>,
    x: &mut State,
    t_end: f64,
    h_nominal: f64,
    bufs: (&mut Work<'a>, &mut Step, &mut Step),
    events: &mut Vec<Event>,
    done: &mut dyn FnMut(&Step),
) -> Result<(), SimError> {
    let (ws, trial, sub) = bufs;
    let nd = x.rings.len();
    let mut guard = 0;
    while x.t < t_end - 1e-12 * h_nominal {
        // A whole step is exactly the nominal one (t_end - t rounds differently far from
        // t = 0, and would defeat the cached factors); after an event, the remainder.
        let h = if guard == 0 { h_nominal } else { t_end - x.t };
        ws.hold_valid = false;
        p.step(x, h, ws, trial)
            .ok_or(SimError::NonFinite { t_s: x.t })?;
        p.holds_at(&trial.next, ws)
            .ok_or(SimError::Singular { t_s: x.t })?;
        // (Kept apart: locating an event computes holding torques at other states.)
        ws.hold_end.copy_from_slice(&ws.hold);
        // Earliest ring whose event function changes sign in this step.
        let mut earliest: Option<(usize, f64)> = None;
        let mut in_sub: Option<usize> = None;
        for k in 0..nd {
            let frictionless = p.mf_d(&x.i, k).0 <= 0.0 && p.mf_d(&trial.next.i, k).0 <= 0.0;
            match x.rings[k] {
                Ring::Smooth => continue,
                Ring::Slipping(_) if frictionless => continue, // a viscous ring never sticks
                _ => {}
            }
            let g_end = p.event_value(&trial.next, k, &ws.hold_end);
            if g_end < 0.0 {
                let (theta, held) =
                    locate(p, x, h, k, g_end, ws, sub).ok_or(SimError::NonFinite { t_s: x.t })?;
                // `sub` holds the sub-step to theta only if this ring's search ended there.
                in_sub = held.then_some(k);
                if earliest.is_none_or(|(_, t)| theta < t) {
                    earliest = Some((k, theta));
                }
            }
        }
        guard += 1;
        match earliest {
            Some((k, theta)) if guard < 64 => {
                if in_sub != Some(k) {
                    p.step(x, theta * h, ws, sub)
                        .ok_or(SimError::NonFinite { t_s: x.t })?;
                }
                done(sub);
                std::mem::swap(x, &mut sub.next);
                let kind = match x.rings[k] {
                    Ring::Slipping(_) => {
                        p.settle(x, k, ws).ok_or(SimError::Singular { t_s: x.t })?
                    }
                    Ring::Stuck => {
                        p.holding_torques(x, ws)
                            .ok_or(SimError::Singular { t_s: x.t })?;
                        x.rings[k] = Ring::Slipping(-ws.hold[k].signum());
                        Some(EventKind::BreakAway)
                    }
                    Ring::Smooth => None,
                };
                if let Some(kind) = kind {
                    events.push(Event {
                        time_s: x.t,
                        damper: k,
                        kind,
                    });
                }
            }
            Some((k, _)) => {
                // A ring grazing its break-away (the holding torque touching M_F at its
                // extremum) alternates between breaking away and a slip that reverses at
                // once. After 64 events in one step it is held stuck for the rest of the step
                // (its holding torque then exceeds M_F by the grazing amount only) instead of
                // accepting a slip against its friction's sign, which would put energy into
                // the train (found by the closed-loop injection test).
                x.w[k] = p.s.at_damper(k, &x.v);
                if x.rings[k] != Ring::Stuck {
                    x.rings[k] = Ring::Stuck;
                    events.push(Event {
                        time_s: x.t,
                        damper: k,
                        kind: EventKind::Stick,
                    });
                }
                p.step(x, h, ws, trial)
                    .ok_or(SimError::NonFinite { t_s: x.t })?;
                done(trial);
                std::mem::swap(x, &mut trial.next);
            }
            None => {
                done(trial);
                std::mem::swap(x, &mut trial.next);
                // The holding torques at the new state are those found for the trial's end.
                ws.hold.copy_from_slice(&ws.hold_end);
                ws.hold_valid = true;
            }
        }
    }
    Ok(())
}

/// Fraction theta in (0, 1] of the step h at which ring k's event function reaches zero, and
/// whether `scratch` holds the sub-step to exactly that theta (the caller then need not repeat
/// it). `g_end` is the event function at the end of the whole step (already known: negative).
/// The search is [`event_root`]; each of its trials is a sub-step of the train from `x`.
pub(super) fn locate<'a>(
    p: &Problem<'a>,
    x: &State,
    h: f64,
    k: usize,
    g_end: f64,
    ws: &mut Work<'a>,
    scratch: &mut Step,
) -> Option<(f64, bool)> {
    if x.rings[k] == Ring::Stuck {
        p.holding_torques(x, ws)?;
    }
    let g_start = p.event_value(x, k, &ws.hold);
    let g = |theta: f64| -> Option<f64> {
        ws.trial_substeps += 1;
        p.step(x, theta * h, ws, scratch)?;
        if scratch.next.rings[k] == Ring::Stuck {
            p.holding_torques(&scratch.next, ws)?;
        }
        Some(p.event_value(&scratch.next, k, &ws.hold))
    };
    event_root(g, g_start, g_end)
}
