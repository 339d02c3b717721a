//! Syntax tree of a spec, as written: nothing is resolved or evaluated here, but every node keeps
//! the byte span it came from so that lowering can point at it.

use crate::units::Unit;

/// Byte range into the spec source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    pub fn join(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

impl From<pest::Span<'_>> for Span {
    fn from(s: pest::Span<'_>) -> Self {
        Span::new(s.start(), s.end())
    }
}

impl From<Span> for miette::SourceSpan {
    fn from(s: Span) -> Self {
        (s.start, s.end.saturating_sub(s.start)).into()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

impl Expr {
    /// A childless placeholder, what a node is left holding when its children are taken.
    fn leaf() -> Expr {
        Expr {
            kind: ExprKind::Number(0.0, None),
            span: Span::default(),
        }
    }

    /// Takes the kind out, leaving a childless placeholder (a type with `Drop` cannot be
    /// destructured by move).
    pub fn take_kind(&mut self) -> ExprKind {
        std::mem::replace(&mut self.kind, ExprKind::Number(0.0, None))
    }
}

/// Dropping a tree iteratively: a 100,000-term sum is a left spine 100,000 nodes deep, and the
/// derived recursive drop overflowed the stack on it (issue 14). Children are moved onto a heap
/// stack before each node is freed, so every node is dropped childless.
impl Drop for Expr {
    fn drop(&mut self) {
        fn take(k: &mut ExprKind, stack: &mut Vec<Expr>) {
            match k {
                ExprKind::Neg(x) | ExprKind::Transpose(x) => {
                    stack.push(std::mem::replace(&mut **x, Expr::leaf()))
                }
                ExprKind::Binary(_, a, b) => {
                    stack.push(std::mem::replace(&mut **a, Expr::leaf()));
                    stack.push(std::mem::replace(&mut **b, Expr::leaf()));
                }
                ExprKind::Call(_, args) => stack.extend(args.drain(..).map(|a| a.value)),
                ExprKind::Matrix(rows) => {
                    for r in rows.drain(..) {
                        stack.extend(r);
                    }
                }
                ExprKind::Number(..) | ExprKind::Name(_) => {}
            }
        }
        if matches!(self.kind, ExprKind::Number(..) | ExprKind::Name(_)) {
            return;
        }
        let mut stack = Vec::new();
        take(&mut self.kind, &mut stack);
        while let Some(mut e) = stack.pop() {
            take(&mut e.kind, &mut stack);
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    /// A literal, with the unit written after it (already resolved to a factor and a dimension).
    Number(f64, Option<Unit>),
    Name(String),
    Neg(Box<Expr>),
    Transpose(Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Call(Ident, Vec<Arg>),
    /// Rows of entries; an entry may itself be a matrix (block concatenation).
    Matrix(Vec<Vec<Expr>>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Arg {
    pub name: Option<Ident>,
    pub value: Expr,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Auto(Span),
    /// A quoted string (its contents, and where it is written with its quotes).
    Text(String, Span),
    Expr(Expr),
}

impl Value {
    pub fn span(&self) -> Span {
        match self {
            Value::Auto(s) | Value::Text(_, s) => *s,
            Value::Expr(e) => e.span,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    pub key: Ident,
    pub value: Value,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub name: Ident,
    pub settings: Vec<Setting>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// `const` values are intermediate and left out of summaries; `param` values are shown.
    pub is_const: bool,
    pub name: Ident,
    pub value: Expr,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub name: Ident,
    pub display_unit: Option<(Unit, Span)>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Inner,
    Outer,
}

#[derive(Debug, Clone, PartialEq)]
pub struct OutputDecl {
    pub side: Option<Side>,
    pub name: Ident,
    pub value: Expr,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StatesDecl {
    /// `states [a, b, c] inner [..] outer [..]`: the order of the whole-plant matrices.
    pub order: Option<Vec<Signal>>,
    pub inner: Vec<Signal>,
    pub outer: Option<Vec<Signal>>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    pub state: Ident,
    pub inside: Expr,
    pub outside: Expr,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LimiterBlock {
    /// Optional when a subsystem has one limiter; scenarios select a limiter by this name.
    pub name: Option<Ident>,
    pub settings: Vec<Setting>,
    pub limits: Vec<Limit>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DesignBlock {
    pub settings: Vec<Setting>,
    pub blocks: Vec<Block>,
    pub span: Span,
}

/// `actuator INPUT { ... }`: the limits and dynamics of one input.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorBlock {
    pub input: Ident,
    pub settings: Vec<Setting>,
    pub span: Span,
}

/// `sensor OUTPUT { ... }`: the range a measured or regulated output must lie in.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorBlock {
    pub output: Ident,
    pub settings: Vec<Setting>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum SubItem {
    Param(Param),
    States(StatesDecl),
    Inputs(Vec<Signal>, Span),
    Output(OutputDecl),
    Measure(Vec<Ident>, Span),
    Regulate(Vec<Ident>, Span),
    Design(DesignBlock),
    Limiter(LimiterBlock),
    Actuator(ActuatorBlock),
    Sensor(SensorBlock),
    Setting(Setting),
}

impl SubItem {
    pub fn setting(&self) -> Option<&Setting> {
        match self {
            SubItem::Setting(s) => Some(s),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Subsystem {
    pub name: Ident,
    pub items: Vec<SubItem>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Uncertainty {
        subsystem: Option<Ident>,
        settings: Vec<Setting>,
        span: Span,
    },
    Switch {
        what: SwitchKind,
        on: bool,
        subsystem: Option<Ident>,
        span: Span,
    },
}

impl Action {
    /// Where the action is written.
    pub fn span(&self) -> Span {
        match self {
            Action::Uncertainty { span, .. } | Action::Switch { span, .. } => *span,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SwitchKind {
    Adaptation,
    Limiter,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ScenItem {
    Param(Param),
    Command {
        target: Ident,
        value: Expr,
        span: Span,
    },
    Event {
        time: Expr,
        actions: Vec<Action>,
        span: Span,
    },
    ExpectDiverges {
        before: Option<Expr>,
        span: Span,
    },
    ExpectCompletes(Span),
    Bound {
        state: Ident,
        value: Expr,
        span: Span,
    },
    Initial {
        state: Ident,
        value: Expr,
        span: Span,
    },
    Setting(Setting),
    /// `compare = [a, b]`: the names, each with its place.
    Compare {
        names: Vec<Ident>,
        span: Span,
    },
}

impl ScenItem {
    pub fn setting(&self) -> Option<&Setting> {
        match self {
            ScenItem::Setting(s) => Some(s),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: Ident,
    pub description: Option<String>,
    pub items: Vec<ScenItem>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum VehicleItem {
    Param(Param),
    Block(Block),
    Setting(Setting),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub name: Ident,
    pub items: Vec<VehicleItem>,
    pub span: Span,
}

/// `campaign NAME "about" { ... }`.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    pub name: Ident,
    pub about: Option<String>,
    pub items: Vec<CampaignItem>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum CampaignItem {
    Setting(Setting),
    /// `vary PATH[INDEX] = DISTRIBUTION`.
    Vary {
        path: Vec<Ident>,
        /// The 1-based indices written (`[2]`, `[1, 2]`), each with where it is.
        index: Vec<(f64, Span)>,
        path_span: Span,
        dist: Expr,
        span: Span,
    },
    /// `fail METRIC OUTPUT > LIMIT`.
    Fail {
        metric: Ident,
        signal: Ident,
        limit: Expr,
        span: Span,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub enum TopItem {
    Title(String, Span),
    Units(Ident),
    Param(Param),
    Subsystem(Subsystem),
    Scenario(Scenario),
    Vehicle(Vehicle),
    Campaign(Campaign),
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct File {
    pub items: Vec<TopItem>,
}
