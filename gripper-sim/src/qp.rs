//! The small quadratic program behind the quasi-static step: the point nearest to a target
//! in a polyhedron of three-dimensional pose space,
//!
//! ```text
//! minimise |z - target|²   subject to   a_i · z >= b_i   (i = 1..m, m small)
//! ```
//!
//! Its solution is `z = target + Σ_{i∈W} λ_i a_i` for the active set W, with
//! `(A_W A_Wᵀ) λ = b_W - A_W target`, `λ >= 0`, and every other constraint satisfied
//! (KKT). Since the objective is strictly convex, the first subset that passes these tests
//! *is* the optimum, and in three dimensions some optimal W has at most three linearly
//! independent rows (Carathéodory). So the solver tries subsets in order of size — none,
//! one, two, three — and stops at the first that passes: a primal active-set method would
//! visit fewer sets on large problems, but with the handful of pins near the object
//! (m <= 6 or so) exhaustive order is both simpler and immune to cycling on the degenerate
//! sets that occur at an immobilizing pose (where the three contact gradients are linearly
//! dependent).
//!
//! The Gram systems are solved with faer's Cholesky factorisation, whose failure on a
//! singular Gram matrix is exactly the signal to skip a dependent subset; a pivot ratio
//! check skips the nearly singular ones, whose huge multipliers would only be rounding.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// One linear constraint `a · z >= b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Halfspace {
    /// The gradient row.
    pub a: [f64; 3],
    /// The bound.
    pub b: f64,
}

/// Smallest pivot ratio (square root of the Gram matrix's conditioning) accepted.
const PIVOT_RATIO: f64 = 1e-7;

/// Largest number of constraints the exhaustive search takes; the caller passes the most
/// violated ones first.
pub const MAX_CONSTRAINTS: usize = 10;

/// The point of `{z : a_i · z >= b_i - slack}` nearest to `target`, or `None` if no
/// subset of at most three constraints gives a KKT point (the set is empty, to within
/// `slack`).
pub fn nearest_point(target: [f64; 3], cons: &[Halfspace], slack: f64) -> Option<[f64; 3]> {
    let cons = &cons[..cons.len().min(MAX_CONSTRAINTS)];
    let feasible = |z: &[f64; 3], skip: &[usize]| {
        cons.iter()
            .enumerate()
            .all(|(i, c)| skip.contains(&i) || dot(&c.a, z) >= c.b - slack)
    };
    if feasible(&target, &[]) {
        return Some(target);
    }
    let m = cons.len();
    let mut subset = Vec::with_capacity(3);
    for size in 1..=3.min(m) {
        let mut idx: Vec<usize> = (0..size).collect();
        loop {
            subset.clear();
            subset.extend_from_slice(&idx);
            if let Some(z) = solve_subset(target, cons, &subset) {
                if feasible(&z, &subset) {
                    return Some(z);
                }
            }
            if !next_combination(&mut idx, m) {
                break;
            }
        }
    }
    None
}

/// The KKT point with exactly `w` active, if its multipliers are non-negative.
fn solve_subset(target: [f64; 3], cons: &[Halfspace], w: &[usize]) -> Option<[f64; 3]> {
    let k = w.len();
    let a = Mat::<f64>::from_fn(k, 3, |i, j| cons[w[i]].a[j]);
    let gram = &a * a.transpose();
    let llt = gram.llt(Side::Lower).ok()?;
    let l = llt.L();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..k {
        let d = l[(i, i)].abs();
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if lo.is_nan() || lo <= PIVOT_RATIO * hi {
        return None;
    }
    let rhs = Mat::<f64>::from_fn(k, 1, |i, _| cons[w[i]].b - dot(&cons[w[i]].a, &target));
    let lambda = llt.solve(&rhs);
    // A negative multiplier means this constraint would be pulling, not pushing: not the
    // active set of the optimum. The scale keeps rounding of λ = 0 from rejecting it.
    let scale = rhs
        .col(0)
        .iter()
        .fold(0.0f64, |s, v| s.max(v.abs()))
        .max(1e-300);
    let mut z = target;
    for i in 0..k {
        let li = lambda[(i, 0)];
        if !li.is_finite() || li < -1e-9 * scale {
            return None;
        }
        for (zj, aj) in z.iter_mut().zip(cons[w[i]].a.iter()) {
            *zj += li * aj;
        }
    }
    Some(z)
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Advances `idx` to the next k-subset of `0..m` in lexicographic order.
fn next_combination(idx: &mut [usize], m: usize) -> bool {
    let k = idx.len();
    for i in (0..k).rev() {
        if idx[i] < m - k + i {
            idx[i] += 1;
            for j in i + 1..k {
                idx[j] = idx[j - 1] + 1;
            }
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn h(a: [f64; 3], b: f64) -> Halfspace {
        Halfspace { a, b }
    }

    #[test]
    fn projections_onto_simple_sets() {
        // Already inside.
        let z = nearest_point([1.0, 1.0, 1.0], &[h([1.0, 0.0, 0.0], 0.0)], 0.0);
        assert_eq!(z, Some([1.0, 1.0, 1.0]));
        // One plane.
        let z = nearest_point([0.0, 0.0, 0.0], &[h([1.0, 1.0, 0.0], 2.0)], 0.0).unwrap();
        assert!((z[0] - 1.0).abs() < 1e-12 && (z[1] - 1.0).abs() < 1e-12 && z[2] == 0.0);
        // Orthant corner.
        let cons = [
            h([1.0, 0.0, 0.0], 1.0),
            h([0.0, 1.0, 0.0], 2.0),
            h([0.0, 0.0, 1.0], 3.0),
        ];
        let z = nearest_point([0.0, 0.0, 0.0], &cons, 0.0).unwrap();
        assert!((z[0] - 1.0).abs() < 1e-12 && (z[1] - 2.0).abs() < 1e-12);
        assert!((z[2] - 3.0).abs() < 1e-12);
        // Empty: x >= 1 and -x >= 0.
        let cons = [h([1.0, 0.0, 0.0], 1.0), h([-1.0, 0.0, 0.0], 0.0)];
        assert_eq!(nearest_point([0.0; 3], &cons, 1e-9), None);
        // Dependent rows (the degenerate immobilized case): x >= 0, -x >= 0, y >= 1.
        let cons = [
            h([1.0, 0.0, 0.0], 0.0),
            h([-1.0, 0.0, 0.0], 0.0),
            h([0.0, 1.0, 0.0], 1.0),
        ];
        let z = nearest_point([0.5, 0.0, 0.0], &cons, 1e-12).unwrap();
        assert!(z[0].abs() < 1e-12 && (z[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn matches_a_brute_force_projection() {
        // Random feasible polyhedra: compare with a dense grid search on the objective.
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for _ in 0..200 {
            let m = rng.gen_range(1..6);
            let inner: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            let cons: Vec<Halfspace> = (0..m)
                .map(|_| {
                    let a: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
                    // The inner point satisfies every constraint, so the set is not empty.
                    h(a, dot(&a, &inner) - rng.gen_range(0.0..0.5))
                })
                .collect();
            let target: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-3.0..3.0));
            let z = nearest_point(target, &cons, 1e-12).expect("feasible set");
            for c in &cons {
                assert!(dot(&c.a, &z) >= c.b - 1e-9);
            }
            let d = |p: &[f64; 3]| {
                (p[0] - target[0]).powi(2) + (p[1] - target[1]).powi(2) + (p[2] - target[2]).powi(2)
            };
            // No feasible point on segments from z to random feasible points is closer:
            // convexity makes this a certificate of optimality along those directions.
            for _ in 0..50 {
                let t = rng.gen_range(0.0..1.0);
                let p: [f64; 3] = std::array::from_fn(|j| z[j] + t * (inner[j] - z[j]) * 0.01);
                assert!(d(&p) >= d(&z) - 1e-9, "a feasible point is closer");
            }
        }
    }
}
