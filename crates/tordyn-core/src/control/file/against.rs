//! What a control file can only be checked against with the model and a scenario's step: the
//! loop's and the metrics' sensor names, the initial and the strategies' currents, the faults'
//! targets, whole numbers of steps, the recorded samples and the work of a run. Checked once,
//! before the first run, each error with the file, line and column of its key (not once per
//! run, not after the runs).

use super::schema::{RawControl, RawLoop};
use super::{ControlFile, Parser, Place, Res, ScenarioEntry};
use crate::control::registry;
use crate::control::runs::loop_for_strategy;
use crate::control::{LoopKey, LoopSettings};
use crate::limits::{self, readable};
use crate::model::schema::S;
use crate::model::{Model, ModelErrorKind as Kind};

/// Fewest integration steps a scenario must span: a run of fewer has no dynamics to report.
pub const MIN_SCENARIO_STEPS: f64 = 10.0;

/// Fewest samples a run must record (its first, at t = 0, and at least one more).
pub const MIN_RECORDED_SAMPLES: f64 = 2.0;

/// Places of the entries that are checked against the model and the scenarios' steps before
/// the first run ([`ControlFile::check_against`]), so that those messages name them too.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Places {
    /// `[loop] sampling_hz`.
    pub sampling_hz: Option<Place>,
    /// `[loop] delay_s`.
    pub delay_s: Option<Place>,
    /// `[loop] initial_current_a`.
    pub initial_current_a: Option<Place>,
    /// Each name of `[loop] sensors`.
    pub loop_sensors: Vec<Place>,
    /// Each `[[fault]]` (its target, else its kind).
    pub faults: Vec<Place>,
    /// Each name of `[metrics] sensors`.
    pub metrics_sensors: Vec<Place>,
    /// `[metrics] record_hz`.
    pub record_hz: Option<Place>,
    /// The `[loop]` table, `[metrics]` table (for what they leave to the defaults).
    pub loop_table: Option<Place>,
    pub metrics_table: Option<Place>,
}

impl Parser<'_> {
    /// `[loop] delay_s` below every scenario's duration (the set-point queue is sized from it).
    pub(super) fn delay_inside_scenarios(
        &self,
        raw: Option<&S<RawLoop>>,
        scenarios: &[ScenarioEntry],
    ) -> Res<()> {
        let Some(v) = raw.and_then(|l| l.get_ref().delay_s.as_ref()) else {
            return Ok(());
        };
        let delay = *v.get_ref();
        let Some(shortest) = scenarios
            .iter()
            .min_by(|a, b| a.scenario.duration_s.total_cmp(&b.scenario.duration_s))
        else {
            return Ok(());
        };
        if delay == 0.0 || delay < shortest.scenario.duration_s {
            return Ok(());
        }
        Err(self.err(
            Kind::OutOfRange,
            v.span(),
            format!(
                "delay_s = {} s is not shorter than scenario `{}` ({} s)",
                readable(delay),
                shortest.scenario.name,
                readable(shortest.scenario.duration_s)
            ),
            &format!(
                "0 <= delay_s <= {} s and below every scenario's duration_s",
                readable(super::bounds::MAX_DELAY_S)
            ),
        ))
    }

    /// The places of the entries checked against the model.
    pub(super) fn places(&self, raw: &RawControl) -> Places {
        let at = |s: std::ops::Range<usize>| Some(self.place(s));
        let mut p = Places::default();
        if let Some(l) = &raw.sampled_loop {
            let r = l.get_ref();
            p.loop_table = at(l.span());
            p.sampling_hz = r.sampling_hz.as_ref().and_then(|v| at(v.span()));
            p.delay_s = r.delay_s.as_ref().and_then(|v| at(v.span()));
            p.initial_current_a = r.initial_current_a.as_ref().and_then(|v| at(v.span()));
            if let Some(v) = &r.sensors {
                p.loop_sensors = v.get_ref().iter().map(|n| self.place(n.span())).collect();
            }
        }
        p.faults = raw
            .fault
            .iter()
            .map(|f| {
                let r = f.get_ref();
                self.place(r.target.as_ref().map_or(r.kind.span(), |t| t.span()))
            })
            .collect();
        if let Some(m) = &raw.metrics {
            let r = m.get_ref();
            p.metrics_table = at(m.span());
            p.record_hz = r.record_hz.as_ref().and_then(|v| at(v.span()));
            if let Some(v) = &r.sensors {
                p.metrics_sensors = v.get_ref().iter().map(|n| self.place(n.span())).collect();
            }
        }
        p
    }
}

/// One scenario's step and recording, as the runs take them.
#[derive(Debug, Clone, Copy)]
pub struct CaseSteps {
    /// Integration step, s.
    pub dt_s: f64,
    /// Steps between recorded samples.
    pub record_every: usize,
}

impl ControlFile {
    fn at_or(&self, place: Option<Place>, fallback: Place) -> String {
        self.at(place.unwrap_or(fallback))
    }

    /// Check everything of the file that needs `model` (with the file's sensors added,
    /// [`Self::model_with_sensors`]) and each scenario's step, before any run: the loop's
    /// settings per strategy ([`LoopSettings::check`]), the strategies' parameters (a strategy
    /// that cannot be built from them), the recorded samples and the steps of every run. The
    /// error names the file, line and column of the offending key. `steps` gives each of
    /// [`Self::scenarios`] its step and recording stride.
    pub fn check_against(&self, model: &Model, steps: &[CaseSteps]) -> Result<(), String> {
        let settings = self.loop_for(model);
        for (entry, st) in self.scenarios.iter().zip(steps) {
            self.check_loop(model, &settings, entry, *st)?;
        }
        for s in &self.strategies {
            let own = loop_for_strategy(self, s, &settings, model.dampers.len());
            if let Err(e) = registry::build(s, model, &own) {
                if !e.design {
                    let at = self.at(s.place_for(&e.message));
                    return Err(format!("{at}: strategy `{}`: {e}", s.name));
                }
            }
        }
        for (entry, st) in self.scenarios.iter().zip(steps) {
            self.check_steps(&settings, entry, *st)?;
        }
        Ok(())
    }

    /// The loop of every strategy against the model and the scenario's step.
    fn check_loop(
        &self,
        model: &Model,
        settings: &LoopSettings,
        entry: &ScenarioEntry,
        st: CaseSteps,
    ) -> Result<(), String> {
        let sc = &entry.scenario;
        let here = self.at(entry.place);
        for s in &self.strategies {
            let own = loop_for_strategy(self, s, settings, model.dampers.len());
            let Err((key, m)) = own.check(model, st.dt_s) else {
                continue;
            };
            let p = &self.places;
            let at = match key {
                LoopKey::SamplingHz => match entry.dt_place {
                    Some(dt) => self.at(dt),
                    None => self.at_or(p.sampling_hz, entry.place),
                },
                LoopKey::DelayS => self.at_or(p.delay_s, entry.place),
                LoopKey::Sensor(k) => self.at_or(p.loop_sensors.get(k).copied(), entry.place),
                // A constant's own current is its initial one (loop_for_strategy).
                LoopKey::InitialCurrentA if self.initial_current_a.is_none() => {
                    self.at(s.place_of("current_a"))
                }
                LoopKey::InitialCurrentA => self.at_or(p.initial_current_a, s.place),
                LoopKey::Fault(k) => self.at_or(p.faults.get(k).copied(), entry.place),
                LoopKey::Other => self.at_or(p.loop_table, entry.place),
            };
            // Only the whole numbers of steps depend on the scenario's step.
            return Err(match key {
                LoopKey::SamplingHz | LoopKey::DelayS => format!(
                    "{at}: {m} (scenario `{}` at {here}, dt_s = {} s)",
                    sc.name,
                    readable(st.dt_s)
                ),
                LoopKey::InitialCurrentA if self.initial_current_a.is_none() => format!(
                    "{at}: strategy `{}`: its current_a is the current before t = 0 too: {m}",
                    s.name
                ),
                _ => format!("{at}: {m}"),
            });
        }
        Ok(())
    }

    /// The scenario's steps and recorded samples: enough for a result, within the limits.
    fn check_steps(
        &self,
        settings: &LoopSettings,
        entry: &ScenarioEntry,
        st: CaseSteps,
    ) -> Result<(), String> {
        let sc = &entry.scenario;
        let here = self.at(entry.place);
        let steps = (sc.duration_s / st.dt_s).round();
        let period = 1.0 / settings.sampling_hz;
        if steps < MIN_SCENARIO_STEPS || sc.duration_s < 2.0 * period {
            return Err(format!(
                "{here}: scenario `{}`: duration_s = {} s is {} integration steps of {} s and {} \
                 sampling periods of {} s; allowed: at least {MIN_SCENARIO_STEPS} steps and 2 \
                 sampling periods",
                sc.name,
                readable(sc.duration_s),
                readable(steps),
                readable(st.dt_s),
                readable(sc.duration_s / period),
                readable(period)
            ));
        }
        limits::check(
            &format!("the time steps of scenario `{}`", sc.name),
            sc.duration_s / st.dt_s,
            limits::MAX_TIME_STEPS as f64,
            "shorten its duration_s or lengthen its dt_s",
        )
        .map_err(|e| format!("{here}: {e}"))?;
        let recorded = (steps / st.record_every as f64).floor() + 1.0;
        let record_at = self.at_or(self.places.record_hz, entry.place);
        limits::check(
            &format!("the recorded samples of a run of scenario `{}`", sc.name),
            recorded,
            limits::MAX_OUTPUT_SAMPLES as f64,
            "lower [metrics] record_hz or shorten duration_s",
        )
        .map_err(|e| format!("{record_at}: {e}"))?;
        if recorded < MIN_RECORDED_SAMPLES {
            return Err(format!(
                "{record_at}: record_hz = {} Hz records {} sample(s) in scenario `{}` ({} s, \
                 every {} s); allowed: a rate that records at least {MIN_RECORDED_SAMPLES} \
                 samples per run, record_hz >= {} Hz here",
                readable(self.metrics.record_hz),
                readable(recorded),
                sc.name,
                readable(sc.duration_s),
                readable(st.dt_s * st.record_every as f64),
                readable(1.0 / sc.duration_s)
            ));
        }
        Ok(())
    }
}
