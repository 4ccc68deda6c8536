//! The magnitudes tordyn accepts for each key of the model file.
//!
//! A value that is finite and of the right sign can still be physically absurd (an inertia of
//! 1.8e308 kg m^2, a 5e-324 m diameter, a 0.5 Pa shear modulus): such values overflow or
//! underflow in the assembly and surface much later as "singular at 0.001 Hz" or as a hang.
//! They are refused where they enter, with the range, which is generous for any machine drive
//! train (from watch movements to ship shafting). The key's unit suffix names the unit.

use super::{Kind, Res, Validator};
use crate::element::ShaftSegment;
use crate::limits::readable;
use crate::model::schema::RawModel;
use crate::model::MeshSettings;

/// Accepted interval `lo <= x <= hi` of a key, in the key's unit. A key that may be zero (an
/// optional damping, a coupling's drawing length, a solid shaft's inner diameter) also accepts
/// exactly 0 below `lo`. The control file's keys use it too (`control::file::bounds`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    pub lo: f64,
    pub hi: f64,
    pub unit: &'static str,
}

pub(crate) const fn b(lo: f64, hi: f64, unit: &'static str) -> Option<Bounds> {
    Some(Bounds { lo, hi, unit })
}

impl Bounds {
    /// "lo <= key <= hi unit", with ", or 0" where 0 is allowed below `lo`: what an error
    /// message says is allowed.
    pub(crate) fn interval(&self, key: &str, zero_ok: bool) -> String {
        let zero = if zero_ok && self.lo > 0.0 {
            ", or 0"
        } else {
            ""
        };
        format!(
            "{} <= {key} <= {} {}{zero}",
            readable(self.lo),
            readable(self.hi),
            self.unit
        )
        .replace("  ", " ")
        .trim_end()
        .to_string()
    }
}

/// The bounds of a key (the last word of `what`, e.g. "shaft `s1`: length_m" -> "length_m").
/// Keys without an entry (dimensionless Bouc-Wen shape parameters) have none.
pub(super) fn bounds_for(what: &str) -> Option<Bounds> {
    let key = what.rsplit([' ', ':']).next().unwrap_or(what);
    match key {
        "length_m" | "max_element_length_m" => b(1e-6, 1e4, "m"),
        "outer_diameter_m" | "inner_diameter_m" => b(1e-5, 10.0, "m"),
        "polar_moment_m4" | "inertia_layer_m4" => b(1e-20, 1e3, "m^4"),
        "inertia_layer_kg_m2_per_m" => b(0.0, 1e8, "kg m^2/m"),
        "shear_modulus_pa" => b(1e3, 1e13, "Pa"),
        "density_kg_m3" => b(1.0, 1e5, "kg/m^3"),
        "inertia_kg_m2" | "ring_inertia_kg_m2" => b(1e-12, 1e8, "kg m^2"),
        "external_damping_nms_per_rad" | "damping_nms_per_rad" => b(0.0, 1e9, "N m s/rad"),
        "external_damping_nms_per_rad_m" => b(0.0, 1e9, "N m s/rad per m"),
        "stiffness_nm_per_rad" => b(1e-3, 1e16, "N m/rad"),
        "retardation_time_s" | "coil_time_constant_s" => b(0.0, 10.0, "s"),
        "torque_nm" | "after_nm" | "amplitude_nm" | "nominal_torque_nm" => b(-1e9, 1e9, "N m"),
        "nominal_speed_rpm" => b(0.0, 1e6, "rpm"),
        "frequency_hz" | "f0_hz" | "f1_hz" => b(0.0, 1e5, "Hz"),
        "current_bandwidth_hz" => b(1e-3, 1e6, "Hz"),
        "time_s" | "duration_s" => b(0.0, 1e6, "s"),
        "ramp_time_s" => b(1e-6, 1e5, "s"),
        "temperature_c" => b(-273.15, 3000.0, "deg C"),
        "stiffness_factor" => b(1e-6, 1e6, ""),
        "amplitude_of_nominal" => b(0.0, 100.0, "x nominal torque"),
        "stator_resistance_ohm" | "rotor_resistance_ohm" | "coil_resistance_ohm" => {
            b(1e-6, 1e4, "Ohm")
        }
        "stator_leakage_inductance_h"
        | "rotor_leakage_inductance_h"
        | "magnetizing_inductance_h" => b(1e-9, 1e3, "H"),
        "phase_voltage_v" | "boost_voltage_v" => b(0.0, 1e6, "V"),
        "rotor_flux_wb" => b(1e-6, 1e3, "Wb"),
        "max_current_a" | "current_a" => b(0.0, 1e3, "A"),
        "friction_torque_nm" => b(0.0, 1e7, "N m"),
        "viscous_damping_nms_per_rad" => b(0.0, 1e9, "N m s/rad"),
        "regularization_speed_rad_s" => b(1e-9, 1e6, "rad/s"),
        _ => None,
    }
}

/// The key alone, for the "allowed" part of a message.
pub(super) fn key_of(what: &str) -> &str {
    what.rsplit([' ', ':']).next().unwrap_or(what)
}

impl Validator<'_> {
    /// The FEM mesh within [`crate::limits::MAX_MESH_ELEMENTS`], counted in floating point so
    /// that a 1e12 m shaft or a 1e-300 m element length cannot overflow the count.
    pub(super) fn mesh_size(
        &self,
        mesh: &MeshSettings,
        shafts: &[ShaftSegment],
        raw: &RawModel,
    ) -> Res<()> {
        let per_shaft = |s: &ShaftSegment| {
            (s.length_m / mesh.max_element_length_m)
                .ceil()
                .max(mesh.elements_per_segment as f64)
        };
        let total: f64 = shafts.iter().map(per_shaft).sum();
        let limit = crate::limits::MAX_MESH_ELEMENTS as f64;
        if total <= limit {
            return Ok(());
        }
        let span = raw.mesh.as_ref().map_or_else(
            || {
                let worst = (0..shafts.len())
                    .max_by(|&a, &b| per_shaft(&shafts[a]).total_cmp(&per_shaft(&shafts[b])))
                    .unwrap_or(0);
                raw.shaft[worst].get_ref().length_m.span()
            },
            |m| m.span(),
        );
        Err(self.err(
            Kind::OutOfRange,
            span,
            format!(
                "the finite-element mesh would have {} elements ({} shaft segments, \
                 max_element_length_m = {} m, elements_per_segment = {}), above the limit of {}",
                readable(total),
                shafts.len(),
                readable(mesh.max_element_length_m),
                mesh.elements_per_segment,
                readable(limit)
            ),
            "[mesh] settings giving at most 2e6 elements in all (the lab rig needs ~60)",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/limits.md documents these ranges: the table there must be the one enforced here.
    #[test]
    fn the_documented_table_is_the_enforced_one() {
        let doc = include_str!("../../../../../docs/limits.md");
        let mut rows = 0;
        for line in doc.lines().filter(|l| l.starts_with("| `")) {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            let (keys, lo, hi) = (cells[1], cells[2], cells[3]);
            if lo.parse::<f64>().is_err() {
                continue; // the work-limits table
            }
            for key in keys.split(", ").map(|k| k.trim_matches('`')) {
                let b = bounds_for(key).unwrap_or_else(|| panic!("{key} documented, not bounded"));
                assert_eq!(
                    (b.lo, b.hi),
                    (lo.parse().unwrap(), hi.parse().unwrap()),
                    "{key}"
                );
                rows += 1;
            }
        }
        assert!(rows >= 40, "only {rows} keys documented");
    }

    #[test]
    fn the_key_is_the_last_word() {
        assert_eq!(key_of("shaft `s1`: length_m"), "length_m");
        assert!(bounds_for("machine of `m`: rotor_resistance_ohm").is_some());
        assert!(bounds_for("bouc_wen_a").is_none());
    }
}
