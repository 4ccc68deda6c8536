//! The simplex search's moves (`numeric::nelder_mead_min`) against the rules of Lagarias et al.
//! (1998), section 2, coefficients 1, 2, 1/2, 1/2: from a simplex whose values are given, the
//! points it evaluates next are known exactly (all of them are dyadic, so the arithmetic is
//! exact). The search's own tests check minima and costs; a rule applied to the wrong case (a
//! reflection kept that should have been contracted, a shrink mirrored through the best vertex)
//! only changes its path, which these tests see.

use tordyn_core::numeric::nelder_mead_min;

/// The start simplex from (1, 1) with unit step: best (1, 1), next (2, 1), worst (1, 2).
const START: [([f64; 2], f64); 3] = [([1.0, 1.0], 0.0), ([2.0, 1.0], 1.0), ([1.0, 2.0], 2.0)];
/// The first iteration's candidates: the centroid of best and next is (1.5, 1), and
/// `c + t (c - worst)` for t = 1 (reflection), 2 (expansion), 1/2 (outside contraction) and
/// -1/2 (inside contraction).
const REFLECTED: [f64; 2] = [2.0, 0.0];
const EXPANDED: [f64; 2] = [2.5, -1.0];
const OUTSIDE: [f64; 2] = [1.75, 0.5];
const INSIDE: [f64; 2] = [1.25, 1.5];
/// The shrink towards the best vertex halves its distance to the others.
const SHRUNK: [[f64; 2]; 2] = [[1.5, 1.0], [1.0, 1.5]];

/// The first `count` points the search evaluates when the start simplex and `values` give f
/// (any other point: 100, worse than all of them).
fn evaluated(values: &[([f64; 2], f64)], count: usize) -> Vec<[f64; 2]> {
    let mut seen = Vec::new();
    nelder_mead_min(
        |x| {
            seen.push([x[0], x[1]]);
            START
                .iter()
                .chain(values)
                .find(|(p, _)| p[0] == x[0] && p[1] == x[1])
                .map_or(100.0, |(_, v)| *v)
        },
        &[1.0, 1.0],
        &[-10.0, -10.0],
        &[10.0, 10.0],
        1.0,
        1e-9,
        count,
    );
    seen.truncate(count);
    seen
}

/// The start simplex, then `then`.
fn path(then: &[[f64; 2]]) -> Vec<[f64; 2]> {
    START
        .iter()
        .map(|(p, _)| *p)
        .chain(then.iter().copied())
        .collect()
}

#[test]
fn a_reflection_below_the_best_is_expanded_and_the_better_of_the_two_kept() {
    // Expansion better than the reflection: the expanded point replaces the worst; the next
    // iteration reflects (2, 1) through the centroid of (2.5, -1) and (1, 1): (1.5, -1).
    let got = evaluated(&[(REFLECTED, -1.0), (EXPANDED, -2.0)], 6);
    assert_eq!(got, path(&[REFLECTED, EXPANDED, [1.5, -1.0]]));
    // Expansion worse: the reflection is kept; next, (2, 1) through (1.5, 0.5): (1, 0).
    let got = evaluated(&[(REFLECTED, -1.0), (EXPANDED, -0.5)], 6);
    assert_eq!(got, path(&[REFLECTED, EXPANDED, [1.0, 0.0]]));
}

#[test]
fn a_reflection_between_the_best_and_the_next_is_kept() {
    // Next iteration: (2, 1) is now the worst, reflected through (1.5, 0.5) to (1, 0).
    let got = evaluated(&[(REFLECTED, 0.5)], 5);
    assert_eq!(got, path(&[REFLECTED, [1.0, 0.0]]));
}

#[test]
fn a_reflection_between_the_next_and_the_worst_is_contracted_outside() {
    // The outside contraction no worse than the reflection replaces the worst vertex and is
    // the worst next: reflected through (1.5, 1) to (1.25, 1.5).
    let got = evaluated(&[(REFLECTED, 1.5), (OUTSIDE, 1.2)], 6);
    assert_eq!(got, path(&[REFLECTED, OUTSIDE, [1.25, 1.5]]));
    // Worse than the reflection: shrink.
    let got = evaluated(&[(REFLECTED, 1.5), (OUTSIDE, 1.8)], 7);
    assert_eq!(got, path(&[REFLECTED, OUTSIDE, SHRUNK[0], SHRUNK[1]]));
}

#[test]
fn a_reflection_no_better_than_the_worst_is_contracted_inside_or_the_simplex_shrunk() {
    // The inside contraction better than the worst replaces it and is the worst next:
    // reflected through (1.5, 1) to (1.75, 0.5).
    let got = evaluated(&[(REFLECTED, 3.0), (INSIDE, 1.5)], 6);
    assert_eq!(got, path(&[REFLECTED, INSIDE, [1.75, 0.5]]));
    // No better than the worst: every vertex but the best moves half way towards it.
    let got = evaluated(&[(REFLECTED, 3.0), (INSIDE, 2.5)], 7);
    assert_eq!(got, path(&[REFLECTED, INSIDE, SHRUNK[0], SHRUNK[1]]));
}
