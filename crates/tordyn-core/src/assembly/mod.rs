//! Assembly of the structural models from the one element description.
//!
//! - [`fem`]: the finite-element model of paper eq. (3.5), tridiagonal K, M, C.
//! - [`chain`]: banded numerics shared by the analyses.

pub mod chain;
pub mod fem;
pub mod hybrid;

pub use chain::SymTridiagonal;
pub use fem::{FemModel, RingState};
pub use hybrid::HybridModel;
