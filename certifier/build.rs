//! Links the system BLAS/LAPACK and, with the `csdp-library` feature (default) when Debian's
//! `libsdp-dev` is installed, CSDP's C library with the in-process shim
//! (`csrc/csdp_inprocess.c`, see its header comment). `ROAGUARD_NO_CSDP_LIBRARY=1` builds
//! without it.

use std::path::Path;

/// Where Debian's `libsdp-dev` puts CSDP's headers and static library.
const CSDP_HEADER: &str = "/usr/include/csdp/declarations.h";
const CSDP_LIB_DIR: &str = "/usr/lib/x86_64-linux-gnu";

fn main() {
    println!("cargo::rustc-check-cfg=cfg(csdp_library)");
    println!("cargo::rerun-if-changed=csrc/csdp_inprocess.c");
    println!("cargo::rerun-if-env-changed=ROAGUARD_NO_CSDP_LIBRARY");
    let lib_dir = std::env::var("ROAGUARD_CSDP_LIB_DIR").unwrap_or_else(|_| CSDP_LIB_DIR.into());
    let wanted = std::env::var_os("CARGO_FEATURE_CSDP_LIBRARY").is_some()
        && std::env::var_os("ROAGUARD_NO_CSDP_LIBRARY").is_none();
    let found = Path::new(CSDP_HEADER).exists() && Path::new(&lib_dir).join("libsdp.a").exists();
    if wanted && found {
        // The shim first, then the archive: the shim's initparams and user_exit are then
        // the ones easy_sdp calls (the archive's are never pulled in).
        cc::Build::new()
            .file("csrc/csdp_inprocess.c")
            .include("/usr/include")
            .opt_level(2)
            .warnings(true)
            .compile("roaguard_csdp_inprocess");
        println!("cargo::rustc-link-search=native={lib_dir}");
        println!("cargo::rustc-link-lib=static=sdp");
        println!("cargo::rustc-cfg=csdp_library");
    } else if wanted {
        println!(
            "cargo::warning=CSDP's C library was not found ({CSDP_HEADER}, {lib_dir}/libsdp.a; \
             Debian package libsdp-dev): SDPs go to the `csdp` program instead of the in-process path"
        );
    }
    // Clarabel's SDP support and CSDP call BLAS/LAPACK through FFI declarations only; link
    // Debian's system OpenBLAS (package libopenblas-dev), which provides both.
    println!("cargo::rustc-link-lib=openblas");
    println!("cargo::rustc-link-lib=m");
}
