//! The FEM state space of a free train in twist coordinates, so that its response keeps its
//! digits below the first mode.
//!
//! In absolute node angles a free train's response below its first mode `f1` is mostly the
//! rigid rotation, `(f1 / f)^2` larger than the twist the torque sensors read, and the
//! resolvent solve rounds the twist with the size of the rotation (4.6e-9 relative at 0.7 Hz
//! on the lab rig). The states here are the first node's angle and speed, the twist of each
//! element and its rate, and each ring's speed relative to the first node:
//! `[theta:<node 1>, theta':<node 1>, twist:<a>..<b>.., twist':<a>..<b>.., ring-rel:<damper>..]`
//! (`x_abs = T x`, T of 0 and 1 entries: exact). No force depends on the absolute angle of a
//! free train (`K e = 0`) and, without damping to ground, none on a uniform rotation of shaft
//! and rings (`C e = 0`): those columns of `T^-1 A T` are zero in exact arithmetic and set so,
//! which makes the two rigid states a block fed by the elastic ones but feeding nothing back.
//! With them first, a row-pivoted LU of `(j omega I - A)` eliminates them without touching the
//! elastic rows, so the twist is solved to its own precision (tests/state_space_export.rs).

use faer::Mat;

use super::StateSpace;

/// `ss` (absolute coordinates: n node angles, n node speeds, r ring speeds) in twist
/// coordinates (module docs). Only for a free train: every node a state and no stiffness to
/// ground (else `ss` comes back as it is).
pub(super) fn in_twist_coordinates(ss: StateSpace, n: usize, r: usize) -> StateSpace {
    let order = 2 * n + r;
    let twist = |k: usize| 2 + k;
    let rate = |k: usize| n + 1 + k;
    let ring = |j: usize| 2 * n + j;
    // x_abs = T x and x = T^-1 x_abs.
    let mut t = Mat::<f64>::zeros(order, order);
    let mut t_inv = Mat::<f64>::zeros(order, order);
    for i in 0..n {
        t[(i, 0)] = 1.0;
        t[(n + i, 1)] = 1.0;
        for k in 0..i {
            t[(i, twist(k))] = 1.0;
            t[(n + i, rate(k))] = 1.0;
        }
    }
    for j in 0..r {
        t[(2 * n + j, 1)] = 1.0;
        t[(2 * n + j, ring(j))] = 1.0;
        t_inv[(ring(j), 2 * n + j)] = 1.0;
        t_inv[(ring(j), n)] = -1.0;
    }
    t_inv[(0, 0)] = 1.0;
    t_inv[(1, n)] = 1.0;
    for k in 0..n.saturating_sub(1) {
        t_inv[(twist(k), k + 1)] = 1.0;
        t_inv[(twist(k), k)] = -1.0;
        t_inv[(rate(k), n + k + 1)] = 1.0;
        t_inv[(rate(k), n + k)] = -1.0;
    }
    let mut at = &ss.a * &t;
    // The absolute angle: K e = 0 for a free train, so its column is zero but for rounding
    // (far below 1e-10 of the largest stiffness entry); a train held by anything else stays
    // in absolute coordinates.
    let stiffness_scale = (n..order)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| ss.a[(i, j)].abs())
        .fold(f64::MIN_POSITIVE, f64::max);
    if (0..order).any(|i| at[(i, 0)].abs() > 1e-10 * stiffness_scale) {
        return ss;
    }
    for i in 0..order {
        at[(i, 0)] = 0.0;
    }
    // The uniform rotation of shaft and rings: damped only by damping to ground. Its forces
    // are a sum of internal terms that cancel; at rounding level (far below 1e-10 of the
    // largest damping entry) they are that cancellation, not a physical torque.
    let scale = (n..order)
        .flat_map(|i| (n..order).map(move |j| (i, j)))
        .map(|(i, j)| ss.a[(i, j)].abs())
        .fold(f64::MIN_POSITIVE, f64::max);
    if (n..order).all(|i| at[(i, 1)].abs() <= 1e-10 * scale) {
        for i in n..order {
            at[(i, 1)] = 0.0;
        }
    }
    let a = &t_inv * &at;
    let b = &t_inv * &ss.b;
    let c = &ss.c * &t;
    let energy = t.transpose() * &ss.energy * &t;
    let ring_energy = t.transpose() * &ss.ring_energy * &t;
    let node = |i: usize| {
        ss.states[i]
            .strip_prefix("theta:")
            .unwrap_or(&ss.states[i])
            .to_string()
    };
    let mut states = vec![format!("theta:{}", node(0)), format!("theta':{}", node(0))];
    states.extend((0..n.saturating_sub(1)).map(|k| format!("twist:{}..{}", node(k), node(k + 1))));
    states.extend((0..n.saturating_sub(1)).map(|k| format!("twist':{}..{}", node(k), node(k + 1))));
    states.extend((0..r).map(|j| {
        let name = &ss.states[2 * n + j];
        format!("ring-rel:{}", name.strip_prefix("ring:").unwrap_or(name))
    }));
    StateSpace {
        a,
        b,
        c,
        d: ss.d,
        states,
        inputs: ss.inputs,
        outputs: ss.outputs,
        energy,
        ring_energy,
        structure: ss.structure,
    }
}
