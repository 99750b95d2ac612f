//! Recorded replays for the emulated flight computer (`monitor/targets/cortex-m4`): state
//! sequences from the HIL scenarios (closed-loop responses inside, gusts across the
//! boundary, divergent upsets, faults) with the host's f64 and f32 verdicts. The firmware
//! replays them and must give the same verdicts.
//!
//! This test regenerates the replays from the committed certificates and requires the
//! committed files to be identical, so they never drift from the host's behaviour.
//! `ROAGUARD_BLESS=1 cargo test -p roaguard-tests --test replay_fixtures` rewrites them.
//!
//! File format (little-endian): `RPLY`, u32 state count n, u32 frame count, then per frame
//! n f64 (physical state) and two u8 verdict codes (f64 path, f32 path; codes as in the C
//! ABI: 0 invalid, 1 inside, 2 outside, 3 out of validity).

use roaguard_models::sim::{rk4_step, PolyField};
use roaguard_monitor::Monitor;
use roaguard_monitor_capi::verdict_code;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// The frames of one replay: closed-loop runs at 100 Hz from upsets of growing size (with
/// a gust in the middle of each), random states over and beyond the validity box, and
/// faults.
fn frames(cert: &[u8], model_name: &str) -> Vec<Vec<f64>> {
    let c = roaguard_shared::decode(cert).unwrap();
    let model = roaguard_models::builtin(model_name).unwrap();
    let n = c.dim();
    let field = PolyField::new(&model.f);
    let half: Vec<f64> = (0..n)
        .map(|i| (c.validity_hi[i] - c.validity_lo[i]) / 2.0)
        .collect();
    let mut seed = 42u64;
    let mut out = Vec::new();
    for run in 0..8 {
        let size = 0.05 + 0.08 * run as f64;
        let mut dx: Vec<f64> = (0..n)
            .map(|i| (lcg(&mut seed) - 0.5) * 2.0 * size * half[i])
            .collect();
        for frame in 0..120 {
            out.push(dx.iter().zip(&c.trim).map(|(d, t)| d + t).collect());
            rk4_step(&field, &mut dx, 0.01);
            if frame == 40 {
                dx[0] += 0.3 * half[0];
            }
            if dx.iter().any(|v| !v.is_finite() || v.abs() > 1e6) {
                break;
            }
        }
    }
    for _ in 0..200 {
        out.push(
            (0..n)
                .map(|i| c.trim[i] + (lcg(&mut seed) - 0.5) * 2.4 * half[i])
                .collect(),
        );
    }
    let mut fault = c.trim.to_vec();
    for v in [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -0.0,
        f64::MIN_POSITIVE,
    ] {
        fault[n - 1] = v;
        out.push(fault.clone());
    }
    out
}

fn encode_replay(cert: &[u8], states: &[Vec<f64>]) -> Vec<u8> {
    let m = Monitor::load_unverified(cert).unwrap();
    let n = m.dim();
    let mut b = b"RPLY".to_vec();
    b.extend_from_slice(&(n as u32).to_le_bytes());
    b.extend_from_slice(&(states.len() as u32).to_le_bytes());
    for x in states {
        for v in x {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let x32: Vec<f32> = x.iter().map(|v| *v as f32).collect();
        b.push(verdict_code(m.check(x).verdict) as u8);
        b.push(verdict_code(m.check_f32(&x32).verdict) as u8);
    }
    b
}

#[test]
fn committed_replays_match_the_host() {
    let bless = std::env::var("ROAGUARD_BLESS").is_ok();
    for (cert, model, replay) in [
        (
            "gtm-sp-cubic-N1-deg4.cert",
            "gtm-sp-cubic",
            "replay-gtm-sp-cubic-deg4.bin",
        ),
        ("gtm-long-deg2.cert", "gtm-long", "replay-gtm-long-deg2.bin"),
        (
            "f18-baseline-deg2.cert",
            "f18-baseline",
            "replay-f18-baseline-deg2.bin",
        ),
    ] {
        let bytes = std::fs::read(fixtures().join(cert)).unwrap();
        let data = encode_replay(&bytes, &frames(&bytes, model));
        let path = fixtures().join(replay);
        if bless {
            std::fs::write(&path, &data).unwrap();
        }
        let committed = std::fs::read(&path).unwrap_or_default();
        assert!(
            committed == data,
            "{} differs from the host's verdicts; rerun with ROAGUARD_BLESS=1 and commit",
            path.display()
        );
        // Every verdict kind occurs, so the replay exercises each path.
        let n = u32::from_le_bytes(data[4..8].try_into().unwrap()) as usize;
        let mut seen = [false; 4];
        for f in data[12..].chunks(8 * n + 2) {
            seen[f[8 * n] as usize] = true;
        }
        assert!(seen.iter().all(|s| *s), "{replay}: verdicts seen {seen:?}");
    }
}
