//! A small dense SDP front end on clarabel for the outer loop's own convex sub-problems (the
//! automatic choice of `X_D`): minimise `c' x` subject to linear matrix inequalities
//! `F_0 + sum_i x_i F_i >= 0` and scalar inequalities `a' x <= b`.
//!
//! Clarabel solves `min 1/2 x'Px + q'x  s.t.  A x + s = b, s in K`. A matrix inequality
//! `S = F_0 + sum_i x_i F_i` in the PSD cone is `s = svec(S)` (upper triangle, column by column,
//! off-diagonal entries times `sqrt(2)`, clarabel's `PSDTriangleConeT` convention), so its rows of
//! `A` are `-svec(F_i)` and of `b` are `svec(F_0)`. A scalar inequality is a row of the
//! nonnegative cone: `s = b - a' x >= 0`.

use nalgebra::DMatrix;

use crate::conic::{self, Cone};

/// `F_0 + sum_i x_i F_i >= 0`; every `F` is symmetric and of the same size.
#[derive(Debug, Clone)]
pub(crate) struct MatrixIneq {
    pub f0: DMatrix<f64>,
    /// One matrix per variable (`F_i`), in variable order.
    pub fi: Vec<DMatrix<f64>>,
}

/// The problem. `nvar` variables, objective `c' x`.
#[derive(Debug, Clone)]
pub(crate) struct Sdp {
    pub nvar: usize,
    pub c: Vec<f64>,
    pub lmis: Vec<MatrixIneq>,
    /// `a' x <= b`.
    pub scalar: Vec<(Vec<f64>, f64)>,
}

/// A solution with clarabel's report.
#[derive(Debug, Clone)]
pub(crate) struct SdpSolution {
    pub x: Vec<f64>,
    pub status: String,
    pub iterations: u32,
}

/// Why the SDP gave no solution.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SdpFailure {
    pub status: String,
    pub iterations: u32,
}

use crate::lmi::sdp::{svec_into, tri};

pub(crate) fn solve(p: &Sdp, tol: f64, max_iter: u32) -> Result<SdpSolution, SdpFailure> {
    let fail = |s: &str| SdpFailure {
        status: s.to_string(),
        iterations: 0,
    };
    if p.c.len() != p.nvar {
        return Err(fail(
            "objective length differs from the number of variables",
        ));
    }
    let mut rows = p.scalar.len();
    for l in &p.lmis {
        let m = l.f0.nrows();
        if l.f0.ncols() != m || l.fi.len() != p.nvar || l.fi.iter().any(|f| f.shape() != (m, m)) {
            return Err(fail("matrix inequality with inconsistent shapes"));
        }
        rows += tri(m);
    }
    if p.scalar.iter().any(|(a, _)| a.len() != p.nvar) {
        return Err(fail("scalar inequality with the wrong length"));
    }
    let mut a = DMatrix::<f64>::zeros(rows, p.nvar);
    let mut b = vec![0.0; rows];
    let mut cones = Vec::new();
    let mut r0 = 0;
    if !p.scalar.is_empty() {
        for (k, (ak, bk)) in p.scalar.iter().enumerate() {
            for (j, v) in ak.iter().enumerate() {
                a[(k, j)] = *v;
            }
            b[k] = *bk;
        }
        cones.push(Cone::Nonnegative(p.scalar.len()));
        r0 = p.scalar.len();
    }
    for l in &p.lmis {
        let m = l.f0.nrows();
        let t = tri(m);
        if t == 0 {
            continue;
        }
        svec_into(&l.f0, &mut b[r0..r0 + t]);
        let mut col = vec![0.0; t];
        for (j, f) in l.fi.iter().enumerate() {
            svec_into(f, &mut col);
            for (k, v) in col.iter().enumerate() {
                a[(r0 + k, j)] = -v;
            }
        }
        cones.push(Cone::PsdTriangle(m));
        r0 += t;
    }
    if a.iter()
        .chain(b.iter())
        .chain(p.c.iter())
        .any(|v| !v.is_finite())
    {
        return Err(fail("non-finite problem data"));
    }
    let sol = conic::solve(&conic::Problem {
        q: &p.c,
        a: &a,
        b: &b,
        cones: &cones,
        tol,
        max_iter,
    })
    .map_err(|r| fail(&r.status()))?;
    if !sol.solved || sol.x.len() != p.nvar || sol.x.iter().any(|v| !v.is_finite()) {
        return Err(SdpFailure {
            status: sol.status,
            iterations: sol.iterations,
        });
    }
    Ok(SdpSolution {
        x: sol.x,
        status: sol.status,
        iterations: sol.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smallest_eigenvalue_as_an_sdp() {
        // max t s.t. A - t I >= 0  ->  t = lambda_min(A).
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 3.0]);
        let p = Sdp {
            nvar: 1,
            c: vec![-1.0],
            lmis: vec![MatrixIneq {
                f0: a.clone(),
                fi: vec![-DMatrix::identity(2, 2)],
            }],
            scalar: vec![(vec![1.0], 100.0)],
        };
        let s = solve(&p, 1e-10, 100).unwrap();
        let want = 2.5 - 0.5 * 5f64.sqrt();
        assert!((s.x[0] - want).abs() < 1e-7, "{} vs {want}", s.x[0]);
    }

    #[test]
    fn bad_shapes_are_failures_not_panics() {
        let p = Sdp {
            nvar: 2,
            c: vec![1.0],
            lmis: vec![],
            scalar: vec![],
        };
        assert!(solve(&p, 1e-9, 10).is_err());
    }
}
