//! From the raw file to a checked [`Model`]: every error names file, line, column, what was
//! found and what is allowed.

use std::collections::HashMap;
use std::ops::Range;

use super::error::{ModelError, ModelErrorKind as Kind};
use super::schema::*;
use super::*;
use crate::element::{tube_polar_moment_m4, Coupling, ShaftSegment};

/// Parse and validate a model file. `file` names the source in messages only; no file is read.
pub fn parse_model(source: &str, file: &str) -> Result<Model, ModelError> {
    let raw: RawModel = toml::from_str(source).map_err(|e| toml_error(&e, file, source))?;
    Validator { file, source }.model(raw)
}

fn toml_error(e: &toml::de::Error, file: &str, source: &str) -> ModelError {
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

struct Validator<'a> {
    file: &'a str,
    source: &'a str,
}

type Res<T> = Result<T, ModelError>;

impl Validator<'_> {
    fn err(
        &self,
        kind: Kind,
        span: Range<usize>,
        msg: impl Into<String>,
        allowed: &str,
    ) -> ModelError {
        let allowed = (!allowed.is_empty()).then(|| allowed.to_string());
        ModelError::at(kind, self.file, self.source, span, msg, allowed)
    }

    fn positive(&self, what: &str, v: &S<f64>) -> Res<f64> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(
                Kind::OutOfRange,
                v.span(),
                format!("{what} must be positive, found {x}"),
                "a finite number > 0",
            ))
        }
    }

    fn non_negative(&self, what: &str, v: Option<&S<f64>>) -> Res<f64> {
        let Some(v) = v else { return Ok(0.0) };
        let x = *v.get_ref();
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(
                Kind::OutOfRange,
                v.span(),
                format!("{what} must not be negative, found {x}"),
                "a finite number >= 0",
            ))
        }
    }

    fn finite(&self, what: &str, v: Option<&S<f64>>) -> Res<f64> {
        let Some(v) = v else { return Ok(0.0) };
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(
                Kind::OutOfRange,
                v.span(),
                format!("{what} must be finite, found {x}"),
                "a finite number",
            ))
        }
    }

    /// Index names of one kind, rejecting duplicates and empty names.
    fn names<'n>(
        &self,
        kind: &str,
        names: impl Iterator<Item = &'n S<String>>,
    ) -> Res<HashMap<String, usize>> {
        let mut map = HashMap::new();
        for (i, n) in names.enumerate() {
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

    fn lookup(&self, what: &str, map: &HashMap<String, usize>, name: &S<String>) -> Res<usize> {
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
            });
        }
        let mut motors = Vec::new();
        for m in &raw.motor {
            let r = m.get_ref();
            let kind = match r.kind.get_ref().as_str() {
                "constant-torque" => MotorKind::ConstantTorque {
                    torque_nm: self.finite("torque_nm", r.torque_nm.as_ref())?,
                },
                other => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        r.kind.span(),
                        format!("unknown motor kind `{other}`"),
                        "`constant-torque` (asynchronous machines come in a later version)",
                    ))
                }
            };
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
        let mut loads = Vec::new();
        for l in &raw.load {
            let r = l.get_ref();
            let torque_nm = self.finite("torque_nm", r.torque_nm.as_ref())?;
            let kind = match r.kind.get_ref().as_str() {
                "constant" => LoadKind::Constant { torque_nm },
                "harmonic" => LoadKind::Harmonic {
                    torque_nm,
                    amplitude_nm: self.non_negative("amplitude_nm", r.amplitude_nm.as_ref())?,
                    frequency_hz: self.non_negative("frequency_hz", r.frequency_hz.as_ref())?,
                },
                other => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        r.kind.span(),
                        format!("unknown load kind `{other}`"),
                        "`constant`, `harmonic`",
                    ))
                }
            };
            loads.push(Load {
                name: r.name.get_ref().clone(),
                station: station(&r.station)?,
                kind,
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

    fn mesh(&self, raw: Option<&S<RawMesh>>) -> Res<MeshSettings> {
        let mut mesh = MeshSettings::default();
        let Some(raw) = raw else { return Ok(mesh) };
        let r = raw.get_ref();
        if let Some(h) = &r.max_element_length_m {
            mesh.max_element_length_m = self.positive("max_element_length_m", h)?;
        }
        if let Some(n) = &r.elements_per_segment {
            let v = *n.get_ref();
            if !(1..=1_000_000).contains(&v) {
                return Err(self.err(
                    Kind::OutOfRange,
                    n.span(),
                    format!("elements_per_segment must be at least 1, found {v}"),
                    "an integer from 1 to 1000000",
                ));
            }
            mesh.elements_per_segment = v as usize;
        }
        if let Some(m) = &r.mass {
            mesh.mass = match m.get_ref().as_str() {
                "consistent" => MassFormulation::Consistent,
                "lumped" => MassFormulation::Lumped,
                other => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        m.span(),
                        format!("unknown mass formulation `{other}`"),
                        "`consistent`, `lumped`",
                    ))
                }
            };
        }
        Ok(mesh)
    }

    fn shaft(&self, r: &RawShaft, mat: &RawMaterial) -> Res<ShaftSegment> {
        let name = r.name.get_ref();
        let length_m = self.positive(&format!("shaft `{name}`: length_m"), &r.length_m)?;
        let polar_moment_m4 = match (&r.outer_diameter_m, &r.polar_moment_m4) {
            (Some(_), Some(j)) => {
                return Err(self.err(
                    Kind::Conflict,
                    j.span(),
                    format!("shaft `{name}` gives both outer_diameter_m and polar_moment_m4"),
                    "either diameters or polar_moment_m4",
                ))
            }
            (None, None) => {
                return Err(self.err(
                    Kind::Missing,
                    r.name.span(),
                    format!("shaft `{name}` has neither outer_diameter_m nor polar_moment_m4"),
                    "outer_diameter_m (with optional inner_diameter_m) or polar_moment_m4",
                ))
            }
            (None, Some(j)) => {
                if let Some(di) = &r.inner_diameter_m {
                    return Err(self.err(
                        Kind::Conflict,
                        di.span(),
                        "inner_diameter_m needs outer_diameter_m",
                        "outer_diameter_m with inner_diameter_m, or polar_moment_m4 alone",
                    ));
                }
                self.positive(&format!("shaft `{name}`: polar_moment_m4"), j)?
            }
            (Some(d_o), None) => {
                let d_o_m = self.positive(&format!("shaft `{name}`: outer_diameter_m"), d_o)?;
                let d_i_m = self.non_negative("inner_diameter_m", r.inner_diameter_m.as_ref())?;
                if d_i_m >= d_o_m {
                    let span = r.inner_diameter_m.as_ref().map_or(d_o.span(), |d| d.span());
                    return Err(self.err(Kind::Geometry, span, format!("shaft `{name}`: inner_diameter_m {d_i_m} is not smaller than outer_diameter_m {d_o_m}"), &format!("0 <= inner_diameter_m < {d_o_m}")));
                }
                tube_polar_moment_m4(d_o_m, d_i_m)
            }
        };
        let density = self.positive(
            &format!("material `{}`: density_kg_m3", mat.name.get_ref()),
            &mat.density_kg_m3,
        )?;
        let inertia_layer_m4 = match (&r.inertia_layer_m4, &r.inertia_layer_kg_m2_per_m) {
            (Some(j), Some(_)) => {
                return Err(self.err(
                    Kind::Conflict,
                    j.span(),
                    format!(
                        "shaft `{name}` gives both inertia_layer_m4 and inertia_layer_kg_m2_per_m"
                    ),
                    "one of the two",
                ))
            }
            (Some(j), None) => self.non_negative("inertia_layer_m4", Some(j))?,
            (None, Some(q)) => self.non_negative("inertia_layer_kg_m2_per_m", Some(q))? / density,
            (None, None) => 0.0,
        };
        let temperature_c = r
            .temperature_c
            .as_ref()
            .map(|t| self.finite("temperature_c", Some(t)))
            .transpose()?;
        let shear_modulus_pa = self.modulus(mat, r, temperature_c)?;
        Ok(ShaftSegment {
            name: name.clone(),
            length_m,
            shear_modulus_pa,
            density_kg_m3: density,
            polar_moment_m4,
            inertia_layer_m4,
            retardation_time_s: self
                .non_negative("retardation_time_s", r.retardation_time_s.as_ref())?,
            external_damping_nms_per_rad_m: self.non_negative(
                "external_damping_nms_per_rad_m",
                r.external_damping_nms_per_rad_m.as_ref(),
            )?,
            temperature_c,
        })
    }

    /// G of a material at a segment's temperature: constant, or linear in a table G(T).
    fn modulus(&self, mat: &RawMaterial, shaft: &RawShaft, temperature_c: Option<f64>) -> Res<f64> {
        let mname = mat.name.get_ref();
        match (&mat.shear_modulus_pa, &mat.shear_modulus_table) {
            (Some(_), Some(t)) => Err(self.err(Kind::Conflict, t.span(), format!("material `{mname}` gives both shear_modulus_pa and shear_modulus_table"), "one of the two")),
            (None, None) => Err(self.err(Kind::Missing, mat.name.span(), format!("material `{mname}` has no shear modulus"), "shear_modulus_pa, or shear_modulus_table with temperature_c and shear_modulus_pa arrays")),
            (Some(g), None) => self.positive(&format!("material `{mname}`: shear_modulus_pa"), g),
            (None, Some(table)) => {
                let t = table.get_ref();
                let temps = t.temperature_c.get_ref();
                let moduli = t.shear_modulus_pa.get_ref();
                if temps.len() != moduli.len() || temps.is_empty() {
                    return Err(self.err(Kind::Conflict, table.span(), format!("material `{mname}`: {} temperatures but {} moduli", temps.len(), moduli.len()), "two non-empty arrays of equal length"));
                }
                self.strictly_increasing("temperature_c", &t.temperature_c)?;
                for g in moduli {
                    if !(g.is_finite() && *g > 0.0) {
                        return Err(self.err(Kind::OutOfRange, t.shear_modulus_pa.span(), format!("material `{mname}`: shear modulus {g} in table"), "finite moduli > 0"));
                    }
                }
                let Some(temp) = temperature_c else {
                    return Err(self.err(Kind::Missing, shaft.name.span(), format!("shaft `{}` uses temperature-dependent material `{mname}` but gives no temperature_c", shaft.name.get_ref()), "temperature_c = <operating temperature, deg C>"));
                };
                interpolate(temps, moduli, temp).ok_or_else(|| {
                    let span = shaft.temperature_c.as_ref().map_or(shaft.name.span(), |t| t.span());
                    self.err(Kind::OutOfRange, span, format!("temperature_c {temp} lies outside the table of material `{mname}`"), &format!("{} <= temperature_c <= {}", temps[0], temps[temps.len() - 1]))
                })
            }
        }
    }

    fn strictly_increasing(&self, what: &str, v: &S<Vec<f64>>) -> Res<()> {
        let xs = v.get_ref();
        for (i, w) in xs.windows(2).enumerate() {
            if w[1] <= w[0] || !w[0].is_finite() || !w[1].is_finite() {
                return Err(self.err(
                    Kind::Unsorted,
                    v.span(),
                    format!(
                        "{what} is not strictly increasing: entry {} is {} after {}",
                        i + 2,
                        w[1],
                        w[0]
                    ),
                    "finite values in strictly increasing order",
                ));
            }
        }
        Ok(())
    }

    fn characteristic(&self, r: &RawCharacteristic) -> Res<CurrentCharacteristic> {
        let name = r.name.get_ref();
        let n = r.current_a.get_ref().len();
        if n == 0 {
            return Err(self.err(
                Kind::Missing,
                r.current_a.span(),
                format!("characteristic `{name}` has no points"),
                "at least one current",
            ));
        }
        self.strictly_increasing(&format!("characteristic `{name}`: current_a"), &r.current_a)?;
        if r.current_a.get_ref()[0] < 0.0 {
            return Err(self.err(
                Kind::OutOfRange,
                r.current_a.span(),
                format!(
                    "characteristic `{name}`: negative current {}",
                    r.current_a.get_ref()[0]
                ),
                "currents >= 0 A",
            ));
        }
        for (what, col) in [
            ("friction_torque_nm", &r.friction_torque_nm),
            (
                "viscous_damping_nms_per_rad",
                &r.viscous_damping_nms_per_rad,
            ),
        ] {
            let v = col.get_ref();
            if v.len() != n {
                return Err(self.err(
                    Kind::Conflict,
                    col.span(),
                    format!(
                        "characteristic `{name}`: {what} has {} values for {n} currents",
                        v.len()
                    ),
                    &format!("{n} values, one per current"),
                ));
            }
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(self.err(
                    Kind::OutOfRange,
                    col.span(),
                    format!("characteristic `{name}`: {what} contains {x}"),
                    "finite values >= 0",
                ));
            }
            if let Some(i) = v.windows(2).position(|w| w[1] < w[0]) {
                return Err(self.err(
                    Kind::NonMonotone,
                    col.span(),
                    format!(
                        "characteristic `{name}`: {what} falls from {} to {} as the current rises",
                        v[i],
                        v[i + 1]
                    ),
                    "values that do not decrease with current (the MR effect grows with the field)",
                ));
            }
        }
        Ok(CurrentCharacteristic {
            name: name.clone(),
            current_a: r.current_a.get_ref().clone(),
            friction_torque_nm: r.friction_torque_nm.get_ref().clone(),
            viscous_damping_nms_per_rad: r.viscous_damping_nms_per_rad.get_ref().clone(),
            extrapolate: r.extrapolate,
        })
    }

    /// Order the stations into one serial chain. Returns file indices in chain order and links.
    fn chain(
        &self,
        raw: &RawModel,
        ends: &[(ElementId, usize, usize, Range<usize>)],
    ) -> Res<(Vec<usize>, Vec<Link>)> {
        let n = raw.station.len();
        let name = |i: usize| raw.station[i].get_ref().name.get_ref().clone();
        let mut adjacent: Vec<Vec<usize>> = vec![Vec::new(); n]; // indices into ends
        for (e, (_, a, b, span)) in ends.iter().enumerate() {
            for s in [*a, *b] {
                adjacent[s].push(e);
                if adjacent[s].len() > 2 {
                    return Err(self.err(Kind::Topology, span.clone(), format!("station `{}` joins more than two elements: branched trains need gear stages, which this version does not support", name(s)), "a serial chain: every station joins at most two elements"));
                }
            }
        }
        for (e, (_, a, b, span)) in ends.iter().enumerate() {
            if ends[..e]
                .iter()
                .any(|(_, c, d, _)| (c, d) == (a, b) || (c, d) == (b, a))
            {
                return Err(self.err(
                    Kind::Topology,
                    span.clone(),
                    format!(
                        "a second element joins stations `{}` and `{}`",
                        name(*a),
                        name(*b)
                    ),
                    "one element between two stations; combine parallel couplings into one",
                ));
            }
        }
        // Start at the first listed station that is an end of the chain.
        let start = (0..n).find(|&s| adjacent[s].len() <= 1).ok_or_else(|| {
            self.err(
                Kind::Topology,
                raw.station[0].span(),
                "the elements form a closed loop",
                "an open serial chain",
            )
        })?;
        let mut order = vec![start];
        let mut links = Vec::new();
        let mut used = vec![false; ends.len()];
        let mut current = start;
        while let Some(&e) = adjacent[current].iter().find(|&&e| !used[e]) {
            used[e] = true;
            let (element, a, b, _) = &ends[e];
            let (next, reversed) = if *a == current {
                (*b, false)
            } else {
                (*a, true)
            };
            if order.contains(&next) {
                return Err(self.err(
                    Kind::Topology,
                    ends[e].3.clone(),
                    "the elements form a closed loop",
                    "an open serial chain",
                ));
            }
            links.push(Link {
                element: *element,
                left: order.len() - 1,
                reversed,
            });
            order.push(next);
            current = next;
        }
        if let Some(s) = (0..n).find(|s| !order.contains(s)) {
            return Err(self.err(
                Kind::Topology,
                raw.station[s].span(),
                format!(
                    "station `{}` is not connected to station `{}`: the train is disconnected",
                    name(s),
                    name(start)
                ),
                "one connected chain of shafts and couplings",
            ));
        }
        Ok((order, links))
    }
}

/// Linear interpolation in a strictly increasing table; None outside its range.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    if xs.len() == 1 {
        return (x == xs[0]).then_some(ys[0]);
    }
    if x < xs[0] || x > xs[xs.len() - 1] {
        return None;
    }
    let i = xs.windows(2).position(|w| x <= w[1])?;
    let t = (x - xs[i]) / (xs[i + 1] - xs[i]);
    Some(ys[i] + t * (ys[i + 1] - ys[i]))
}
