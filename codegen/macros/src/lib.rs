//! Proc macros over `hac-codegen` (`controller!`, `simulation!`).
//!
//! The entry points arrive with the code-generation issue. This crate exists now so the workspace
//! layout is the one the design card fixes; it exports nothing yet rather than a macro that would
//! pretend to work.
