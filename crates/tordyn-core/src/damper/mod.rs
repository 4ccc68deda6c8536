//! MR rotary damper (paper eq. 2.1): current characteristics M_F(i), d(i) and the torque
//! laws between shaft and inertial ring.
//!
//! `M_D = -M_F(i) sgn(dOmega) - d(i) dOmega`, `dOmega = Omega_shaft - Omega_ring`; the ring
//! obeys `J_j dOmega_j/dt = -M_D` and `+M_D` acts on the shaft station (physics-notes §3).

pub mod characteristic;
pub mod law;

pub use characteristic::{Characteristic, Interpolated};
pub use law::{BoucWen, CoilLag, TorqueLaw};
