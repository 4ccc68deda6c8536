//! MR rotary damper (paper eq. 2.1): current characteristics M_F(i), d(i) and the torque
//! laws between shaft and inertial ring.
//!
//! `M_D = -M_F(i) sgn(dOmega) - d(i) dOmega`, `dOmega = Omega_shaft - Omega_ring`; the ring
//! obeys `J_j dOmega_j/dt = -M_D` and `+M_D` acts on the shaft station (physics-notes §3).

pub mod characteristic;
pub mod law;

pub use characteristic::{Characteristic, Interpolated};
pub use law::{BoucWen, CoilLag, TorqueLaw};

use crate::model::Model;

/// The coefficient range every damper of `model` realizes alike, N m s/rad: the intersection
/// of their characteristics' ranges ([`Characteristic::damping_range_nms_per_rad`]); None
/// when the model has no damper or the ranges do not overlap.
pub fn common_damping_range_nms_per_rad(model: &Model) -> Option<(f64, f64)> {
    model
        .dampers
        .iter()
        .map(|d| {
            Characteristic::new(&model.characteristics[d.characteristic])
                .damping_range_nms_per_rad()
        })
        .reduce(|(a, b), (c, e)| (a.max(c), b.min(e)))
        .filter(|(lo, hi)| lo <= hi)
}
