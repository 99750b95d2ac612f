//! `roaguard bench`: the seeds' lower-bound table, reproduced with the default options, and
//! written with the machine, the date and the commit to a results file.

use super::common::{load, resolve_shape};
use clap::Args;
use roaguard_certifier::certificate::{build_certificate, write_atomic};
use roaguard_certifier::job::{Event, Job, Start};
use roaguard_certifier::roa::options::degrees_up_to;
use roaguard_certifier::roa::RoaOptions;
use roaguard_certifier::shape::ShapeSpec;
use roaguard_certifier::verify::verify;
use std::fmt::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct BenchArgs {
    /// Run only the rows whose model name contains this text.
    #[arg(long)]
    only: Option<String>,
    /// V-s iterations per degree at most.
    #[arg(long, default_value_t = 100)]
    max_iter: usize,
    /// Results file to write (Markdown: the machine, date, commit and the table).
    #[arg(long, default_value = "bench-results.md")]
    out: PathBuf,
}

/// What the results file says about where they were measured.
fn provenance() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or("unknown".into(), |kb| format!("{:.1} GiB", kb / 1048576.0));
    let run = |cmd: &str, args: &[&str]| {
        std::process::Command::new(cmd)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit =
        run("git", &["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = run("git", &["status", "--porcelain", "--untracked-files=no"])
        .is_some_and(|s| !s.is_empty());
    let date = run("date", &["-u", "+%Y-%m-%d %H:%M UTC"]).unwrap_or_else(|| "unknown".into());
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    format!(
        "- machine: {cpu}, {cores} cores, {mem}\n- date: {date}\n- commit: {commit}{}\n- {} ; load average at the start {load}\n",
        if dirty { " (with uncommitted changes)" } else { "" },
        roaguard_certifier::certificate::CERTIFIER_VERSION
    )
}

pub fn cmd_bench(a: BenchArgs) -> Result<ExitCode, String> {
    // (model, shape, highest degree, paper lower bound, paper time)
    let rows: [(&str, &str, u32, f64, &str); 9] = [
        ("gtm-sp-cubic", "N1", 6, 1.76, "-"),
        ("gtm-sp-cubic", "N2", 6, 5.69, "-"),
        ("gtm-design", "D", 2, 0.21, "363 s"),
        ("gtm-design", "D", 4, 1.86, "7075 s"),
        ("gtm-long", "N", 6, 3.36, "-"),
        ("f18-baseline", "N", 2, 0.8921, "0.11 h"),
        ("f18-baseline", "N", 4, 2.006, "7.9 h"),
        ("f18-revised", "N", 2, 3.719, "0.11 h"),
        ("f18-revised", "N", 4, 4.299, "7.4 h"),
    ];
    let mut table = String::from(
        "| model | shape | degrees | our beta | paper beta | paper MC ceiling | iterations | SDPs | largest Gram: bound / solved | rows (bound) | certify s | paper time | post-solve check | exact proof (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let (mut total_certify, mut total_proof, mut total_sdps, mut proved, mut count) =
        (0.0, 0.0, 0usize, 0usize, 0usize);
    let header = provenance();
    log::info!(
        "bench: {} rows (results in {})",
        rows.len(),
        a.out.display()
    );
    for (name, shape, deg, paper, ptime) in rows {
        if a.only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let model = load(name)?;
        let (shape_name, matrix) = resolve_shape(&model, Some(&ShapeSpec::Named(shape.into())))?;
        let degrees = degrees_up_to(deg)?;
        let mc = model
            .published(&format!("beta_mc_{shape}"))
            .or_else(|| model.published("beta_mc"));
        let job = Job {
            model,
            shape_name,
            shape: matrix,
            options: RoaOptions {
                degrees: degrees.clone(),
                max_iterations: a.max_iter,
                ..RoaOptions::default()
            },
            start: Start::Fresh,
            checkpoint: None,
        };
        log::info!("bench: {name} {shape} degrees {degrees:?}");
        // The largest program's size as planned (Gram blocks from every monomial up to half
        // the degree; rows from every coefficient), beside the largest block solved.
        let mut planned = None;
        let run = job.run(|event| {
            if let Event::Started { size, .. } = event {
                planned = Some(size);
            }
        })?;
        let rep = &run.report;
        // The exact proof of the row's certificate, from the file's contents and the model
        // alone (what `roaguard verify` does).
        let proof = match (&run.result.best, rep.verified) {
            (Some(best), true) => {
                let cert = build_certificate(&run.model, best)?;
                let bytes = roaguard_certifier::certificate::to_bytes(&cert);
                let decoded =
                    roaguard_shared::decode(&bytes).map_err(|e| e.message().to_string())?;
                log::info!("bench: proving {name} {shape} exactly");
                let v = verify(&decoded, &run.model)?;
                Some((v.verified, v.wall_s))
            }
            _ => None,
        };
        count += 1;
        total_certify += rep.wall_s;
        total_sdps += rep.sdp_solves;
        if let Some((ok, t)) = proof {
            total_proof += t;
            proved += usize::from(ok);
        }
        let row = format!(
            "| {name} | {shape} | {} | {:.4} | {paper} | {} | {} | {} | {} / {} | {} | {:.1} | {ptime} | {} | {} |",
            degrees
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join("/"),
            rep.beta,
            mc.map_or("-".into(), |m| m.to_string()),
            rep.iterations,
            rep.sdp_solves,
            planned.map_or("-".into(), |p| p.gram.to_string()),
            rep.sdp_max_gram,
            planned.map_or("-".into(), |p| p.rows.to_string()),
            rep.wall_s,
            if rep.verified { "passed" } else { "FAILED" },
            match proof {
                Some((true, t)) => format!("proved ({t:.1})"),
                Some((false, t)) => format!("NOT PROVED ({t:.1})"),
                None => "no certificate".into(),
            }
        );
        println!("{row}");
        let _ = writeln!(table, "{row}");
        let total = format!(
            "| total ({count} rows) | | | | | | | {total_sdps} | | | {total_certify:.1} | | | {proved} of {count} proved ({total_proof:.1}) |\n"
        );
        // Written after every row, so that an interrupted bench keeps what it measured.
        let text = format!(
            "# roaguard bench\n\n{header}- command: `{}`\n\n{table}{total}",
            std::env::args().collect::<Vec<_>>().join(" ")
        );
        write_atomic(&a.out, text.as_bytes()).map_err(|e| format!("{}: {e}", a.out.display()))?;
    }
    log::info!("results written: {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}
