//! Envelope sweeps: one certificate per trim point (a trim speed, or a speed and a second
//! scheduling variable such as the flight-path angle or the centre of gravity), assembled
//! into a certificate set file the monitor's
//! [`ScheduledSet`](../../roaguard_monitor/struct.ScheduledSet.html) loads.
//!
//! Each trim point is an independent job, so a sweep can be split into shards (`K/N`: the
//! points whose index is `K-1` modulo `N`) and run by a batch scheduler's array jobs; the
//! set file is assembled once every point's certificate is in the output folder.
//!
//! **What a band means.** Each certificate is a proof about the model trimmed at exactly
//! its speed. The set gives it the band of speeds nearer to it than to its neighbours
//! (half a step beyond the ends): a scheduling choice, as in any gain-scheduled design, not
//! part of the proof.

use crate::error::Error;
use std::path::{Path, PathBuf};

/// Values from `a:b:step` (inclusive) or a comma-separated list; sorted, distinct. `flag`
/// names the option in errors.
pub fn parse_values(spec: &str, flag: &str) -> Result<Vec<f64>, String> {
    let bad = |why: &str| format!("{flag} '{spec}': {why} (expected a:b:step or v1,v2,...)");
    let mut v: Vec<f64> = if let Some((a, rest)) = spec.split_once(':') {
        let (b, step) = rest.split_once(':').ok_or_else(|| bad("missing step"))?;
        let parse = |s: &str| s.trim().parse::<f64>().map_err(|e| bad(&e.to_string()));
        let (a, b, step) = (parse(a)?, parse(b)?, parse(step)?);
        if !(step > 0.0 && b >= a && ((b - a) / step) < 1000.0) {
            return Err(bad("need a <= b, step > 0 and at most 1000 points"));
        }
        let n = ((b - a) / step + 1e-9).floor() as usize;
        // Rounded to 12 significant digits, so that 0.1 steps read back as written.
        (0..=n)
            .map(|k| {
                let x = a + step * k as f64;
                roaguard_models::poly::format_sig(x, 12)
                    .parse()
                    .unwrap_or(x)
            })
            .collect()
    } else {
        spec.split(',')
            .map(|s| s.trim().parse::<f64>().map_err(|e| bad(&e.to_string())))
            .collect::<Result<_, _>>()?
    };
    if v.iter().any(|x| !x.is_finite()) {
        return Err(bad("values must be finite"));
    }
    v.sort_by(f64::total_cmp);
    if let Some(w) = v.windows(2).find(|w| w[0] == w[1]) {
        return Err(bad(&format!("the value {} is given twice", w[0])));
    }
    if v.is_empty() {
        return Err(bad("no values"));
    }
    Ok(v)
}

/// Trim speeds from `a:b:step` (inclusive) or a comma-separated list; sorted, distinct.
pub fn parse_speeds(spec: &str) -> Result<Vec<f64>, String> {
    let v = parse_values(spec, "--speeds")?;
    if v.iter().any(|x| *x <= 0.0) {
        return Err(format!("--speeds '{spec}': speeds must be positive"));
    }
    Ok(v)
}

/// A sweep's grid: the trim speeds, and optionally a second scheduling variable with its
/// values (`fpa` in degrees for the GTM short-period and longitudinal models, `xcg` in cbar for the RCAM models
/// with uncertain centre of gravity). Points are speed-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Trim speeds (the model's speed unit).
    pub speeds: Vec<f64>,
    /// The second variable's name and values.
    pub second: Option<(String, Vec<f64>)>,
}

/// One point of a [`Grid`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridPoint {
    /// Trim speed.
    pub speed: f64,
    /// The second variable's value.
    pub second: Option<f64>,
}

impl Grid {
    /// `--speeds` and, when given, `--second NAME=VALUES`.
    pub fn parse(speeds: &str, second: Option<&str>) -> Result<Grid, String> {
        let speeds = parse_speeds(speeds)?;
        let second = match second {
            None => None,
            Some(spec) => {
                let (name, values) = spec.split_once('=').ok_or_else(|| {
                    format!("--second '{spec}': expected NAME=VALUES, e.g. fpa=-2:2:2 or xcg=0.15:0.31:0.08")
                })?;
                let name = name.trim();
                if !matches!(name, "fpa" | "xcg") {
                    return Err(format!(
                        "--second '{spec}': no scheduling variable '{name}' (fpa: flight-path angle in degrees, the GTM short-period and longitudinal models; xcg: centre of gravity in cbar, rcam-sp-xcg and rcam-long-xcg)"
                    ));
                }
                Some((name.to_string(), parse_values(values, "--second")?))
            }
        };
        Ok(Grid { speeds, second })
    }

    /// The number of scheduling variables (1 or 2).
    pub fn dims(&self) -> usize {
        1 + usize::from(self.second.is_some())
    }

    /// Every point, speed-major.
    pub fn points(&self) -> Vec<GridPoint> {
        let seconds: Vec<Option<f64>> = match &self.second {
            None => vec![None],
            Some((_, w)) => w.iter().map(|x| Some(*x)).collect(),
        };
        self.speeds
            .iter()
            .flat_map(|&speed| {
                seconds
                    .iter()
                    .map(move |&second| GridPoint { speed, second })
            })
            .collect()
    }

    /// Each point's cell: per variable, its band of values nearer to it than to its
    /// neighbours (half a step beyond the ends; see [`bands`]).
    pub fn cells(&self) -> Vec<Vec<(f64, f64)>> {
        let vb = bands(&self.speeds);
        let wb = self.second.as_ref().map(|(_, w)| bands(w));
        vb.iter()
            .flat_map(|v| match &wb {
                None => vec![vec![*v]],
                Some(wb) => wb.iter().map(|w| vec![*v, *w]).collect(),
            })
            .collect()
    }

    /// The model name of a point, as the catalog spells it (`gtm-sp-cubic@45`,
    /// `gtm-sp-cubic@45[fpa=2]`, `rcam-sp-xcg@85[xcg=0.23]`).
    pub fn point_model(&self, base: &str, p: GridPoint) -> String {
        match (&self.second, p.second) {
            (Some((name, _)), Some(w)) => format!("{base}@{}[{name}={w}]", p.speed),
            _ => format!("{base}@{}", p.speed),
        }
    }

    /// The file of a point in the output folder (`gtm-sp-cubic@45_fpa=2.cert`).
    pub fn point_file(&self, dir: &Path, base: &str, p: GridPoint, ext: &str) -> PathBuf {
        match (&self.second, p.second) {
            (Some((name, _)), Some(w)) => dir.join(format!("{base}@{}_{name}={w}.{ext}", p.speed)),
            _ => dir.join(format!("{base}@{}.{ext}", p.speed)),
        }
    }
}

/// `K/N` (1-based) as `(K - 1, N)`.
pub fn parse_shard(spec: &str) -> Result<(usize, usize), Error> {
    let bad = || format!("--shard '{spec}': expected K/N with 1 <= K <= N");
    let (k, n) = spec.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || k > n {
        return Err(bad().into());
    }
    Ok((k - 1, n))
}

/// The indices of `count` points that shard `(k, n)` runs.
pub fn shard_indices(count: usize, shard: (usize, usize)) -> Vec<usize> {
    (0..count).filter(|i| i % shard.1 == shard.0).collect()
}

/// The band `[lo, hi)` of each speed: up to the midpoints with its neighbours, and half a
/// step (or half the speed's distance to its only neighbour) beyond the ends. A single
/// speed gets `[0.99 v, 1.01 v)`.
pub fn bands(speeds: &[f64]) -> Vec<(f64, f64)> {
    let n = speeds.len();
    if n == 1 {
        return vec![(0.99 * speeds[0], 1.01 * speeds[0])];
    }
    (0..n)
        .map(|i| {
            let lo = if i == 0 {
                speeds[0] - 0.5 * (speeds[1] - speeds[0])
            } else {
                0.5 * (speeds[i - 1] + speeds[i])
            };
            let hi = if i == n - 1 {
                speeds[n - 1] + 0.5 * (speeds[n - 1] - speeds[n - 2])
            } else {
                0.5 * (speeds[i] + speeds[i + 1])
            };
            (lo, hi)
        })
        .collect()
}

/// Whether a sweep point is finished, from its files.
pub enum PointStatus {
    /// Its certificate decodes, is bound to the point's model, and its report was made with
    /// the same options: a resumed shard need not compute it again.
    Done(Box<roaguard_shared::Certificate>),
    /// No certificate file.
    Missing(PathBuf),
    /// A file is there but does not finish the point (corrupt, another model, stale
    /// options, no report): the reason.
    Invalid(String),
}

impl PointStatus {
    /// Why the point is not done (`None` when it is).
    pub fn reason(&self) -> Option<String> {
        match self {
            PointStatus::Done(_) => None,
            PointStatus::Missing(p) => Some(format!("{}: missing", p.display())),
            PointStatus::Invalid(why) => Some(why.clone()),
        }
    }
}

/// The status of a sweep point whose certificate is `cert_path` and report `report_path`,
/// for `model` and `options`: done only when the certificate is bound to `model`, proved
/// again in exact arithmetic, and was made with `options`.
pub fn point_status(
    cert_path: &Path,
    report_path: &Path,
    model: &roaguard_models::PolyModel,
    options: &crate::roa::RoaOptions,
) -> PointStatus {
    if !cert_path.exists() {
        return PointStatus::Missing(cert_path.to_path_buf());
    }
    let cert = match crate::certificate::read_certificate(cert_path) {
        Ok(c) => c,
        Err(e) => {
            return PointStatus::Invalid(format!(
                "{}: not a valid certificate ({e})",
                cert_path.display()
            ))
        }
    };
    let why = crate::certificate::binding_mismatches(&cert, model);
    if !why.is_empty() {
        return PointStatus::Invalid(format!(
            "{}: not for model '{}' ({})",
            cert_path.display(),
            model.name,
            why.join("; ")
        ));
    }
    // A file on disk is proved again before it goes into a set: it may have been edited.
    match crate::verify::verify(&cert, model) {
        Ok(r) if r.verified => {}
        Ok(r) => {
            let failed: Vec<String> = r
                .conditions
                .iter()
                .filter(|c| !c.verified)
                .map(|c| c.name.clone())
                .collect();
            return PointStatus::Invalid(format!(
                "{}: does not verify ({} not proved)",
                cert_path.display(),
                failed.join(", ")
            ));
        }
        Err(e) => {
            return PointStatus::Invalid(format!("{}: does not verify ({e})", cert_path.display()))
        }
    }
    let made_with = std::fs::read_to_string(report_path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|j| j.get("options").cloned())
        .and_then(|o| serde_json::from_value::<crate::roa::RoaOptions>(o).ok());
    match made_with {
        Some(o) if &o == options => PointStatus::Done(Box::new(cert)),
        Some(_) => PointStatus::Invalid(format!(
            "{}: made with other options",
            report_path.display()
        )),
        None => PointStatus::Invalid(format!("{}: missing or unreadable", report_path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_shards_and_bands() {
        assert_eq!(parse_speeds("30:40:5").unwrap(), vec![30.0, 35.0, 40.0]);
        assert_eq!(parse_speeds("45, 35,40").unwrap(), vec![35.0, 40.0, 45.0]);
        assert!(parse_speeds("45, 35,40,40")
            .unwrap_err()
            .contains("the value 40 is given twice"));
        assert!(parse_speeds("40:30:5").is_err());
        assert!(parse_speeds("30:40:0").is_err());
        assert!(parse_speeds("-5,10").is_err());
        assert!(parse_speeds("abc").unwrap_err().contains("--speeds"));
        assert_eq!(parse_shard("2/3").unwrap(), (1, 3));
        assert!(parse_shard("0/3").is_err() && parse_shard("4/3").is_err());
        // Every point is in exactly one shard.
        let mut all: Vec<usize> = (0..3).flat_map(|k| shard_indices(10, (k, 3))).collect();
        all.sort();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(
            bands(&[30.0, 40.0, 45.0]),
            vec![(25.0, 35.0), (35.0, 42.5), (42.5, 47.5)]
        );
        assert_eq!(bands(&[50.0]), vec![(49.5, 50.5)]);
    }
}
