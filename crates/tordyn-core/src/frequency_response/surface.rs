//! FRF over a grid of frequencies and damper coefficients (the paper's Fig. 7 surface),
//! parallel over the frequencies.

use rayon::prelude::*;
use serde::Serialize;

use super::{FrfError, Response};
use crate::assembly::chain::complex_abs;
use crate::model::{SensorKind, StationId};
use crate::units::hz_to_rad_s;

/// Which dampers a damping value applies to.
#[derive(Debug, Clone, PartialEq)]
pub enum DamperSetting {
    /// Every damper gets the value (default).
    AllEqual,
    /// Only the dampers flagged true get the value; the others keep `others_nms_per_rad`.
    Some {
        vary: Vec<bool>,
        others_nms_per_rad: f64,
    },
}

impl DamperSetting {
    /// Per-damper coefficients for one grid value.
    pub fn coefficients(&self, dampers: usize, d: f64) -> Vec<f64> {
        match self {
            DamperSetting::AllEqual => vec![d; dampers],
            DamperSetting::Some {
                vary,
                others_nms_per_rad,
            } => vary
                .iter()
                .map(|&v| if v { d } else { *others_nms_per_rad })
                .collect(),
        }
    }
}

/// |FRF| on a (d, f) grid: `amplitude[j][i]` at `d_nms_per_rad[j]`, `frequency_hz[i]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrfSurface {
    pub frequency_hz: Vec<f64>,
    pub d_nms_per_rad: Vec<f64>,
    pub amplitude: Vec<Vec<f64>>,
}

/// Evaluate the FRF amplitude of `sensor` for a unit torque at `input` on the grid, parallel
/// over the frequencies. At each frequency the path's [`Response::port_block`] (one set of
/// solves) gives every d its response through a small checked system; a point whose check
/// does not pass, and every point of a path or frequency without a block, is solved on its
/// own by [`Response::response`], whose verdict stands.
pub fn frf_surface(
    response: &dyn Response,
    dampers: usize,
    input: StationId,
    sensor: &SensorKind,
    frequency_hz: &[f64],
    d_nms_per_rad: &[f64],
    setting: &DamperSetting,
) -> Result<FrfSurface, FrfError> {
    let coefficients: Vec<Vec<f64>> = d_nms_per_rad
        .iter()
        .map(|&d| setting.coefficients(dampers, d))
        .collect();
    let columns = frequency_hz
        .par_iter()
        .with_min_len(4)
        .map(|&f| {
            let w = hz_to_rad_s(f);
            let block = response
                .port_block(input, sensor, w)
                .and_then(Result::ok)
                .filter(|_| coefficients.iter().all(|c| c.len() == dampers));
            coefficients
                .iter()
                .map(|c| {
                    match block.as_ref().and_then(|b| b.response(c)) {
                        Some(z) => Ok(z),
                        None => response.response(input, sensor, c, w),
                    }
                    .map(complex_abs)
                })
                .collect::<Result<Vec<f64>, FrfError>>()
        })
        .collect::<Result<Vec<_>, _>>()?;
    let amplitude = (0..d_nms_per_rad.len())
        .map(|j| columns.iter().map(|c| c[j]).collect())
        .collect();
    Ok(FrfSurface {
        frequency_hz: frequency_hz.to_vec(),
        d_nms_per_rad: d_nms_per_rad.to_vec(),
        amplitude,
    })
}

/// Steps of the default damping axis of an FRF surface.
pub const DEFAULT_DAMPING_STEPS: usize = 100;

/// The default damping axis of an FRF surface for `model`, `(start, end, step)` in N m s/rad:
/// the coefficients every damper realizes ([`crate::damper::common_damping_range_nms_per_rad`];
/// where the characteristics do not overlap, from the lowest d(0) to the highest d at full
/// current) in [`DEFAULT_DAMPING_STEPS`] equal steps; from 0 to twice the value of a
/// characteristic that realizes one coefficient only. None without dampers, or where every
/// characteristic realizes d = 0 alone.
pub fn default_damping_axis_nms_per_rad(model: &crate::Model) -> Option<(f64, f64, f64)> {
    let (lo, hi) = crate::damper::common_damping_range_nms_per_rad(model).or_else(|| {
        model
            .dampers
            .iter()
            .map(|d| {
                crate::damper::Characteristic::new(&model.characteristics[d.characteristic])
                    .damping_range_nms_per_rad()
            })
            .reduce(|(a, b), (c, e)| (a.min(c), b.max(e)))
    })?;
    let (lo, hi) = if hi > lo { (lo, hi) } else { (0.0, 2.0 * hi) };
    (hi > lo).then(|| (lo, hi, (hi - lo) / DEFAULT_DAMPING_STEPS as f64))
}
