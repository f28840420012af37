//! Prints the built-in presets as TOML (the source of `python/hydrus_pivot/data/*.toml`).
//!
//! `cargo run -p hydrus_core --example dump_params -- quad|hexa|box`

use hydrus_core::{BoxParams, Params, RobotParams};

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "quad".into());
    let text = match which.as_str() {
        "quad" => RobotParams::hydrus(4, true).and_then(|p| p.to_toml()),
        "hexa" => RobotParams::hydrus(6, true).and_then(|p| p.to_toml()),
        "box" => BoxParams::paper().to_toml(),
        other => {
            eprintln!("unknown preset {other:?}: use quad, hexa or box");
            std::process::exit(2);
        }
    };
    match text {
        Ok(t) => print!("{t}"),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
