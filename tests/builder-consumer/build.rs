//! Generates `$OUT_DIR/ghv.rs` and `$OUT_DIR/b747.rs` from the shipped specs.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    hac_codegen::Builder::new()
        .spec("../../specs/ghv.spec")
        .spec("../../specs/b747.spec")
        .generate()?;
    Ok(())
}
