//! The `vehicle` block: the evaluation model's data (settings and `NAME { ... }` blocks, such as
//! `trim { ... }`), evaluated but not interpreted.

use std::collections::HashMap;

use crate::ast::{self, Setting, Span};
use crate::spec::*;

use super::{e, Lowerer};

impl<'s> Lowerer<'s> {
    /// The `vehicle` block: each key (`NAME` or `BLOCK.NAME`) once, its params in a scope of
    /// their own.
    pub(super) fn vehicle(&mut self, v: &ast::Vehicle) -> Vehicle {
        self.env.push();
        let mut values: Vec<(String, Mat)> = Vec::new();
        let mut key_spans: Vec<Span> = Vec::new();
        let mut texts: Vec<(String, String, Span)> = Vec::new();
        let mut seen: HashMap<String, Span> = HashMap::new();
        let mut put = |l: &mut Self, key: String, s: &Setting| {
            if let Some(prev) = seen.get(&key) {
                let (line, _) = crate::diag::line_col(l.src, prev.start);
                l.push(
                    e(
                        "hac::duplicate",
                        s.key.span,
                        format!("`{key}` is set twice"),
                    )
                    .label(format!("first set on line {line}")),
                );
                return;
            }
            seen.insert(key.clone(), s.key.span);
            if let ast::Value::Text(t, _) = &s.value {
                texts.push((key, t.clone(), s.key.span));
                return;
            }
            match l.expr_of(s).and_then(|x| l.eval(x)) {
                Some(val) => {
                    values.push((key, val.m));
                    key_spans.push(s.key.span);
                }
                None => l.vehicle_failed.push(key),
            }
        };
        for it in &v.items {
            match it {
                ast::VehicleItem::Param(p) => {
                    self.param(p);
                }
                ast::VehicleItem::Setting(s) => put(self, s.key.name.clone(), s),
                ast::VehicleItem::Block(b) => {
                    for s in &b.settings {
                        put(self, format!("{}.{}", b.name.name, s.key.name), s);
                    }
                }
            }
        }
        self.env.pop();
        let line_cols = key_spans
            .iter()
            .zip(&values)
            .map(|(sp, (k, _))| (k, sp))
            .chain(texts.iter().map(|(k, _, sp)| (k, sp)))
            .map(|(k, sp)| {
                let (l, c) = crate::diag::line_col(self.src, sp.start);
                (k.clone(), l, c)
            })
            .collect();
        Vehicle {
            name: v.name.name.clone(),
            span: v.name.span,
            values,
            key_spans,
            texts,
            line_cols,
        }
    }
}
