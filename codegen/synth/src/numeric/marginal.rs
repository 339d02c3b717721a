//! How far a computed eigenvalue on the imaginary axis may stray into the right half-plane.
//!
//! A semisimple eigenvalue moves by about `eps ||A||` under rounding, but a Jordan block of size
//! `k` splits like `(eps ||A||^k)^(1/k)`: a double integrator in the outer kinematics computes as
//! `+-1e-8` on a matrix of norm 1. A check that allows "marginal, not unstable" with a fixed
//! `1e-9 ||A||` therefore flags pure kinematics as unstable. The tolerance here is derived from
//! the largest Jordan block at `s = 0`, found structurally (the index of the zero eigenvalue: the
//! smallest `k` with `rank A^k = rank A^(k+1)`), so it widens only where the matrix is defective.

use nalgebra::DMatrix;

use super::subspace;
use super::NumResult;

/// The index of the eigenvalue 0 of `a`: the size of its largest Jordan block (0 when `a` is
/// nonsingular). Found by the chain of kernels `ker a ⊂ ker a^2 ⊂ ...` without forming powers
/// (whose rank decisions degrade with the spread of `a`'s singular values): with `K_k` a basis of
/// `ker a^k`, `ker a^(k+1) = { v : a v ∈ span K_k }`, the first `n` rows of the kernel of
/// `[a, -K_k]`. The chain stops growing at the index. Rank decisions use `64 n eps ||a||_2`:
/// the zeros this is for are structural (kinematic integrators), exact up to rounding.
pub fn zero_eigenvalue_index(a: &DMatrix<f64>) -> NumResult<usize> {
    let n = a.nrows();
    if n == 0 {
        return Ok(0);
    }
    let sigma = subspace::singular_values(a)?
        .iter()
        .copied()
        .fold(0.0, f64::max);
    if sigma == 0.0 {
        // The zero matrix: every block has size 1.
        return Ok(1);
    }
    let tol = 64.0 * n as f64 * f64::EPSILON * sigma;
    let mut basis = subspace::right_annihilator_with_tol(a, tol)?;
    let mut index = 0;
    let mut dim = 0;
    while basis.ncols() > dim {
        index += 1;
        dim = basis.ncols();
        if dim == n {
            break;
        }
        let mut stacked = DMatrix::zeros(n, n + dim);
        stacked.view_mut((0, 0), (n, n)).copy_from(a);
        stacked.view_mut((0, n), (n, dim)).copy_from(&(-&basis));
        let kernel = subspace::right_annihilator_with_tol(&stacked, tol)?;
        let next = kernel.rows(0, n).into_owned();
        basis = if next.ncols() == 0 {
            next
        } else {
            subspace::range_basis_with_tol(&next, 1e-8)?
        };
    }
    Ok(index)
}

/// Tolerance on the spectral abscissa of `a` for a check that accepts eigenvalues on the axis at
/// `s = 0` (pure integrators): `scale * max(rel, (16 n eps)^(1/k))` with `k` the index of the zero
/// eigenvalue, `scale = max(||a||_F, 1)`.
pub fn marginal_tolerance(a: &DMatrix<f64>, rel: f64) -> NumResult<f64> {
    let scale = a.norm().max(1.0);
    let k = zero_eigenvalue_index(a)?;
    let split = if k <= 1 {
        0.0
    } else {
        (16.0 * a.nrows() as f64 * f64::EPSILON).powf(1.0 / k as f64)
    };
    Ok(scale * rel.max(split))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_of_jordan_blocks() {
        let nil2 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 1.0, 0.0]);
        assert_eq!(zero_eigenvalue_index(&nil2).unwrap(), 2);
        let nil3 = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(zero_eigenvalue_index(&nil3).unwrap(), 3);
        assert_eq!(zero_eigenvalue_index(&DMatrix::zeros(3, 3)).unwrap(), 1);
        let stable = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 1.0, -2.0]);
        assert_eq!(zero_eigenvalue_index(&stable).unwrap(), 0);
        // A semisimple zero next to a stable mode.
        let semi = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, -3.0]);
        assert_eq!(zero_eigenvalue_index(&semi).unwrap(), 1);
    }

    /// The computed eigenvalues of a similarity-transformed double integrator do leave the axis
    /// by more than 1e-9 ||A||, and the derived tolerance covers them.
    #[test]
    fn tolerance_covers_the_split_of_a_defective_pair() {
        let nil2 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 1.0, 0.0]);
        let t = DMatrix::from_row_slice(2, 2, &[1.0, 0.3, -0.7, 2.0]);
        let a = &t * nil2 * t.clone().try_inverse().unwrap();
        let abscissa = super::super::spectral_abscissa(&a).unwrap();
        let tol = marginal_tolerance(&a, 1e-9).unwrap();
        assert!(abscissa <= tol, "{abscissa} > {tol}");
        assert!(tol > 1e-9 * a.norm().max(1.0));
    }
}
