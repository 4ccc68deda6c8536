//! Time integration of the train with MR dampers (paper eqs. 2.1, 3.2, with 3.4 or 3.5) under
//! each damper's torque law: exact Bingham stick-slip, its tanh regularization or Bouc-Wen
//! hysteresis ([`crate::damper::TorqueLaw`]), with the coil current held or following its
//! command through the coil lag ([`simulate_with_coils`]), or set by a sampled-data controller
//! ([`simulate_controlled`], docs/closed-loop.md).
//!
//! **Integrator.** The trapezoidal rule (Newmark's average acceleration) with a fixed step:
//! unconditionally stable (the FEM model's high element modes cannot blow up), second order,
//! and with an exact discrete energy identity, so the energy balance closes to rounding. The
//! step is chosen from the highest frequency that matters: the trapezoidal rule's relative
//! frequency error is `(omega h)^2 / 12`, so `h = sqrt(12 tol) / omega_max`.
//!
//! **Stick-slip.** Each ring is either slipping (friction torque `-M_F sgn(slip)` constant over
//! the step, viscous part implicit) or stuck (ring speed = station speed exactly: the ring is
//! added inertia). Re-sticking (slip crosses zero) and break-away (the torque needed to hold the
//! ring exceeds M_F) are located inside the step by a safeguarded inverse quadratic search on
//! the sub-step length (module `event_root`), the step is split there and the mode switched: no
//! creep, no chatter.
//!
//! **Smooth laws and the coil lag.** A ring under tanh or Bouc-Wen has no stick phase; its
//! trapezoidal ring equation is solved with the drives' end torques by Newton's method, z by the
//! trapezoidal rule, the coil current exactly: second order throughout (module `laws`).
//!
//! **Motors.** Drives ([`crate::motor`]) carry electrical states integrated by the same
//! trapezoidal rule; by default their end-of-step torques are solved together with the train
//! (monolithic), optionally by the paper's step-by-step extrapolation ([`Coupling`]).

pub mod controlled;
mod coupling;
pub(crate) mod dense;
mod event_root;
mod events;
pub mod fem;
mod laws;
pub mod modal;
mod settling;
mod start;
pub mod steady;
mod stepper;
pub mod structure;
pub mod sweep_peak;
mod trapezoid;
mod types;

pub use crate::motor::Drive;
pub use controlled::{
    simulate_controlled, simulate_with_controller, ControlledHistory, FaultRecord,
};
pub use stepper::{simulate, simulate_with_coils};
pub use structure::LinearStructure;
pub use types::{
    CoilCurrents, Coupling, DriveHistory, EnergyBalance, Event, EventKind, Excitation, SimError,
    SimOptions, Start, SteadyOutcome, SteadyState, TimeHistory,
};
