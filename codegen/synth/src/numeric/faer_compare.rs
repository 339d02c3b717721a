//! faer against the former hand-written numerics on the shipped specs' own matrices (issue 15):
//! every SVD-based rank, range and kernel the synthesis takes of a plant, and the PBH tests of the
//! augmented inner loop. The random rank-deficient and condition-1e12 comparisons live next to
//! the code they test (`svd::faer_vs_jacobi`, `structure::tests`).

use nalgebra::DMatrix;

use super::structure::check_pbh_against_dense;
use super::svd::{faer_vs_jacobi::compare, jacobi};
use crate::assumptions::augment;

fn shipped() -> Vec<(String, hac_dsl::spec::Subsystem)> {
    let dir = format!("{}/../../specs", env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{dir}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "spec"))
        .collect();
    files.sort();
    for path in files {
        let spec = hac_dsl::load(&path).unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
        for sub in &spec.subsystems {
            out.push((format!("{}/{}", path.display(), sub.name), sub.clone()));
        }
    }
    assert!(
        out.len() >= 6,
        "expected the shipped specs, found {}",
        out.len()
    );
    out
}

/// Compare both SVDs of `m` at the default rank tolerance; the angle allowed between the null
/// spaces (and ranges) is rounding over the smallest kept singular value.
fn compare_default(what: &str, m: &DMatrix<f64>) {
    if m.is_empty() {
        return;
    }
    let s = jacobi::svd(m).unwrap().s;
    let tol = super::subspace::default_rank_tol(m.nrows(), m.ncols(), s[0]);
    let kept = s
        .iter()
        .copied()
        .filter(|&x| x > tol)
        .fold(f64::INFINITY, f64::min);
    let angle = if kept.is_finite() {
        1e3 * f64::EPSILON * s[0] / kept
    } else {
        1e-12
    };
    let worst = compare(m, tol, angle.max(1e-13));
    assert!(
        worst < 1e-14,
        "{what}: singular values differ by {worst:e} sigma_max"
    );
}

fn hcat(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    m.columns_mut(0, a.ncols()).copy_from(a);
    m.columns_mut(a.ncols(), b.ncols()).copy_from(b);
    m
}

fn vcat(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    hcat(&a.transpose(), &b.transpose()).transpose()
}

#[test]
fn shipped_specs_give_the_same_ranks_kernels_and_pbh_reports() {
    for (name, sub) in shipped() {
        let pl = &sub.plant;
        let aug = augment(&sub);
        let mut mats = vec![
            ("A_p", pl.a_p.clone()),
            ("B_p", pl.b_p.clone()),
            ("C_p", pl.c_p.clone()),
            ("C_pz", pl.c_pz.clone()),
            (
                "[A_p B_p; C_pz D_pz]",
                vcat(&hcat(&pl.a_p, &pl.b_p), &hcat(&pl.c_pz, &pl.d_pz)),
            ),
            ("A", aug.a.clone()),
            ("B", aug.b.clone()),
            ("C", aug.c.clone()),
            ("C B", &aug.c * &aug.b),
            ("[A, B]", hcat(&aug.a, &aug.b)),
            ("[A; C]", vcat(&aug.a, &aug.c)),
        ];
        if let Some(o) = &pl.outer {
            mats.push(("A_g", o.a_g.clone()));
            mats.push(("B_gp", o.b_gp.clone()));
            mats.push(("B_gd", o.b_gd.clone()));
            mats.push(("C_g", o.c_g.clone()));
            mats.push(("C_gz", o.c_gz.clone()));
        }
        for (what, m) in &mats {
            compare_default(&format!("{name}: {what}"), m);
            compare_default(&format!("{name}: {what}^T"), &m.transpose());
        }
        check_pbh_against_dense(&aug.a, &aug.b);
        check_pbh_against_dense(&aug.a.transpose(), &aug.c.transpose());
    }
}
