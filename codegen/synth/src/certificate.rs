//! The certificate: each condition of the theorems, re-checked on the final matrices with its
//! measured value and bound. Hard checks are the theorem's hypotheses (a failing one means no
//! design); soft checks are properties the thesis recommends but does not need (Remark 6) or
//! that lie outside what the inner-loop theorem covers (the loop with B_gd put back).

/// One named condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub name: String,
    /// Where in the thesis the condition comes from, e.g. `(2.20)`.
    pub source: &'static str,
    pub value: f64,
    /// `<`, `<=`, `>`, `>=`.
    pub relation: &'static str,
    pub bound: f64,
    pub holds: bool,
    pub hard: bool,
    /// What the value means, when the name alone does not say it.
    pub note: Option<String>,
}

impl Check {
    /// NaN never holds; an infinite value holds when the comparison does (the spectral abscissa
    /// of an empty matrix is -inf < 0).
    pub(crate) fn new(
        name: impl Into<String>,
        source: &'static str,
        value: f64,
        relation: &'static str,
        bound: f64,
        hard: bool,
    ) -> Check {
        let holds = !value.is_nan()
            && match relation {
                "<" => value < bound,
                "<=" => value <= bound,
                ">" => value > bound,
                _ => value >= bound,
            };
        Check {
            name: name.into(),
            source,
            value,
            relation,
            bound,
            holds,
            hard,
            note: None,
        }
    }

    pub(crate) fn with_note(mut self, note: impl Into<String>) -> Check {
        self.note = Some(note.into());
        self
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Certificate {
    pub checks: Vec<Check>,
}

impl Certificate {
    /// True when every hard check holds.
    pub fn holds(&self) -> bool {
        self.checks.iter().all(|c| c.holds || !c.hard)
    }

    pub fn failed_hard(&self) -> Vec<Check> {
        self.checks
            .iter()
            .filter(|c| c.hard && !c.holds)
            .cloned()
            .collect()
    }

    pub fn warnings(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| !c.hard && !c.holds)
    }

    pub fn push(&mut self, c: Check) {
        self.checks.push(c);
    }

    fn compare(
        &mut self,
        name: String,
        source: &'static str,
        value: f64,
        relation: &'static str,
        bound: f64,
        hard: bool,
    ) {
        self.push(Check::new(name, source, value, relation, bound, hard));
    }

    /// `value < bound`.
    pub fn less(
        &mut self,
        name: impl Into<String>,
        source: &'static str,
        value: f64,
        bound: f64,
        hard: bool,
    ) {
        self.compare(name.into(), source, value, "<", bound, hard);
    }

    pub fn at_most(
        &mut self,
        name: impl Into<String>,
        source: &'static str,
        value: f64,
        bound: f64,
        hard: bool,
    ) {
        self.compare(name.into(), source, value, "<=", bound, hard);
    }

    pub fn greater(
        &mut self,
        name: impl Into<String>,
        source: &'static str,
        value: f64,
        bound: f64,
        hard: bool,
    ) {
        self.compare(name.into(), source, value, ">", bound, hard);
    }

    pub fn at_least(
        &mut self,
        name: impl Into<String>,
        source: &'static str,
        value: f64,
        bound: f64,
        hard: bool,
    ) {
        self.compare(name.into(), source, value, ">=", bound, hard);
    }

    /// Attach an explanation to the last check.
    pub fn note(&mut self, note: impl Into<String>) {
        if let Some(c) = self.checks.last_mut() {
            c.note = Some(note.into());
        }
    }
}
