//! A `subsystem` block's plant: its `states` and `inputs`, the plant matrices in either form (the
//! partition (1.2) of `A_p`, `B_p`, `B_gd`, `A_g`, `B_gp`, or the whole plant `A_w`, `B_w`, `C_w`
//! reordered into it), and the assembly of the [`Subsystem`] from the plant, its outputs, its
//! `design`, `limiter` and `actuator` blocks.

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{self, Setting, Span};
use crate::diag::suggest;
use crate::eval::{shape, Val};
use crate::spec::*;

use super::{e, Given, Lowerer};

const PLANT_KEYS: &[&str] = &[
    "A_p", "B_p", "B_gd", "A_g", "B_gp", "C_p", "C_pz", "D_pz", "C_g", "C_gz", "A_w", "B_w", "C_w",
];
const PARTITION_KEYS: &[&str] = &[
    "A_p", "B_p", "B_gd", "A_g", "B_gp", "C_p", "C_pz", "D_pz", "C_g", "C_gz",
];
const WHOLE_KEYS: &[&str] = &["A_w", "B_w", "C_w"];

impl<'s> Lowerer<'s> {
    fn signals(&mut self, list: &[ast::Signal], seen: &mut HashMap<String, Span>) -> Vec<Signal> {
        let mut out = Vec::new();
        for s in list {
            if let Some(prev) = seen.insert(s.name.name.clone(), s.name.span) {
                let (line, _) = crate::diag::line_col(self.src, prev.start);
                self.push(
                    e(
                        "hac::duplicate",
                        s.name.span,
                        format!("`{}` is declared twice", s.name.name),
                    )
                    .label(format!("first declared on line {line}")),
                );
            }
            let display = s.display_unit.map(|(u, sp)| DisplayUnit {
                text: self.text(sp).to_string(),
                per_base: 1.0 / u.to_base(self.units),
            });
            out.push(Signal {
                name: s.name.name.clone(),
                display,
            });
        }
        out
    }

    pub(super) fn subsystem(
        &mut self,
        s: &ast::Subsystem,
        state_owner: &mut HashMap<String, String>,
    ) -> Option<Subsystem> {
        let before = self.errors.len();
        self.env.push();
        let r = self.subsystem_inner(s, state_owner);
        self.env.pop();
        if self.errors.len() > before {
            return None;
        }
        r
    }

    fn subsystem_inner(
        &mut self,
        s: &ast::Subsystem,
        state_owner: &mut HashMap<String, String>,
    ) -> Option<Subsystem> {
        use ast::SubItem as I;
        let name = s.name.name.clone();
        let here = format!("subsystem `{name}`");
        for it in &s.items {
            if let I::Param(p) = it {
                self.param(p);
            }
        }
        // States and inputs.
        let states: Vec<&ast::StatesDecl> = s
            .items
            .iter()
            .filter_map(|i| if let I::States(d) = i { Some(d) } else { None })
            .collect();
        let inputs: Vec<(&Vec<ast::Signal>, Span)> = s
            .items
            .iter()
            .filter_map(|i| {
                if let I::Inputs(v, sp) = i {
                    Some((v, *sp))
                } else {
                    None
                }
            })
            .collect();
        for extra in states.iter().skip(1) {
            self.push(
                e(
                    "hac::duplicate",
                    extra.span,
                    format!("{here} declares its states twice"),
                )
                .label("second `states`"),
            );
        }
        for extra in inputs.iter().skip(1) {
            self.push(
                e(
                    "hac::duplicate",
                    extra.1,
                    format!("{here} declares its inputs twice"),
                )
                .label("second `inputs`"),
            );
        }
        let Some(st) = states.first() else {
            self.push(
                e(
                    "hac::missing",
                    s.name.span,
                    format!("{here} declares no states"),
                )
                .label("no `states` in this subsystem")
                .help("add `states inner [x1, x2] outer [x3]` (outer is optional)"),
            );
            return None;
        };
        let Some((inp, inp_span)) = inputs.first().copied() else {
            self.push(
                e(
                    "hac::missing",
                    s.name.span,
                    format!("{here} declares no inputs"),
                )
                .label("no `inputs` in this subsystem")
                .help("add `inputs [u1, u2]`"),
            );
            return None;
        };
        let mut seen = HashMap::new();
        let inner = self.signals(&st.inner, &mut seen);
        let outer = st
            .outer
            .as_deref()
            .map(|o| self.signals(o, &mut seen))
            .unwrap_or_default();
        let mut in_seen = HashMap::new();
        let inputs = self.signals(inp, &mut in_seen);
        if inner.is_empty() {
            self.push(
                e(
                    "hac::missing",
                    st.span,
                    format!("{here} has no inner states"),
                )
                .label("`inner [...]` is empty"),
            );
            return None;
        }
        if inputs.is_empty() {
            self.push(
                e("hac::missing", inp_span, format!("{here} has no inputs"))
                    .label("`inputs [...]` is empty"),
            );
            return None;
        }
        if st.outer.as_ref().is_some_and(|o| o.is_empty()) {
            self.push(
                e(
                    "hac::missing",
                    st.span,
                    format!("{here} has an empty `outer [...]`"),
                )
                .label("no outer states")
                .help("leave `outer` out for an inner-loop-only subsystem"),
            );
        }
        for sig in st.inner.iter().chain(st.outer.iter().flatten()) {
            if let Some(owner) = state_owner.get(&sig.name.name) {
                if *owner != name {
                    self.push(
                        e("hac::duplicate", sig.name.span, format!("state `{}` is already a state of subsystem `{owner}`", sig.name.name))
                            .label("name used twice")
                            .help("state names are unique across subsystems because scenarios refer to them by name"),
                    );
                }
            } else {
                state_owner.insert(sig.name.name.clone(), name.clone());
            }
        }
        if let Some(u) = inputs.iter().find(|u| seen.contains_key(&u.name)) {
            let sp = in_seen[&u.name];
            self.push(
                e(
                    "hac::duplicate",
                    sp,
                    format!("input `{}` has the name of a state", u.name),
                )
                .label("also a state"),
            );
        }
        let (n_p, n_g, m) = (inner.len(), outer.len(), inputs.len());
        let has_outer = n_g > 0;

        // Plant settings.
        let settings: Vec<&Setting> = s.items.iter().filter_map(I::setting).collect();
        let before_keys = self.errors.len();
        let given = self.keyed(settings.iter().copied(), PLANT_KEYS, &here);
        self.given_keys = given.iter().map(|g| g.key).collect();
        // After a misspelt key, "missing A_p" would only repeat the same mistake.
        self.misspelt_key = self.errors.len() > before_keys;
        let mut mats: HashMap<&str, (Mat, Span)> = HashMap::new();
        for g in &given {
            if let Some(x) = self.expr_of(g.setting) {
                if let Some(v) = self.eval(x) {
                    mats.insert(g.key, (v.m, x.span));
                }
            }
        }
        let whole_given: Vec<&Given> = given
            .iter()
            .filter(|g| WHOLE_KEYS.contains(&g.key))
            .collect();
        let part_given: Vec<&Given> = given
            .iter()
            .filter(|g| PARTITION_KEYS.contains(&g.key))
            .collect();
        if let (Some(w), Some(p)) = (whole_given.first(), part_given.first()) {
            self.push(
                e(
                    "hac::plant-form",
                    p.setting.key.span,
                    format!(
                        "{here} mixes the whole plant (`{}`) with the partition (`{}`)",
                        w.key, p.key
                    ),
                )
                .label("partition matrix")
                .help("give either A_w, B_w, C_w or the partition matrices A_p, B_p, ..."),
            );
            return None;
        }
        let form = if whole_given.is_empty() {
            PlantForm::Partition
        } else {
            PlantForm::Whole
        };
        let state_list = |v: &[Signal]| {
            v.iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let inner_desc = format!("inner states {}", state_list(&inner));
        let outer_desc = format!("outer states {}", state_list(&outer));
        let input_desc = format!("inputs {}", state_list(&inputs));

        // Output rows over the whole state [inner; outer], from `output`, `measure`, `regulate`.
        let nw = n_p + n_g;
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
        let side_of = |row: &Mat| -> Option<Option<Loop>> {
            let in_nz = (0..n_p).any(|j| row[(0, j)] != 0.0);
            let out_nz = (n_p..nw).any(|j| row[(0, j)] != 0.0);
            match (in_nz, out_nz) {
                (true, false) => Some(Some(Loop::Inner)),
                (false, true) => Some(Some(Loop::Outer)),
                (false, false) => Some(None),
                (true, true) => None,
            }
        };
        // (names, rows) per loop for measure and regulate.
        let mut lists: [[Vec<(String, Mat, Span)>; 2]; 2] = Default::default(); // [measure|regulate][inner|outer]
        let before_outputs = self.errors.len();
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

        // Assemble the partition.
        let (a_p, b_p);
        let (mut b_gd, mut a_g, mut b_gp) = (None, None, None);
        let mut c_w_rows: Vec<(Mat, Loop)> = Vec::new();
        match form {
            PlantForm::Whole => {
                // Permutation from the written order to inner ++ outer.
                let perm: Vec<usize> = match &st.order {
                    None => (0..nw).collect(),
                    Some(order) => {
                        let names: Vec<&str> = inner
                            .iter()
                            .chain(outer.iter())
                            .map(|s| s.name.as_str())
                            .collect();
                        let written: Vec<&str> =
                            order.iter().map(|s| s.name.name.as_str()).collect();
                        let mut ok = written.len() == names.len();
                        let mut perm = Vec::new();
                        for n in &names {
                            match written.iter().position(|w| w == n) {
                                Some(i) => perm.push(i),
                                None => ok = false,
                            }
                        }
                        if !ok {
                            self.push(
                                e(
                                    "hac::partition",
                                    st.span,
                                    "the state order must list exactly the inner and outer states",
                                )
                                .label("not a permutation of inner ++ outer"),
                            );
                            return None;
                        }
                        perm
                    }
                };
                let whole_desc = format!(
                    "all states {}",
                    state_list(
                        &inner
                            .iter()
                            .chain(outer.iter())
                            .cloned()
                            .collect::<Vec<_>>()
                    )
                );
                let aw = self.take_sized(&mats, "A_w", nw, nw, &whole_desc, &here, s.name.span);
                let bw = self.take_sized(
                    &mats,
                    "B_w",
                    nw,
                    m,
                    &format!("all states by {input_desc}"),
                    &here,
                    s.name.span,
                );
                let (Some(aw), Some(bw)) = (aw, bw) else {
                    return None;
                };
                let aw = DMatrix::from_fn(nw, nw, |i, j| aw[(perm[i], perm[j])]);
                let bw = DMatrix::from_fn(nw, m, |i, j| bw[(perm[i], j)]);
                let span_b = mats["B_w"].1;
                for i in n_p..nw {
                    for j in 0..m {
                        if bw[(i, j)] != 0.0 {
                            self.push(
                                e(
                                    "hac::partition",
                                    span_b,
                                    format!(
                                        "`B_w` drives outer state `{}` from input `{}` ({})",
                                        outer[i - n_p].name,
                                        inputs[j].name,
                                        bw[(i, j)]
                                    ),
                                )
                                .label("must be zero in the outer rows")
                                .help("in (1.2) inputs enter only the inner-loop dynamics"),
                            );
                        }
                    }
                }
                a_p = Some(aw.view((0, 0), (n_p, n_p)).into_owned());
                b_p = Some(bw.view((0, 0), (n_p, m)).into_owned());
                if has_outer {
                    b_gd = Some(aw.view((0, n_p), (n_p, n_g)).into_owned());
                    b_gp = Some(aw.view((n_p, 0), (n_g, n_p)).into_owned());
                    a_g = Some(aw.view((n_p, n_p), (n_g, n_g)).into_owned());
                }
                if let Some((cw, sp)) = mats.get("C_w") {
                    if cw.ncols() != nw {
                        self.push(
                            e(
                                "hac::shape",
                                *sp,
                                format!(
                                    "`C_w` must have {nw} columns ({whole_desc}), found {}",
                                    shape(cw)
                                ),
                            )
                            .label(format!("this is {}", shape(cw))),
                        );
                        return None;
                    }
                    for r in 0..cw.nrows() {
                        let row = DMatrix::from_fn(1, nw, |_, j| cw[(r, perm[j])]);
                        match side_of(&row) {
                            Some(Some(lp)) => c_w_rows.push((row, lp)),
                            Some(None) => self.push(
                                e("hac::shape", *sp, format!("row {} of `C_w` is zero", r + 1))
                                    .label("zero row"),
                            ),
                            None => self.push(
                                e(
                                    "hac::partition",
                                    *sp,
                                    format!("row {} of `C_w` mixes inner and outer states", r + 1),
                                )
                                .label("not of the form (1.2)"),
                            ),
                        }
                    }
                    if !lists[0][0].is_empty() || !lists[0][1].is_empty() {
                        self.push(
                            e(
                                "hac::duplicate",
                                *sp,
                                "measured outputs are given twice: by `C_w` and by `measure`",
                            )
                            .label("C_w")
                            .help("keep one of them"),
                        );
                    }
                }
            }
            PlantForm::Partition => {
                a_p = self.take_sized(&mats, "A_p", n_p, n_p, &inner_desc, &here, s.name.span);
                b_p = self.take_sized(
                    &mats,
                    "B_p",
                    n_p,
                    m,
                    &format!("{inner_desc} by {input_desc}"),
                    &here,
                    s.name.span,
                );
                if has_outer {
                    a_g = self.take_sized(&mats, "A_g", n_g, n_g, &outer_desc, &here, s.name.span);
                    b_gp = self.take_sized(
                        &mats,
                        "B_gp",
                        n_g,
                        n_p,
                        &format!("{outer_desc} by {inner_desc}"),
                        &here,
                        s.name.span,
                    );
                    b_gd = self.take_sized(
                        &mats,
                        "B_gd",
                        n_p,
                        n_g,
                        &format!("{inner_desc} by {outer_desc}"),
                        &here,
                        s.name.span,
                    );
                } else {
                    for k in ["A_g", "B_gp", "B_gd", "C_g", "C_gz"] {
                        if let Some((_, sp)) = mats.get(k) {
                            self.push(
                                e(
                                    "hac::partition",
                                    *sp,
                                    format!("`{k}` is given but {here} has no outer states"),
                                )
                                .label("outer-loop matrix")
                                .help("declare them with `states inner [...] outer [...]`"),
                            );
                        }
                    }
                }
            }
        }

        // Output matrices per loop: names and rows.
        let states_of = |lp: Loop| -> Vec<String> {
            let v = if lp == Loop::Inner { &inner } else { &outer };
            v.iter().map(|s| s.name.clone()).collect()
        };
        let outputs = |lp: Loop,
                       which: usize,
                       key: &str,
                       prefix: &str,
                       l: &mut Self|
         -> Option<(Vec<String>, Mat)> {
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
                for (r, rl) in &c_w_rows {
                    if *rl == lp {
                        let row = r.view((0, off), (1, len)).into_owned();
                        names.push(row_name(&row, states_of(lp), prefix, names.len() + 1));
                        rows.push(row);
                    }
                }
            }
            if let Some((mat, sp)) = mats.get(key) {
                if !names.is_empty() {
                    l.push(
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
                        &inner_desc
                    } else {
                        &outer_desc
                    };
                    l.push(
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
        };
        let yp = outputs(Loop::Inner, 0, "C_p", "y", self);
        let zp = outputs(Loop::Inner, 1, "C_pz", "z", self);
        let (yg, zg) = if has_outer {
            (
                outputs(Loop::Outer, 0, "C_g", "yg", self),
                outputs(Loop::Outer, 1, "C_gz", "zg", self),
            )
        } else {
            for list in &lists {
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
        let (Some(a_p), Some(b_p)) = (a_p, b_p) else {
            return None;
        };
        let outer_plant = if has_outer {
            let (Some(a_g), Some(b_gp), Some(b_gd)) = (a_g, b_gp, b_gd) else {
                return None;
            };
            Some(OuterPlant {
                a_g,
                b_gp,
                b_gd,
                c_g,
                c_gz,
            })
        } else {
            None
        };
        let plant = Plant {
            a_p,
            b_p,
            c_p,
            c_pz,
            d_pz,
            outer: outer_plant,
        };
        let actuators = self.actuators(s, inp, &inputs, &here);
        let mut sub = Subsystem {
            name: name.clone(),
            span: s.span,
            name_span: s.name.span,
            inner_states: inner,
            outer_states: outer,
            inputs,
            measured: y_names,
            regulated: z_names,
            outer_measured: yg_names,
            outer_regulated: zg_names,
            form,
            plant,
            design: Design {
                rate_hz: 0.0,
                sign_lambda: vec![],
                psi_max: 0.0,
                inner: InnerDesign {
                    q: DMatrix::zeros(0, 0),
                    r: DMatrix::zeros(0, 0),
                    x: XChoice::Auto,
                    objective: Objective::MinNorm,
                    remark6: Remark6::Report,
                    gamma: DMatrix::zeros(0, 0),
                    projection: ProjectionChoice::Off,
                    projection_tolerance: 0.1,
                    saturation: Saturation::Ignore,
                },
                outer: None,
                lambda_range: None,
            },
            limiters: Vec::new(),
            actuators,
            given: given.iter().map(|g| g.key.to_string()).collect(),
        };
        let designs: Vec<&ast::DesignBlock> = s
            .items
            .iter()
            .filter_map(|i| if let I::Design(d) = i { Some(d) } else { None })
            .collect();
        for extra in designs.iter().skip(1) {
            self.push(
                e(
                    "hac::duplicate",
                    extra.span,
                    format!("{here} has two `design` blocks"),
                )
                .label("second design block"),
            );
        }
        match designs.first() {
            Some(d) => {
                let design = self.design(d, &sub, &here)?;
                sub.design = design.0;
                sub.given.extend(design.1);
            }
            None => {
                self.push(
                    e("hac::missing", s.name.span, format!("{here} has no `design` block"))
                        .label("no design knobs")
                        .help("add `design { rate = 1 kHz  uncertainty { ... }  inner { Q = ...  R = ... } }`"),
                );
                return None;
            }
        }
        for it in &s.items {
            if let I::Limiter(lb) = it {
                if let Some(lim) = self.limiter(lb, &sub, &here) {
                    if sub.limiters.iter().any(|x| x.name == lim.name) {
                        let sp = lb.name.as_ref().map_or(lb.span, |n| n.span);
                        self.push(
                            e(
                                "hac::duplicate",
                                sp,
                                format!("{here} has two limiters named `{}`", lim.name),
                            )
                            .label("same name")
                            .help("name each limiter: `limiter beta { ... }`"),
                        );
                        continue;
                    }
                    sub.limiters.push(lim);
                }
            }
        }
        Some(sub)
    }

    #[allow(clippy::too_many_arguments)]
    fn take_sized(
        &mut self,
        mats: &HashMap<&str, (Mat, Span)>,
        key: &str,
        r: usize,
        c: usize,
        role: &str,
        here: &str,
        at: Span,
    ) -> Option<Mat> {
        match mats.get(key) {
            Some((m, sp)) => {
                if m.shape() == (r, c) {
                    Some(m.clone())
                } else {
                    self.push(
                        e(
                            "hac::shape",
                            *sp,
                            format!("`{key}` must be {r}x{c} ({role}), found {}", shape(m)),
                        )
                        .label(format!("this is {}", shape(m))),
                    );
                    None
                }
            }
            None if self.given_keys.contains(&key) || self.misspelt_key => None,
            None => {
                {
                    let help = if key == "B_gd" {
                        format!("write `B_gd = zeros({r}, {c})` if the kinematics truly do not couple into the dynamics (THESIS-NOTES B)")
                    } else {
                        format!("add `{key} = [...]` ({r}x{c})")
                    };
                    self.push(
                        e(
                            "hac::missing",
                            at,
                            format!("{here} is missing `{key}` ({r}x{c}, {role})"),
                        )
                        .label("required")
                        .help(help),
                    );
                }
                None
            }
        }
    }
}

/// A matrix-given output that picks out one state is named after it; others are numbered.
fn row_name(row: &Mat, states: Vec<String>, prefix: &str, k: usize) -> String {
    let nz: Vec<usize> = (0..row.ncols()).filter(|&j| row[(0, j)] != 0.0).collect();
    match nz.as_slice() {
        [j] if row[(0, *j)] == 1.0 => states[*j].clone(),
        _ => format!("{prefix}{k}"),
    }
}
