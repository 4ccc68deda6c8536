//! The controller's side of one connection, without any I/O (issue 14 items 1 and 4): judge a
//! hello, then turn each measurement frame into set-points through the control file's
//! [`Strategy`] (the closed-loop code itself, not a copy), with the fail-safe: NaN or
//! out-of-range readings, a non-finite set-point and a silent client give the safe current
//! and say so in the status. Nothing is allocated per frame.

use super::frames::{decode_measurement, Accept, Hello, SensorDecl};
use super::protocol::{ProtocolError, RefuseCode, Role, Status, VERSION};
use tordyn_core::control::file::ServeSection;
use tordyn_core::control::sampled::LoopSettings;
use tordyn_core::control::strategy::{Sample, Strategy};
use tordyn_core::damper::Characteristic;
use tordyn_core::model::{Model, SensorKind};

/// The unit a protocol hello gives a sensor of this kind.
pub fn sensor_unit(kind: &SensorKind) -> &'static str {
    match kind {
        SensorKind::Torque { .. } => "N m",
        SensorKind::Angle { .. } => "rad",
        SensorKind::Speed { .. } => "rad/s",
    }
}

/// The loop's sensors of `settings` as a hello declares them (names of `model`'s sensors).
pub fn sensor_decls(model: &Model, settings: &LoopSettings) -> Result<Vec<SensorDecl>, String> {
    settings
        .sensors
        .iter()
        .map(|name| {
            let s = model
                .sensors
                .iter()
                .find(|s| &s.name == name)
                .ok_or_else(|| format!("the loop reads sensor `{name}`, which the model lacks"))?;
            Ok(SensorDecl {
                name: name.clone(),
                unit: sensor_unit(&s.kind).to_string(),
            })
        })
        .collect()
}

/// Compare two secrets in time independent of where they differ (the length is not secret:
/// it is compared too, but after the same work).
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    let n = a.len().max(b.len());
    let mut diff = (a.len() != b.len()) as u8;
    for k in 0..n {
        let x = a.get(k).copied().unwrap_or(0);
        let y = b.get(k).copied().unwrap_or(0);
        diff |= x ^ y;
    }
    // Keep the loop from being cut short by the optimizer's reasoning about `diff`.
    std::hint::black_box(diff) == 0
}

/// Judge a hello against what a server accepts: None if served, else the refusal's code and
/// reason. A controlling hello must declare the server's sensors (names and units, in
/// order), dampers and sampling period (to 1e-9 relative); a monitor's only the token.
pub fn judge(accept: &Accept, token: Option<&[u8]>, hello: &Hello) -> Option<(RefuseCode, String)> {
    if let Some(t) = token {
        if !constant_time_eq(t, &hello.token) {
            return Some((RefuseCode::Token, "wrong or missing token".into()));
        }
    }
    if hello.role == Role::Monitor {
        return None;
    }
    let a = accept;
    if hello.sensors != a.sensors {
        let list = |s: &[SensorDecl]| {
            s.iter()
                .map(|s| format!("{} [{}]", s.name, s.unit))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Some((
            RefuseCode::Sensors,
            format!(
                "the strategy reads the sensors {} in this order; the hello declares {}",
                list(&a.sensors),
                list(&hello.sensors)
            ),
        ));
    }
    if hello.dampers != a.dampers {
        return Some((
            RefuseCode::Dampers,
            format!(
                "the model's dampers are {}; the hello declares {}",
                a.dampers.join(", "),
                hello.dampers.join(", ")
            ),
        ));
    }
    let p = hello.sampling_period_s;
    if (p - accept.sampling_period_s).abs() > 1e-9 * accept.sampling_period_s {
        return Some((
            RefuseCode::SamplingPeriod,
            format!(
                "the strategy was built for a sampling period of {} s; the hello's is {p} s",
                accept.sampling_period_s
            ),
        ));
    }
    None
}

/// One controlling connection's controller.
pub struct Session {
    strategy: Box<dyn Strategy>,
    accept: Accept,
    token: Option<Vec<u8>>,
    max_current_a: Vec<f64>,
    safe_current_a: Vec<f64>,
    safe_current_source: String,
    ranges: Vec<(f64, f64)>,
    period_s: f64,
    /// Last sequence number and time received.
    last: Option<(u64, f64)>,
    // Per-frame buffers, sized once.
    values: Vec<f64>,
    valid: Vec<bool>,
    coil_a: Vec<f64>,
    last_setpoint_a: Vec<f64>,
    setpoints_a: Vec<f64>,
    diagnostics: Vec<f64>,
    status: Status,
    /// Times the strategy was reset for a non-finite state or set-point.
    strategy_resets: u64,
}

impl Session {
    /// A session running `strategy` (built from the control file for `model` and `settings`)
    /// with the fail-safe of `serve`; `token`: the secret a hello must carry (None: no check).
    pub fn new(
        model: &Model,
        settings: &LoopSettings,
        strategy: Box<dyn Strategy>,
        serve: &ServeSection,
        token: Option<Vec<u8>>,
    ) -> Result<Self, String> {
        let nd = model.dampers.len();
        let max_current_a: Vec<f64> = model
            .dampers
            .iter()
            .map(|d| {
                Characteristic::new(&model.characteristics[d.characteristic])
                    .max_admissible_current_a()
            })
            .collect();
        for (d, max) in model.dampers.iter().zip(&max_current_a) {
            if serve.safe_current_a > *max {
                return Err(format!(
                    "[serve] safe_current_a = {} A is above damper `{}`'s largest admissible \
                     current {max} A",
                    serve.safe_current_a, d.name
                ));
            }
        }
        let diagnostics = strategy.diagnostic_names();
        let ns = settings.sensors.len();
        // A sensor without a `[[serve.range]]` gets the physically possible range of its
        // reading from the model (issue 28 item 1): a +inf or 1e20 N m reading never reaches
        // the strategy.
        let plausible = tordyn_core::control::plausible::reading_ranges(model, &settings.sensors);
        let ranges = plausible
            .iter()
            .enumerate()
            .map(|(k, &from_model)| match serve.ranges.get(k) {
                Some(&(lo, hi)) if lo.is_finite() || hi.is_finite() => (lo, hi),
                _ => from_model,
            })
            .collect();
        Ok(Session {
            accept: Accept {
                version: VERSION,
                strategy: strategy.name().to_string(),
                sampling_period_s: 1.0 / settings.sampling_hz,
                sensors: sensor_decls(model, settings)?,
                dampers: model.dampers.iter().map(|d| d.name.clone()).collect(),
                diagnostics: diagnostics.clone(),
                // What the simulated loop's amplifier holds before the first answer
                // (LoopSettings::initial_current_a, empty: 0 A).
                initial_setpoints_a: if settings.initial_current_a.is_empty() {
                    vec![0.0; nd]
                } else {
                    settings.initial_current_a.clone()
                },
            },
            strategy,
            token,
            max_current_a,
            safe_current_a: vec![serve.safe_current_a; nd],
            safe_current_source: "configured".into(),
            ranges,
            period_s: 1.0 / settings.sampling_hz,
            last: None,
            values: vec![0.0; ns],
            valid: vec![true; ns],
            coil_a: vec![0.0; nd],
            last_setpoint_a: vec![0.0; nd],
            setpoints_a: vec![serve.safe_current_a; nd],
            diagnostics: vec![0.0; diagnostics.len()],
            status: Status::Ok,
            strategy_resets: 0,
        })
    }

    /// Replace the safe current by one per damper, A (the open-loop optimum of eq. (5.1),
    /// `[serve] safe_current_a = "open-loop-optimum"`), each checked admissible as
    /// [`Self::new`] checks the configured one.
    /// `source` names where the currents come from, for the status and the log.
    pub fn set_safe_current_a(&mut self, per_damper_a: &[f64], source: &str) -> Result<(), String> {
        if per_damper_a.len() != self.safe_current_a.len() {
            return Err(format!(
                "{} safe currents for {} dampers",
                per_damper_a.len(),
                self.safe_current_a.len()
            ));
        }
        for ((i, max), name) in per_damper_a
            .iter()
            .zip(&self.max_current_a)
            .zip(&self.accept.dampers)
        {
            if !(i.is_finite() && *i >= 0.0 && *i <= *max) {
                return Err(format!(
                    "the safe current {i} A of damper `{name}` lies outside its admissible \
                     range [0, {max}] A"
                ));
            }
        }
        self.safe_current_a.copy_from_slice(per_damper_a);
        self.setpoints_a.copy_from_slice(per_damper_a);
        self.safe_current_source = source.to_string();
        Ok(())
    }

    /// Where the safe current comes from: `configured` (`[serve] safe_current_a`, A) or what
    /// [`Self::set_safe_current_a`] was given.
    pub fn safe_current_source(&self) -> &str {
        &self.safe_current_source
    }

    /// The safe current per damper, A.
    pub fn safe_current_a(&self) -> &[f64] {
        &self.safe_current_a
    }

    /// What the server answers a hello it serves.
    pub fn accept(&self) -> &Accept {
        &self.accept
    }

    /// Judge a hello: None if served, else the refusal's code and reason. A controlling
    /// hello must declare the server's sensors (names and units, in order), dampers and
    /// sampling period (to 1e-9 relative); a monitor's only the token.
    pub fn judge(&self, hello: &Hello) -> Option<(RefuseCode, String)> {
        judge(&self.accept, self.token.as_deref(), hello)
    }

    /// The token hellos must carry.
    pub fn token(&self) -> Option<&[u8]> {
        self.token.as_deref()
    }

    /// Start a controlling connection's run: the strategy forgets its state.
    pub fn begin(&mut self, hello: &Hello) {
        self.strategy.reset();
        self.period_s = hello.sampling_period_s;
        self.last = None;
        self.status = Status::Ok;
        self.strategy_resets = 0;
        self.setpoints_a.copy_from_slice(&self.safe_current_a);
        self.diagnostics.fill(0.0);
    }

    /// Answer a measurement frame (type byte first): set-points in [`Self::setpoints_a`],
    /// diagnostics in [`Self::diagnostics`]; returns its sequence number and the status. The
    /// first frame's coil currents are the strategy's "previous set-points" (the amplifier's
    /// command before the controller took over).
    pub fn measurement(&mut self, frame: &[u8]) -> Result<(u64, Status), ProtocolError> {
        let head = decode_measurement(frame, &mut self.values, &mut self.valid, &mut self.coil_a)?;
        match self.last {
            Some((seq, t)) if head.seq <= seq || head.time_s < t => {
                return Err(ProtocolError::OutOfOrder {
                    last: seq,
                    found: head.seq,
                })
            }
            None => self.last_setpoint_a.copy_from_slice(&self.coil_a),
            _ => {}
        }
        self.last = Some((head.seq, head.time_s));
        let in_range = self
            .values
            .iter()
            .zip(&self.valid)
            .zip(&self.ranges)
            .all(|((v, ok), (lo, hi))| !ok || (v.is_finite() && *v >= *lo && *v <= *hi));
        // A coil current no amplifier can drive (twice the largest admissible, or not finite)
        // is a broken reading too: it would be the strategy's previous set-point.
        let coils_possible = self
            .coil_a
            .iter()
            .zip(&self.max_current_a)
            .all(|(i, max)| i.is_finite() && i.abs() <= 2.0 * max);
        if !coils_possible {
            // Not the strategy's previous set-point either (the first frame copies it).
            self.last_setpoint_a.copy_from_slice(&self.safe_current_a);
        }
        if !in_range || !coils_possible {
            return Ok((head.seq, self.safe(Status::SafeInvalidMeasurement)));
        }
        self.setpoints_a.copy_from_slice(&self.last_setpoint_a);
        let sample = Sample {
            time_s: head.time_s,
            period_s: self.period_s,
            measured: &self.values,
            valid: &self.valid,
            coil_current_a: &self.coil_a,
            last_setpoint_a: &self.last_setpoint_a,
        };
        self.strategy.update(&sample, &mut self.setpoints_a);
        if self.setpoints_a.iter().any(|i| !i.is_finite()) || !self.strategy.healthy() {
            // A non-finite state stays so: the strategy starts afresh from the next frame.
            self.strategy.reset();
            self.strategy_resets += 1;
            self.last_setpoint_a.copy_from_slice(&self.safe_current_a);
            self.diagnostics.fill(0.0);
            return Ok((head.seq, self.safe(Status::SafeStrategy)));
        }
        // The loop's own clamp (integration::controlled), so that a rig gets what the
        // simulator would apply.
        for (sp, max) in self.setpoints_a.iter_mut().zip(&self.max_current_a) {
            *sp = sp.clamp(0.0, *max);
        }
        self.last_setpoint_a.copy_from_slice(&self.setpoints_a);
        self.strategy.diagnostics(&mut self.diagnostics);
        self.status = Status::Ok;
        Ok((head.seq, Status::Ok))
    }

    /// The client has been silent for the configured periods: the safe current; returns the
    /// last sequence number received (0 before any) to echo.
    pub fn silence(&mut self) -> u64 {
        self.safe(Status::SafeSilent);
        self.last.map_or(0, |l| l.0)
    }

    fn safe(&mut self, status: Status) -> Status {
        self.setpoints_a.copy_from_slice(&self.safe_current_a);
        self.status = status;
        status
    }

    /// The set-points of the last answer, A.
    pub fn setpoints_a(&self) -> &[f64] {
        &self.setpoints_a
    }
    /// The diagnostics after the last answer.
    pub fn diagnostics(&self) -> &[f64] {
        &self.diagnostics
    }
    /// The last measurement's sensor values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    /// The last measurement's valid flags.
    pub fn valid(&self) -> &[bool] {
        &self.valid
    }
    /// The last measurement's coil currents, A.
    pub fn coil_a(&self) -> &[f64] {
        &self.coil_a
    }
    /// Times the strategy was reset this run because its state or set-point was not finite.
    pub fn strategy_resets(&self) -> u64 {
        self.strategy_resets
    }
    /// The range each reading must lie in (`[[serve.range]]`, else the model's physically
    /// possible one), in the loop's sensor order.
    pub fn ranges(&self) -> &[(f64, f64)] {
        &self.ranges
    }
    /// The status of the last answer.
    pub fn status(&self) -> Status {
        self.status
    }
    /// The time of the last measurement, s (0 before any).
    pub fn last_time_s(&self) -> f64 {
        self.last.map_or(0.0, |l| l.1)
    }
    /// The sampling period of the current run, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }
}
