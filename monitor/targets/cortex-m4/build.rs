//! Puts memory.x where the linker finds it, and writes the certificates the firmware
//! measures, each with its V as generated code (`roaguard codegen`, the same generator):
//! `roaguard_monitor_codegen::write_standard_cases`.
use roaguard_monitor_codegen::write_standard_cases;
use std::{env, fs, path::Path, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    fs::copy("memory.x", out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    let fixtures = Path::new("../../../tests/fixtures");
    for path in write_standard_cases(fixtures, &out).unwrap() {
        println!("cargo:rerun-if-changed={}", path.display());
    }
    println!("cargo:rerun-if-changed=build.rs");
}
