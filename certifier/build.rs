// Clarabel's SDP support calls BLAS/LAPACK through FFI declarations only; link Debian's
// system OpenBLAS (package libopenblas-dev), which provides both.
fn main() {
    println!("cargo:rustc-link-lib=openblas");
}
