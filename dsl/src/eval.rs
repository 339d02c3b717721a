//! Expression evaluation. Every value is a real matrix (a scalar is 1x1) with a dimension that is
//! known when units were written and unknown otherwise.

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{BinOp, Expr, ExprKind, Span};
use crate::diag::{suggest, SpecError};
use crate::units::{Dim, UnitSystem};

#[derive(Debug, Clone, PartialEq)]
pub struct Val {
    pub m: DMatrix<f64>,
    /// `None`: no unit was written anywhere in the expression; the value is taken as base units.
    pub dim: Option<Dim>,
}

impl Val {
    pub fn scalar(v: f64) -> Val {
        Val {
            m: DMatrix::from_element(1, 1, v),
            dim: None,
        }
    }
    pub fn is_scalar(&self) -> bool {
        self.m.nrows() == 1 && self.m.ncols() == 1
    }
    pub fn shape(&self) -> String {
        shape(&self.m)
    }
}

pub fn shape(m: &DMatrix<f64>) -> String {
    format!("{}x{}", m.nrows(), m.ncols())
}

/// Names visible to an expression: a chain of scopes, innermost last.
#[derive(Debug, Clone, Default)]
pub struct Env {
    scopes: Vec<HashMap<String, Val>>,
}

impl Env {
    pub fn new() -> Self {
        Env {
            scopes: vec![HashMap::new()],
        }
    }
    pub fn push(&mut self) {
        self.scopes.push(HashMap::new());
    }
    pub fn pop(&mut self) {
        if self.scopes.len() > 1 {
            self.scopes.pop();
        }
    }
    /// Binds in the innermost scope; returns false if the name is already bound there.
    pub fn bind(&mut self, name: &str, v: Val) -> bool {
        let top = self.scopes.last_mut().expect("at least one scope");
        if top.contains_key(name) {
            return false;
        }
        top.insert(name.to_string(), v);
        true
    }
    pub fn get(&self, name: &str) -> Option<&Val> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }
    fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.scopes.iter().flat_map(|s| s.keys().cloned()).collect();
        v.push("pi".into());
        v
    }
}

const FUNCTIONS: &[&str] = &[
    "sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "abs", "diag", "eye",
    "zeros", "ones",
];

/// Explains why a name is unbound in a given context ("`theta` is an outer state").
pub type NameHint<'a> = &'a dyn Fn(&str) -> Option<String>;

/// Largest magnitude of any value a spec may define. Squares of entries appear in every norm,
/// Gramian and Riccati solution the synthesis forms; beyond about 1.3e154 they overflow to
/// infinity (and nalgebra's balancing used to loop forever on them). 1e150 leaves a factor 1e8
/// of headroom for the sums and products built on top.
pub const MAX_MAGNITUDE: f64 = 1e150;

pub struct Evaluator<'a> {
    pub env: &'a Env,
    pub units: UnitSystem,
    /// Why a name may be missing here, for a better message (e.g. "states are only names inside
    /// `output`").
    pub unbound_hint: Option<NameHint<'a>>,
}

type R<T> = Result<T, SpecError>;

fn err(span: Span, msg: impl Into<String>) -> SpecError {
    SpecError::new("hac::expr", span, msg)
}

impl Evaluator<'_> {
    pub fn eval(&self, e: &Expr) -> R<Val> {
        let v = self.eval_inner(e)?;
        if let Some(bad) = v.m.iter().find(|x| !x.is_finite()) {
            return Err(err(e.span, format!("expression evaluates to {bad}"))
                .label("not a finite number")
                .help("check for a division by zero or an overflow"));
        }
        if let Some(big) = v.m.iter().find(|x| x.abs() > MAX_MAGNITUDE) {
            return Err(err(
                e.span,
                format!("expression evaluates to {big:e}, beyond the limit of {MAX_MAGNITUDE:e}"),
            )
            .label("too large")
            .help(
                "every value must lie within 1e150 in magnitude, so that its square (which \
                 norms, Riccati and Lyapunov solutions form) is a finite number; rescale the units",
            ));
        }
        Ok(v)
    }

    /// Evaluates iteratively along the left spine (the left operands of `+ - * /` and the
    /// operands of `'`): a 100,000-term sum is that deep and recursion overflowed the stack on
    /// it. Everything else recurses, bounded by the parser's nesting limits. Operands are
    /// evaluated left to right, as before.
    fn eval_inner(&self, e: &Expr) -> R<Val> {
        let mut spine = Vec::new();
        let mut cur = e;
        loop {
            match &cur.kind {
                ExprKind::Binary(op, a, _) if *op != BinOp::Pow => {
                    spine.push(cur);
                    cur = a;
                }
                ExprKind::Transpose(x) => {
                    spine.push(cur);
                    cur = x;
                }
                _ => break,
            }
        }
        let mut v = self.eval_node(cur)?;
        for node in spine.into_iter().rev() {
            v = match &node.kind {
                ExprKind::Binary(op, _, b) => {
                    let y = self.eval_inner(b)?;
                    self.binary(*op, v, y, node.span, b.span)?
                }
                _ => Val {
                    m: v.m.transpose(),
                    dim: v.dim,
                },
            };
        }
        Ok(v)
    }

    fn eval_node(&self, e: &Expr) -> R<Val> {
        match &e.kind {
            ExprKind::Number(v, unit) => Ok(match unit {
                None => Val::scalar(*v),
                Some(u) => Val {
                    m: DMatrix::from_element(1, 1, v * u.to_base(self.units)),
                    dim: Some(u.dim),
                },
            }),
            ExprKind::Name(n) => {
                if n == "pi" && self.env.get("pi").is_none() {
                    return Ok(Val::scalar(std::f64::consts::PI));
                }
                if let Some(v) = self.env.get(n) {
                    return Ok(v.clone());
                }
                let mut e = err(e.span, format!("unknown name `{n}`")).label("not defined");
                e.code = "hac::unknown-name";
                let hint = self.unbound_hint.and_then(|h| h(n));
                if let Some(h) =
                    hint.or_else(|| suggest(n, self.env.names().iter().map(|s| s.as_str())))
                {
                    e = e.help(h);
                } else {
                    e = e.help("define it with `param` (before its first use)");
                }
                Err(e)
            }
            ExprKind::Neg(x) => {
                let v = self.eval_inner(x)?;
                Ok(Val {
                    m: -v.m,
                    dim: v.dim,
                })
            }
            ExprKind::Transpose(x) => {
                let v = self.eval_inner(x)?;
                Ok(Val {
                    m: v.m.transpose(),
                    dim: v.dim,
                })
            }
            ExprKind::Binary(op, a, b) => {
                let x = self.eval_inner(a)?;
                let y = self.eval_inner(b)?;
                self.binary(*op, x, y, e.span, b.span)
            }
            ExprKind::Call(name, args) => self.call(&name.name, name.span, args, e.span),
            ExprKind::Matrix(rows) => self.matrix(rows, e.span),
        }
    }

    fn binary(&self, op: BinOp, x: Val, y: Val, span: Span, sb: Span) -> R<Val> {
        match op {
            BinOp::Add | BinOp::Sub => {
                let dim = match (x.dim, y.dim) {
                    (Some(a), Some(b)) if a != b => {
                        return Err(err(
                            span,
                            format!(
                                "cannot add a quantity of dimension {a} to one of dimension {b}"
                            ),
                        )
                        .label("mismatched units"))
                    }
                    (a, b) => a.or(b),
                };
                let (xm, ym) = broadcast(x.m, y.m);
                if xm.shape() != ym.shape() {
                    return Err(err(
                        span,
                        format!(
                            "cannot {} a {} and a {} matrix",
                            if op == BinOp::Add { "add" } else { "subtract" },
                            shape(&xm),
                            shape(&ym)
                        ),
                    )
                    .label("shapes differ"));
                }
                let m = if op == BinOp::Add { xm + ym } else { xm - ym };
                Ok(Val { m, dim })
            }
            BinOp::Mul => {
                let dim = mul_dim(x.dim, y.dim, false);
                let m = if x.is_scalar() {
                    y.m * x.m[(0, 0)]
                } else if y.is_scalar() {
                    x.m * y.m[(0, 0)]
                } else if x.m.ncols() == y.m.nrows() {
                    x.m * y.m
                } else {
                    return Err(err(
                        span,
                        format!(
                            "cannot multiply a {} matrix by a {} matrix",
                            shape(&x.m),
                            shape(&y.m)
                        ),
                    )
                    .label("inner dimensions differ"));
                };
                Ok(Val { m, dim })
            }
            BinOp::Div => {
                if !y.is_scalar() {
                    return Err(err(sb, "can only divide by a scalar")
                        .label(format!("this is {}", shape(&y.m))));
                }
                let d = y.m[(0, 0)];
                if d == 0.0 {
                    return Err(err(sb, "division by zero").label("this is 0"));
                }
                Ok(Val {
                    m: x.m / d,
                    dim: mul_dim(x.dim, y.dim, true),
                })
            }
            BinOp::Pow => {
                if !x.is_scalar() || !y.is_scalar() {
                    return Err(
                        err(span, "`^` takes a scalar base and exponent").label(format!(
                            "{} ^ {}",
                            shape(&x.m),
                            shape(&y.m)
                        )),
                    );
                }
                if y.dim.is_some_and(|d| d != Dim::NONE) {
                    return Err(err(sb, "an exponent must be dimensionless").label("has a unit"));
                }
                let (b, k) = (x.m[(0, 0)], y.m[(0, 0)]);
                let dim = match x.dim {
                    None => None,
                    Some(d) if d == Dim::NONE => Some(d),
                    Some(d) => {
                        if k.fract() != 0.0 || k.abs() > 16.0 {
                            return Err(err(
                                sb,
                                "a quantity with a unit can only be raised to a small integer power",
                            )
                            .label(format!("{k}")));
                        }
                        Some(d.pow(k as i8))
                    }
                };
                Ok(Val {
                    m: DMatrix::from_element(1, 1, b.powf(k)),
                    dim,
                })
            }
        }
    }

    fn args_plain(&self, name: &str, args: &[crate::ast::Arg]) -> R<Vec<(Val, Span)>> {
        args.iter()
            .map(|a| {
                if let Some(n) = &a.name {
                    return Err(err(n.span, format!("`{name}` takes no named arguments"))
                        .label("remove `name =`"));
                }
                Ok((self.eval_inner(&a.value)?, a.value.span))
            })
            .collect()
    }

    fn call(&self, name: &str, nspan: Span, args: &[crate::ast::Arg], span: Span) -> R<Val> {
        let a = self.args_plain(name, args)?;
        let want = |k: usize| -> R<()> {
            if a.len() == k {
                Ok(())
            } else {
                Err(err(
                    span,
                    format!(
                        "`{name}` takes {k} argument{}, found {}",
                        if k == 1 { "" } else { "s" },
                        a.len()
                    ),
                )
                .label("wrong number of arguments"))
            }
        };
        let scalar_arg = |i: usize| -> R<f64> {
            let (v, s) = &a[i];
            if v.is_scalar() {
                Ok(v.m[(0, 0)])
            } else {
                Err(err(*s, format!("`{name}` needs a scalar here"))
                    .label(format!("this is {}", v.shape())))
            }
        };
        let size_arg = |i: usize| -> R<usize> {
            let v = scalar_arg(i)?;
            if v >= 0.0 && v.fract() == 0.0 && v <= 1000.0 {
                Ok(v as usize)
            } else {
                Err(err(
                    a[i].1,
                    format!("`{name}` needs a whole number from 0 to 1000"),
                )
                .label(format!("this is {v}")))
            }
        };
        let elementwise = |f: fn(f64) -> f64, keeps_dim: bool| -> R<Val> {
            want(1)?;
            let v = &a[0].0;
            Ok(Val {
                m: v.m.map(f),
                dim: if keeps_dim { v.dim } else { None },
            })
        };
        match name {
            "sin" => elementwise(f64::sin, false),
            "cos" => elementwise(f64::cos, false),
            "tan" => elementwise(f64::tan, false),
            "asin" => elementwise(f64::asin, false),
            "acos" => elementwise(f64::acos, false),
            "atan" => elementwise(f64::atan, false),
            "exp" => elementwise(f64::exp, false),
            "log" => elementwise(f64::ln, false),
            "abs" => elementwise(f64::abs, true),
            "sqrt" => {
                want(1)?;
                let v = &a[0].0;
                if let Some(x) = v.m.iter().find(|x| **x < 0.0) {
                    return Err(
                        err(a[0].1, format!("square root of a negative number ({x})"))
                            .label("negative"),
                    );
                }
                let dim = match v.dim {
                    Some(d) if d.length % 2 == 0 && d.mass % 2 == 0 && d.time % 2 == 0 => {
                        Some(Dim {
                            length: d.length / 2,
                            mass: d.mass / 2,
                            time: d.time / 2,
                        })
                    }
                    _ => None,
                };
                Ok(Val {
                    m: v.m.map(f64::sqrt),
                    dim,
                })
            }
            "eye" => {
                want(1)?;
                let n = size_arg(0)?;
                Ok(Val {
                    m: DMatrix::identity(n, n),
                    dim: None,
                })
            }
            "zeros" | "ones" => {
                want(2)?;
                let (r, c) = (size_arg(0)?, size_arg(1)?);
                let v = if name == "ones" { 1.0 } else { 0.0 };
                Ok(Val {
                    m: DMatrix::from_element(r, c, v),
                    dim: None,
                })
            }
            "diag" => {
                // diag(a, b, c) or diag([a, b, c]) / diag([a; b; c]).
                let mut entries = Vec::new();
                for (v, s) in &a {
                    if a.len() == 1 && (v.m.nrows() == 1 || v.m.ncols() == 1) {
                        entries.extend(v.m.iter().copied());
                    } else if v.is_scalar() {
                        entries.push(v.m[(0, 0)]);
                    } else {
                        return Err(err(*s, "`diag` takes scalars or one vector")
                            .label(format!("this is {}", v.shape())));
                    }
                }
                Ok(Val {
                    m: DMatrix::from_diagonal(&nalgebra::DVector::from_vec(entries)),
                    dim: a.first().and_then(|x| x.0.dim),
                })
            }
            _ => {
                let mut e =
                    err(nspan, format!("unknown function `{name}`")).label("not a function");
                let h = suggest(name, FUNCTIONS.iter().copied())
                    .unwrap_or_else(|| format!("functions are: {}", FUNCTIONS.join(", ")));
                e = e.help(h);
                Err(e)
            }
        }
    }

    fn matrix(&self, rows: &[Vec<Expr>], span: Span) -> R<Val> {
        if rows.is_empty() {
            return Ok(Val {
                m: DMatrix::zeros(0, 0),
                dim: None,
            });
        }
        let mut dim: Option<Dim> = None;
        let mut first = true;
        let mut row_blocks: Vec<DMatrix<f64>> = Vec::new();
        let mut ncols_first: Option<(usize, Span)> = None;
        for row in rows {
            let mut blocks = Vec::new();
            for e in row {
                let v = self.eval_inner(e)?;
                // Entries of a physical matrix legitimately differ in dimension (a state matrix
                // mixes 1/s and 1/s^2); the matrix has a dimension only when all entries agree.
                dim = match (first, dim, v.dim) {
                    (true, _, d) => d,
                    (false, Some(a), Some(b)) if a == b => Some(a),
                    _ => None,
                };
                first = false;
                blocks.push((v.m, e.span));
            }
            // Horizontal concatenation: every block in a row has the same number of rows.
            let h = blocks[0].0.nrows();
            if let Some((m, s)) = blocks.iter().find(|(m, _)| m.nrows() != h) {
                return Err(err(
                    *s,
                    "blocks in one matrix row must have the same number of rows",
                )
                .label(format!("{} rows, where the first block has {h}", m.nrows())));
            }
            let w: usize = blocks.iter().map(|(m, _)| m.ncols()).sum();
            let mut rm = DMatrix::zeros(h, w);
            let mut c = 0;
            for (m, _) in &blocks {
                rm.view_mut((0, c), (h, m.ncols())).copy_from(m);
                c += m.ncols();
            }
            let row_span = row
                .first()
                .map(|f| f.span.join(row.last().map_or(f.span, |l| l.span)))
                .unwrap_or(span);
            match ncols_first {
                None => ncols_first = Some((w, row_span)),
                Some((w0, _)) if w0 != w => {
                    return Err(err(row_span, "matrix rows have different lengths")
                        .label(format!("{w} columns, where the first row has {w0}")))
                }
                _ => {}
            }
            row_blocks.push(rm);
        }
        let w = row_blocks[0].ncols();
        let h: usize = row_blocks.iter().map(|m| m.nrows()).sum();
        let mut out = DMatrix::zeros(h, w);
        let mut r = 0;
        for m in &row_blocks {
            out.view_mut((r, 0), (m.nrows(), w)).copy_from(m);
            r += m.nrows();
        }
        Ok(Val { m: out, dim })
    }
}

fn mul_dim(a: Option<Dim>, b: Option<Dim>, divide: bool) -> Option<Dim> {
    let b = b.map(|d| if divide { d.inv() } else { d });
    match (a, b) {
        (None, None) => None,
        (x, y) => Some(x.unwrap_or(Dim::NONE).times(y.unwrap_or(Dim::NONE))),
    }
}

/// Scalar + matrix adds the scalar to every entry.
fn broadcast(x: DMatrix<f64>, y: DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let xs = x.nrows() == 1 && x.ncols() == 1;
    let ys = y.nrows() == 1 && y.ncols() == 1;
    match (xs, ys) {
        (true, false) => (DMatrix::from_element(y.nrows(), y.ncols(), x[(0, 0)]), y),
        (false, true) => {
            let (r, c) = (x.nrows(), x.ncols());
            (x, DMatrix::from_element(r, c, y[(0, 0)]))
        }
        _ => (x, y),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ast::TopItem;
    use crate::parse::parse;

    fn eval(src: &str) -> Result<Val, SpecError> {
        let f = parse(&format!("param x = {src}")).unwrap();
        let TopItem::Param(p) = &f.items[0] else {
            unreachable!()
        };
        let env = Env::new();
        Evaluator {
            env: &env,
            units: UnitSystem::Si,
            unbound_hint: None,
        }
        .eval(&p.value)
    }

    #[test]
    fn arithmetic_and_functions() {
        assert_eq!(eval("1 + 2*3 - 4/2").unwrap().m[(0, 0)], 5.0);
        assert_eq!(eval("-2^2").unwrap().m[(0, 0)], -4.0);
        assert_eq!(eval("2^3^2").unwrap().m[(0, 0)], 512.0);
        assert!(
            (eval("sin(pi/2) + sqrt(16) + exp(0) + abs(-1)").unwrap().m[(0, 0)] - 7.0).abs()
                < 1e-15
        );
        assert!((eval("1.5e-3").unwrap().m[(0, 0)] - 1.5e-3).abs() < 1e-18);
    }

    #[test]
    fn matrices_blocks_and_builders() {
        let v = eval("[eye(2), zeros(2, 1); 1, 2, 3]").unwrap();
        assert_eq!(v.m.shape(), (3, 3));
        assert_eq!(v.m[(2, 2)], 3.0);
        assert_eq!(eval("diag(1, 2, 3)").unwrap().m[(1, 1)], 2.0);
        assert_eq!(eval("diag([1, 2])").unwrap().m.shape(), (2, 2));
        assert_eq!(eval("[1; 2]'").unwrap().m.shape(), (1, 2));
        assert_eq!(eval("[1, 2; 3, 4] * [1; 1]").unwrap().m[(1, 0)], 7.0);
    }

    #[test]
    fn units_convert_and_are_checked() {
        assert!((eval("1000 ft").unwrap().m[(0, 0)] - 304.8).abs() < 1e-9);
        assert!(eval("1 ft + 1 s").is_err());
        assert!(eval("1 m + 2").is_ok());
    }

    #[test]
    fn shape_errors_are_reported() {
        assert!(eval("[1, 2; 3]")
            .unwrap_err()
            .message
            .contains("different lengths"));
        assert!(eval("[1, 2] * [3, 4]")
            .unwrap_err()
            .message
            .contains("multiply"));
        assert!(eval("1/0")
            .unwrap_err()
            .message
            .contains("division by zero"));
        assert!(eval("foo(1)")
            .unwrap_err()
            .message
            .contains("unknown function"));
        assert!(eval("y").unwrap_err().message.contains("unknown name"));
    }
}
