//! A tridiagonal linear solve (the Thomas algorithm), used once per step by the implicit
//! damping of eq 11.

/// Solves `T x = rhs` in place for a tridiagonal `T` given by its `lower` (`lower[i]` multiplies
/// `x[i-1]` in row `i`; `lower[0]` is unused), `diag` and `upper` (`upper[i]` multiplies `x[i+1]`;
/// the last entry is unused) bands. `rhs` is overwritten with the solution and `scratch` (length
/// n) is work space.
///
/// No pivoting: the matrix must be diagonally dominant, as `M + Δt/2·KᵀDK` always is.
pub fn solve_in_place(lower: &[f64], diag: &[f64], upper: &[f64], rhs: &mut [f64], scratch: &mut [f64]) {
    let n = diag.len();
    debug_assert!(lower.len() == n && upper.len() == n && rhs.len() == n && scratch.len() == n);
    if n == 0 {
        return;
    }
    // Forward sweep: scratch holds the modified upper band.
    let mut beta = diag[0];
    scratch[0] = upper[0] / beta;
    rhs[0] /= beta;
    for i in 1..n {
        beta = diag[i] - lower[i] * scratch[i - 1];
        scratch[i] = upper[i] / beta;
        rhs[i] = (rhs[i] - lower[i] * rhs[i - 1]) / beta;
    }
    // Back substitution.
    for i in (0..n - 1).rev() {
        rhs[i] -= scratch[i] * rhs[i + 1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_diagonally_dominant_system_against_a_dense_residual() {
        let n = 50;
        // A fixed, non-trivial matrix: bands from a simple deterministic sequence.
        let lower: Vec<f64> = (0..n).map(|i| if i == 0 { 0.0 } else { -1.0 - 0.01 * i as f64 }).collect();
        let upper: Vec<f64> = (0..n).map(|i| if i == n - 1 { 0.0 } else { -0.5 - 0.02 * i as f64 }).collect();
        let diag: Vec<f64> = (0..n).map(|i| 3.0 + (i % 7) as f64).collect();
        let x_true: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let mut rhs: Vec<f64> = (0..n)
            .map(|i| {
                let mut s = diag[i] * x_true[i];
                if i > 0 {
                    s += lower[i] * x_true[i - 1];
                }
                if i + 1 < n {
                    s += upper[i] * x_true[i + 1];
                }
                s
            })
            .collect();
        let mut scratch = vec![0.0; n];
        solve_in_place(&lower, &diag, &upper, &mut rhs, &mut scratch);
        for i in 0..n {
            assert!((rhs[i] - x_true[i]).abs() < 1e-12, "x[{i}] = {} vs {}", rhs[i], x_true[i]);
        }
    }
}
