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
    println!("cargo::rustc-check-cfg=cfg(csdp_second_instance)");
    println!("cargo::rerun-if-changed=csrc/csdp_inprocess.c");
    println!("cargo::rerun-if-changed=csrc/csdp_schur.c");
    println!("cargo::rerun-if-env-changed=ROAGUARD_CSDP_LIBSDP_SCHUR");
    println!("cargo::rerun-if-env-changed=ROAGUARD_NO_CSDP_LIBRARY");
    println!("cargo::rerun-if-env-changed=ROAGUARD_CSDP_LIB_DIR");
    let lib_dir = std::env::var("ROAGUARD_CSDP_LIB_DIR").unwrap_or_else(|_| CSDP_LIB_DIR.into());
    watch(Path::new(CSDP_HEADER));
    watch(&Path::new(&lib_dir).join("libsdp.a"));
    let wanted = std::env::var_os("CARGO_FEATURE_CSDP_LIBRARY").is_some()
        && std::env::var_os("ROAGUARD_NO_CSDP_LIBRARY").is_none();
    let found = Path::new(CSDP_HEADER).exists() && Path::new(&lib_dir).join("libsdp.a").exists();
    if wanted && found {
        // The shim first, then the archive: the shim's initparams and user_exit are then
        // the ones easy_sdp calls (the archive's are never pulled in).
        shim().compile("roaguard_csdp_inprocess");
        println!("cargo::rustc-link-search=native={lib_dir}");
        println!("cargo::rustc-link-lib=static=sdp");
        // A second CSDP, every symbol of the archive renamed, with a shim of its own: CSDP
        // keeps a static workspace, so two solves at once need two copies of it.
        match second_instance(&lib_dir) {
            Ok(()) => println!("cargo::rustc-cfg=csdp_second_instance"),
            Err(e) => println!(
                "cargo::warning=no second in-process CSDP ({e}): level probes will not solve in parallel"
            ),
        }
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

/// Reruns this script when `path` changes, or, while it does not exist, when the nearest
/// directory above it that does changes (an install that adds the file changes its
/// directory's time), so that installing libsdp-dev after a build takes effect on the next
/// build instead of leaving a binary without CSDP's library.
fn watch(path: &Path) {
    if let Some(existing) = path.ancestors().find(|p| p.exists()) {
        println!("cargo::rerun-if-changed={}", existing.display());
    }
}

/// The build of the shim `csrc/csdp_inprocess.c` against Debian's CSDP headers.
fn shim() -> cc::Build {
    let mut b = cc::Build::new();
    // `csdp_schur.c` replaces libsdp's op_o (the Schur complement); with
    // ROAGUARD_CSDP_LIBSDP_SCHUR=1 libsdp's own is linked (for comparisons).
    if std::env::var_os("ROAGUARD_CSDP_LIBSDP_SCHUR").is_none() {
        b.file("csrc/csdp_schur.c");
    }
    b.file("csrc/csdp_inprocess.c")
        .include("/usr/include")
        // O3: the Schur complement's inner loops are vectorised.
        .opt_level(3)
        .warnings(true);
    b
}

/// The prefix of the second CSDP's symbols.
const SECOND: &str = "roaguard_b_";

/// Builds `libsdp_b.a` (libsdp.a with every global symbol `s` renamed `roaguard_b_s`, by
/// `objcopy --redefine-syms`) and the shim compiled against those names (its entry point
/// `roaguard_csdp_solve_b`), and links both.
fn second_instance(lib_dir: &str) -> Result<(), String> {
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    let archive = Path::new(lib_dir).join("libsdp.a");
    let listed = std::process::Command::new("nm")
        .args(["-g", "--defined-only"])
        .arg(&archive)
        .output()
        .map_err(|e| format!("nm: {e}"))?;
    if !listed.status.success() {
        return Err("nm failed on libsdp.a".into());
    }
    let mut symbols: Vec<String> = String::from_utf8_lossy(&listed.stdout)
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 3).then(|| f[2].to_string())
        })
        .collect();
    symbols.sort();
    symbols.dedup();
    if !symbols.iter().any(|s| s == "easy_sdp") {
        return Err("libsdp.a does not define easy_sdp".into());
    }
    let map: String = symbols
        .iter()
        .map(|s| format!("{s} {SECOND}{s}\n"))
        .collect();
    let map_file = out.join("sdp_b.syms");
    std::fs::write(&map_file, map).map_err(|e| e.to_string())?;
    let renamed = std::process::Command::new("objcopy")
        .arg(format!("--redefine-syms={}", map_file.display()))
        .arg(&archive)
        .arg(out.join("libsdp_b.a"))
        .status()
        .map_err(|e| format!("objcopy: {e}"))?;
    if !renamed.success() {
        return Err("objcopy failed on libsdp.a".into());
    }
    let mut renamed_shim = shim();
    renamed_shim.define("roaguard_csdp_solve", "roaguard_csdp_solve_b");
    renamed_shim.define(
        "roaguard_csdp_schur_threads",
        "roaguard_csdp_schur_threads_b",
    );
    for s in &symbols {
        renamed_shim.define(s, format!("{SECOND}{s}").as_str());
    }
    renamed_shim
        .try_compile("roaguard_csdp_inprocess_b")
        .map_err(|e| e.to_string())?;
    println!("cargo::rustc-link-search=native={}", out.display());
    println!("cargo::rustc-link-lib=static=sdp_b");
    Ok(())
}
