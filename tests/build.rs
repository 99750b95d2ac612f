//! Writes the certificates that tests/tests/compiled_v.rs and the monitor bench
//! (examples/bench_monitor.rs) use, each with its V as generated code (`roaguard codegen`,
//! the same generator): `roaguard_monitor_codegen::write_standard_cases`.
use roaguard_monitor_codegen::write_standard_cases;
use std::{env, path::Path, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    let fixtures = Path::new("fixtures");
    for path in write_standard_cases(fixtures, &out).unwrap() {
        println!("cargo:rerun-if-changed={}", path.display());
    }
    println!("cargo:rerun-if-changed=build.rs");
}
