//! The one call into the conic solver, and the seam where a recorded design replays it.
//!
//! Every semidefinite program of the synthesis (the inner-loop LMI of Sec. 2.2.2, the outer
//! loop's `X_D` and `L_g` problems, Remark 6's joint problem) is assembled by its own module into
//! clarabel's standard form, `min q'x  s.t.  A x + s = b,  s in K` (`P = 0`), and solved here.
//! Clarabel's SDP cones need BLAS/LAPACK, the only system library synthesis needs; this seam is
//! why a user of `controller!` can build without one (issue 15 item 4):
//!
//! - with the `solve` feature, [`solve`] calls clarabel, and inside [`record`] it also keeps
//!   each problem's fingerprint and outcome;
//! - inside [`replay`] it returns the recorded outcomes instead, in order, after checking that
//!   each problem is the one recorded (same fingerprint), so that the rest of the synthesis,
//!   the certificate included, runs unchanged in pure Rust and produces bit for bit the design
//!   the recording produced. A problem that differs ends the replay as stale.
//!
//! The log is thread-local and scoped to one call of [`record`] or [`replay`], rather than a
//! parameter of every synthesis function: the procedure does not know (and must not behave
//! differently depending on) where its SDP solutions come from.

use std::cell::RefCell;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A cone of clarabel's `SupportedConeT` that the synthesis uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Cone {
    Nonnegative(usize),
    SecondOrder(usize),
    /// Packed upper triangle of an `m x m` symmetric matrix (`svec`, off-diagonals times sqrt 2).
    PsdTriangle(usize),
}

/// `min q'x  s.t.  A x + s = b,  s in cones` with clarabel's settings.
pub(crate) struct Problem<'a> {
    pub q: &'a [f64],
    pub a: &'a DMatrix<f64>,
    pub b: &'a [f64],
    pub cones: &'a [Cone],
    pub tol: f64,
    pub max_iter: u32,
}

/// What the solver returned: enough for every caller's acceptance test and report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Clarabel's status, as its `Debug` form (`Solved`, `AlmostSolved`, `PrimalInfeasible`...).
    pub status: String,
    /// `Solved` or `AlmostSolved`.
    pub solved: bool,
    pub iterations: u32,
    pub x: Vec<f64>,
    #[serde(with = "finite_or_null")]
    pub primal_objective: f64,
    #[serde(with = "finite_or_null")]
    pub dual_objective: f64,
    #[serde(with = "finite_or_null")]
    pub primal_residual: f64,
    #[serde(with = "finite_or_null")]
    pub dual_residual: f64,
    /// Wall-clock seconds; not recorded (a design file must not change when remade).
    #[serde(skip)]
    pub solve_time: f64,
}

/// Why no outcome: the solver refused the problem, panicked, or this build has none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Refusal {
    Rejected(String),
    Panicked,
    /// Built without the `solve` feature and not replaying a recorded design.
    NoSolver,
    /// Replaying a recorded design whose problem `index` differs from the one asked now.
    Stale {
        index: usize,
    },
}

impl Refusal {
    /// The status text callers put into their own errors.
    pub(crate) fn status(&self) -> String {
        match self {
            Refusal::Rejected(why) => why.clone(),
            Refusal::Panicked => "panicked".to_string(),
            Refusal::NoSolver => {
                "no SDP solver in this build (hac-synth's `solve` feature is off) \
                                  and no recorded design to replay"
                    .to_string()
            }
            Refusal::Stale { index } => {
                format!("the recorded design is stale (SDP {index} differs from the recording)")
            }
        }
    }
}

/// One SDP of a recording: the fingerprint of its data and what the solver returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solve {
    /// FNV-1a 64 of the problem's dimensions, cones, data bits and settings, as `0x...`.
    pub fingerprint: String,
    pub result: Result<Outcome, Refusal>,
}

enum Log {
    Recording(Vec<Solve>),
    Replaying {
        solves: Vec<Solve>,
        next: usize,
        /// The first problem that did not match (the replay is stale from there on).
        stale: Option<Stale>,
    },
}

/// Where and why a replay stopped matching its recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Stale {
    /// Index of the SDP (in solve order) that differs, or that the recording does not have.
    pub index: usize,
    pub recorded: usize,
    /// The replay matched as far as it went, but left recorded solves unasked.
    pub unused: bool,
    pub reason: String,
}

thread_local! {
    static LOG: RefCell<Option<Log>> = const { RefCell::new(None) };
}

/// Restores the previous log when a scope ends, even by unwinding.
struct Scope(Option<Log>);

impl Drop for Scope {
    fn drop(&mut self) {
        let prev = self.0.take();
        LOG.with(|l| *l.borrow_mut() = prev);
    }
}

fn enter(log: Log) -> Scope {
    Scope(LOG.with(|l| l.borrow_mut().replace(log)))
}

fn leave() -> Option<Log> {
    LOG.with(|l| l.borrow_mut().take())
}

/// Runs `f` (a synthesis) solving every SDP, and returns its result with the solves in order.
pub fn record<T>(f: impl FnOnce() -> T) -> (T, Vec<Solve>) {
    let _scope = enter(Log::Recording(Vec::new()));
    let out = f();
    match leave() {
        Some(Log::Recording(solves)) => (out, solves),
        _ => (out, Vec::new()),
    }
}

/// Runs `f` (a synthesis) with every SDP answered from `solves`, in order. With `f`'s result
/// comes where the replay stopped matching, if it did: a problem that differs from its
/// recording, one the recording lacks, or recorded solves `f` never asked for.
pub fn replay<T>(solves: Vec<Solve>, f: impl FnOnce() -> T) -> (T, Option<Stale>) {
    let recorded = solves.len();
    let _scope = enter(Log::Replaying {
        solves,
        next: 0,
        stale: None,
    });
    let out = f();
    let stale = match leave() {
        Some(Log::Replaying { stale: Some(s), .. }) => Some(s),
        Some(Log::Replaying { next, .. }) if next != recorded => Some(Stale {
            index: next,
            recorded,
            unused: true,
            reason: format!("the synthesis asked for {next} SDPs, the recording has {recorded}"),
        }),
        _ => None,
    };
    (out, stale)
}

/// Solves `p` (or answers it from the replayed recording).
pub(crate) fn solve(p: &Problem) -> Result<Outcome, Refusal> {
    let fingerprint = fingerprint(p);
    let replayed = LOG.with(|l| match l.borrow_mut().as_mut() {
        Some(Log::Replaying {
            solves,
            next,
            stale,
        }) => Some(answer(solves, next, stale, &fingerprint)),
        _ => None,
    });
    if let Some(r) = replayed {
        return r;
    }
    let result = clarabel_solve(p);
    LOG.with(|l| {
        if let Some(Log::Recording(solves)) = l.borrow_mut().as_mut() {
            solves.push(Solve {
                fingerprint,
                result: result.clone(),
            });
        }
    });
    result
}

/// The next recorded answer, if it was recorded for this problem.
fn answer(
    solves: &[Solve],
    next: &mut usize,
    stale: &mut Option<Stale>,
    fingerprint: &str,
) -> Result<Outcome, Refusal> {
    let index = *next;
    *next += 1;
    if stale.is_some() {
        return Err(Refusal::Stale { index });
    }
    let reason = match solves.get(index) {
        Some(s) if s.fingerprint == fingerprint => return s.result.clone(),
        Some(s) => format!(
            "SDP {index} has fingerprint {fingerprint}, the recording {}",
            s.fingerprint
        ),
        None => format!("the recording has only {} SDPs", solves.len()),
    };
    *stale = Some(Stale {
        index,
        recorded: solves.len(),
        unused: false,
        reason,
    });
    Err(Refusal::Stale { index })
}

/// FNV-1a 64 (`hac_runtime::fixed::fnv1a64`, the spec hash's function) over everything that
/// defines the problem: two problems with one fingerprint are the same bits, so a recorded
/// outcome is the outcome the solver would give.
fn fingerprint(p: &Problem) -> String {
    let mut bytes = Vec::with_capacity(8 * (p.q.len() + p.a.len() + p.b.len() + 8));
    let mut word = |v: u64| bytes.extend_from_slice(&v.to_le_bytes());
    for n in [p.q.len(), p.a.nrows(), p.a.ncols(), p.b.len()] {
        word(n as u64);
    }
    for c in p.cones {
        let (k, n) = match c {
            Cone::Nonnegative(n) => (1, n),
            Cone::SecondOrder(n) => (2, n),
            Cone::PsdTriangle(n) => (3, n),
        };
        word(k);
        word(*n as u64);
    }
    // -0.0 and 0.0 are the same problem for the solver.
    let bits = |v: f64| if v == 0.0 { 0 } else { v.to_bits() };
    for v in p.q.iter().chain(p.a.iter()).chain(p.b.iter()) {
        word(bits(*v));
    }
    word(bits(p.tol));
    word(u64::from(p.max_iter));
    format!("{:#018x}", hac_runtime::fixed::fnv1a64(&bytes))
}

#[cfg(feature = "solve")]
fn clarabel_solve(p: &Problem) -> Result<Outcome, Refusal> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    use std::panic::{catch_unwind, AssertUnwindSafe};

    let cones: Vec<SupportedConeT<f64>> = p
        .cones
        .iter()
        .map(|c| match *c {
            Cone::Nonnegative(n) => SupportedConeT::NonnegativeConeT(n),
            Cone::SecondOrder(n) => SupportedConeT::SecondOrderConeT(n),
            Cone::PsdTriangle(n) => SupportedConeT::PSDTriangleConeT(n),
        })
        .collect();
    let nvar = p.q.len();
    let p_mat = CscMatrix::<f64>::zeros((nvar, nvar));
    let a_csc = to_csc(p.a);
    let settings = DefaultSettingsBuilder::<f64>::default()
        .verbose(false)
        .max_iter(p.max_iter)
        .tol_gap_abs(p.tol)
        .tol_gap_rel(p.tol)
        .tol_feas(p.tol)
        .build()
        .map_err(|e| Refusal::Rejected(format!("settings rejected: {e}")))?;
    // Clarabel validates its input and returns errors, but it is a foreign library: a panic in
    // it must not take the synthesis down.
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        crate::blas::single_threaded();
        let mut solver = DefaultSolver::new(&p_mat, p.q, &a_csc, p.b, &cones, settings)
            .map_err(|e| Refusal::Rejected(format!("setup rejected: {e}")))?;
        solver.solve();
        Ok::<_, Refusal>(solver.solution)
    }));
    let sol = match outcome {
        Ok(r) => r?,
        Err(_) => return Err(Refusal::Panicked),
    };
    Ok(Outcome {
        status: format!("{:?}", sol.status),
        solved: matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        iterations: sol.iterations,
        x: sol.x.clone(),
        primal_objective: sol.obj_val,
        dual_objective: sol.obj_val_dual,
        primal_residual: sol.r_prim,
        dual_residual: sol.r_dual,
        solve_time: sol.solve_time,
    })
}

#[cfg(not(feature = "solve"))]
fn clarabel_solve(_: &Problem) -> Result<Outcome, Refusal> {
    Err(Refusal::NoSolver)
}

/// Column-major dense to CSC, dropping exact zeros.
#[cfg(feature = "solve")]
fn to_csc(a: &DMatrix<f64>) -> clarabel::algebra::CscMatrix<f64> {
    let (m, n) = a.shape();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for i in 0..m {
            let v = a[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    clarabel::algebra::CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// JSON has no NaN or infinity: non-finite report values (a failed solve's residuals) are null.
mod finite_or_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// max t s.t. [[2, 1], [1, 3]] - t I >= 0, t <= 100: t = lambda_min.
    fn problem_data() -> (Vec<f64>, DMatrix<f64>, Vec<f64>, Vec<Cone>) {
        let r2 = std::f64::consts::SQRT_2;
        // Rows: t <= 100 (nonnegative), then svec(A - t I) in the PSD cone.
        let a = DMatrix::from_column_slice(4, 1, &[1.0, 1.0, 0.0, 1.0]);
        let b = vec![100.0, 2.0, r2, 3.0];
        (
            vec![-1.0],
            a,
            b,
            vec![Cone::Nonnegative(1), Cone::PsdTriangle(2)],
        )
    }

    fn with<T>(f: impl FnOnce(&Problem) -> T) -> T {
        let (q, a, b, cones) = problem_data();
        f(&Problem {
            q: &q,
            a: &a,
            b: &b,
            cones: &cones,
            tol: 1e-10,
            max_iter: 100,
        })
    }

    #[cfg(feature = "solve")]
    #[test]
    fn a_replay_returns_the_recorded_outcome_bit_for_bit() {
        let (got, log) = record(|| with(solve));
        let got = got.unwrap();
        assert!(got.solved);
        assert!((got.x[0] - (2.5 - 0.5 * 5f64.sqrt())).abs() < 1e-7);
        assert_eq!(log.len(), 1);
        let (again, stale) = replay(log.clone(), || with(solve));
        assert_eq!(stale, None);
        let again = again.unwrap();
        assert_eq!(again, got);
        // Through JSON and back, the same bits (serde_json's float_roundtrip).
        let text = serde_json::to_string(&log).unwrap();
        let mut back: Vec<Solve> = serde_json::from_str(&text).unwrap();
        if let (Ok(b), Ok(l)) = (&mut back[0].result, &log[0].result) {
            b.solve_time = l.solve_time;
        }
        assert_eq!(back, log);
    }

    #[test]
    fn a_different_problem_makes_the_replay_stale() {
        let log = vec![Solve {
            fingerprint: "0x0000000000000001".to_string(),
            result: Err(Refusal::Panicked),
        }];
        let stale = replay(log, || with(solve)).1.unwrap();
        assert_eq!(stale.index, 0);
        assert!(stale.reason.contains("fingerprint"), "{}", stale.reason);
    }

    #[test]
    fn unused_recorded_solves_make_the_replay_stale() {
        let fp = with(fingerprint);
        let entry = Solve {
            fingerprint: fp,
            result: Err(Refusal::Panicked),
        };
        let stale = replay(vec![entry.clone(), entry], || with(solve))
            .1
            .unwrap();
        assert!(stale.unused);
        assert_eq!((stale.index, stale.recorded), (1, 2), "{}", stale.reason);
    }

    #[test]
    fn the_fingerprint_sees_every_bit_of_the_data() {
        let (q, a, b, cones) = problem_data();
        let fp = |b: &[f64]| {
            fingerprint(&Problem {
                q: &q,
                a: &a,
                b,
                cones: &cones,
                tol: 1e-10,
                max_iter: 100,
            })
        };
        let mut b2 = b.clone();
        b2[0] = f64::from_bits(b2[0].to_bits() + 1);
        assert_ne!(fp(&b), fp(&b2));
        let mut b3 = b.clone();
        b3[2] = 0.0;
        let mut b4 = b.clone();
        b4[2] = -0.0;
        assert_eq!(fp(&b3), fp(&b4));
    }

    #[cfg(not(feature = "solve"))]
    #[test]
    fn without_the_solver_an_sdp_is_refused_by_name() {
        assert_eq!(with(solve), Err(Refusal::NoSolver));
    }
}
