//! Solving an [`SosProgram`] with CSDP (COIN-OR's primal-dual interior-point SDP solver,
//! Debian package `coinor-csdp`), run as the `csdp` program on the SDPA file of
//! [`super::sdpa`].
//!
//! Why a second solver: CSDP reduces each Newton step to the Schur complement on the
//! equality rows (one per monomial), so its cost per iteration grows with the number of
//! monomials, not with the cube of the Gram blocks' `svec` length as Clarabel's KKT
//! factorisation does. Whatever solved it, a solution is only used after the post-solve
//! check.

use super::{SolveOutcome, SolverSettings, SosProgram};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The CSDP program's name (looked up on `PATH`).
pub const CSDP_PROGRAM: &str = "csdp";

static RUNS: AtomicUsize = AtomicUsize::new(0);

/// True when the `csdp` program can be started.
pub fn available() -> bool {
    Command::new(CSDP_PROGRAM)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// A scratch folder that is removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// CSDP's parameter file: its defaults, with our tolerance and iteration limit.
fn parameters(settings: &SolverSettings) -> String {
    let tol = settings.tolerance;
    format!(
        "axtol={tol:e}\natytol={tol:e}\nobjtol={tol:e}\npinftol=1.0e8\ndinftol=1.0e8\n\
         maxiter={}\nminstepfrac=0.90\nmaxstepfrac=0.97\nminstepp=1.0e-8\nminstepd=1.0e-8\n\
         usexzgap=1\ntweakgap=0\naffine=0\nprintlevel=1\nperturbobj=1\nfastmode=0\n",
        settings.max_iter
    )
}

/// What CSDP's exit code means (its manual, section "return codes").
fn status_name(code: i32) -> &'static str {
    match code {
        0 => "Solved",
        1 => "PrimalInfeasible",
        2 => "DualInfeasible",
        3 => "PartialSuccess",
        4 => "MaxIterations",
        5 => "StuckAtPrimalEdge",
        6 => "StuckAtDualEdge",
        7 => "LackOfProgress",
        8 => "Singular",
        9 => "NaNOrInf",
        _ => "UnknownExit",
    }
}

/// Reads the primal matrix `X` (lines `2 block i j value`) of a CSDP solution file.
fn read_primal(path: &Path) -> Result<Vec<(usize, usize, usize, f64)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read CSDP solution {}: {e}", path.display()))?;
    let mut x = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 5 || f[0] != "2" {
            continue;
        }
        let num = |s: &str| s.parse::<usize>().ok();
        let (Some(b), Some(i), Some(j), Ok(v)) = (num(f[1]), num(f[2]), num(f[3]), f[4].parse())
        else {
            return Err(format!(
                "CSDP solution {}: bad line {line:?}",
                path.display()
            ));
        };
        x.push((b, i, j, v));
    }
    Ok(x)
}

/// The interior-point iteration count from CSDP's log (its last `Iter:` line).
fn iterations(log: &str) -> u32 {
    log.lines()
        .filter_map(|l| l.strip_prefix("Iter:"))
        .filter_map(|l| l.split_whitespace().next()?.parse().ok())
        .next_back()
        .unwrap_or(0)
}

/// Solves `prog` with CSDP. Exit codes 0 (solved) and 3 (partial success: a solution, not
/// to full accuracy) give [`SolveOutcome::Solved`]; the post-solve check is the arbiter.
/// Everything else, including a run past `settings.time_limit`, is a failed step.
pub fn solve(prog: &SosProgram, settings: &SolverSettings) -> SolveOutcome {
    let dir = std::env::temp_dir().join(format!(
        "roaguard-csdp-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return SolveOutcome::Failed(format!("cannot create {}: {e}", dir.display()));
    }
    let scratch = Scratch(dir);
    let (text, layout) = prog.to_sdpa();
    let problem = scratch.0.join("problem.dat-s");
    let solution = scratch.0.join("solution");
    let written = std::fs::write(&problem, text)
        .and_then(|_| std::fs::write(scratch.0.join("param.csdp"), parameters(settings)));
    if let Err(e) = written {
        return SolveOutcome::Failed(format!("cannot write in {}: {e}", scratch.0.display()));
    }
    let child = Command::new(CSDP_PROGRAM)
        .arg(&problem)
        .arg(&solution)
        .current_dir(&scratch.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) => return SolveOutcome::Failed(format!("cannot start {CSDP_PROGRAM}: {e}")),
    };
    // Drain the log on a thread so that a full pipe cannot stall CSDP.
    let mut stdout = child.stdout.take();
    let reader = std::thread::spawn(move || {
        let mut log = String::new();
        if let Some(out) = stdout.as_mut() {
            let _ = out.read_to_string(&mut log);
        }
        log
    });
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(st)) => break Ok(st),
            Ok(None) if start.elapsed().as_secs_f64() > settings.time_limit => {
                let _ = child.kill();
                let _ = child.wait();
                break Err("TimeLimit".to_string());
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => break Err(format!("waiting for {CSDP_PROGRAM}: {e}")),
        }
    };
    let log = reader.join().unwrap_or_default();
    if settings.verbose {
        log::info!("{log}");
    }
    let code = match status {
        Ok(st) => st.code().unwrap_or(-1),
        Err(msg) => return SolveOutcome::Failed(msg),
    };
    if code != 0 && code != 3 {
        return SolveOutcome::Failed(status_name(code).into());
    }
    let x = match read_primal(&solution) {
        Ok(x) => x,
        Err(e) => return SolveOutcome::Failed(e),
    };
    let y = layout.decision(prog, &x);
    let objective = prog.objective.eval(&y);
    SolveOutcome::Solved {
        y,
        objective,
        iterations: iterations(&log),
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use roaguard_models::Poly;

    fn csdp_settings() -> SolverSettings {
        assert!(
            super::available(),
            "the csdp program is not installed (Debian package coinor-csdp; see the README)"
        );
        SolverSettings {
            backend: Backend::Csdp,
            ..SolverSettings::default()
        }
    }

    #[test]
    fn finds_the_minimum_of_a_univariate_quartic() {
        // max t s.t. x^4 - 3x^2 + 2 - t in SOS: t* = -1/4. The free t is eliminated through
        // the constant's matching row and recovered from the solution.
        let p = Poly::from_terms(1, &[(vec![4], 1.0), (vec![2], -3.0), (vec![0], 2.0)]);
        let (prog, t) = lower_bound_program(&p);
        let (out, _, _) = prog.solve(&csdp_settings());
        let y = out.solution().expect("solved");
        assert!((y[t] + 0.25).abs() < 1e-6, "t = {}", y[t]);
        // The Gram matrix recovered from CSDP's X reproduces the polynomial.
        let g = &prog.grams()[0];
        let q = g.value(y);
        let k = g.size();
        assert!(
            (q[k * k - 1] - 1.0).abs() < 1e-6,
            "x^4 coefficient {}",
            q[k * k - 1]
        );
    }

    #[test]
    fn maximises_a_gram_margin_and_reports_infeasibility() {
        // x^2 + 1 = z'Qz, z = (1, x): Q = I is the only choice, so the best margin is 1.
        let mut prog = SosProgram::new(1);
        let t = prog.new_scalar();
        let p = Poly::from_terms(1, &[(vec![2], 1.0), (vec![0], 1.0)]);
        prog.require_sos("p", AffPoly::from_poly(&p), Margin::Var(t));
        prog.minimize(AffExpr::var(t, -1.0));
        let (out, _, _) = prog.solve(&csdp_settings());
        let y = out.solution().expect("solved");
        assert!((y[t] - 1.0).abs() < 1e-6, "margin {}", y[t]);
        // -x^2 - 1 is not SOS.
        let mut bad = SosProgram::new(1);
        let p = Poly::from_terms(1, &[(vec![2], -1.0), (vec![0], -1.0)]);
        bad.require_sos("negative", AffPoly::from_poly(&p), Margin::Fixed(0.0));
        let (out, _, _) = bad.solve(&csdp_settings());
        assert!(out.solution().is_none(), "{out:?}");
    }
}
