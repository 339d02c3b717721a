//! Generates `$OUT_DIR/ghv.rs` and `$OUT_DIR/b747.rs` from the shipped specs, and the GHV's
//! specialised simulation `$OUT_DIR/ghv_sim.rs`.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    hac_codegen::Builder::new()
        .spec("../../specs/ghv.spec")
        .spec("../../specs/b747.spec")
        .generate()?;
    hac_codegen::Builder::new()
        .spec("../../specs/ghv.spec")
        .simulation(true)
        .generate()?;
    Ok(())
}
