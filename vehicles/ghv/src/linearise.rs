//! Central-difference linearisation (4.13)-(4.14) of the rigid-body model about a point.

use nalgebra::DMatrix;

use super::model::{state, GhvModel};

/// `x' = A x + B u` about a point: A is 12 x 12, B is 12 x 4 (U of (4.9)).
#[derive(Clone, Debug, PartialEq)]
pub struct Linearisation {
    /// df/dx.
    pub a: DMatrix<f64>,
    /// df/du.
    pub b: DMatrix<f64>,
}

/// Perturbation used for variable `v` with natural scale `scale`: `1e-6 max(|v|, scale)`. With a
/// central difference the truncation error is O(step^2 f''') ~ 1e-12 relative and the rounding
/// error about 1e-16 |f| / step ~ 1e-10 relative to the terms of f, both far below the 5 %
/// tolerance the tests use and below the smallest Appendix A entry compared (1e-3).
fn step(v: f64, scale: f64) -> f64 {
    1e-6 * v.abs().max(scale)
}

impl GhvModel {
    /// Linearise the 12-state rigid-body model at `(x0, u0)` by central differences.
    pub fn linearise(&self, x0: &[f64; state::N], u0: &[f64; 4]) -> Linearisation {
        let n = state::N;
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, 4);
        for j in 0..n {
            // Lengths: about 1 ft/m; angles and rates: 1 rad (rad/s).
            let h = step(x0[j], 1.0);
            let (mut xp, mut xm) = (*x0, *x0);
            xp[j] += h;
            xm[j] -= h;
            let (fp, fm) = (self.derivative(&xp, u0), self.derivative(&xm, u0));
            for i in 0..n {
                a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        for j in 0..4 {
            let h = step(u0[j], 1.0);
            let (mut up, mut um) = (*u0, *u0);
            up[j] += h;
            um[j] -= h;
            let (fp, fm) = (self.derivative(x0, &up), self.derivative(x0, &um));
            for i in 0..n {
                b[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        Linearisation { a, b }
    }

    /// Linearisation at the model's trim.
    pub fn linearise_at_trim(&self) -> Linearisation {
        self.linearise(&self.trim_state, &self.trim_input)
    }
}

impl Linearisation {
    /// The submatrix of A with the given state rows and state columns.
    pub fn a_block(&self, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| self.a[(rows[i], cols[j])])
    }
    /// The submatrix of B with the given state rows and input columns.
    pub fn b_block(&self, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| self.b[(rows[i], cols[j])])
    }
}
