//! Excitation signals, spectra, and the online frequency estimator of the scheduled strategy.

pub mod excitation;
pub mod frequency_estimator;
pub mod spectrum;
