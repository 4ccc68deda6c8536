//! Assembly of the structural models from the one element description.
//!
//! - [`fem`]: the finite-element model of paper eq. (3.5), tridiagonal K, M, C.
//! - [`chain`]: banded numerics shared by the analyses.
//! - [`series`]: the same matrices in element form, accurate for fine meshes and stiff links.

pub mod chain;
pub mod fem;
pub mod hybrid;
pub mod series;

pub use chain::SymTridiagonal;
pub use fem::{FemModel, RingState};
pub use hybrid::HybridModel;
