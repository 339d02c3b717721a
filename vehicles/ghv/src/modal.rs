//! Modal analysis of Sec. 4.3.2: eigenvalues, the sensitivity (participation) matrix and a
//! classification of the flight modes.
//!
//! With `A V = V Lambda` (V the modal matrix), the sensitivity matrix of the thesis is
//! `S_ij = V_ij (V^-1)_ji` (row i of V times the diagonal of column i of V^-1): the share of
//! state i in mode j, independent of the states' units. Each column sums to 1 in complex
//! arithmetic; the magnitudes are what Tables 4.2/4.3 print.
//!
//! Classification (mode names of Sec. 4.3.2), from the magnitudes of a mode's column and the
//! state names: a mode is longitudinal when V, alpha, q, theta, h hold most of its
//! participation, else lateral. Longitudinal: velocity if V holds at least half, short period if
//! alpha + q outweigh theta + h, else phugoid. Lateral: dutch roll if oscillatory, roll if
//! p + beta outweigh r + phi (Table 4.2's lambda_2), else spiral.

use nalgebra::{Complex, DMatrix, Schur};

use hac_runtime::balance::balance;

/// A flight mode's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeKind {
    /// Speed mode (Table 4.2's lambda_8).
    Velocity,
    /// Short period (alpha, q).
    ShortPeriod,
    /// Phugoid (theta, h).
    Phugoid,
    /// Roll (p, beta).
    Roll,
    /// Dutch roll (beta, p, r, phi, oscillatory).
    DutchRoll,
    /// Spiral (r, phi).
    Spiral,
}

impl ModeKind {
    /// Name for reports.
    pub fn name(self) -> &'static str {
        match self {
            ModeKind::Velocity => "velocity",
            ModeKind::ShortPeriod => "short period",
            ModeKind::Phugoid => "phugoid",
            ModeKind::Roll => "roll",
            ModeKind::DutchRoll => "dutch roll",
            ModeKind::Spiral => "spiral",
        }
    }
}

/// One eigenvalue (or conjugate pair) with its participation.
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    /// Classification.
    pub kind: ModeKind,
    /// The eigenvalue (for a pair, the one with positive imaginary part).
    pub eigenvalue: Complex<f64>,
    /// Whether it stands for a conjugate pair.
    pub pair: bool,
    /// |S_ij| for every state i (this mode's column).
    pub participation: Vec<f64>,
    /// States with at least a tenth of the column's largest participation (the thesis's "one
    /// order of magnitude"), largest first.
    pub dominant: Vec<String>,
}

/// The result of [`modal_analysis`].
#[derive(Clone, Debug, PartialEq)]
pub struct ModalAnalysis {
    /// State names (rows of the sensitivity matrix).
    pub states: Vec<String>,
    /// All eigenvalues, sorted by real part then imaginary part.
    pub eigenvalues: Vec<Complex<f64>>,
    /// |S| (states x eigenvalues, in the order of `eigenvalues`).
    pub sensitivity: DMatrix<f64>,
    /// The modes (a conjugate pair once).
    pub modes: Vec<Mode>,
}

/// Why the analysis failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModalError {
    /// Bad input.
    #[error("modal analysis: {0}")]
    Input(String),
    /// The Schur iteration did not converge.
    #[error("modal analysis: the eigenvalue iteration did not converge")]
    Eigenvalues,
    /// The modal matrix is singular (a defective A: repeated eigenvalue without a full set of
    /// eigenvectors), so the sensitivity matrix is not defined.
    #[error("modal analysis: the modal matrix is singular (defective eigenvalue near {0})")]
    Defective(Complex<f64>),
}

const LONGITUDINAL: [&str; 5] = ["V", "alpha", "q", "theta", "h"];

/// Eigenvalues (balanced Schur), eigenvectors (null vector of `A - lambda I` by complex SVD),
/// sensitivity matrix and modes of `a`, whose rows/columns are the states `names`.
pub fn modal_analysis(a: &DMatrix<f64>, names: &[&str]) -> Result<ModalAnalysis, ModalError> {
    let n = a.nrows();
    if a.ncols() != n || names.len() != n || n == 0 {
        return Err(ModalError::Input(format!(
            "A is {}x{} with {} state names",
            a.nrows(),
            a.ncols(),
            names.len()
        )));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(ModalError::Input("A has a non-finite entry".into()));
    }
    let mut balanced = a.clone();
    balance(&mut balanced).map_err(|e| ModalError::Input(e.to_string()))?;
    let schur =
        Schur::try_new(balanced, f64::EPSILON, 1000 + 100 * n).ok_or(ModalError::Eigenvalues)?;
    let mut ev: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    let ac: DMatrix<Complex<f64>> = a.map(|v| Complex::new(v, 0.0));
    let mut vm = DMatrix::<Complex<f64>>::zeros(n, n);
    for (j, &l) in ev.iter().enumerate() {
        let m = &ac - DMatrix::<Complex<f64>>::identity(n, n) * l;
        // A finite budget (nalgebra's `svd` iterates without one).
        let svd = m
            .try_svd(false, true, f64::EPSILON, 1000 + 100 * n)
            .ok_or(ModalError::Eigenvalues)?;
        let vt = svd.v_t.ok_or(ModalError::Eigenvalues)?;
        let k = svd
            .singular_values
            .iter()
            .enumerate()
            .min_by(|x, y| x.1.total_cmp(y.1))
            .map(|x| x.0)
            .unwrap_or(0);
        for i in 0..n {
            vm[(i, j)] = vt[(k, i)].conj();
        }
    }
    let vinv = vm
        .clone()
        .try_inverse()
        .ok_or(ModalError::Defective(ev[0]))?;
    let sens = DMatrix::from_fn(n, n, |i, j| (vm[(i, j)] * vinv[(j, i)]).norm());
    // A (near-)defective A shows up as huge |S| (the columns no longer sum to ~1).
    for j in 0..n {
        let sum: Complex<f64> = (0..n).map(|i| vm[(i, j)] * vinv[(j, i)]).sum();
        if (sum - Complex::new(1.0, 0.0)).norm() > 1e-6 || sens.column(j).max() > 1e6 {
            return Err(ModalError::Defective(ev[j]));
        }
    }
    let mut modes = Vec::new();
    for (j, &l) in ev.iter().enumerate() {
        if l.im < 0.0 {
            continue;
        }
        let col: Vec<f64> = sens.column(j).iter().copied().collect();
        let share = |set: &[&str]| -> f64 {
            names
                .iter()
                .zip(&col)
                .filter(|(nm, _)| set.contains(nm))
                .map(|(_, s)| s)
                .sum()
        };
        let total: f64 = col.iter().sum();
        let long = share(&LONGITUDINAL);
        let kind = if long >= 0.5 * total {
            if share(&["V"]) >= 0.5 * total {
                ModeKind::Velocity
            } else if share(&["alpha", "q"]) > share(&["theta", "h"]) {
                ModeKind::ShortPeriod
            } else {
                ModeKind::Phugoid
            }
        } else if l.im > 0.0 {
            ModeKind::DutchRoll
        } else if share(&["p", "beta"]) > share(&["r", "phi"]) {
            ModeKind::Roll
        } else {
            ModeKind::Spiral
        };
        let max = col.iter().copied().fold(0.0, f64::max);
        let mut dom: Vec<(f64, String)> = names
            .iter()
            .zip(&col)
            .filter(|(_, &s)| s >= 0.1 * max)
            .map(|(nm, &s)| (s, nm.to_string()))
            .collect();
        dom.sort_by(|x, y| y.0.total_cmp(&x.0));
        modes.push(Mode {
            kind,
            eigenvalue: l,
            pair: l.im > 0.0,
            participation: col,
            dominant: dom.into_iter().map(|x| x.1).collect(),
        });
    }
    Ok(ModalAnalysis {
        states: names.iter().map(|s| s.to_string()).collect(),
        eigenvalues: ev,
        sensitivity: sens,
        modes,
    })
}

impl ModalAnalysis {
    /// The modes of one kind.
    pub fn of_kind(&self, kind: ModeKind) -> Vec<&Mode> {
        self.modes.iter().filter(|m| m.kind == kind).collect()
    }

    /// A text table in the layout of Table 4.2 (states down, eigenvalues across), then the modes.
    pub fn report(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!("{:>10}", ""));
        for l in &self.eigenvalues {
            s.push_str(&format!(" {:>18}", fmt_c(*l)));
        }
        s.push('\n');
        for (i, nm) in self.states.iter().enumerate() {
            s.push_str(&format!("{nm:>10}"));
            for j in 0..self.eigenvalues.len() {
                s.push_str(&format!(" {:>18.3e}", self.sensitivity[(i, j)]));
            }
            s.push('\n');
        }
        s.push('\n');
        for m in &self.modes {
            let l = m.eigenvalue;
            let ev = if m.pair {
                format!("{:.4} +- {:.4}j", l.re, l.im)
            } else {
                format!("{:.4}", l.re)
            };
            let stab = if l.re > 1e-9 {
                "unstable"
            } else if l.re < -1e-9 {
                "stable"
            } else {
                "neutral"
            };
            s.push_str(&format!(
                "{:<13} {:<24} {:<9} dominant: {}\n",
                m.kind.name(),
                ev,
                stab,
                m.dominant.join(", ")
            ));
        }
        s
    }
}

fn fmt_c(l: Complex<f64>) -> String {
    if l.im == 0.0 {
        format!("{:.4}", l.re)
    } else {
        format!("{:.4}{:+.4}j", l.re, l.im)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A diagonal-ish system whose modes are known: each state is its own mode, S = I.
    #[test]
    fn decoupled_modes_have_identity_sensitivity() {
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, -2.0, -3.0]));
        let m = modal_analysis(&a, &["V", "p", "phi"]).unwrap();
        // Eigenvalues sorted -3, -2, -1: the columns are phi, p, V.
        let want = DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(
            (m.sensitivity.clone() - want).abs().max() < 1e-12,
            "{}",
            m.sensitivity
        );
        assert_eq!(m.modes.len(), 3);
        assert_eq!(m.modes[0].kind, ModeKind::Spiral); // phi alone, -3
        assert_eq!(m.modes[1].kind, ModeKind::Roll); // p alone, -2
        assert_eq!(m.modes[2].kind, ModeKind::Velocity); // V alone, -1
    }

    /// An oscillator in (beta, r) is a dutch roll; its participation splits by the eigenvector.
    #[test]
    fn oscillator_is_dutch_roll_and_columns_sum_to_one() {
        let a = DMatrix::from_row_slice(2, 2, &[-0.1, -1.0, 4.0, -0.1]);
        let m = modal_analysis(&a, &["beta", "r"]).unwrap();
        assert_eq!(m.modes.len(), 1);
        assert_eq!(m.modes[0].kind, ModeKind::DutchRoll);
        assert!((m.modes[0].eigenvalue.im - 2.0).abs() < 1e-12);
        // For this symmetric-magnitude oscillator each state holds half.
        for s in &m.modes[0].participation {
            assert!((s - 0.5).abs() < 1e-12, "{s}");
        }
    }

    /// A Jordan block has no sensitivity matrix: reported, not a garbage table.
    #[test]
    fn defective_matrix_is_an_error() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        assert!(matches!(
            modal_analysis(&a, &["theta", "h"]),
            Err(ModalError::Defective(_))
        ));
    }
}
