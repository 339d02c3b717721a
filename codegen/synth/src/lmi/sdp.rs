//! Assembly of the scaled SDP in clarabel's form and the call into clarabel.
//!
//! Clarabel solves `min 1/2 x'Px + q'x  s.t.  A x + s = b,  s in K`. Here `P = 0`, the variable is
//! `[t; zeta]` (epigraph of the norm, then the free coordinates of the scaled gain), `q = e_t`, and
//! `K` is the objective's cone followed by the LMI's `PSDTriangleConeT`. A symmetric matrix `S` in
//! a `PSDTriangleConeT(m)` is the vector `svec(S)` of its upper triangle, column by column
//! (`S_00, S_01, S_11, S_02, S_12, S_22, ...`), with the off-diagonal entries multiplied by
//! `sqrt(2)` so that `svec(S)' svec(T) = trace(S T)` (clarabel's SDP example uses exactly this,
//! with `-sqrt(2)` coefficients on the off-diagonal slots).

use nalgebra::{DMatrix, DVector};

use crate::conic::{self, Cone};

use super::{LmiError, LmiOptions, LmiResult, Objective, SolverReport};

/// The scaled problem. With `x = x0 + N zeta` (the scaled unknown `X = mat(x)` divided by `nu`):
/// - the LMI is `V' (G1 + nu He(P_b mat(N zeta) C')) V <= -margin I`;
/// - the objective is `t >= || omega o (x0 + N zeta) ||` (Frobenius) or the spectral norm of
///   `omega o mat(x0 + N zeta)`.
pub(super) struct SdpInput<'a> {
    pub n: usize,
    pub p: usize,
    /// Entrywise weights (n x p, in (0, 1]) that turn the scaled unknown into `L` up to a scalar.
    pub omega: &'a DMatrix<f64>,
    /// Particular part of the unknown, already divided by `nu`.
    pub x0: &'a DVector<f64>,
    /// Null-space basis of the equality (`np x nfree`; the identity for the strict problem).
    pub null: &'a DMatrix<f64>,
    pub nu: f64,
    /// Orthonormal basis (n x m) of the subspace on which the LMI is imposed.
    pub v: &'a DMatrix<f64>,
    /// The scaled constant term `G0 + He(P_b X0 C')`.
    pub g1: &'a DMatrix<f64>,
    pub pb: &'a DMatrix<f64>,
    pub cp: &'a DMatrix<f64>,
    pub margin: f64,
    pub objective: Objective,
    pub opts: &'a LmiOptions,
}

/// Length of the packed upper triangle of an m x m matrix (clarabel's PSD cone dimension).
pub(crate) const fn tri(m: usize) -> usize {
    m * (m + 1) / 2
}

/// `svec` of the symmetric part of `s` into `out` (length `tri(m)`): packs it the way clarabel's `PSDTriangleConeT` reads it: upper triangle,
/// column-major, off-diagonals scaled by sqrt(2).
pub(crate) fn svec_into(s: &DMatrix<f64>, out: &mut [f64]) {
    let m = s.nrows();
    let r2 = std::f64::consts::SQRT_2;
    let mut k = 0;
    for j in 0..m {
        for i in 0..=j {
            out[k] = if i == j {
                s[(i, i)]
            } else {
                0.5 * (s[(i, j)] + s[(j, i)]) * r2
            };
            k += 1;
        }
    }
}

fn failed(status: String, iterations: u32) -> LmiError {
    LmiError::SolverFailed {
        status,
        iterations,
        primal_residual: f64::NAN,
        dual_residual: f64::NAN,
    }
}

/// Assemble and solve. Returns `zeta` and the report (objective values still in scaled units).
pub(super) fn solve(inp: &SdpInput) -> LmiResult<(DVector<f64>, SolverReport)> {
    let (n, p) = (inp.n, inp.p);
    let np = n * p;
    let nf = inp.null.ncols();
    if nf == 0 {
        // The equality fixes L completely: nothing to optimise, the caller verifies.
        return Ok((
            DVector::zeros(0),
            SolverReport {
                status: "NotRun".to_string(),
                iterations: 0,
                primal_objective: f64::NAN,
                dual_objective: f64::NAN,
                primal_residual: 0.0,
                dual_residual: 0.0,
                solve_time: 0.0,
                free_variables: 0,
            },
        ));
    }
    let nvar = 1 + nf;
    let w: Vec<f64> = inp.omega.as_slice().to_vec(); // column-major, matches vec(X)

    // Objective cone rows.
    let (obj_rows, obj_cone) = match inp.objective {
        Objective::MinFrobenius => (1 + np, Cone::SecondOrder(1 + np)),
        Objective::MinSpectral => (tri(n + p), Cone::PsdTriangle(n + p)),
    };
    let m = inp.v.ncols();
    let lmi_rows = tri(m);
    let rows = obj_rows + lmi_rows;
    let mut a = DMatrix::<f64>::zeros(rows, nvar);
    let mut b = vec![0.0; rows];

    match inp.objective {
        Objective::MinFrobenius => {
            // s_0 = t;  s_{1+k} = w_k (x0_k + (N zeta)_k).
            a[(0, 0)] = -1.0;
            for k in 0..np {
                b[1 + k] = w[k] * inp.x0[k];
                for l in 0..nf {
                    a[(1 + k, 1 + l)] = -w[k] * inp.null[(k, l)];
                }
            }
        }
        Objective::MinSpectral => {
            // S = [[t I, Om], [Om', t I]] with Om = omega o mat(x0 + N zeta).
            let big = n + p;
            let block = |v: &[f64]| {
                let mut s = DMatrix::<f64>::zeros(big, big);
                for j in 0..p {
                    for i in 0..n {
                        let val = w[i + n * j] * v[i + n * j];
                        s[(i, n + j)] = val;
                        s[(n + j, i)] = val;
                    }
                }
                s
            };
            svec_into(&block(inp.x0.as_slice()), &mut b[..obj_rows]);
            let mut col = vec![0.0; obj_rows];
            svec_into(&DMatrix::<f64>::identity(big, big), &mut col);
            for (k, c) in col.iter().enumerate() {
                a[(k, 0)] = -c;
            }
            for l in 0..nf {
                let nl: Vec<f64> = inp.null.column(l).iter().copied().collect();
                svec_into(&block(&nl), &mut col);
                for (k, c) in col.iter().enumerate() {
                    a[(k, 1 + l)] = -c;
                }
            }
        }
    }

    // LMI rows: S = -V'G1V - margin I - sum_l zeta_l nu V' He(P_b N_l C') V  in the PSD cone.
    let mut cones = vec![obj_cone];
    if m > 0 {
        let vt = inp.v.transpose();
        let s0 = -(&vt * inp.g1 * inp.v) - DMatrix::<f64>::identity(m, m) * inp.margin;
        svec_into(&s0, &mut b[obj_rows..]);
        let mut col = vec![0.0; lmi_rows];
        for l in 0..nf {
            let nl = DMatrix::from_column_slice(n, p, inp.null.column(l).as_slice());
            let z = inp.pb * nl * inp.cp;
            let h = (&z + z.transpose()) * inp.nu;
            svec_into(&(&vt * h * inp.v), &mut col);
            for (k, c) in col.iter().enumerate() {
                a[(obj_rows + k, 1 + l)] = *c;
            }
        }
        cones.push(Cone::PsdTriangle(m));
    }

    let mut q = vec![0.0; nvar];
    q[0] = 1.0;
    let sol = conic::solve(&conic::Problem {
        q: &q,
        a: &a,
        b: &b,
        cones: &cones,
        tol: inp.opts.solver_tol,
        max_iter: inp.opts.max_iter,
    })
    .map_err(|r| failed(r.status(), 0))?;
    let status = sol.status.clone();
    if !sol.solved {
        return Err(LmiError::SolverFailed {
            status,
            iterations: sol.iterations,
            primal_residual: sol.primal_residual,
            dual_residual: sol.dual_residual,
        });
    }
    if sol.x.len() != nvar || sol.x.iter().any(|v| !v.is_finite()) {
        return Err(LmiError::SolverFailed {
            status: format!("{status} (non-finite solution)"),
            iterations: sol.iterations,
            primal_residual: sol.primal_residual,
            dual_residual: sol.dual_residual,
        });
    }
    let zeta = DVector::from_iterator(nf, sol.x[1..].iter().copied());
    Ok((
        zeta,
        SolverReport {
            status,
            iterations: sol.iterations,
            primal_objective: sol.primal_objective,
            dual_objective: sol.dual_objective,
            primal_residual: sol.primal_residual,
            dual_residual: sol.dual_residual,
            solve_time: sol.solve_time,
            free_variables: nf,
        },
    ))
}
