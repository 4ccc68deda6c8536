//! # tordyn-rig
//!
//! The rig's measurement-control system (paper sec. 2, Fig. 3; issue 14; docs/protocol.md):
//! a controller process (`tordyn serve`) that runs a control file's strategy and speaks a
//! versioned binary protocol over TCP with the rig's data acquisition, or with tordyn's
//! simulator standing in for the rig.
//!
//! [`protocol`] and [`frames`]: the wire format. [`session`]: one connection's controller,
//! without I/O. [`server`]: the TCP server (std threads, bounded connections and buffers).
//! [`client`]: the simulator's remote controller. [`log`]: the frame log. [`stats`]: latency
//! histograms.
//!
//! The network and file I/O of the rig live here, outside tordyn-core, which stays pure
//! computation: the seam both sides meet at, `tordyn_core::control::Controller`, and the
//! sampled-data loop `tordyn_core::integration::simulate_with_controller` are tordyn-core's.

pub mod affinity;
pub mod client;
pub mod frames;
pub mod io;
pub mod json;
pub mod log;
pub mod monitor;
pub mod protocol;
pub mod server;
pub mod session;
pub mod stats;

#[cfg(test)]
mod tests;
