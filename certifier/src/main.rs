//! `roaguard`: sum-of-squares region-of-attraction certificates, from the command line.
//! Everything about the command line is in [`cli`]; the work is the library's.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
