//! A `subsystem` block's plant: its `states` and `inputs`, the plant matrices in either form (the
//! partition (1.2) of `A_p`, `B_p`, `B_gd`, `A_g`, `B_gp`, or the whole plant `A_w`, `B_w`, `C_w`
//! reordered into it), and the assembly of the [`Subsystem`] from the plant, its outputs, its
//! `design`, `limiter` and `actuator` blocks.

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{self, Setting, Span};
use crate::eval::shape;
use crate::spec::*;

use super::outputs::{side_of, Listed, Outputs};
use super::{e, Given, Lowerer};

const PLANT_KEYS: &[&str] = &[
    "A_p", "B_p", "B_gd", "A_g", "B_gp", "C_p", "C_pz", "D_pz", "C_g", "C_gz", "A_w", "B_w", "C_w",
];
const PARTITION_KEYS: &[&str] = &[
    "A_p", "B_p", "B_gd", "A_g", "B_gp", "C_p", "C_pz", "D_pz", "C_g", "C_gz",
];
const WHOLE_KEYS: &[&str] = &["A_w", "B_w", "C_w"];

/// Plant matrices as written, by key, with the span of each value.
pub(super) type Mats = HashMap<&'static str, (Mat, Span)>;

/// A subsystem's states and inputs once both are declared and non-empty: what every later step
/// of lowering the subsystem reads. `inner`, `outer` and `inputs` move into the [`Subsystem`] at
/// the end.
pub(super) struct Declared<'a> {
    /// The `states` declaration: its span, and the written `order` the whole plant is given in.
    pub(super) st: &'a ast::StatesDecl,
    /// The `inputs` as written, for the `actuator` blocks.
    pub(super) decl_inputs: &'a [ast::Signal],
    pub(super) inner: Vec<Signal>,
    pub(super) outer: Vec<Signal>,
    pub(super) inputs: Vec<Signal>,
    /// Where each state is declared: outputs and inputs may not take a state's name.
    pub(super) seen: HashMap<String, Span>,
    pub(super) n_p: usize,
    pub(super) n_g: usize,
    pub(super) m: usize,
    /// `n_p + n_g`: the length of a row over the whole state [inner; outer].
    pub(super) nw: usize,
    pub(super) has_outer: bool,
    /// "inner states a, b", "outer states ...", "inputs ...": the roles shape errors name.
    pub(super) inner_desc: String,
    pub(super) outer_desc: String,
    pub(super) input_desc: String,
}

/// The partition (1.2) blocks, each `None` where it failed (already reported) or, for the outer
/// blocks, where there is no outer loop; and the rows of `C_w`, each with the loop it measures.
struct Parts {
    a_p: Option<Mat>,
    b_p: Option<Mat>,
    b_gd: Option<Mat>,
    a_g: Option<Mat>,
    b_gp: Option<Mat>,
    c_w_rows: Vec<(Mat, Loop)>,
}

/// Signal names as a comma-separated list, for the roles in shape errors.
fn state_list(v: &[Signal]) -> String {
    v.iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

impl<'s> Lowerer<'s> {
    /// The signals of a `[...]` list, with their display units; `seen` catches a name declared
    /// twice.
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
                dim: u.dim,
                per_base: 1.0 / u.to_base(self.units),
            });
            out.push(Signal {
                name: s.name.name.clone(),
                display,
            });
        }
        out
    }

    /// A `subsystem` block, its params in a scope of their own; `None` if it has any error.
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

    /// The steps of lowering a `subsystem` block, in the order their errors were always found;
    /// each step that returns `None` ends the subsystem (its error is reported, and what follows
    /// would only repeat it).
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
        let d = self.declared(s, &here, state_owner)?;
        let (given, mats, form) = self.plant_settings(s, &here)?;
        let out_rows = self.output_rows(s, &d);
        let before_outputs = self.errors.len();
        let lists = self.listed_outputs(s, &d, &out_rows, &here);
        let parts = match form {
            PlantForm::Whole => self.whole_plant(s, &d, &mats, &lists, &here)?,
            PlantForm::Partition => self.partition_plant(s, &d, &mats, &here),
        };
        let Outputs {
            y_names,
            c_p,
            z_names,
            c_pz,
            yg_names,
            c_g,
            zg_names,
            c_gz,
        } = self.output_matrices(&d, &lists, &parts.c_w_rows, &mats, &here)?;
        self.check_outputs(s, &d, [&c_p, &c_pz, &c_g, &c_gz], before_outputs, &here);
        let d_pz = self.feedthrough(&d, &mats, c_pz.nrows())?;
        let Parts {
            a_p,
            b_p,
            b_gd,
            a_g,
            b_gp,
            ..
        } = parts;
        let has_outer = d.has_outer;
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
        let Declared {
            decl_inputs: inp,
            inner,
            outer,
            inputs,
            ..
        } = d;
        let actuators = self.actuators(s, inp, &inputs, &here);
        let mut sub = Subsystem {
            name,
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
            design: undesigned(),
            limiters: Vec::new(),
            actuators,
            sensors: Vec::new(),
            given: given.iter().map(|g| g.key.to_string()).collect(),
        };
        sub.sensors = self.sensors(s, &sub, &here);
        self.design_of(s, &mut sub, &here)?;
        self.limiters_of(s, &mut sub, &here);
        Some(sub)
    }

    /// The signals a subsystem's `states` and `inputs` declare, and the checks among them (none
    /// empty, each name once, state names unique across subsystems because scenarios name
    /// states, no input named like a state). A separate step because everything after reads its
    /// result, and nothing after makes sense without it.
    fn declared<'a>(
        &mut self,
        s: &'a ast::Subsystem,
        here: &str,
        state_owner: &mut HashMap<String, String>,
    ) -> Option<Declared<'a>> {
        let name = s.name.name.clone();
        let (st, inp, inp_span) = self.declarations(s, here)?;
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
        Some(Declared {
            st,
            decl_inputs: inp,
            inner_desc: format!("inner states {}", state_list(&inner)),
            outer_desc: format!("outer states {}", state_list(&outer)),
            input_desc: format!("inputs {}", state_list(&inputs)),
            inner,
            outer,
            inputs,
            seen,
            n_p,
            n_g,
            m,
            nw: n_p + n_g,
            has_outer,
        })
    }

    /// The one `states` and the one `inputs` declaration of a subsystem, and the span of the
    /// latter. Separate because without either the subsystem ends here, and a second one is an
    /// error of the declaration, not of the signals it lists.
    fn declarations<'a>(
        &mut self,
        s: &'a ast::Subsystem,
        here: &str,
    ) -> Option<(&'a ast::StatesDecl, &'a [ast::Signal], Span)> {
        use ast::SubItem as I;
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
        Some((st, inp, inp_span))
    }

    /// The plant settings of a subsystem (`A_p = ...`, `A_w = ...`): each key once and known,
    /// each value evaluated, and one plant form, the partition (1.2) or the whole plant. Separate
    /// because it also records which keys were written, which later steps read to avoid
    /// reporting a matrix missing that was given but failed.
    fn plant_settings<'a>(
        &mut self,
        s: &'a ast::Subsystem,
        here: &str,
    ) -> Option<(Vec<Given<'a>>, Mats, PlantForm)> {
        use ast::SubItem as I;
        let settings: Vec<&Setting> = s.items.iter().filter_map(I::setting).collect();
        let before_keys = self.errors.len();
        let given = self.keyed(settings.iter().copied(), PLANT_KEYS, here);
        self.given_keys = given.iter().map(|g| g.key).collect();
        // After a misspelt key, "missing A_p" would only repeat the same mistake.
        self.misspelt_key = self.errors.len() > before_keys;
        let mut mats: Mats = HashMap::new();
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
        Some((given, mats, form))
    }

    /// The whole plant `A_w`, `B_w`, `C_w`, over the states in their written order, cut into the
    /// partition (1.2): inputs may drive only the inner (dynamics) rows, and each row of `C_w`
    /// must measure one loop. Separate from the partition form because the two forms share
    /// nothing but the result.
    fn whole_plant(
        &mut self,
        s: &ast::Subsystem,
        d: &Declared,
        mats: &Mats,
        lists: &Listed,
        here: &str,
    ) -> Option<Parts> {
        let (n_p, n_g, m, nw, has_outer) = (d.n_p, d.n_g, d.m, d.nw, d.has_outer);
        let (inner, outer, inputs, input_desc) = (&d.inner, &d.outer, &d.inputs, &d.input_desc);
        let (a_p, b_p);
        let (mut b_gd, mut a_g, mut b_gp) = (None, None, None);
        let perm = self.state_order(d)?;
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
        let aw = self.take_sized(mats, "A_w", nw, nw, &whole_desc, here, s.name.span);
        let bw = self.take_sized(
            mats,
            "B_w",
            nw,
            m,
            &format!("all states by {input_desc}"),
            here,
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
        let c_w_rows = self.whole_outputs(d, mats, &perm, &whole_desc, lists)?;
        Some(Parts {
            a_p,
            b_p,
            b_gd,
            a_g,
            b_gp,
            c_w_rows,
        })
    }

    /// The permutation from the order the whole plant's states are written in (`states [a, b]
    /// inner [...] outer [...]`) to inner ++ outer. Separate because it is its own check: the
    /// written order must list exactly the declared states.
    fn state_order(&mut self, d: &Declared) -> Option<Vec<usize>> {
        let (st, nw, inner, outer) = (d.st, d.nw, &d.inner, &d.outer);
        let perm: Vec<usize> = match &st.order {
            None => (0..nw).collect(),
            Some(order) => {
                let names: Vec<&str> = inner
                    .iter()
                    .chain(outer.iter())
                    .map(|s| s.name.as_str())
                    .collect();
                let written: Vec<&str> = order.iter().map(|s| s.name.name.as_str()).collect();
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
        Some(perm)
    }

    /// The rows of `C_w`, reordered into inner ++ outer, each with the loop it measures (the
    /// partition (1.2) lets an output see one loop's states only). Separate because the measured
    /// outputs may come from `C_w` or from `measure`, and the two must not both be given.
    fn whole_outputs(
        &mut self,
        d: &Declared,
        mats: &Mats,
        perm: &[usize],
        whole_desc: &str,
        lists: &Listed,
    ) -> Option<Vec<(Mat, Loop)>> {
        let (n_p, nw) = (d.n_p, d.nw);
        let side_of = |row: &Mat| side_of(row, n_p, nw);
        let mut c_w_rows: Vec<(Mat, Loop)> = Vec::new();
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
        Some(c_w_rows)
    }

    /// The partition (1.2) as written: `A_p`, `B_p` and, with outer states, `A_g`, `B_gp`,
    /// `B_gd`, each of its fixed size; without outer states, no outer-loop matrix. Separate from
    /// the whole form because the two forms share nothing but the result.
    fn partition_plant(
        &mut self,
        s: &ast::Subsystem,
        d: &Declared,
        mats: &Mats,
        here: &str,
    ) -> Parts {
        let (n_p, n_g, m, has_outer) = (d.n_p, d.n_g, d.m, d.has_outer);
        let (inner_desc, outer_desc, input_desc) = (&d.inner_desc, &d.outer_desc, &d.input_desc);
        let (a_p, b_p);
        let (mut b_gd, mut a_g, mut b_gp) = (None, None, None);
        a_p = self.take_sized(mats, "A_p", n_p, n_p, inner_desc, here, s.name.span);
        b_p = self.take_sized(
            mats,
            "B_p",
            n_p,
            m,
            &format!("{inner_desc} by {input_desc}"),
            here,
            s.name.span,
        );
        if has_outer {
            a_g = self.take_sized(mats, "A_g", n_g, n_g, outer_desc, here, s.name.span);
            b_gp = self.take_sized(
                mats,
                "B_gp",
                n_g,
                n_p,
                &format!("{outer_desc} by {inner_desc}"),
                here,
                s.name.span,
            );
            b_gd = self.take_sized(
                mats,
                "B_gd",
                n_p,
                n_g,
                &format!("{inner_desc} by {outer_desc}"),
                here,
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
        Parts {
            a_p,
            b_p,
            b_gd,
            a_g,
            b_gp,
            c_w_rows: Vec::new(),
        }
    }

    /// The plant matrix `key` at its size `r`x`c`, or a located error: of its shape, or of its
    /// absence (unless it was written and failed, or a key was misspelt).
    #[allow(clippy::too_many_arguments)]
    fn take_sized(
        &mut self,
        mats: &Mats,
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

/// The design a [`Subsystem`] holds until its `design` block is lowered: `design` reads the
/// subsystem's dimensions, so the subsystem exists before its design does.
fn undesigned() -> Design {
    Design {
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
            anti_windup: AntiWindupChoice::Off,
        },
        outer: None,
        lambda_range: None,
    }
}
