//! The whole front end (parse and lower) on arbitrary bytes: it may reject, never panic, hang or
//! exhaust memory, and a spec it accepts is synthesised (which must return, certified or not).
//!
//! Run with
//! `cargo +nightly fuzz run compile -- -dict=fuzz/spec.dict -max_len=65536 -timeout=20 -rss_limit_mb=2048`,
//! seeding the corpus with the shipped specs:
//! `mkdir -p fuzz/corpus/compile && cp specs/*.spec fuzz/corpus/compile/`.
//!
//! Long inputs (issue 14: 5,000 nested parentheses, 100,000-term sums) are reached without a
//! huge `-max_len`: an input whose first byte is `0xff` is a *repetition* `0xff, k, a..b, rest`:
//! the text `a..b` (up to the first `0xfe`) repeated `k * 256` times, then `rest`. Large numbers
//! (`1e155`, `1e300`, `-1.7976931348623157e308`) are in the dictionary.
#![no_main]

use libfuzzer_sys::fuzz_target;

/// The text the input stands for (see the module docs).
fn expand(data: &[u8]) -> Option<String> {
    if let [0xff, k, rest @ ..] = data {
        let cut = rest.iter().position(|&b| b == 0xfe).unwrap_or(rest.len());
        let unit = std::str::from_utf8(&rest[..cut]).ok()?;
        let tail = std::str::from_utf8(rest.get(cut + 1..).unwrap_or(&[])).ok()?;
        let mut s = unit.repeat(*k as usize * 256);
        s.push_str(tail);
        return Some(s);
    }
    std::str::from_utf8(data).ok().map(str::to_string)
}

fuzz_target!(|data: &[u8]| {
    let Some(src) = expand(data) else {
        return;
    };
    match hac_dsl::compile("fuzz.spec", &src) {
        Err(e) => {
            for err in &e.errors {
                assert!(err.span.start <= src.len() && err.span.end <= src.len());
            }
            let _ = e.plain();
        }
        Ok(spec) => {
            // Numbers the front end accepted must not hang or crash the synthesis.
            let _ = hac_synth::synthesize(&spec);
        }
    }
});
