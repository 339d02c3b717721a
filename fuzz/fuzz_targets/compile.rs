//! The whole front end (parse and lower) on arbitrary bytes: it may reject, never panic.
//! Run with `cargo +nightly fuzz run compile -- -dict=fuzz/spec.dict`, seeding the corpus
//! with the shipped specs: `mkdir -p fuzz/corpus/compile && cp specs/*.spec fuzz/corpus/compile/`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(src) = std::str::from_utf8(data) {
        if let Err(e) = hac_dsl::compile("fuzz.spec", src) {
            for err in &e.errors {
                assert!(err.span.start <= src.len() && err.span.end <= src.len());
            }
            let _ = e.plain();
        }
    }
});
