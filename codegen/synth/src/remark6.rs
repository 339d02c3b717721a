//! Remark 6 imposed together with the LMI (2.20): one SDP in `L` with both inequalities,
//!
//! ```text
//!   He(P_x (A + L C)) + Q_x < 0                        (2.20)
//!   He(P_x (A + L C + B K_x^T)) + 2 decay P_x < 0      (Remark 6 with a decay rate)
//! ```
//!
//! both affine in `L` for the fixed `P_x` of (2.24), minimising `||L||_2`. The common Lyapunov
//! matrix makes it sufficient, not necessary. It is the fallback after the cheaper route of
//! `inner::remark6_bound` (one LMI with an enlarged Q, through the crate's main LMI solver),
//! which is more conservative: that route needs one Q above both right-hand sides, this one does
//! not.
//!
//! Scaling: the congruence `T = diag(P_x)^(-1/2)` (as the main solver's balancing) and division by
//! `sigma = ||He(P_b A_b)|| + ||Q_b||`; the margins are `1e-6 sigma` and the result is verified on
//! the caller's matrices.

use nalgebra::DMatrix;

use crate::lmi::{CrmGain, SolverReport};
use crate::numeric::{self, symmetric_part as sym};
use crate::outer::sdp::{self, MatrixIneq, Sdp};

type Mat = DMatrix<f64>;

fn he(m: &Mat) -> Mat {
    m + m.transpose()
}

/// Why the joint SDP gave no gain.
#[derive(Debug, Clone, PartialEq)]
pub struct JointFailure {
    pub status: String,
    /// Largest eigenvalues of the two inequalities for the returned `L`, when one was returned.
    pub max_eigs: Option<(f64, f64)>,
}

/// Solve both inequalities for `L` (n x p).
#[allow(clippy::too_many_arguments)]
pub fn solve_joint(
    a: &Mat,
    b: &Mat,
    c: &Mat,
    k_x: &Mat,
    p_x: &Mat,
    q_x: &Mat,
    decay: f64,
) -> Result<CrmGain, JointFailure> {
    let (n, p) = (a.nrows(), c.nrows());
    let fail = |status: &str| JointFailure {
        status: status.to_string(),
        max_eigs: None,
    };
    if (0..n).any(|i| p_x[(i, i)] <= 0.0) {
        return Err(fail("P_x has a non-positive diagonal"));
    }
    // Balanced data: P_b = T P T, A_b = T^-1 A T, C_b = C T, L_b = T^-1 L.
    let t: Vec<f64> = (0..n).map(|i| 1.0 / p_x[(i, i)].sqrt()).collect();
    let pb = Mat::from_fn(n, n, |i, j| t[i] * p_x[(i, j)] * t[j]);
    let ab = Mat::from_fn(n, n, |i, j| a[(i, j)] * t[j] / t[i]);
    let cb = Mat::from_fn(p, n, |k, j| c[(k, j)] * t[j]);
    let qb = Mat::from_fn(n, n, |i, j| t[i] * q_x[(i, j)] * t[j]);
    let bkb = Mat::from_fn(n, n, |i, j| (b * k_x.transpose())[(i, j)] * t[j] / t[i]);
    let norm = |m: &Mat| numeric::spectral_norm(m);
    let sigma = (norm(&he(&(&pb * &ab))) + norm(&qb)).max(f64::MIN_POSITIVE);
    let margin = 1e-6;
    let w1 = (he(&(&pb * &ab)) + &qb) / sigma;
    let w2 = (he(&(&pb * (&ab + &bkb))) + &pb * (2.0 * decay)) / sigma;
    // Variables: vec(L_b / sigma) (n p, column-major), then t (the spectral-norm epigraph).
    let nv = n * p + 1;
    let eye = Mat::identity(n, n);
    let mut f1 = Vec::with_capacity(nv);
    let mut f_norm = Vec::with_capacity(nv);
    for j in 0..p {
        for i in 0..n {
            let mut e = Mat::zeros(n, p);
            e[(i, j)] = 1.0;
            // -He(P_b E C_b) is the coefficient of this entry in -(W + He(P_b L C_b)).
            f1.push(-he(&(&pb * &e * &cb)));
            let mut s = Mat::zeros(n + p, n + p);
            s[(i, n + j)] = 1.0;
            s[(n + j, i)] = 1.0;
            f_norm.push(s);
        }
    }
    let zn = Mat::zeros(n, n);
    let mut fi1 = f1.clone();
    fi1.push(zn.clone());
    let mut fi2 = f1;
    fi2.push(zn);
    f_norm.push(Mat::identity(n + p, n + p));
    let lmis = vec![
        MatrixIneq {
            f0: -&w1 - &eye * margin,
            fi: fi1,
        },
        MatrixIneq {
            f0: -&w2 - &eye * margin,
            fi: fi2,
        },
        MatrixIneq {
            f0: Mat::zeros(n + p, n + p),
            fi: f_norm,
        },
    ];
    let mut cvec = vec![0.0; nv];
    cvec[nv - 1] = 1.0;
    let sol = sdp::solve(
        &Sdp {
            nvar: nv,
            c: cvec,
            lmis,
            scalar: Vec::new(),
        },
        1e-9,
        200,
    )
    .map_err(|f| fail(&format!("{} after {} iterations", f.status, f.iterations)))?;
    let lb = Mat::from_column_slice(n, p, &sol.x[..n * p]) * sigma;
    // L = T L_b (back from the balanced coordinates).
    let l = Mat::from_fn(n, p, |i, j| t[i] * lb[(i, j)]);
    // Verification on the caller's matrices.
    let acl = a + &l * c;
    let m1 = numeric::symmetric_max_eigenvalue(&sym(&(he(&(p_x * &acl)) + q_x)))
        .map_err(|e| fail(&e.to_string()))?;
    let m2 = numeric::symmetric_max_eigenvalue(&sym(
        &(he(&(p_x * (&acl + b * k_x.transpose()))) + p_x * (2.0 * decay))
    ))
    .map_err(|e| fail(&e.to_string()))?;
    if !(m1 < 0.0 && m2 < 0.0) {
        return Err(JointFailure {
            status: format!("{} but the verification failed", sol.status),
            max_eigs: Some((m1, m2)),
        });
    }
    Ok(CrmGain {
        norm: numeric::spectral_norm(&l),
        l,
        max_eig: m1,
        balanced_max_eig: m1 / sigma,
        margin_used: margin * sigma,
        scale: sigma,
        solver: SolverReport {
            status: sol.status,
            iterations: sol.iterations,
            primal_objective: f64::NAN,
            dual_objective: f64::NAN,
            primal_residual: f64::NAN,
            dual_residual: f64::NAN,
            solve_time: 0.0,
            free_variables: n * p,
        },
    })
}
