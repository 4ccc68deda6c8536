//! From the raw file to a checked [`Model`]: every error names file, line, column, what was
//! found and what is allowed.

use std::collections::HashMap;
use std::ops::Range;

use super::error::{ModelError, ModelErrorKind as Kind};
use super::schema::*;
use super::*;
use crate::element::Coupling;

mod items;
mod machines;
pub(crate) mod ranges;
mod topology;

use crate::limits::readable;

/// Parse and validate a model file. `file` names the source in messages only; no file is read.
pub fn parse_model(source: &str, file: &str) -> Result<Model, ModelError> {
    let raw: RawModel = toml::from_str(source).map_err(|e| toml_error(&e, file, source))?;
    Validator { file, source }.model(raw)
}

/// Parse and validate a model file given as raw bytes: text that is not UTF-8 is refused with
/// the line and column of the first invalid byte (a Latin-1 comment, a binary file).
pub fn parse_model_bytes(bytes: &[u8], file: &str) -> Result<Model, ModelError> {
    parse_model(utf8_source(bytes, file)?, file)
}

/// `bytes` as UTF-8 text, or an error at the line and column of the first invalid byte (the
/// model and the control file alike).
pub(crate) fn utf8_source<'a>(bytes: &'a [u8], file: &str) -> Result<&'a str, ModelError> {
    std::str::from_utf8(bytes).map_err(|e| {
        let valid = &bytes[..e.valid_up_to()];
        let valid = std::str::from_utf8(valid).unwrap_or_default();
        let (line, column) = super::error::line_column(valid, valid.len());
        ModelError {
            kind: Kind::Syntax,
            file: file.to_string(),
            line,
            column,
            message: format!(
                "byte 0x{:02x} is not valid UTF-8 (is the file saved as Latin-1?)",
                bytes[e.valid_up_to()]
            ),
            allowed: Some("a UTF-8 text file (TOML)".to_string()),
        }
    })
}

pub(crate) fn toml_error(e: &toml::de::Error, file: &str, source: &str) -> ModelError {
    let message = e.message().trim().to_string();
    let kind = if message.starts_with("unknown field") {
        Kind::UnknownKey
    } else if message.starts_with("missing field") {
        Kind::Missing
    } else if message.starts_with("invalid type") || message.starts_with("invalid value") {
        Kind::WrongType
    } else {
        Kind::Syntax
    };
    let allowed = match kind {
        Kind::UnknownKey => message
            .split_once(", expected ")
            .map(|(_, rest)| rest.to_string()),
        _ => None,
    };
    let message = match (&allowed, kind) {
        (Some(_), Kind::UnknownKey) => message
            .split_once(", expected ")
            .map_or(message.clone(), |(m, _)| m.to_string()),
        _ => message,
    };
    ModelError::at(
        kind,
        file,
        source,
        e.span().unwrap_or(0..0),
        message,
        allowed,
    )
}

pub(super) struct Validator<'a> {
    file: &'a str,
    source: &'a str,
}

pub(super) type Res<T> = Result<T, ModelError>;

impl Validator<'_> {
    pub(super) fn err(
        &self,
        kind: Kind,
        span: Range<usize>,
        msg: impl Into<String>,
        allowed: &str,
    ) -> ModelError {
        let allowed = (!allowed.is_empty()).then(|| allowed.to_string());
        ModelError::at(kind, self.file, self.source, span, msg, allowed)
    }

    pub(super) fn positive(&self, what: &str, v: &S<f64>) -> Res<f64> {
        let x = *v.get_ref();
        if !(x.is_finite() && x > 0.0) {
            return Err(self.err(
                Kind::OutOfRange,
                v.span(),
                format!("{what} must be positive, found {}", readable(x)),
                &self.allowed(what, "a finite number > 0", false),
            ));
        }
        self.bounded(what, v, false)
    }

    pub(super) fn non_negative(&self, what: &str, v: Option<&S<f64>>) -> Res<f64> {
        let Some(v) = v else { return Ok(0.0) };
        let x = *v.get_ref();
        if !(x.is_finite() && x >= 0.0) {
            return Err(self.err(
                Kind::OutOfRange,
                v.span(),
                format!("{what} must not be negative, found {}", readable(x)),
                &self.allowed(what, "a finite number >= 0", true),
            ));
        }
        self.bounded(what, v, true)
    }

    pub(super) fn finite(&self, what: &str, v: Option<&S<f64>>) -> Res<f64> {
        let Some(v) = v else { return Ok(0.0) };
        let x = *v.get_ref();
        if !x.is_finite() {
            return Err(self.err(
                Kind::OutOfRange,
                v.span(),
                format!("{what} must be finite, found {x}"),
                &self.allowed(what, "a finite number", true),
            ));
        }
        self.bounded(what, v, true)
    }

    /// The value if it lies within the key's accepted magnitudes ([`ranges::bounds_for`]);
    /// `zero_ok`: exactly 0 is accepted below the lower bound.
    fn bounded(&self, what: &str, v: &S<f64>, zero_ok: bool) -> Res<f64> {
        let x = *v.get_ref();
        let Some(r) = ranges::bounds_for(what) else {
            return Ok(x);
        };
        if (r.lo..=r.hi).contains(&x) || (zero_ok && x == 0.0) {
            return Ok(x);
        }
        Err(self.err(
            Kind::OutOfRange,
            v.span(),
            format!(
                "{what} = {} {} is outside the physically meaningful range tordyn accepts",
                readable(x),
                r.unit
            ),
            &self.allowed(what, "", zero_ok),
        ))
    }

    /// "lo <= key <= hi unit" for a key with bounds, else `fallback`.
    fn allowed(&self, what: &str, fallback: &str, zero_ok: bool) -> String {
        match ranges::bounds_for(what) {
            Some(r) => r.interval(ranges::key_of(what), zero_ok),
            None => fallback.to_string(),
        }
    }

    /// Index names of one kind, rejecting duplicates and empty names.
    pub(super) fn names<'n>(
        &self,
        kind: &str,
        names: impl Iterator<Item = &'n S<String>>,
    ) -> Res<HashMap<String, usize>> {
        let mut map = HashMap::new();
        let max = crate::limits::MAX_NAME_CHARS;
        for (i, n) in names.enumerate() {
            let chars = n.get_ref().chars().count();
            if chars > max {
                return Err(self.err(
                    Kind::OutOfRange,
                    n.span(),
                    format!("{kind} name of {chars} characters is too long"),
                    &format!("a name of at most {max} characters"),
                ));
            }
            if n.get_ref().trim().is_empty() {
                return Err(self.err(
                    Kind::Missing,
                    n.span(),
                    format!("{kind} name is empty"),
                    "a non-empty name",
                ));
            }
            if map.insert(n.get_ref().clone(), i).is_some() {
                return Err(self.err(
                    Kind::Duplicate,
                    n.span(),
                    format!("duplicate {kind} name `{}`", n.get_ref()),
                    &format!("a name not used by another {kind}"),
                ));
            }
        }
        Ok(map)
    }

    pub(super) fn lookup(
        &self,
        what: &str,
        map: &HashMap<String, usize>,
        name: &S<String>,
    ) -> Res<usize> {
        map.get(name.get_ref()).copied().ok_or_else(|| {
            let mut known: Vec<&String> = map.keys().collect();
            known.sort();
            let known = known
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ");
            self.err(
                Kind::UnknownReference,
                name.span(),
                format!("no {what} named `{}`", name.get_ref()),
                &if known.is_empty() {
                    format!("no {what} is defined")
                } else {
                    known
                },
            )
        })
    }

    fn model(&self, raw: RawModel) -> Res<Model> {
        let mesh = self.mesh(raw.mesh.as_ref())?;
        let materials = self.names("material", raw.material.iter().map(|m| &m.get_ref().name))?;
        let station_names = self.names("station", raw.station.iter().map(|s| &s.get_ref().name))?;
        if raw.station.is_empty() {
            return Err(self.err(
                Kind::Missing,
                0..0,
                "the model has no [[station]]",
                "at least one [[station]] with a name",
            ));
        }
        // Elements share one namespace: sensors refer to shafts and couplings alike.
        let element_names = self.names(
            "element (shaft or coupling)",
            raw.shaft
                .iter()
                .map(|s| &s.get_ref().name)
                .chain(raw.coupling.iter().map(|c| &c.get_ref().name)),
        )?;
        let characteristics_idx = self.names(
            "characteristic",
            raw.characteristic.iter().map(|c| &c.get_ref().name),
        )?;
        self.names(
            "rigid body",
            raw.rigid_body.iter().map(|b| &b.get_ref().name),
        )?;
        self.names("damper", raw.damper.iter().map(|d| &d.get_ref().name))?;
        self.names("motor", raw.motor.iter().map(|m| &m.get_ref().name))?;
        self.names("load", raw.load.iter().map(|l| &l.get_ref().name))?;
        self.names("sensor", raw.sensor.iter().map(|s| &s.get_ref().name))?;

        let mut shafts = Vec::new();
        let mut ends = Vec::new(); // (element, from, to, span of element)
        for s in &raw.shaft {
            let r = s.get_ref();
            let mat = &raw.material[self.lookup("material", &materials, &r.material)?].get_ref();
            shafts.push(self.shaft(r, mat)?);
            ends.push((
                ElementId::Shaft(shafts.len() - 1),
                self.lookup("station", &station_names, &r.from)?,
                self.lookup("station", &station_names, &r.to)?,
                r.name.span(),
            ));
        }
        self.mesh_size(&mesh, &shafts, &raw)?;
        let mut couplings = Vec::new();
        for c in &raw.coupling {
            let r = c.get_ref();
            let k = self.positive(
                &format!("coupling `{}`: stiffness_nm_per_rad", r.name.get_ref()),
                &r.stiffness_nm_per_rad,
            )?;
            let d = self.non_negative("damping_nms_per_rad", r.damping_nms_per_rad.as_ref())?;
            let tau = self.non_negative("retardation_time_s", r.retardation_time_s.as_ref())?;
            couplings.push(Coupling {
                name: r.name.get_ref().clone(),
                stiffness_nm_per_rad: k,
                damping_nms_per_rad: d + k * tau,
                length_m: self.non_negative("length_m", r.length_m.as_ref())?,
            });
            ends.push((
                ElementId::Coupling(couplings.len() - 1),
                self.lookup("station", &station_names, &r.from)?,
                self.lookup("station", &station_names, &r.to)?,
                r.name.span(),
            ));
        }
        for (_, a, b, span) in &ends {
            if a == b {
                return Err(self.err(
                    Kind::Topology,
                    span.clone(),
                    format!(
                        "element joins station `{}` to itself",
                        raw.station[*a].get_ref().name.get_ref()
                    ),
                    "`from` and `to` naming two different stations",
                ));
            }
        }
        let (order, links) = self.chain(&raw, &ends)?;

        // Stations in chain order with axial positions.
        let mut stations = Vec::with_capacity(order.len());
        let mut file_to_chain = vec![0; order.len()];
        let mut x = 0.0;
        for (k, &fi) in order.iter().enumerate() {
            if k > 0 {
                let el = links[k - 1].element;
                x += match el {
                    ElementId::Shaft(i) => shafts[i].length_m,
                    ElementId::Coupling(i) => couplings[i].length_m,
                };
            }
            let s = raw.station[fi].get_ref();
            stations.push(Station {
                name: s.name.get_ref().clone(),
                fixed: s.fixed,
                position_m: x,
            });
            file_to_chain[fi] = k;
        }
        let station = |name: &S<String>| -> Res<StationId> {
            Ok(file_to_chain[self.lookup("station", &station_names, name)?])
        };

        let mut rigid_bodies = Vec::new();
        for b in &raw.rigid_body {
            let r = b.get_ref();
            rigid_bodies.push(RigidBody {
                name: r.name.get_ref().clone(),
                station: station(&r.station)?,
                inertia_kg_m2: self.positive(
                    &format!("rigid body `{}`: inertia_kg_m2", r.name.get_ref()),
                    &r.inertia_kg_m2,
                )?,
                external_damping_nms_per_rad: self.non_negative(
                    "external_damping_nms_per_rad",
                    r.external_damping_nms_per_rad.as_ref(),
                )?,
            });
        }
        let mut characteristics = Vec::new();
        for c in &raw.characteristic {
            characteristics.push(self.characteristic(c.get_ref())?);
        }
        let mut dampers = Vec::new();
        for d in &raw.damper {
            let r = d.get_ref();
            dampers.push(Damper {
                name: r.name.get_ref().clone(),
                station: station(&r.station)?,
                ring_inertia_kg_m2: self.positive(
                    &format!("damper `{}`: ring_inertia_kg_m2", r.name.get_ref()),
                    &r.ring_inertia_kg_m2,
                )?,
                characteristic: self.lookup(
                    "characteristic",
                    &characteristics_idx,
                    &r.characteristic,
                )?,
                law: self.damper_law(r)?,
                coil: crate::damper::CoilLag {
                    time_constant_s: self
                        .non_negative("coil_time_constant_s", r.coil_time_constant_s.as_ref())?,
                },
                coil_resistance_ohm: r
                    .coil_resistance_ohm
                    .as_ref()
                    .map(|v| {
                        self.positive(
                            &format!("damper `{}`: coil_resistance_ohm", r.name.get_ref()),
                            v,
                        )
                    })
                    .transpose()?,
            });
        }
        let mut motors = Vec::new();
        for m in &raw.motor {
            let r = m.get_ref();
            let kind = self.motor_kind(r, m.span())?;
            motors.push(Motor {
                name: r.name.get_ref().clone(),
                station: station(&r.station)?,
                kind,
                nominal_torque_nm: r
                    .nominal_torque_nm
                    .as_ref()
                    .map(|v| self.positive("nominal_torque_nm", v))
                    .transpose()?,
                nominal_speed_rpm: r
                    .nominal_speed_rpm
                    .as_ref()
                    .map(|v| self.positive("nominal_speed_rpm", v))
                    .transpose()?,
            });
        }
        let nominal_nm = motors.iter().find_map(|m| m.nominal_torque_nm);
        let mut loads = Vec::new();
        for l in &raw.load {
            let r = l.get_ref();
            let torque_nm = self.finite("torque_nm", r.torque_nm.as_ref())?;
            let kind = match r.kind.get_ref().as_str() {
                "constant" => LoadKind::Constant { torque_nm },
                "harmonic" => LoadKind::Harmonic {
                    torque_nm,
                    amplitude_nm: self.load_amplitude(r, nominal_nm)?,
                    frequency_hz: self.non_negative("frequency_hz", r.frequency_hz.as_ref())?,
                },
                "step" => LoadKind::Step {
                    torque_nm,
                    time_s: self.non_negative("time_s", r.time_s.as_ref())?,
                    after_nm: self.finite("after_nm", r.after_nm.as_ref())?,
                },
                "chirp" => {
                    let Some(duration) = &r.duration_s else {
                        return Err(self.err(
                            Kind::Missing,
                            l.span(),
                            format!("chirp load `{}` needs duration_s", r.name.get_ref()),
                            "duration_s = <sweep time, s, > 0>",
                        ));
                    };
                    LoadKind::Chirp {
                        torque_nm,
                        amplitude_nm: self.load_amplitude(r, nominal_nm)?,
                        f0_hz: self.non_negative("f0_hz", r.f0_hz.as_ref())?,
                        f1_hz: self.non_negative("f1_hz", r.f1_hz.as_ref())?,
                        duration_s: self.positive("duration_s", duration)?,
                    }
                }
                "table" => {
                    let Some(file) = &r.file else {
                        return Err(self.err(
                            Kind::Missing,
                            l.span(),
                            format!("table load `{}` needs file", r.name.get_ref()),
                            "file = \"<two-column CSV: time_s, torque_nm>\"",
                        ));
                    };
                    LoadKind::Table {
                        file: file.get_ref().clone(),
                    }
                }
                other => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        r.kind.span(),
                        format!("unknown load kind `{other}`"),
                        "`constant`, `harmonic`, `step`, `chirp`, `table`",
                    ))
                }
            };
            loads.push(Load {
                name: r.name.get_ref().clone(),
                station: station(&r.station)?,
                kind,
                machine: self.load_machine(r, l.span())?,
            });
        }
        let mut sensors = Vec::new();
        for s in &raw.sensor {
            let r = s.get_ref();
            let kind = match r.kind.get_ref().as_str() {
                "torque" => {
                    let Some(el) = &r.element else {
                        return Err(self.err(
                            Kind::Missing,
                            s.span(),
                            format!("torque sensor `{}` needs `element`", r.name.get_ref()),
                            "element = \"<shaft or coupling name>\"",
                        ));
                    };
                    let idx = self.lookup("shaft or coupling", &element_names, el)?;
                    let element = if idx < shafts.len() {
                        ElementId::Shaft(idx)
                    } else {
                        ElementId::Coupling(idx - shafts.len())
                    };
                    let length = match element {
                        ElementId::Shaft(i) => shafts[i].length_m,
                        ElementId::Coupling(i) => couplings[i].length_m,
                    };
                    let position_m = match &r.position_m {
                        None => 0.5 * length,
                        Some(p) => {
                            let x = *p.get_ref();
                            if !(0.0..=length).contains(&x) {
                                return Err(self.err(
                                    Kind::OutOfRange,
                                    p.span(),
                                    format!(
                                        "position_m {x} lies outside element `{}`",
                                        el.get_ref()
                                    ),
                                    &format!("0 <= position_m <= {length}"),
                                ));
                            }
                            x
                        }
                    };
                    SensorKind::Torque {
                        element,
                        position_m,
                    }
                }
                kind @ ("angle" | "speed") => {
                    let Some(st) = &r.station else {
                        return Err(self.err(
                            Kind::Missing,
                            s.span(),
                            format!("{kind} sensor `{}` needs `station`", r.name.get_ref()),
                            "station = \"<station name>\"",
                        ));
                    };
                    let station = station(st)?;
                    if kind == "angle" {
                        SensorKind::Angle { station }
                    } else {
                        SensorKind::Speed { station }
                    }
                }
                other => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        r.kind.span(),
                        format!("unknown sensor kind `{other}`"),
                        "`torque`, `angle`, `speed`",
                    ))
                }
            };
            sensors.push(Sensor {
                name: r.name.get_ref().clone(),
                kind,
            });
        }
        // Couplings are massless: a free station needs a rigid body or a shaft end.
        for (k, st) in stations.iter().enumerate() {
            let shaft_end = links
                .iter()
                .enumerate()
                .any(|(i, l)| matches!(l.element, ElementId::Shaft(_)) && (i == k || i + 1 == k));
            if !st.fixed && !shaft_end && !rigid_bodies.iter().any(|b| b.station == k) {
                let fi = order[k];
                return Err(self.err(Kind::Missing, raw.station[fi].span(), format!("station `{}` has no inertia: only couplings meet there", st.name), "a [[rigid_body]] at the station (e.g. the coupling half), a shaft ending there, or fixed = true"));
            }
        }
        let meta = raw.model.unwrap_or(RawMeta {
            name: None,
            description: None,
        });
        Ok(Model {
            name: meta.name.unwrap_or_else(|| self.file.to_string()),
            description: meta.description.unwrap_or_default(),
            stations,
            links,
            shafts,
            couplings,
            rigid_bodies,
            characteristics,
            dampers,
            motors,
            loads,
            sensors,
            mesh,
        })
    }
}
