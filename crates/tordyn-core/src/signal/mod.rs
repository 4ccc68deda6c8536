//! Excitation signals and spectra.

pub mod excitation;
pub mod spectrum;
