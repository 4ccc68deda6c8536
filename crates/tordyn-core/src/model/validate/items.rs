//! Validation of single items: mesh settings, shaft segments, materials, current tables.

use super::*;
use crate::damper::{BoucWen, TorqueLaw};
use crate::element::{tube_polar_moment_m4, ShaftSegment};
use crate::limits::readable;
use crate::model::schema::RawDamper;
use crate::model::{MassFormulation, MeshSettings};

impl Validator<'_> {
    /// The torque law of a damper: `bingham` (default), `tanh` or `bouc-wen` with its keys.
    pub(super) fn damper_law(&self, r: &RawDamper) -> Res<TorqueLaw> {
        let name = r.name.get_ref();
        let law = r.law.as_ref().map_or("bingham", |l| l.get_ref().as_str());
        match law {
            "bingham" => Ok(TorqueLaw::Bingham),
            "tanh" => {
                let Some(eps) = &r.regularization_speed_rad_s else {
                    return Err(self.err(
                        Kind::Missing,
                        r.name.span(),
                        format!(
                            "damper `{name}` with law = \"tanh\" needs regularization_speed_rad_s"
                        ),
                        "regularization_speed_rad_s = <slip speed scale, rad/s, > 0>",
                    ));
                };
                Ok(TorqueLaw::Tanh {
                    regularization_speed_rad_s: self.positive("regularization_speed_rad_s", eps)?,
                })
            }
            "bouc-wen" => {
                let Some(bw) = &r.bouc_wen else {
                    return Err(self.err(
                        Kind::Missing,
                        r.name.span(),
                        format!("damper `{name}` with law = \"bouc-wen\" needs a bouc_wen table"),
                        "bouc_wen = { a = .., beta = .., gamma = .., n = .. }",
                    ));
                };
                let p = bw.get_ref();
                if !(p.a > 0.0
                    && p.beta + p.gamma > 0.0
                    && p.n >= 1.0
                    && [p.a, p.beta, p.gamma, p.n].iter().all(|v| v.is_finite()))
                {
                    return Err(self.err(Kind::OutOfRange, bw.span(), format!("damper `{name}`: Bouc-Wen parameters a = {}, beta = {}, gamma = {}, n = {}", p.a, p.beta, p.gamma, p.n), "a > 0, beta + gamma > 0, n >= 1"));
                }
                Ok(TorqueLaw::BoucWen(BoucWen {
                    a: p.a,
                    beta: p.beta,
                    gamma: p.gamma,
                    n: p.n,
                }))
            }
            other => {
                let span = r.law.as_ref().map_or(r.name.span(), |l| l.span());
                Err(self.err(
                    Kind::OutOfRange,
                    span,
                    format!("unknown damper law `{other}`"),
                    "`bingham`, `tanh`, `bouc-wen`",
                ))
            }
        }
    }

    pub(super) fn mesh(&self, raw: Option<&S<RawMesh>>) -> Res<MeshSettings> {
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

    pub(super) fn shaft(&self, r: &RawShaft, mat: &RawMaterial) -> Res<ShaftSegment> {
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
            stiffness_factor: match &r.stiffness_factor {
                Some(f) => self.positive(&format!("shaft `{name}`: stiffness_factor"), f)?,
                None => 1.0,
            },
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
                        return Err(self.err(Kind::OutOfRange, t.shear_modulus_pa.span(), format!("material `{mname}`: shear modulus {} in table", readable(*g)), "finite moduli > 0"));
                    }
                }
                self.bounded_values(&format!("material `{mname}`: shear_modulus_pa"), &t.shear_modulus_pa)?;
                self.bounded_values(&format!("material `{mname}`: temperature_c"), &t.temperature_c)?;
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

    /// Every value of a table column within the key's accepted magnitudes (0 allowed where the
    /// key may be zero).
    fn bounded_values(&self, what: &str, v: &S<Vec<f64>>) -> Res<()> {
        let Some(r) = super::ranges::bounds_for(what) else {
            return Ok(());
        };
        for (i, &x) in v.get_ref().iter().enumerate() {
            if !((r.lo..=r.hi).contains(&x) || x == 0.0 && r.lo >= 0.0) {
                return Err(self.err(
                    Kind::OutOfRange,
                    v.span(),
                    format!(
                        "{what}: entry {} = {} {} is outside the physically meaningful range",
                        i + 1,
                        readable(x),
                        r.unit
                    ),
                    &format!(
                        "{} <= {} <= {} {}",
                        readable(r.lo),
                        super::ranges::key_of(what),
                        readable(r.hi),
                        r.unit
                    ),
                ));
            }
        }
        Ok(())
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
                        readable(w[1]),
                        readable(w[0])
                    ),
                    "finite values in strictly increasing order",
                ));
            }
        }
        Ok(())
    }

    pub(super) fn characteristic(&self, r: &RawCharacteristic) -> Res<CurrentCharacteristic> {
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
        // 0 A is always an operating state of an MR damper (coil off, and the fall-back on
        // power loss): the passive reference of eq. (5.1) and every closed-loop strategy need
        // it, so the table must start there rather than fail later in `optimize`.
        if r.current_a.get_ref()[0] != 0.0 {
            return Err(self.err(
                Kind::OutOfRange,
                r.current_a.span(),
                format!(
                    "characteristic `{name}`: the table starts at {} A, not at 0 A",
                    readable(r.current_a.get_ref()[0])
                ),
                "current_a starting at 0 (the coil off: the passive damper)",
            ));
        }
        self.bounded_values(&format!("characteristic `{name}`: current_a"), &r.current_a)?;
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
            self.bounded_values(&format!("characteristic `{name}`: {what}"), col)?;
            if let Some(i) = v.windows(2).position(|w| w[1] < w[0]) {
                return Err(self.err(
                    Kind::NonMonotone,
                    col.span(),
                    format!(
                        "characteristic `{name}`: {what} falls from {} to {} as the current rises",
                        readable(v[i]),
                        readable(v[i + 1])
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
            max_current_a: match &r.max_current_a {
                Some(m) => self.positive(&format!("characteristic `{name}`: max_current_a"), m)?,
                None => r.current_a.get_ref()[n - 1] * if r.extrapolate { 2.0 } else { 1.0 },
            },
        })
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
