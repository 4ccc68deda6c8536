//! Semi-active control of the MR dampers. Open loop (paper sec. 5): the constant current whose
//! viscous coefficient minimizes the worst-case frequency response, eq. (5.1), and its
//! per-frequency counterpart i0(f) for the scheduled strategy ([`schedule`]). Closed loop
//! (physics-notes §6, docs/closed-loop.md): the sampled-data loop's settings and measurement
//! model ([`sampled`]), the strategy interface ([`strategy`]) and the strategies.

pub mod clipped;
pub mod clipped_optimal;
pub mod controller;
pub mod estimator;
pub mod file;
pub mod kalman;
pub mod linalg;
pub mod lqr;
pub mod lyapunov;
pub mod on_off;
pub mod open_loop;
pub mod plausible;
pub mod registry;
pub mod root_locus;
pub mod runs;
pub mod sampled;
pub mod scenario;
pub mod schedule;
pub mod scheduled;
pub mod state_space;
pub mod strategy;

pub use clipped_optimal::{ClippedOptimal, ClippedOptimalSettings, ClippedVariant};
pub use controller::{Answer, Controller, InProcess};
pub use estimator::{EstimatorSettings, MeanRemoval, ModalEstimator};
pub use file::{parse_control, ControlFile};
pub use lyapunov::{Lyapunov, LyapunovSettings};
pub use on_off::{OnOff, OnOffSettings};
pub use sampled::{Fault, FaultKind, LoopKey, LoopSettings, Measurement};
pub use scheduled::{Scheduled, ScheduledSettings};
pub use strategy::{Constant, Sample, Strategy, StrategyError};
