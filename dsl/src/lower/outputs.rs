//! A subsystem's outputs: `output NAME = ...` rows over the states, the `measure` and
//! `regulate` lists, the output matrices per loop (`C_p`, `C_pz`, `C_g`, `C_gz` of (1.2), from the
//! lists, from `C_w` or written), the checks that every loop has its outputs, and `D_pz`.

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{self, Span};
use crate::diag::suggest;
use crate::eval::{shape, Val};
use crate::spec::*;

use super::plant::{Declared, Mats};
use super::{e, Lowerer};

/// Named output rows over the whole state, per list and loop: `[measure|regulate][inner|outer]`,
/// each `(name, row, span)`.
pub(super) type Listed = [[Vec<(String, Mat, Span)>; 2]; 2];

/// The output names and matrices of both loops (the outer ones empty without an outer loop).
pub(super) struct Outputs {
    pub(super) y_names: Vec<String>,
    pub(super) c_p: Mat,
    pub(super) z_names: Vec<String>,
    pub(super) c_pz: Mat,
    pub(super) yg_names: Vec<String>,
    pub(super) c_g: Mat,
    pub(super) zg_names: Vec<String>,
    pub(super) c_gz: Mat,
}

/// Which loop a row over [inner; outer] sees: `Some(None)` for a zero row, `None` for a row that
/// mixes both (not of the form (1.2)).
pub(super) fn side_of(row: &Mat, n_p: usize, nw: usize) -> Option<Option<Loop>> {
    let in_nz = (0..n_p).any(|j| row[(0, j)] != 0.0);
    let out_nz = (n_p..nw).any(|j| row[(0, j)] != 0.0);
    match (in_nz, out_nz) {
        (true, false) => Some(Some(Loop::Inner)),
        (false, true) => Some(Some(Loop::Outer)),
        (false, false) => Some(None),
        (true, true) => None,
    }
}

impl<'s> Lowerer<'s> {
    /// The `output NAME = ...` declarations, as rows over the whole state [inner; outer]: written
    /// from state names, or with `inner`/`outer` as a row over that loop's states. Separate
    /// because `measure` and `regulate` name these rows, so all must be known first.
    pub(super) fn output_rows(
        &mut self,
        s: &ast::Subsystem,
        d: &Declared,
    ) -> HashMap<String, (Mat, Span)> {
        use ast::SubItem as I;
        let (n_p, n_g, nw) = (d.n_p, d.n_g, d.nw);
        let (inner, outer, seen) = (&d.inner, &d.outer, &d.seen);
        let mut out_rows: HashMap<String, (Mat, Span)> = HashMap::new();
        let full_env = {
            let mut env = self.env.clone();
            env.push();
            for (i, sname) in inner.iter().chain(outer.iter()).enumerate() {
                let mut row = DMatrix::zeros(1, nw);
                row[(0, i)] = 1.0;
                env.bind(&sname.name, Val { m: row, dim: None });
            }
            env
        };
        for it in &s.items {
            let I::Output(o) = it else { continue };
            if seen.contains_key(&o.name.name) {
                self.push(
                    e(
                        "hac::duplicate",
                        o.name.span,
                        format!("output `{}` has the name of a state", o.name.name),
                    )
                    .label("also a state"),
                );
                continue;
            }
            if out_rows.contains_key(&o.name.name) {
                self.push(
                    e(
                        "hac::duplicate",
                        o.name.span,
                        format!("output `{}` is defined twice", o.name.name),
                    )
                    .label("second definition"),
                );
                continue;
            }
            let row = match o.side {
                None => {
                    let Some(v) = self.eval_with(&o.value, &full_env, None) else {
                        continue;
                    };
                    if v.m.shape() != (1, nw) {
                        self.push(
                            e("hac::shape", o.value.span, format!("output `{}` must be a row over the states ({} entries), found {}", o.name.name, nw, shape(&v.m)))
                                .label("not a state row")
                                .help("write it from state names (`l*theta + x`), or use `output inner NAME = [...]` for a literal row"),
                        );
                        continue;
                    }
                    v.m
                }
                Some(side) => {
                    let (names, offset, len) = match side {
                        ast::Side::Inner => (&inner, 0, n_p),
                        ast::Side::Outer => (&outer, n_p, n_g),
                    };
                    let mut env = self.env.clone();
                    env.push();
                    for (i, sname) in names.iter().enumerate() {
                        let mut row = DMatrix::zeros(1, len);
                        row[(0, i)] = 1.0;
                        env.bind(&sname.name, Val { m: row, dim: None });
                    }
                    let other: Vec<String> = match side {
                        ast::Side::Inner => outer.iter().map(|s| s.name.clone()).collect(),
                        ast::Side::Outer => inner.iter().map(|s| s.name.clone()).collect(),
                    };
                    let sidew = if side == ast::Side::Inner {
                        "inner"
                    } else {
                        "outer"
                    };
                    let hint = move |n: &str| -> Option<String> {
                        other.iter().any(|o| o == n).then(|| format!("`{n}` is not an {sidew} state; an `output {sidew}` uses only {sidew} states"))
                    };
                    let Some(v) = self.eval_with(&o.value, &env, Some(&hint)) else {
                        continue;
                    };
                    if v.m.shape() != (1, len) {
                        self.push(
                            e("hac::shape", o.value.span, format!("output `{}` must be a 1x{len} row over the {sidew} states, found {}", o.name.name, shape(&v.m)))
                                .label(format!("this is {}", shape(&v.m))),
                        );
                        continue;
                    }
                    let mut row = DMatrix::zeros(1, nw);
                    row.view_mut((0, offset), (1, len)).copy_from(&v.m);
                    row
                }
            };
            out_rows.insert(o.name.name.clone(), (row, o.value.span));
        }
        out_rows
    }

    /// The `measure` and `regulate` lists: each name a state or an `output`, sorted into the loop
    /// its row sees, each listed once. Separate because these lists, `C_w` and the output
    /// matrices are three ways to give the same outputs, checked against each other later.
    pub(super) fn listed_outputs(
        &mut self,
        s: &ast::Subsystem,
        d: &Declared,
        out_rows: &HashMap<String, (Mat, Span)>,
        here: &str,
    ) -> Listed {
        use ast::SubItem as I;
        let (n_p, nw) = (d.n_p, d.nw);
        let (inner, outer) = (&d.inner, &d.outer);
        let side_of = |row: &Mat| side_of(row, n_p, nw);
        // (names, rows) per loop for measure and regulate.
        let mut lists: Listed = Default::default();
        for it in &s.items {
            let (which, names) = match it {
                I::Measure(v, _) => (0, v),
                I::Regulate(v, _) => (1, v),
                _ => continue,
            };
            for id in names {
                let row = if let Some(i) = inner
                    .iter()
                    .chain(outer.iter())
                    .position(|x| x.name == id.name)
                {
                    let mut r = DMatrix::zeros(1, nw);
                    r[(0, i)] = 1.0;
                    r
                } else if let Some((r, _)) = out_rows.get(&id.name) {
                    r.clone()
                } else {
                    let cands: Vec<&str> = inner
                        .iter()
                        .chain(outer.iter())
                        .map(|x| x.name.as_str())
                        .chain(out_rows.keys().map(|k| k.as_str()))
                        .collect();
                    let mut err = e(
                        "hac::unknown-name",
                        id.span,
                        format!("`{}` is neither a state nor an output of {here}", id.name),
                    )
                    .label("unknown output");
                    err = err.help(suggest(&id.name, cands.iter().copied()).unwrap_or_else(|| {
                        "define it with `output NAME = ...` or name a state".into()
                    }));
                    self.push(err);
                    continue;
                };
                match side_of(&row) {
                    Some(Some(lp)) => {
                        let k = if lp == Loop::Inner { 0 } else { 1 };
                        if lists[which][k].iter().any(|(n, _, _)| *n == id.name) {
                            self.push(e("hac::duplicate", id.span, format!("`{}` is listed twice", id.name)).label("listed again"));
                            continue;
                        }
                        lists[which][k].push((id.name.clone(), row, id.span));
                    }
                    Some(None) => self.push(e("hac::shape", id.span, format!("output `{}` is identically zero", id.name)).label("zero row")),
                    None => self.push(
                        e("hac::partition", id.span, format!("output `{}` mixes inner and outer states", id.name))
                            .label("not of the form (1.2)")
                            .help("in the partition (1.2) inner outputs see only x_p and outer outputs only x_g"),
                    ),
                }
            }
        }
        lists
    }

    /// The output matrices of all four output sets (`C_p`, `C_pz`, and with an outer loop `C_g`,
    /// `C_gz`), with their names. Separate so that all four are tried, and all their errors
    /// reported, before any failure ends the subsystem.
    pub(super) fn output_matrices(
        &mut self,
        d: &Declared,
        lists: &Listed,
        c_w_rows: &[(Mat, Loop)],
        mats: &Mats,
        here: &str,
    ) -> Option<Outputs> {
        let has_outer = d.has_outer;
        let src = OutputSources {
            lists,
            c_w_rows,
            mats,
        };
        let yp = self.loop_outputs(d, &src, Loop::Inner, 0, "C_p", "y");
        let zp = self.loop_outputs(d, &src, Loop::Inner, 1, "C_pz", "z");
        let (yg, zg) = if has_outer {
            (
                self.loop_outputs(d, &src, Loop::Outer, 0, "C_g", "yg"),
                self.loop_outputs(d, &src, Loop::Outer, 1, "C_gz", "zg"),
            )
        } else {
            for list in lists {
                if let Some((n, _, sp)) = list[1].first() {
                    self.push(
                        e(
                            "hac::partition",
                            *sp,
                            format!("`{n}` is an outer output but {here} has no outer states"),
                        )
                        .label("outer output"),
                    );
                }
            }
            (
                Some((vec![], DMatrix::zeros(0, 0))),
                Some((vec![], DMatrix::zeros(0, 0))),
            )
        };
        let (
            Some((y_names, c_p)),
            Some((z_names, c_pz)),
            Some((yg_names, c_g)),
            Some((zg_names, c_gz)),
        ) = (yp, zp, yg, zg)
        else {
            return None;
        };
        Some(Outputs {
            y_names,
            c_p,
            z_names,
            c_pz,
            yg_names,
            c_g,
            zg_names,
            c_gz,
        })
    }

    /// One loop's measured (`which` 0) or regulated (1) outputs: from the lists (and, for
    /// measured outputs, the rows of `C_w`), or from the matrix `key` (`C_p`, `C_pz`, `C_g`,
    /// `C_gz`), not both; a matrix row that picks out one state is named after it. Separate
    /// because the same rules hold for all four output sets of (1.2).
    fn loop_outputs(
        &mut self,
        d: &Declared,
        src: &OutputSources,
        lp: Loop,
        which: usize,
        key: &str,
        prefix: &str,
    ) -> Option<(Vec<String>, Mat)> {
        let (n_p, n_g) = (d.n_p, d.n_g);
        let (inner_desc, outer_desc) = (&d.inner_desc, &d.outer_desc);
        let OutputSources {
            lists,
            c_w_rows,
            mats,
        } = *src;
        let (inner, outer) = (&d.inner, &d.outer);
        let states_of = |lp: Loop| -> Vec<String> {
            let v = if lp == Loop::Inner { inner } else { outer };
            v.iter().map(|s| s.name.clone()).collect()
        };
        let (k, off, len) = if lp == Loop::Inner {
            (0, 0, n_p)
        } else {
            (1, n_p, n_g)
        };
        let mut names = Vec::new();
        let mut rows: Vec<Mat> = Vec::new();
        for (n, r, _) in &lists[which][k] {
            names.push(n.clone());
            rows.push(r.view((0, off), (1, len)).into_owned());
        }
        if which == 0 {
            for (r, rl) in c_w_rows {
                if *rl == lp {
                    let row = r.view((0, off), (1, len)).into_owned();
                    names.push(row_name(&row, states_of(lp), prefix, names.len() + 1));
                    rows.push(row);
                }
            }
        }
        if let Some((mat, sp)) = mats.get(key) {
            if !names.is_empty() {
                self.push(
                    e(
                        "hac::duplicate",
                        *sp,
                        format!(
                            "`{key}` repeats outputs already given by `{}`",
                            if which == 0 { "measure" } else { "regulate" }
                        ),
                    )
                    .label("given twice")
                    .help("keep the matrix or the names, not both"),
                );
                return None;
            }
            if mat.ncols() != len || mat.nrows() == 0 {
                let desc = if lp == Loop::Inner {
                    inner_desc
                } else {
                    outer_desc
                };
                self.push(
                    e(
                        "hac::shape",
                        *sp,
                        format!(
                            "`{key}` must have {len} columns ({desc}), found {}",
                            shape(mat)
                        ),
                    )
                    .label(format!("this is {}", shape(mat))),
                );
                return None;
            }
            let names = (0..mat.nrows())
                .map(|i| row_name(&mat.rows(i, 1).into_owned(), states_of(lp), prefix, i + 1))
                .collect();
            return Some((names, mat.clone()));
        }
        let mut mat = DMatrix::zeros(rows.len(), len);
        for (i, r) in rows.iter().enumerate() {
            mat.row_mut(i).copy_from(&r.row(0));
        }
        Some((names, mat))
    }

    /// Every loop has its measured and regulated outputs, and no more inner regulated outputs
    /// than inputs ((1.2): n_ep <= m). `before_outputs` counts the errors before the outputs were
    /// read: a misspelt output name is not also reported as a missing output. Separate because
    /// these checks see all four output sets at once.
    pub(super) fn check_outputs(
        &mut self,
        s: &ast::Subsystem,
        d: &Declared,
        [c_p, c_pz, c_g, c_gz]: [&Mat; 4],
        before_outputs: usize,
        here: &str,
    ) {
        let (m, has_outer) = (d.m, d.has_outer);
        // A misspelt output name would otherwise also be reported as a missing output.
        let output_failed = self.errors.len() > before_outputs;
        let what_missing = |what: &str, how: &str| {
            e("hac::missing", s.name.span, format!("{here} has no {what}"))
                .label(format!("no {what}"))
                .help(how.to_string())
        };
        let missing = [
            (
                c_p.nrows() == 0,
                "inner measured output",
                "add `measure NAME` with an inner state or output, or `C_p`",
            ),
            (
                c_pz.nrows() == 0,
                "inner regulated output",
                "add `regulate NAME` with an inner state or output, or `C_pz`",
            ),
            (
                has_outer && c_g.nrows() == 0,
                "outer measured output",
                "add `measure NAME` with an outer state or output, or `C_g`",
            ),
            (
                has_outer && c_gz.nrows() == 0,
                "outer regulated output",
                "add `regulate NAME` with an outer state or output, or `C_gz`",
            ),
        ];
        for (absent, what, how) in missing {
            if absent && !output_failed {
                self.push(what_missing(what, how));
            }
        }
        let n_e = c_pz.nrows();
        if n_e > m {
            self.push(
                e(
                    "hac::shape",
                    s.name.span,
                    format!("{here} regulates {n_e} inner outputs with {m} inputs"),
                )
                .label("too many regulated outputs")
                .help("(1.2) requires n_ep <= m: no more regulated outputs than inputs"),
            );
        }
    }

    /// `D_pz`, the feedthrough of the inputs into the inner regulated outputs (zero when not
    /// given; a written `0` stands for the zero matrix). Separate because its size is known only
    /// once the regulated outputs are (`n_e` of them).
    pub(super) fn feedthrough(&mut self, d: &Declared, mats: &Mats, n_e: usize) -> Option<Mat> {
        let (m, input_desc) = (d.m, &d.input_desc);
        let d_pz = match mats.get("D_pz") {
            Some((mat, sp)) => {
                if mat.shape() != (n_e, m) && !(mat.len() == 1 && mat[(0, 0)] == 0.0) {
                    self.push(e("hac::shape", *sp, format!("`D_pz` must be {n_e}x{m} (regulated inner outputs by {input_desc}), found {}", shape(mat))).label(format!("this is {}", shape(mat))));
                    return None;
                }
                if mat.shape() == (n_e, m) {
                    mat.clone()
                } else {
                    DMatrix::zeros(n_e, m)
                }
            }
            None => DMatrix::zeros(n_e, m),
        };
        Some(d_pz)
    }
}

/// Where a loop's outputs may come from: the lists, the rows of `C_w`, the written matrices.
#[derive(Clone, Copy)]
struct OutputSources<'a> {
    lists: &'a Listed,
    c_w_rows: &'a [(Mat, Loop)],
    mats: &'a Mats,
}

/// A matrix-given output that picks out one state is named after it; others are numbered.
fn row_name(row: &Mat, states: Vec<String>, prefix: &str, k: usize) -> String {
    let nz: Vec<usize> = (0..row.ncols()).filter(|&j| row[(0, j)] != 0.0).collect();
    match nz.as_slice() {
        [j] if row[(0, *j)] == 1.0 => states[*j].clone(),
        _ => format!("{prefix}{k}"),
    }
}
