//! Proving a certificate, or every entry of a certificate set, from the file and the models
//! alone: what `roaguard verify` does, and what `roaguard check` does before it trusts a file
//! whose digest it was not given.

use crate::error::Error;
use crate::verify::VerifyReport;
use roaguard_shared::Certificate;

/// The model a certificate is checked against: `given` (a built-in name or a model file),
/// else the built-in model the certificate names. The name a file carries is never opened as
/// a path: a certificate of a model file needs `given`.
pub fn model_spec(cert: &Certificate, given: Option<&str>) -> Result<String, Error> {
    match given {
        Some(g) => Ok(g.to_string()),
        None => {
            let name = cert.model_name.as_str();
            roaguard_models::catalog::check_builtin_name(name).map_err(|e| {
                Error::Other(format!(
                    "the certificate names model '{name}': {e}; pass --model FILE with the model file it was certified for"
                ))
            })?;
            Ok(name.to_string())
        }
    }
}

/// Proves `cert` against its model ([`model_spec`]) in exact arithmetic: the polynomial
/// conditions for a polynomial model, the remainder conditions for a non-polynomial one.
/// Returns the report and the model fingerprint to show.
pub fn prove_certificate(
    cert: &Certificate,
    given: Option<&str>,
) -> Result<(VerifyReport, u64), Error> {
    let spec = model_spec(cert, given)?;
    match roaguard_models::load_nonpoly(&spec).map_err(|e| Error::Other(e.to_string()))? {
        Some(m) => Ok((
            crate::nonpoly::verify_exact(cert, &m)?,
            cert.model_fingerprint(),
        )),
        None => {
            let model =
                roaguard_models::load_model(&spec).map_err(|e| Error::Other(e.to_string()))?;
            Ok((crate::verify::verify(cert, &model)?, model.fingerprint()))
        }
    }
}

/// What proving one entry of a set found.
#[derive(Clone, Debug)]
pub struct EntryProof {
    /// Entry number, from 0.
    pub index: usize,
    /// The entry's cell, one `(lo, hi)` per scheduling variable.
    pub cell: Vec<(f64, f64)>,
    /// The model the entry names.
    pub model: String,
    /// The proof, when the entry decoded and named a model.
    pub report: Option<VerifyReport>,
    /// Why the entry is refused without a proof (it does not decode, names no built-in
    /// model, or its scheduling point lies outside its cell); `None` when it was tried.
    pub refused: Option<String>,
}

impl EntryProof {
    /// Proved, bound to its model, and at a point of its own cell.
    pub fn verified(&self) -> bool {
        self.refused.is_none() && self.report.as_ref().is_some_and(|r| r.verified)
    }
}

/// What proving every entry of a set found.
#[derive(Clone, Debug)]
pub struct SetProof {
    /// One per entry, in file order.
    pub entries: Vec<EntryProof>,
    /// The set digest (SHA-256 of the whole file, first 8 bytes little-endian), which
    /// `ScheduledSet::load_pinned` pins.
    pub digest: u64,
}

impl SetProof {
    /// Every entry proved, and the set has at least one.
    pub fn verified(&self) -> bool {
        !self.entries.is_empty() && self.entries.iter().all(EntryProof::verified)
    }
}

/// The scheduling values a built-in model name carries, one per variable of a cell of
/// `dims` variables (`None` where the name does not say): the trim speed of `NAME@SPEED`
/// is the first variable, a parameter value `[k=v]` the second; in a set of one variable
/// whose names carry no speed (a robust set, scheduled on the parameter) the parameter is
/// the first.
fn scheduling_point(name: &str, dims: usize) -> Vec<Option<f64>> {
    let (head, fixed) = match name.split_once('[') {
        Some((h, rest)) => (h, rest.strip_suffix(']')),
        None => (name, None),
    };
    let speed: Option<f64> = head.split_once('@').and_then(|(_, s)| s.parse().ok());
    let param: Option<f64> = fixed
        .and_then(|b| b.split(',').next())
        .and_then(|item| item.split_once('='))
        .and_then(|(_, v)| v.trim().parse().ok());
    match (dims, speed) {
        (1, None) => vec![param],
        (1, Some(_)) => vec![speed],
        _ => vec![speed, param],
    }
}

/// Proves every entry of the set file `bytes` against the built-in model it names, and
/// checks that the model's scheduling point (the name's trim speed and parameter values,
/// where it carries them) lies in the entry's cell. `progress` hears each entry as it is
/// done. A file that is not a well-formed set is an error.
pub fn prove_set(bytes: &[u8], mut progress: impl FnMut(&EntryProof)) -> Result<SetProof, Error> {
    let entries = roaguard_shared::set::decode_set(bytes).map_err(Error::Certificate)?;
    let mut proofs = Vec::new();
    for (index, e) in entries.enumerate() {
        let cell: Vec<(f64, f64)> = e.cell.iter().take(e.dims).copied().collect();
        let mut proof = EntryProof {
            index,
            cell: cell.clone(),
            model: String::new(),
            report: None,
            refused: None,
        };
        match roaguard_shared::decode(e.cert) {
            Err(err) => proof.refused = Some(format!("the certificate does not load: {err}")),
            Ok(cert) => {
                proof.model = cert.model_name.to_string();
                let point = scheduling_point(&proof.model, cell.len());
                let outside = point
                    .iter()
                    .zip(&cell)
                    .filter_map(|(v, c)| v.map(|v| (v, c)))
                    .find(|(v, (lo, hi))| !(*lo <= *v && *v < *hi));
                if let Some((v, (lo, hi))) = outside {
                    proof.refused = Some(format!(
                        "its model '{}' is at {v}, outside the entry's cell [{lo}, {hi})",
                        proof.model
                    ));
                } else {
                    match prove_certificate(&cert, None) {
                        Ok((r, _)) => proof.report = Some(r),
                        Err(err) => proof.refused = Some(err.to_string()),
                    }
                }
            }
        }
        progress(&proof);
        proofs.push(proof);
    }
    Ok(SetProof {
        entries: proofs,
        digest: roaguard_shared::certificate_digest(bytes),
    })
}

#[cfg(test)]
mod tests {
    use super::scheduling_point;

    #[test]
    fn scheduling_points_from_names() {
        assert_eq!(scheduling_point("gtm-sp-cubic@40", 1), vec![Some(40.0)]);
        assert_eq!(scheduling_point("gtm-sp-cubic", 1), vec![None]);
        assert_eq!(
            scheduling_point("gtm-sp-cubic@45[fpa=3]", 2),
            vec![Some(45.0), Some(3.0)]
        );
        // The nominal speed of a two-variable sweep: the parameter is still the second.
        assert_eq!(
            scheduling_point("rcam-sp-xcg[xcg=0.15]", 2),
            vec![None, Some(0.15)]
        );
        // A robust set is scheduled on the parameter alone.
        assert_eq!(
            scheduling_point("rcam-sp-xcg[xcg=0.25]", 1),
            vec![Some(0.25)]
        );
    }
}
