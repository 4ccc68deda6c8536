//! # tordyn-core
//!
//! Torsional-vibration analysis of machine drive trains with magneto-rheological (MR) rotary
//! dampers, after Szolc, Pochanke et al., "On the semi-active control method for torsional
//! vibrations in electro-mechanical systems by means of rotary actuators with a
//! magneto-rheological fluid". The crate holds the physics and numerics; it reads a model from
//! text and returns data, and never prints or writes files.
//!
//! | paper | what | module |
//! |---|---|---|
//! | Fig. 1, 6 | drive-train structure: stations, elements, rigid bodies, dampers, sensors | [`model`] |
//! | eq. (3.1) | continuous visco-elastic macro-element (G, rho, J_E, J_I, tau, c) | [`element`] |
//! | eq. (3.5) | finite-element model M s'' + C s' + K s = F (tridiagonal) | [`assembly::fem`] |
//! | sec. 3 | natural frequencies, mode shapes, modal energies, damped modes | [`modal`] |
//! | eq. (2.1) | MR damper torque: ring impedance for the linear response | [`frequency_response`] |
//! | eq. (4.1) | asynchronous motor and brake by Park's equations, operating point | [`motor`] |
//! | eqs. (3.4), (3.5) | nonlinear time integration with stick-slip and motors | [`integration`] |
//!
//! All quantities are SI (rad, rad/s, N m, kg m^2); frequencies in Hz appear only in result
//! fields whose names end in `_hz`.

pub mod assembly;
pub mod campbell;
pub mod control;
pub mod damper;
pub mod element;
pub mod frequency_response;
pub mod integration;
pub mod limits;
pub mod modal;
pub mod model;
pub mod motor;
pub mod numeric;
pub mod signal;
pub mod tune;
pub mod units;

pub use model::{parse_model, Model, ModelError};
