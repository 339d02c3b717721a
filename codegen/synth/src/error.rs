//! Why a design could not be made. Every variant names the subsystem and carries the numbers
//! that show the cause, so the user can act on the message alone.

use hac_dsl::ast::Span;

use crate::certificate::Check;
use crate::lmi::LmiError;
use crate::numeric::NumericError;

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A control assumption of the thesis fails (Assumption 1/1', A-F).
    #[error("subsystem `{subsystem}`: Assumption {id}: {message}")]
    Assumption {
        subsystem: String,
        span: Span,
        /// `1'A`, `1'D`, `1D`, ...
        id: &'static str,
        message: String,
    },
    /// The method does not cover this case (e.g. a wide plant).
    #[error("subsystem `{subsystem}`: not supported: {message}")]
    Unsupported {
        subsystem: String,
        span: Span,
        message: String,
    },
    /// A design knob from the spec is not admissible (e.g. an X outside the set of (2.43)).
    #[error("subsystem `{subsystem}`: {message}")]
    Knob {
        subsystem: String,
        span: Span,
        message: String,
    },
    /// A step of the procedure failed numerically.
    #[error("subsystem `{subsystem}`: {step}: {source}")]
    Numeric {
        subsystem: String,
        span: Span,
        step: &'static str,
        #[source]
        source: Box<NumericError>,
    },
    #[error("subsystem `{subsystem}`: {step}: {source}")]
    Lmi {
        subsystem: String,
        span: Span,
        step: &'static str,
        #[source]
        source: Box<LmiError>,
    },
    /// The outer-loop design of chapter 3 failed (a case or condition of Theorem 5, an LMI, ...).
    #[error("subsystem `{subsystem}`: outer loop: {source}")]
    Outer {
        subsystem: String,
        span: Span,
        #[source]
        source: Box<crate::outer::OuterError>,
    },
    #[error("subsystem `{subsystem}`: limiter `{limiter}`: {source}")]
    Limiter {
        subsystem: String,
        span: Span,
        limiter: String,
        #[source]
        source: Box<crate::limiter::LimiterError>,
    },
    /// The final matrices fail a hard condition of the theorem: no design is produced.
    #[error("subsystem `{subsystem}`: the certificate fails: {}", failed.iter().map(|c| format!("{} ({} {} {}){}", c.name, fmt_num(c.value), c.relation, fmt_num(c.bound), c.note.as_ref().map(|n| format!(": {n}")).unwrap_or_default())).collect::<Vec<_>>().join("; "))]
    Certificate {
        subsystem: String,
        span: Span,
        failed: Vec<Check>,
    },
}

impl SynthError {
    pub fn span(&self) -> Span {
        match self {
            SynthError::Assumption { span, .. }
            | SynthError::Unsupported { span, .. }
            | SynthError::Knob { span, .. }
            | SynthError::Numeric { span, .. }
            | SynthError::Lmi { span, .. }
            | SynthError::Outer { span, .. }
            | SynthError::Limiter { span, .. }
            | SynthError::Certificate { span, .. } => *span,
        }
    }

    /// Stable short code for tools and tests.
    pub fn code(&self) -> &'static str {
        match self {
            SynthError::Assumption { .. } => "hac::assumption",
            SynthError::Unsupported { .. } => "hac::unsupported",
            SynthError::Knob { .. } => "hac::knob",
            SynthError::Numeric { .. } => "hac::numeric",
            SynthError::Lmi { .. } => "hac::lmi",
            SynthError::Outer { .. } => "hac::outer",
            SynthError::Limiter { .. } => "hac::limiter",
            SynthError::Certificate { .. } => "hac::certificate",
        }
    }
}

pub fn fmt_num(v: f64) -> String {
    if v == 0.0 || (1e-3..1e4).contains(&v.abs()) {
        format!("{v:.6}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v:.4e}")
    }
}
