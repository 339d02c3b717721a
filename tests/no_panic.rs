//! No input may panic the front end: random bytes, and random edits of the shipped specs (which
//! stay close to valid and so reach deep into lowering).

use proptest::prelude::*;

fn shipped() -> Vec<String> {
    ["pendulum", "b747", "ghv"]
        .iter()
        .map(|n| {
            std::fs::read_to_string(format!("{}/specs/{n}.spec", env!("CARGO_MANIFEST_DIR")))
                .unwrap()
        })
        .collect()
}

/// Replace `len` bytes at `at` with `with`, keeping the text valid UTF-8.
fn splice(src: &str, at: usize, len: usize, with: &str) -> String {
    let mut a = at.min(src.len());
    while !src.is_char_boundary(a) {
        a -= 1;
    }
    let mut b = (a + len).min(src.len());
    while !src.is_char_boundary(b) {
        b += 1;
    }
    format!("{}{}{}", &src[..a], with, &src[b..])
}

const TOKENS: &[&str] = &[
    "",
    "[",
    "]",
    "{",
    "}",
    "(",
    ")",
    ",",
    ";",
    "=",
    "-",
    "*",
    "/",
    "^",
    "'",
    "0",
    "1e308",
    "1e999",
    "0.0",
    " deg",
    " ft",
    " s",
    "x",
    "inner",
    "outer",
    "auto",
    "at 1 s:",
    "limit",
    "\"",
    "#",
    "\n",
    "eye(0)",
    "zeros(1000, 1000)",
    "diag()",
    "[;]",
    "1/0",
    "sqrt(-1)",
    // Issue 14: large numbers and the limits around them.
    "1e150",
    "1e155",
    "-1e300",
    "1.7976931348623157e308",
    "((((((((((((((((",
    "- - - - - - - -",
    "^2^2^2^2",
    "\u{feff}",
    "Gamma = -100",
    "duration = 1e9 s",
    // Issue 16: actuators and the robust-law knobs.
    "actuator",
    "actuator elevator { min = -30 deg  max = 30 deg  rate = 0 }",
    "absolute = true",
    "projection = auto",
    "Lambda_min = 0",
    "saturation = hedge",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let src = String::from_utf8_lossy(&bytes);
        let _ = hac_dsl::compile("random.spec", &src);
    }

    #[test]
    fn mutated_shipped_specs_never_panic(which in 0usize..3, edits in proptest::collection::vec((any::<usize>(), 0usize..8, 0usize..TOKENS.len()), 1..4)) {
        let mut src = shipped()[which].clone();
        for (at, len, tok) in edits {
            let at = if src.is_empty() { 0 } else { at % src.len() };
            src = splice(&src, at, len, TOKENS[tok]);
        }
        match hac_dsl::compile("mutated.spec", &src) {
            Ok(_) => {}
            // Errors must carry a location inside the text.
            Err(e) => for err in &e.errors {
                prop_assert!(err.span.start <= src.len() && err.span.end <= src.len());
            },
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Long inputs (issue 14): one token repeated up to 20,000 times at a random place of a
    /// shipped spec (nesting, long sums, long literals). On the test thread's 2 MB stack, so a
    /// recursion that is not bounded overflows here.
    #[test]
    fn long_runs_of_a_token_never_panic(which in 0usize..3, at in any::<usize>(), tok in 0usize..TOKENS.len(), reps in 1usize..20_000) {
        let src = shipped()[which].clone();
        let at = at % src.len().max(1);
        let src = splice(&src, at, 0, &TOKENS[tok].repeat(reps));
        if let Err(e) = hac_dsl::compile("long.spec", &src) {
            for err in &e.errors {
                prop_assert!(err.span.start <= src.len() && err.span.end <= src.len());
            }
        }
    }
}

/// Found by `random_bytes_never_panic`: a syntax error at a multibyte character (a no-break space
/// is whitespace, so the token ended inside it). The error must point there, not panic.
#[test]
fn syntax_error_at_a_multibyte_character() {
    for (src, at) in [
        ("\u{a0}", "1:1"),
        ("title \u{a0}", "1:7"),
        ("é", "1:1"),
        ("title \"x\"\n→", "2:1"),
    ] {
        let err = hac_dsl::compile("multibyte.spec", src).expect_err(src);
        let text = err.to_string();
        assert!(
            text.contains(&format!("multibyte.spec:{at}")),
            "{src:?}: {text}"
        );
    }
}
