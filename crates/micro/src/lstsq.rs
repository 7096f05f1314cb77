//! Dense least squares through faer's column-pivoted QR, with an explicit rank test.
//!
//! Invariant: a solution is returned only when the design matrix has full column rank
//! (every |R_jj| above 1e-10·|R_00|); otherwise `None`, so no caller ever sees the
//! arbitrary solution of a rank-deficient system.

use faer::Mat;
use faer::prelude::SolveLstsq;

/// Relative size below which a diagonal entry of R counts as zero.
const RANK_TOLERANCE: f64 = 1e-10;

/// Minimises ‖X β − y‖₂ for the `rows × cols` design `X` given row by row in `design`
/// (row-major, `rows·cols` entries) and right-hand side `rhs`.
pub(crate) fn least_squares(design: &[f64], cols: usize, rhs: &[f64]) -> Option<Vec<f64>> {
    let rows = rhs.len();
    if cols == 0 || rows < cols || design.len() != rows * cols {
        return None;
    }
    let x = Mat::from_fn(rows, cols, |i, j| design[i * cols + j]);
    let qr = x.col_piv_qr();
    let r = qr.R();
    let scale = r[(0, 0)].abs();
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    if (0..cols).any(|j| {
        let diagonal = r[(j, j)].abs();
        diagonal.is_nan() || diagonal <= RANK_TOLERANCE * scale
    }) {
        return None;
    }
    let y = Mat::from_fn(rows, 1, |i, _| rhs[i]);
    let beta = qr.solve_lstsq(&y);
    let solution: Vec<f64> = (0..cols).map(|j| beta[(j, 0)]).collect();
    solution.iter().all(|v| v.is_finite()).then_some(solution)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_through_exact_points_is_recovered() {
        // y = 2 − 3x at x = 0, 1, 2, 5.
        let xs = [0.0, 1.0, 2.0, 5.0];
        let design: Vec<f64> = xs.iter().flat_map(|&x| [1.0, x]).collect();
        let rhs: Vec<f64> = xs.iter().map(|&x| 2.0 - 3.0 * x).collect();
        let beta = least_squares(&design, 2, &rhs).expect("full rank");
        assert!((beta[0] - 2.0).abs() < 1e-12 && (beta[1] + 3.0).abs() < 1e-12);
    }

    #[test]
    fn least_squares_residual_is_orthogonal_to_the_design() {
        let xs = [0.0, 1.0, 2.0, 3.0];
        let ys = [1.0, 0.0, 3.0, 2.0];
        let design: Vec<f64> = xs.iter().flat_map(|&x| [1.0, x]).collect();
        let beta = least_squares(&design, 2, &ys).expect("full rank");
        let residual: Vec<f64> = xs
            .iter()
            .zip(ys)
            .map(|(&x, y)| y - beta[0] - beta[1] * x)
            .collect();
        let dot0: f64 = residual.iter().sum();
        let dot1: f64 = residual.iter().zip(xs).map(|(r, x)| r * x).sum();
        assert!(dot0.abs() < 1e-12 && dot1.abs() < 1e-12);
    }

    #[test]
    fn rank_deficient_design_is_refused() {
        // Two identical columns.
        let design = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0];
        assert!(least_squares(&design, 2, &[1.0, 2.0, 3.0]).is_none());
        // Fewer rows than unknowns.
        assert!(least_squares(&[1.0, 2.0], 2, &[1.0]).is_none());
    }
}
