//! Text to syntax tree with `pest`. Syntax errors come back as [`SpecError`]s that say, in the
//! spec's own words, what was expected where.

use std::sync::LazyLock;

use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser as _;

use crate::ast::*;
use crate::diag::SpecError;
use crate::units::{self, Unit};

#[derive(pest_derive::Parser)]
#[grammar = "grammar.pest"]
struct Grammar;

static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
        .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
        .op(Op::prefix(Rule::neg) | Op::prefix(Rule::pos))
        .op(Op::infix(Rule::pow, Assoc::Right))
        .op(Op::postfix(Rule::transpose))
});

/// Parses a whole spec. On a syntax error, returns that one error (pest stops at the first);
/// problems inside well-formed syntax (a literal too large for f64) are all collected.
pub fn parse(src: &str) -> Result<File, Vec<SpecError>> {
    // pest and the Pratt parser recurse once per bracket and per chained sign or power: bound
    // both before they run, so a hostile input is a located error instead of a stack overflow.
    check_size(src).map_err(|e| vec![e])?;
    check_nesting(src).map_err(|e| vec![e])?;
    // Record the literal tokens (`]`, `=`, ...) pest tried at the failure point, so a syntax error
    // can say "expected `]`" rather than only naming grammar rules.
    pest::set_error_detail(true);
    let mut pairs = Grammar::parse(Rule::file, src).map_err(|e| vec![syntax_error(src, e)])?;
    let mut b = Builder { errors: Vec::new() };
    let file = pairs.next().map(|p| b.file(p)).unwrap_or_default();
    if b.errors.is_empty() {
        Ok(file)
    } else {
        Err(b.errors)
    }
}

/// Deepest nesting of `(` and `[` (function calls included) a spec may use. The shipped specs
/// need 4; pest, the Pratt parser and the evaluator each recurse once per level, and inside
/// rustc (`controller!`, unoptimised) 2,000 levels overflowed the stack.
pub const MAX_NESTING: usize = 64;

/// Longest run of unary signs and right-associative powers (`- - x`, `2^2^2`) in one
/// expression, for the same reason: each one is a level of recursion.
pub const MAX_CHAIN: usize = 64;

/// Largest spec accepted, in bytes. Parsing, the syntax tree and evaluation hold some 30 times
/// the text (a 7.7 MB matrix literal: 3 s and 230 MB; 44 MB took about a minute and 2.8 GB);
/// the shipped specs are under 50 KB.
pub const MAX_SOURCE_BYTES: usize = 4 << 20;

/// Refuses a spec longer than [`MAX_SOURCE_BYTES`], pointing at the first byte beyond.
fn check_size(src: &str) -> Result<(), SpecError> {
    if src.len() <= MAX_SOURCE_BYTES {
        return Ok(());
    }
    let mut at = MAX_SOURCE_BYTES;
    while !src.is_char_boundary(at) {
        at -= 1;
    }
    let end = src[at..].chars().next().map_or(at, |c| at + c.len_utf8());
    Err(SpecError::new(
        "hac::size",
        Span::new(at, end),
        format!(
            "the spec is {} bytes, more than the limit of {MAX_SOURCE_BYTES} (4 MiB)",
            src.len()
        ),
    )
    .label("beyond the limit")
    .help("read large data from a smaller spec, or generate the matrices with builders"))
}

/// The characters of `src` outside comments (`#` to the end of the line) and strings (`"` to the
/// next `"` or the end of the line), with their byte offsets: what the bracket scans look at.
fn code_chars(src: &str) -> impl Iterator<Item = (usize, char)> + '_ {
    let mut it = src.char_indices();
    std::iter::from_fn(move || loop {
        let (i, ch) = it.next()?;
        match ch {
            '#' => {
                for (_, c) in it.by_ref() {
                    if c == '\n' {
                        break;
                    }
                }
            }
            '"' => {
                for (_, c) in it.by_ref() {
                    if c == '"' || c == '\n' {
                        break;
                    }
                }
            }
            _ => return Some((i, ch)),
        }
    })
}

/// Refuses bracket nesting deeper than [`MAX_NESTING`], pointing at the first bracket too deep.
/// Comments and strings are skipped; unbalanced brackets are left to the grammar's messages.
fn check_nesting(src: &str) -> Result<(), SpecError> {
    let mut depth = 0usize;
    for (i, ch) in code_chars(src) {
        match ch {
            '(' | '[' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(SpecError::new(
                        "hac::nesting",
                        Span::new(i, i + 1),
                        format!("brackets nested deeper than {MAX_NESTING} levels"),
                    )
                    .label("too deep")
                    .help("name intermediate values with `const` instead"));
                }
            }
            ')' | ']' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

fn rule_name(r: &Rule) -> String {
    let s = match r {
        Rule::EOI => "end of file",
        Rule::ident | Rule::decl_name => "a name",
        Rule::expr | Rule::primary => "an expression",
        Rule::quantity | Rule::number => "a number",
        Rule::matrix => "a matrix `[...]`",
        Rule::string => "a string",
        Rule::value => "a value or `auto`",
        Rule::signal_list => "a list of names `[a, b]`",
        Rule::signal => "a name",
        Rule::unit | Rule::unit_name | Rule::unit_atom => "a unit",
        Rule::setting => "a setting `name = value`",
        Rule::top_item => {
            "`title`, `units`, `param`, `const`, `subsystem`, `scenario` or `vehicle`"
        }
        Rule::param_decl | Rule::param_kw => "`param` or `const`",
        Rule::subsystem => "`subsystem`",
        Rule::scenario => "`scenario`",
        Rule::vehicle => "`vehicle`",
        Rule::campaign => "`campaign`",
        Rule::vary | Rule::vary_path | Rule::vary_index => "`vary`",
        Rule::fail_rule => "`fail`",
        Rule::campaign_of => "`scenario = NAME`",
        Rule::title => "`title`",
        Rule::units_decl => "`units`",
        Rule::design => "`design`",
        Rule::limiter => "`limiter`",
        Rule::limit => "`limit`",
        Rule::actuator => "`actuator`",
        Rule::block | Rule::block_name => "a block `name { ... }`",
        Rule::states_decl => "`states`",
        Rule::inputs_decl => "`inputs`",
        Rule::output_decl => "`output`",
        Rule::measure_decl => "`measure`",
        Rule::regulate_decl => "`regulate`",
        Rule::inner_list => "`inner [...]`",
        Rule::outer_list => "`outer [...]`",
        Rule::side => "`inner` or `outer`",
        Rule::command => "`command`",
        Rule::event => "`at`",
        Rule::expect => "`expect`",
        Rule::diverges => "`diverges`",
        Rule::bound => "`bound`",
        Rule::initial => "`initial`",
        Rule::compare => "`compare`",
        Rule::uncertainty => "`uncertainty`",
        Rule::switch | Rule::switch_kw => "`adaptation` or `limiter`",
        Rule::on_off => "`on` or `off`",
        Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow => "an operator",
        Rule::neg | Rule::pos => "a sign",
        Rule::transpose => "`'`",
        Rule::call => "a function call",
        Rule::arg | Rule::named_arg => "an argument",
        Rule::row => "a matrix row",
        Rule::ident_list => "a name",
        Rule::unit_op => "`*` or `/`",
        Rule::unit_pow => "an integer power",
        other => {
            let dbg = format!("{other:?}");
            return match dbg.strip_prefix("k_") {
                Some(kw) => format!("`{kw}`"),
                None => dbg,
            };
        }
    };
    s.to_string()
}

fn syntax_error(src: &str, e: pest::error::Error<Rule>) -> SpecError {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    // Point at the whole offending token rather than one character, when there is one; at
    // least the character at `pos` (whole: it may be several bytes, e.g. a no-break space).
    let first = src[pos..].chars().next().map_or(0, char::len_utf8);
    let end = src[pos..]
        .char_indices()
        .find(|(_, c)| c.is_whitespace())
        .map_or(src.len(), |(i, _)| pos + i)
        .max(pos + first);
    let found = if pos >= src.len() {
        "end of file".to_string()
    } else {
        format!("`{}`", &src[pos..end])
    };
    let (message, label) = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut names: Vec<String> = positives.iter().map(rule_name).collect();
            if let Some(att) = e.parse_attempts() {
                for t in att.expected_tokens() {
                    // `ParsingToken` is not exported; its Display is the literal token.
                    let token = t.to_string();
                    if !token.trim().is_empty()
                        && token != "#"
                        && token.chars().all(|c| !c.is_alphanumeric())
                    {
                        names.push(format!("`{token}`"));
                    }
                }
            }
            // Spell the operators once, and leave out tokens that only add noise (`_` starts a
            // name, `'` and `(` can follow almost anything).
            let ops = ["`*`", "`+`", "`-`", "`/`", "`^`"];
            if names.iter().any(|n| ops.contains(&n.as_str())) {
                names.push("an operator".into());
            }
            names.retain(|n| {
                !ops.contains(&n.as_str()) && !["`_`", "`'`", "`(`"].contains(&n.as_str())
            });
            names.sort();
            names.dedup();
            let expected = match names.len() {
                0 => "something else".to_string(),
                1 => names[0].clone(),
                _ => {
                    let last = names.pop().unwrap_or_default();
                    format!("{} or {}", names.join(", "), last)
                }
            };
            (
                format!("syntax error: expected {expected}, found {found}"),
                format!("expected {expected}"),
            )
        }
        ErrorVariant::CustomError { message } => (message.clone(), String::new()),
    };
    let word = &src[pos..end.min(src.len())];
    let reserved = [
        "title",
        "units",
        "param",
        "const",
        "subsystem",
        "states",
        "inner",
        "outer",
        "inputs",
        "output",
        "measure",
        "regulate",
        "design",
        "limiter",
        "limit",
        "inside",
        "outside",
        "scenario",
        "command",
        "at",
        "uncertainty",
        "adaptation",
        "for",
        "expect",
        "bound",
        "initial",
        "vehicle",
        "auto",
        "actuator",
    ];
    let expects_name = message.contains("a name");
    let mut err = SpecError::new("hac::syntax", Span::new(pos, end), message).label(label);
    if expects_name && reserved.contains(&word) {
        return err.help(format!("`{word}` is a reserved word; choose another name"));
    }
    if let Some((open, close)) = unclosed_before(src, pos) {
        if err.message.contains(&format!("`{close}`")) {
            let (l, c) = crate::diag::line_col(src, open);
            return err.help(format!(
                "the `{}` at line {l}, column {c} is not closed",
                &src[open..open + 1]
            ));
        }
    }
    let top_level = ["subsystem", "scenario", "vehicle", "title", "units"];
    if src[pos..].starts_with('}')
        || pos >= src.len()
        || top_level.iter().any(|k| src[pos..end].starts_with(k))
    {
        err = err.help("check that every `{` and `[` above is closed exactly once");
    }
    err
}

/// The innermost bracket still open at `pos` (byte offset, expected closer), skipping comments
/// and strings.
fn unclosed_before(src: &str, pos: usize) -> Option<(usize, char)> {
    let mut stack: Vec<(usize, char)> = Vec::new();
    for (i, ch) in code_chars(&src[..pos.min(src.len())]) {
        match ch {
            '[' => stack.push((i, ']')),
            '(' => stack.push((i, ')')),
            '{' => stack.push((i, '}')),
            ']' | ')' | '}' => {
                stack.pop();
            }
            _ => {}
        }
    }
    stack.pop()
}

struct Builder {
    errors: Vec<SpecError>,
}

fn ident(p: Pair<Rule>) -> Ident {
    Ident {
        name: p.as_str().to_string(),
        span: p.as_span().into(),
    }
}

impl Builder {
    fn file(&mut self, p: Pair<Rule>) -> File {
        let mut items = Vec::new();
        for it in p.into_inner() {
            let item = match it.as_rule() {
                Rule::title => {
                    let span = it.as_span().into();
                    let s = it.into_inner().nth(1).map(string_of).unwrap_or_default();
                    TopItem::Title(s, span)
                }
                Rule::units_decl => TopItem::Units(ident(last(it))),
                Rule::param_decl => TopItem::Param(self.param(it)),
                Rule::subsystem => TopItem::Subsystem(self.subsystem(it)),
                Rule::scenario => TopItem::Scenario(self.scenario(it)),
                Rule::vehicle => TopItem::Vehicle(self.vehicle(it)),
                Rule::campaign => TopItem::Campaign(self.campaign(it)),
                _ => continue,
            };
            items.push(item);
        }
        File { items }
    }

    fn param(&mut self, p: Pair<Rule>) -> Param {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        let kw = it
            .next()
            .map(|k| k.as_str().to_string())
            .unwrap_or_default();
        let name = ident(it.next().expect("grammar: param name"));
        let value = self.expr(it.next().expect("grammar: param value"));
        Param {
            is_const: kw == "const",
            name,
            value,
            span,
        }
    }

    fn subsystem(&mut self, p: Pair<Rule>) -> Subsystem {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        it.next(); // keyword
        let name = ident(it.next().expect("grammar: subsystem name"));
        let mut items = Vec::new();
        for s in it {
            let sp: Span = s.as_span().into();
            let item = match s.as_rule() {
                Rule::param_decl => SubItem::Param(self.param(s)),
                Rule::states_decl => SubItem::States(self.states(s)),
                Rule::inputs_decl => SubItem::Inputs(self.signals(last(s)), sp),
                Rule::output_decl => SubItem::Output(self.output(s)),
                Rule::measure_decl => SubItem::Measure(ident_list(last(s)), sp),
                Rule::regulate_decl => SubItem::Regulate(ident_list(last(s)), sp),
                Rule::design => SubItem::Design(self.design(s)),
                Rule::limiter => SubItem::Limiter(self.limiter(s)),
                Rule::actuator => SubItem::Actuator(self.actuator(s)),
                Rule::sensor => SubItem::Sensor(self.sensor(s)),
                Rule::setting => SubItem::Setting(self.setting(s)),
                _ => continue,
            };
            items.push(item);
        }
        Subsystem { name, items, span }
    }

    fn states(&mut self, p: Pair<Rule>) -> StatesDecl {
        let span = p.as_span().into();
        let mut d = StatesDecl {
            order: None,
            inner: Vec::new(),
            outer: None,
            span,
        };
        for s in p.into_inner() {
            match s.as_rule() {
                Rule::signal_list => d.order = Some(self.signals(s)),
                Rule::inner_list => d.inner = self.signals(last(s)),
                Rule::outer_list => d.outer = Some(self.signals(last(s))),
                _ => {}
            }
        }
        d
    }

    fn signals(&mut self, p: Pair<Rule>) -> Vec<Signal> {
        p.into_inner()
            .map(|s| {
                let mut it = s.into_inner();
                let name = ident(it.next().expect("grammar: signal name"));
                let display_unit = it.next().map(|u| {
                    let span: Span = u.as_span().into();
                    (self.unit(u), span)
                });
                Signal { name, display_unit }
            })
            .collect()
    }

    fn output(&mut self, p: Pair<Rule>) -> OutputDecl {
        let span = p.as_span().into();
        let mut side = None;
        let mut name = None;
        let mut value = None;
        for s in p.into_inner() {
            match s.as_rule() {
                Rule::side => {
                    side = Some(if s.as_str() == "inner" {
                        Side::Inner
                    } else {
                        Side::Outer
                    })
                }
                Rule::ident => name = Some(ident(s)),
                Rule::expr => value = Some(self.expr(s)),
                _ => {}
            }
        }
        OutputDecl {
            side,
            name: name.expect("grammar: output name"),
            value: value.expect("grammar: output value"),
            span,
        }
    }

    fn design(&mut self, p: Pair<Rule>) -> DesignBlock {
        let span = p.as_span().into();
        let mut d = DesignBlock {
            settings: Vec::new(),
            blocks: Vec::new(),
            span,
        };
        for s in p.into_inner() {
            match s.as_rule() {
                Rule::setting => d.settings.push(self.setting(s)),
                Rule::block => d.blocks.push(self.block(s)),
                _ => {}
            }
        }
        d
    }

    fn limiter(&mut self, p: Pair<Rule>) -> LimiterBlock {
        let span = p.as_span().into();
        let mut d = LimiterBlock {
            name: None,
            settings: Vec::new(),
            limits: Vec::new(),
            span,
        };
        for s in p.into_inner() {
            match s.as_rule() {
                Rule::decl_name => d.name = Some(ident(s)),
                Rule::setting => d.settings.push(self.setting(s)),
                Rule::limit => {
                    let span = s.as_span().into();
                    let mut state = None;
                    let mut exprs = Vec::new();
                    for x in s.into_inner() {
                        match x.as_rule() {
                            Rule::ident => state = Some(ident(x)),
                            Rule::expr => exprs.push(self.expr(x)),
                            _ => {}
                        }
                    }
                    let mut exprs = exprs.into_iter();
                    d.limits.push(Limit {
                        state: state.expect("grammar: limit state"),
                        inside: exprs.next().expect("grammar: inside"),
                        outside: exprs.next().expect("grammar: outside"),
                        span,
                    });
                }
                _ => {}
            }
        }
        d
    }

    fn actuator(&mut self, p: Pair<Rule>) -> ActuatorBlock {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        it.next(); // keyword
        let input = ident(it.next().expect("grammar: actuator input"));
        let settings = it.map(|s| self.setting(s)).collect();
        ActuatorBlock {
            input,
            settings,
            span,
        }
    }

    fn sensor(&mut self, p: Pair<Rule>) -> SensorBlock {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        it.next(); // keyword
        let output = ident(it.next().expect("grammar: sensor output"));
        let settings = it.map(|s| self.setting(s)).collect();
        SensorBlock {
            output,
            settings,
            span,
        }
    }

    fn block(&mut self, p: Pair<Rule>) -> Block {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        let name = ident(it.next().expect("grammar: block name"));
        let settings = it.map(|s| self.setting(s)).collect();
        Block {
            name,
            settings,
            span,
        }
    }

    fn setting(&mut self, p: Pair<Rule>) -> Setting {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        // `ident` in a setting, or `adaptation`/`limiter` in a switch setting.
        let key = ident(it.next().expect("grammar: setting key"));
        let v = it.next().expect("grammar: setting value");
        let inner = v.into_inner().next().expect("grammar: value");
        let value = match inner.as_rule() {
            Rule::k_auto => Value::Auto(inner.as_span().into()),
            Rule::string => Value::Text(string_of(inner.clone()), inner.as_span().into()),
            _ => Value::Expr(self.expr(inner)),
        };
        Setting { key, value, span }
    }

    fn scenario(&mut self, p: Pair<Rule>) -> Scenario {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        it.next(); // keyword
        let name = ident(it.next().expect("grammar: scenario name"));
        let mut description = None;
        let mut items = Vec::new();
        for s in it {
            let sp: Span = s.as_span().into();
            let item = match s.as_rule() {
                Rule::string => {
                    description = Some(string_of(s));
                    continue;
                }
                Rule::param_decl => ScenItem::Param(self.param(s)),
                Rule::command => {
                    let mut x = s.into_inner().skip(1);
                    let target = ident(x.next().expect("grammar: command target"));
                    let value = self.expr(x.next().expect("grammar: command value"));
                    ScenItem::Command {
                        target,
                        value,
                        span: sp,
                    }
                }
                Rule::event => {
                    let mut x = s.into_inner().skip(1);
                    let time = self.expr(x.next().expect("grammar: event time"));
                    let actions = x.map(|a| self.action(a)).collect();
                    ScenItem::Event {
                        time,
                        actions,
                        span: sp,
                    }
                }
                Rule::expect => {
                    let what = last(s);
                    if what.as_rule() == Rule::diverges {
                        let before = what
                            .into_inner()
                            .find(|x| x.as_rule() == Rule::expr)
                            .map(|e| self.expr(e));
                        ScenItem::ExpectDiverges { before, span: sp }
                    } else {
                        ScenItem::ExpectCompletes(sp)
                    }
                }
                Rule::bound | Rule::initial => {
                    let is_bound = s.as_rule() == Rule::bound;
                    let mut x = s.into_inner().skip(1);
                    let state = ident(x.next().expect("grammar: state"));
                    let value = self.expr(x.next().expect("grammar: value"));
                    if is_bound {
                        ScenItem::Bound {
                            state,
                            value,
                            span: sp,
                        }
                    } else {
                        ScenItem::Initial {
                            state,
                            value,
                            span: sp,
                        }
                    }
                }
                Rule::setting | Rule::switch_setting => ScenItem::Setting(self.setting(s)),
                Rule::compare => ScenItem::Compare {
                    names: s
                        .into_inner()
                        .filter(|x| x.as_rule() == Rule::decl_name)
                        .map(ident)
                        .collect(),
                    span: sp,
                },
                _ => continue,
            };
            items.push(item);
        }
        Scenario {
            name,
            description,
            items,
            span,
        }
    }

    fn action(&mut self, p: Pair<Rule>) -> Action {
        let span: Span = p.as_span().into();
        match p.as_rule() {
            Rule::uncertainty => {
                let mut subsystem = None;
                let mut settings = Vec::new();
                for x in p.into_inner() {
                    match x.as_rule() {
                        Rule::ident => subsystem = Some(ident(x)),
                        Rule::setting => settings.push(self.setting(x)),
                        _ => {}
                    }
                }
                Action::Uncertainty {
                    subsystem,
                    settings,
                    span,
                }
            }
            _ => {
                let mut what = SwitchKind::Adaptation;
                let mut on = false;
                let mut subsystem = None;
                for x in p.into_inner() {
                    match x.as_rule() {
                        Rule::switch_kw if x.as_str() == "limiter" => what = SwitchKind::Limiter,
                        Rule::on_off => on = x.as_str() == "on",
                        Rule::ident => subsystem = Some(ident(x)),
                        _ => {}
                    }
                }
                Action::Switch {
                    what,
                    on,
                    subsystem,
                    span,
                }
            }
        }
    }

    fn campaign(&mut self, p: Pair<Rule>) -> Campaign {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        it.next(); // keyword
        let name = ident(it.next().expect("grammar: campaign name"));
        let mut about = None;
        let mut items = Vec::new();
        for s in it {
            let sp: Span = s.as_span().into();
            items.push(match s.as_rule() {
                Rule::string => {
                    about = Some(string_of(s));
                    continue;
                }
                Rule::setting => CampaignItem::Setting(self.setting(s)),
                Rule::campaign_of => {
                    let mut x = s.into_inner();
                    let key = ident(x.next().expect("grammar: `scenario`"));
                    let name = ident(x.next().expect("grammar: scenario name"));
                    CampaignItem::Setting(Setting {
                        key,
                        value: Value::Expr(Expr {
                            kind: ExprKind::Name(name.name),
                            span: name.span,
                        }),
                        span: sp,
                    })
                }
                Rule::vary => {
                    let mut x = s.into_inner().skip(1);
                    let path_pair = x.next().expect("grammar: vary path");
                    let path_span = path_pair.as_span().into();
                    let mut path = Vec::new();
                    let mut index = Vec::new();
                    for q in path_pair.into_inner() {
                        match q.as_rule() {
                            Rule::vary_index => {
                                for n in q.into_inner() {
                                    let v = n.as_str().parse::<f64>().unwrap_or(f64::NAN);
                                    index.push((v, n.as_span().into()));
                                }
                            }
                            _ => path.push(ident(q)),
                        }
                    }
                    let dist = self.expr(x.next().expect("grammar: vary distribution"));
                    CampaignItem::Vary {
                        path,
                        index,
                        path_span,
                        dist,
                        span: sp,
                    }
                }
                Rule::fail_rule => {
                    let mut x = s.into_inner().skip(1);
                    let metric = ident(x.next().expect("grammar: fail metric"));
                    let signal = ident(x.next().expect("grammar: fail signal"));
                    let limit = self.expr(x.next().expect("grammar: fail limit"));
                    CampaignItem::Fail {
                        metric,
                        signal,
                        limit,
                        span: sp,
                    }
                }
                _ => continue,
            });
        }
        Campaign {
            name,
            about,
            items,
            span,
        }
    }

    fn vehicle(&mut self, p: Pair<Rule>) -> Vehicle {
        let span = p.as_span().into();
        let mut it = p.into_inner();
        it.next(); // keyword
        let name = ident(it.next().expect("grammar: vehicle name"));
        let mut items = Vec::new();
        for s in it {
            items.push(match s.as_rule() {
                Rule::param_decl => VehicleItem::Param(self.param(s)),
                Rule::block => VehicleItem::Block(self.block(s)),
                Rule::setting => VehicleItem::Setting(self.setting(s)),
                _ => continue,
            });
        }
        Vehicle { name, items, span }
    }

    fn unit(&mut self, p: Pair<Rule>) -> Unit {
        let mut acc = Unit {
            to_si: 1.0,
            dim: Default::default(),
        };
        let mut divide = false;
        for x in p.into_inner() {
            match x.as_rule() {
                Rule::unit_op => divide = x.as_str() == "/",
                Rule::unit_atom => {
                    let mut a = x.into_inner();
                    let name = a.next().map(|n| n.as_str()).unwrap_or("");
                    let mut u = units::lookup(name).expect("grammar lists only known units");
                    if let Some(pw) = a.next() {
                        match pw.as_str().parse::<i8>() {
                            Ok(k) => u = u.powi(k),
                            Err(_) => self.errors.push(
                                SpecError::new(
                                    "hac::unit",
                                    pw.as_span().into(),
                                    format!("unit power `{}` is out of range", pw.as_str()),
                                )
                                .label("powers from -128 to 127"),
                            ),
                        }
                    }
                    acc = acc.times(if divide { u.powi(-1) } else { u });
                }
                _ => {}
            }
        }
        acc
    }

    fn expr(&mut self, p: Pair<Rule>) -> Expr {
        // Runs of signs and powers make the Pratt parser recurse once each; left-associative
        // operators (`a + b + ...`, any length) do not.
        let mut run = 0usize;
        for q in p.clone().into_inner() {
            match q.as_rule() {
                Rule::neg | Rule::pos | Rule::pow => {
                    run += 1;
                    if run > MAX_CHAIN {
                        self.errors.push(
                            SpecError::new(
                                "hac::nesting",
                                q.as_span().into(),
                                format!("more than {MAX_CHAIN} signs and powers in a row"),
                            )
                            .label("too many in a row")
                            .help("name intermediate values with `const` instead"),
                        );
                        return Expr {
                            kind: ExprKind::Number(0.0, None),
                            span: p.as_span().into(),
                        };
                    }
                }
                Rule::add | Rule::sub | Rule::mul | Rule::div => run = 0,
                _ => {}
            }
        }
        let pairs = p.into_inner();
        self.pratt(pairs)
    }

    fn pratt(&mut self, pairs: Pairs<Rule>) -> Expr {
        // The Pratt parser's closures cannot borrow `self` mutably more than once, so literal
        // errors are collected in a local list and merged afterwards.
        let errors = std::cell::RefCell::new(Vec::new());
        let e = PRATT
            .map_primary(|p| primary(p, &errors))
            .map_prefix(|op, rhs| {
                let span = Span::from(op.as_span()).join(rhs.span);
                match op.as_rule() {
                    Rule::neg => Expr {
                        kind: ExprKind::Neg(Box::new(rhs)),
                        span,
                    },
                    _ => {
                        let mut rhs = rhs;
                        Expr {
                            kind: rhs.take_kind(),
                            span,
                        }
                    }
                }
            })
            .map_postfix(|lhs, op| {
                let span = lhs.span.join(op.as_span().into());
                Expr {
                    kind: ExprKind::Transpose(Box::new(lhs)),
                    span,
                }
            })
            .map_infix(|lhs, op, rhs| {
                let bop = match op.as_rule() {
                    Rule::add => BinOp::Add,
                    Rule::sub => BinOp::Sub,
                    Rule::mul => BinOp::Mul,
                    Rule::div => BinOp::Div,
                    _ => BinOp::Pow,
                };
                let span = lhs.span.join(rhs.span);
                Expr {
                    kind: ExprKind::Binary(bop, Box::new(lhs), Box::new(rhs)),
                    span,
                }
            })
            .parse(pairs);
        self.errors.extend(errors.into_inner());
        e
    }
}

fn primary(p: Pair<Rule>, errors: &std::cell::RefCell<Vec<SpecError>>) -> Expr {
    let span: Span = p.as_span().into();
    let mut b = Builder { errors: Vec::new() };
    let kind = match p.as_rule() {
        Rule::quantity => {
            let mut it = p.into_inner();
            let num = it.next().expect("grammar: number");
            let text = num.as_str();
            let v: f64 = text.parse().unwrap_or(f64::NAN);
            if !v.is_finite() {
                b.errors.push(
                    SpecError::new(
                        "hac::number",
                        num.as_span().into(),
                        format!("number `{text}` does not fit in a 64-bit float"),
                    )
                    .label("too large"),
                );
            }
            let unit = it.next().map(|u| b.unit(u));
            ExprKind::Number(v, unit)
        }
        Rule::ident => ExprKind::Name(p.as_str().to_string()),
        Rule::call => {
            let mut it = p.into_inner();
            let name = ident(it.next().expect("grammar: call name"));
            let args = it
                .map(|a| {
                    let inner = a.into_inner().next().expect("grammar: arg");
                    match inner.as_rule() {
                        Rule::named_arg => {
                            let mut x = inner.into_inner();
                            let n = ident(x.next().expect("grammar: arg name"));
                            Arg {
                                name: Some(n),
                                value: b.expr(x.next().expect("grammar: arg value")),
                            }
                        }
                        _ => Arg {
                            name: None,
                            value: b.expr(inner),
                        },
                    }
                })
                .collect();
            ExprKind::Call(name, args)
        }
        Rule::matrix => {
            let rows = p
                .into_inner()
                .map(|r| r.into_inner().map(|e| b.expr(e)).collect())
                .collect();
            ExprKind::Matrix(rows)
        }
        _ => {
            // A parenthesised expression: keep the parentheses in the span.
            let mut e = b.expr(p);
            errors.borrow_mut().extend(b.errors);
            return Expr {
                kind: e.take_kind(),
                span,
            };
        }
    };
    errors.borrow_mut().extend(b.errors);
    Expr { kind, span }
}

fn last(p: Pair<Rule>) -> Pair<Rule> {
    p.into_inner().last().expect("grammar: non-empty rule")
}

fn ident_list(p: Pair<Rule>) -> Vec<Ident> {
    p.into_inner().map(ident).collect()
}

fn string_of(p: Pair<Rule>) -> String {
    p.into_inner()
        .next()
        .map(|s| s.as_str().to_string())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expr_of(src: &str) -> Expr {
        let f = parse(&format!("param x = {src}")).unwrap();
        match &f.items[0] {
            TopItem::Param(p) => p.value.clone(),
            _ => unreachable!(),
        }
    }

    #[test]
    fn power_binds_tighter_than_unary_minus() {
        let e = expr_of("-2^2");
        assert!(matches!(e.kind, ExprKind::Neg(_)));
    }

    #[test]
    fn unit_attaches_to_number() {
        let e = expr_of("15 deg/s");
        match &e.kind {
            ExprKind::Number(v, Some(u)) => {
                assert_eq!(*v, 15.0);
                assert!((u.to_si - std::f64::consts::PI / 180.0).abs() < 1e-15);
            }
            k => panic!("{k:?}"),
        }
    }

    #[test]
    fn unit_stops_before_a_parameter() {
        // `2 m * x`: `x` is not a unit, so it is multiplication by the parameter `x`.
        let e = expr_of("2 m * x");
        assert!(matches!(e.kind, ExprKind::Binary(BinOp::Mul, _, _)));
    }

    #[test]
    fn statements_need_no_separators() {
        let f = parse("param a = 1 param b = -2\nparam c = [1, 2; 3, 4]'").unwrap();
        assert_eq!(f.items.len(), 3);
    }

    #[test]
    fn syntax_error_names_what_was_expected() {
        let err = parse("param a = ").unwrap_err();
        assert!(err[0].message.contains("expected"), "{}", err[0].message);
    }

    #[test]
    fn keywords_are_not_names_but_prefixes_are() {
        assert!(parse("param limiter = 1").is_err());
        assert!(parse("param limiter_gain = 1 param states2 = 2").is_ok());
    }
}

#[cfg(test)]
mod shipped {
    /// Syntax only; lowering and dimensions are tested in `tests/`.
    #[test]
    fn shipped_specs_parse() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "spec") {
                let src = std::fs::read_to_string(&path).unwrap();
                if let Err(e) = super::parse(&src) {
                    let (l, c) = crate::diag::line_col(&src, e[0].span.start);
                    panic!("{}:{l}:{c}: {}", path.display(), e[0].message);
                }
            }
        }
    }
}

#[cfg(test)]
mod unit_names {
    /// Every unit the evaluator knows parses as a unit, including those that share a prefix with
    /// a shorter one (`slug`/`s`, `min`/`m`).
    #[test]
    fn every_unit_name_parses() {
        for u in [
            "slug", "kHz", "deg", "rad", "min", "lbm", "lbf", "psf", "Hz", "ms", "km", "kt", "ft",
            "in", "mm", "cm", "kg", "Pa", "s", "m", "N",
        ] {
            let f = super::parse(&format!("param x = 2 {u}"))
                .unwrap_or_else(|e| panic!("{u}: {}", e[0].message));
            let crate::ast::TopItem::Param(p) = &f.items[0] else {
                unreachable!()
            };
            match &p.value.kind {
                crate::ast::ExprKind::Number(_, Some(unit)) => {
                    assert_eq!(Some(*unit), crate::units::lookup(u), "{u}")
                }
                k => panic!("{u}: {k:?}"),
            }
        }
    }
}
