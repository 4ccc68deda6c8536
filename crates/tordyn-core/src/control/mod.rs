//! Semi-active control of the MR dampers. Open loop (paper sec. 5): the constant current whose
//! viscous coefficient minimizes the worst-case frequency response, eq. (5.1); its
//! per-frequency counterpart i0(f) for the scheduled strategy ([`schedule`]).

pub mod clipped;
pub mod kalman;
pub mod linalg;
pub mod lqr;
pub mod open_loop;
pub mod root_locus;
pub mod schedule;
pub mod state_space;
