//! The spec language does not depend on the simulator: the arrow goes from the runtime (and the
//! synthesis) to the language's types, never back. A dependency on hac-runtime in hac-dsl's
//! manifest would bring the simulator into every user of the language.

#[test]
fn the_language_does_not_depend_on_the_runtime() {
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .expect("hac-dsl's manifest");
    let deps = manifest
        .split("[dependencies]")
        .nth(1)
        .expect("a [dependencies] table")
        .split("\n[")
        .next()
        .unwrap_or("");
    assert!(
        !deps.contains("hac-runtime") && !deps.contains("hac-codegen"),
        "hac-dsl depends on the runtime or the synthesis:\n{deps}"
    );
}
