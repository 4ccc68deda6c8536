//! Model tuning to measured natural frequencies (paper sec. 5, after Laschet 1988): the
//! parameters changed are those of the elements that carry the largest modal potential
//! (strain) energy of each target mode (optionally the largest kinetic energy, through a rigid
//! body's inertia), solved by Newton's method on the exact sensitivities
//! `d ln(omega_r) / d ln(k_e) = e_r,e / 2` (strain-energy fraction) and
//! `d ln(omega_r) / d ln(J_b) = -t_r,b / 2` (kinetic-energy fraction).

use serde::Serialize;

use crate::assembly::RingState;
use crate::modal::{analyze_modes, ModalError, ModeOptions, StructuralModel};
use crate::model::{ElementId, Model};
use crate::numeric::solve_dense;

/// A tunable parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", content = "index", rename_all = "kebab-case")]
pub enum Parameter {
    /// Torsional rigidity of a shaft segment (its `stiffness_factor`).
    ShaftStiffness(usize),
    /// Stiffness of a coupling.
    CouplingStiffness(usize),
    /// Inertia of a rigid body.
    RigidBodyInertia(usize),
}

/// One changed parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterChange {
    pub parameter: Parameter,
    /// Element or body name.
    pub name: String,
    /// The model-file key that changes.
    pub key: &'static str,
    pub before: f64,
    pub after: f64,
    /// after / before.
    pub factor: f64,
    /// The target mode (1-based elastic mode number) that selected it.
    pub for_mode: usize,
}

/// Result of a tuning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tuning {
    pub targets_hz: Vec<f64>,
    pub before_hz: Vec<f64>,
    pub after_hz: Vec<f64>,
    pub changes: Vec<ParameterChange>,
    pub iterations: usize,
    #[serde(skip)]
    pub model: Model,
}

/// Options of a tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuneOptions {
    pub structure: StructuralModel,
    pub rings: RingState,
    /// Allow inertias of rigid bodies to change where kinetic energy dominates.
    pub inertia: bool,
    /// Relative tolerance on every target.
    pub tolerance: f64,
}

impl Default for TuneOptions {
    fn default() -> Self {
        TuneOptions {
            structure: StructuralModel::Hybrid,
            rings: RingState::Free,
            inertia: false,
            tolerance: 1e-7,
        }
    }
}

/// Why a tuning was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TuneError {
    #[error("targets must be positive and strictly increasing, found {0:?} Hz")]
    BadTargets(Vec<f64>),
    #[error("{targets} targets but the model has only {modes} elastic modes")]
    TooFewModes { targets: usize, modes: usize },
    #[error("no free parameter left for target mode {mode}: every element with energy in it is already used")]
    NoParameter { mode: usize },
    #[error("the free parameters ({parameters}) cannot reach the targets: {reason}")]
    Unreachable { parameters: String, reason: String },
    #[error(transparent)]
    Modal(#[from] ModalError),
}

fn value(model: &Model, p: Parameter) -> f64 {
    match p {
        Parameter::ShaftStiffness(i) => model.shafts[i].stiffness_factor,
        Parameter::CouplingStiffness(i) => model.couplings[i].stiffness_nm_per_rad,
        Parameter::RigidBodyInertia(i) => model.rigid_bodies[i].inertia_kg_m2,
    }
}

fn set(model: &mut Model, p: Parameter, v: f64) {
    match p {
        Parameter::ShaftStiffness(i) => model.shafts[i].stiffness_factor = v,
        Parameter::CouplingStiffness(i) => {
            let c = &mut model.couplings[i];
            // Keep the coupling's retardation time (damping proportional to stiffness).
            c.damping_nms_per_rad *= v / c.stiffness_nm_per_rad;
            c.stiffness_nm_per_rad = v;
        }
        Parameter::RigidBodyInertia(i) => model.rigid_bodies[i].inertia_kg_m2 = v,
    }
}

fn name(model: &Model, p: Parameter) -> (String, &'static str) {
    match p {
        Parameter::ShaftStiffness(i) => (model.shafts[i].name.clone(), "stiffness_factor"),
        Parameter::CouplingStiffness(i) => {
            (model.couplings[i].name.clone(), "stiffness_nm_per_rad")
        }
        Parameter::RigidBodyInertia(i) => (model.rigid_bodies[i].name.clone(), "inertia_kg_m2"),
    }
}

/// Per target mode, each candidate parameter with its `d ln f / d ln p`.
type Sensitivities = Vec<Vec<(Parameter, f64)>>;

/// Elastic frequencies (Hz) and, per mode, (parameter, d ln f / d ln p) for every candidate.
fn analyse(
    model: &Model,
    count: usize,
    options: &TuneOptions,
) -> Result<(Vec<f64>, Sensitivities), TuneError> {
    let rigid = usize::from(!model.stations.iter().any(|s| s.fixed));
    let modal = analyze_modes(
        model,
        &ModeOptions {
            structure: options.structure,
            count: count + rigid,
            rings: options.rings,
            damped: false,
            mesh: None,
        },
    )?;
    let elastic: Vec<_> = modal.modes.iter().filter(|m| !m.rigid).collect();
    let freqs = elastic.iter().map(|m| m.frequency_hz).collect();
    let sens = elastic
        .iter()
        .map(|m| {
            let mut out = Vec::new();
            for share in m.strain_energy.as_deref().unwrap_or(&[]) {
                let p = model
                    .links
                    .iter()
                    .find(|l| model.element_name(l.element) == share.name)
                    .map(|l| match l.element {
                        ElementId::Shaft(i) => Parameter::ShaftStiffness(i),
                        ElementId::Coupling(i) => Parameter::CouplingStiffness(i),
                    });
                if let Some(p) = p {
                    out.push((p, 0.5 * share.fraction));
                }
            }
            if options.inertia {
                for share in &m.kinetic_energy {
                    if let Some(i) = model.rigid_bodies.iter().position(|b| b.name == share.name) {
                        out.push((Parameter::RigidBodyInertia(i), -0.5 * share.fraction));
                    }
                }
            }
            out
        })
        .collect();
    Ok((freqs, sens))
}

/// Tune `model` so that its first elastic natural frequencies equal `targets_hz`.
pub fn tune(model: &Model, targets_hz: &[f64], options: &TuneOptions) -> Result<Tuning, TuneError> {
    if targets_hz.is_empty()
        || targets_hz.iter().any(|t| !(t.is_finite() && *t > 0.0))
        || targets_hz.windows(2).any(|w| w[1] <= w[0])
    {
        return Err(TuneError::BadTargets(targets_hz.to_vec()));
    }
    let r = targets_hz.len();
    let mut tuned = model.clone();
    let (before, sens) = analyse(&tuned, r, options)?;
    if before.len() < r {
        return Err(TuneError::TooFewModes {
            targets: r,
            modes: before.len(),
        });
    }
    // Laschet: for each target mode a parameter carrying the largest energy of that mode.
    // Among the candidates within half of that mode's largest share, take the one that keeps
    // the sensitivity matrix best conditioned (two elements that move all target modes alike
    // cannot set them independently).
    let sensitivity = |mode: usize, p: Parameter| {
        sens[mode]
            .iter()
            .find(|(q, _)| *q == p)
            .map_or(0.0, |s| s.1)
    };
    let mut params: Vec<Parameter> = Vec::with_capacity(r);
    for (mode, s) in sens.iter().enumerate().take(r) {
        let free: Vec<&(Parameter, f64)> = s.iter().filter(|(p, _)| !params.contains(p)).collect();
        let largest = free.iter().fold(0.0f64, |a, (_, v)| a.max(v.abs()));
        let best = free
            .iter()
            .filter(|(_, v)| v.abs() >= 0.5 * largest && largest > 0.0)
            .map(|(p, _)| {
                let mut trial = params.clone();
                trial.push(*p);
                let jac: Vec<Vec<f64>> = (0..=mode)
                    .map(|i| trial.iter().map(|&q| sensitivity(i, q)).collect())
                    .collect();
                (*p, determinant(jac).abs())
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(p, _)| p);
        params.push(best.ok_or(TuneError::NoParameter { mode: mode + 1 })?);
    }
    let describe = |m: &Model| {
        params
            .iter()
            .map(|&p| name(m, p).0)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let initial: Vec<f64> = params.iter().map(|&p| value(model, p)).collect();
    let mut freqs = before.clone();
    let mut iterations = 0;
    let residual_of = |f: &[f64]| -> Vec<f64> {
        f.iter()
            .zip(targets_hz)
            .map(|(f, t)| (t / f).ln())
            .collect()
    };
    let norm = |r: &[f64]| r.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    loop {
        let residual = residual_of(&freqs);
        if norm(&residual) <= options.tolerance {
            break;
        }
        iterations += 1;
        if iterations > 40 {
            return Err(TuneError::Unreachable {
                parameters: describe(model),
                reason: "Newton's method did not converge in 40 iterations".into(),
            });
        }
        let (_, sens) = analyse(&tuned, r, options)?;
        let jac: Vec<Vec<f64>> = (0..r)
            .map(|i| {
                params
                    .iter()
                    .map(|p| sens[i].iter().find(|(q, _)| q == p).map_or(0.0, |s| s.1))
                    .collect()
            })
            .collect();
        let step = solve_dense(jac, residual.clone(), 1e-9).ok_or_else(|| TuneError::Unreachable {
            parameters: describe(model),
            reason: "their sensitivities are linearly dependent (the chosen parameters move the target modes together)".into(),
        })?;
        // Backtracking: halve the (at most factor-2) step until the residual falls.
        let mut scale = 1.0
            / (step.iter().fold(0.0f64, |a, s| a.max(s.abs())) / std::f64::consts::LN_2).max(1.0);
        let accepted = loop {
            let mut trial = tuned.clone();
            for (&p, s) in params.iter().zip(&step) {
                set(&mut trial, p, value(&tuned, p) * (s * scale).exp());
            }
            let f = analyse(&trial, r, options)?.0;
            if norm(&residual_of(&f)) < norm(&residual) {
                break Some((trial, f));
            }
            scale *= 0.5;
            if scale < 1e-4 {
                break None;
            }
        };
        let Some((trial, f)) = accepted else {
            return Err(TuneError::Unreachable {
                parameters: describe(model),
                reason: format!(
                    "no step reduces the mismatch below {:.3e} (relative)",
                    norm(&residual)
                ),
            });
        };
        tuned = trial;
        freqs = f;
        for (&p, v0) in params.iter().zip(&initial) {
            let factor = value(&tuned, p) / v0;
            if !(1e-3..=1e3).contains(&factor) {
                return Err(TuneError::Unreachable {
                    parameters: describe(model),
                    reason: format!(
                        "`{}` would change by a factor {factor:.3e} (allowed 1e-3 to 1e3)",
                        name(model, p).0
                    ),
                });
            }
        }
    }
    let changes = params
        .iter()
        .enumerate()
        .map(|(mode, &p)| {
            let (n, key) = name(model, p);
            let (b, a) = (value(model, p), value(&tuned, p));
            ParameterChange {
                parameter: p,
                name: n,
                key,
                before: b,
                after: a,
                factor: a / b,
                for_mode: mode + 1,
            }
        })
        .collect();
    Ok(Tuning {
        targets_hz: targets_hz.to_vec(),
        before_hz: before[..r].to_vec(),
        after_hz: freqs[..r].to_vec(),
        changes,
        iterations,
        model: tuned,
    })
}

/// Determinant of a small dense matrix by elimination with partial pivoting.
fn determinant(mut a: Vec<Vec<f64>>) -> f64 {
    let n = a.len();
    let mut det = 1.0;
    for c in 0..n {
        let Some(p) = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())) else {
            return 0.0;
        };
        if a[p][c] == 0.0 {
            return 0.0;
        }
        if p != c {
            a.swap(c, p);
            det = -det;
        }
        det *= a[c][c];
        let pivot_row = a[c].clone();
        for row in a.iter_mut().skip(c + 1) {
            let f = row[c] / pivot_row[c];
            for (x, y) in row[c..].iter_mut().zip(&pivot_row[c..]) {
                *x -= f * y;
            }
        }
    }
    det
}
