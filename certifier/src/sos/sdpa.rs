//! Writing an [`SosProgram`] in the SDPA sparse format (`.dat-s`), so that the same SDP can
//! be handed to another solver (CSDP, SDPA, SeDuMi's `fromsdpa`) for a cross-check or a
//! timing comparison.
//!
//! SDPA's primal form is `max tr(C X)  s.t.  tr(A_i X) = a_i,  X >= 0` with `X` block
//! diagonal. Free scalars (V's coefficients in a V step, levels) are first eliminated
//! through equalities they appear in where possible ([`eliminate_free`]). The blocks written
//! are: one per Gram matrix, `X_g = Q_g - margin I`, in the program's order, then one
//! diagonal (LP) block holding, in order, each remaining free scalar twice (`y = u - w`,
//! `u, w >= 0`; variable Gram margins are among them), and one slack per `>= 0`
//! constraint. Every coefficient-matching row and explicit equality left after the
//! elimination is one
//! constraint `i`; each `>= 0` constraint `e(y) >= 0` becomes `e(y) - s = 0`. The objective
//! `min c'y` becomes `max -c'y` (its constant is dropped). SDPA lists the upper triangle of
//! each symmetric `A_i`, so a term `a Q_jk` with `j < k` is the entry `a / 2`.

use super::{AffExpr, Margin, SosProgram, VarId};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Where a decision variable of the program lives in the SDPA problem.
#[derive(Clone, Copy)]
enum Slot {
    /// Entry `(i, j)` (0-based, `i <= j`) of Gram block `g`, with the block's margin.
    Gram { g: usize, i: usize, j: usize },
    /// A free scalar: LP entries `pos` (u) and `pos + 1` (w), 0-based.
    Free { pos: usize },
    /// A free scalar eliminated through an equality (see [`SdpaLayout::eliminated`]).
    Eliminated,
}

/// How the program's decision variables sit in the SDPA problem written by
/// [`SosProgram::to_sdpa`]; maps an SDPA primal solution back to the decision vector.
pub struct SdpaLayout {
    slots: Vec<Slot>,
    /// Sizes of the Gram blocks, then (if any) the LP block's length, as written.
    blocks: Vec<usize>,
    /// The free scalars eliminated before writing, in order, each with its value as an
    /// affine expression in the variables left (and in those eliminated after it).
    eliminated: Vec<(VarId, AffExpr)>,
}

impl SdpaLayout {
    /// The decision vector `y` of the program from an SDPA primal solution `X`, given as
    /// its upper-triangle entries `(block, i, j, value)` (1-based, as in a solution file).
    /// Entries not listed are zero.
    pub fn decision(&self, prog: &SosProgram, x: &[(usize, usize, usize, f64)]) -> Vec<f64> {
        let mut dense: Vec<Vec<f64>> = self
            .blocks
            .iter()
            .enumerate()
            .map(|(b, &k)| {
                if b < prog.grams.len() {
                    vec![0.0; k * k]
                } else {
                    vec![0.0; k]
                }
            })
            .collect();
        for &(b, i, j, v) in x {
            let (Some(blk), Some(i), Some(j)) =
                (b.checked_sub(1), i.checked_sub(1), j.checked_sub(1))
            else {
                continue;
            };
            let Some(m) = dense.get_mut(blk) else {
                continue;
            };
            let k = self.blocks[blk];
            if blk < prog.grams.len() {
                if i < k && j < k {
                    m[i * k + j] = v;
                    m[j * k + i] = v;
                }
            } else if i == j && i < k {
                m[i] = v;
            }
        }
        let lp = prog.grams.len();
        let free = |pos: usize| dense[lp][pos] - dense[lp][pos + 1];
        let mut y: Vec<f64> = self
            .slots
            .iter()
            .map(|s| match *s {
                Slot::Eliminated => 0.0,
                Slot::Free { pos } => free(pos),
                Slot::Gram { g, i, j } => {
                    let k = self.blocks[g];
                    let shift = match (i == j, prog.grams[g].margin) {
                        (false, _) => 0.0,
                        (true, Margin::Fixed(m)) => m,
                        (true, Margin::Var(t)) => match self.slots[t] {
                            Slot::Free { pos } => free(pos),
                            _ => 0.0,
                        },
                    };
                    dense[g][i * k + j] + shift
                }
            })
            .collect();
        // Each definition refers only to variables kept or eliminated later.
        for (k, def) in self.eliminated.iter().rev() {
            y[*k] = def.eval(&y);
        }
        y
    }
}

impl SosProgram {
    /// The program in SDPA sparse format (see the module documentation for the layout), and
    /// the layout that maps a solution back.
    pub fn to_sdpa(&self) -> (String, SdpaLayout) {
        let (problem, layout) = self.to_sdpa_problem();
        (problem.to_text(self.grams.len()), layout)
    }

    /// The program in SDPA's primal form (see the module documentation for the layout), and
    /// the layout that maps a solution back.
    pub fn to_sdpa_problem(&self) -> (SdpaProblem, SdpaLayout) {
        let n = self.n_decision;
        let mut slot: Vec<Option<Slot>> = vec![None; n];
        for (g, block) in self.grams.iter().enumerate() {
            let k = block.size();
            for j in 0..k {
                for i in 0..=j {
                    slot[block.var(i, j)] = Some(Slot::Gram { g, i, j });
                }
            }
        }
        let mut equalities = self.matching_rows();
        equalities.extend(self.equalities.iter().cloned());
        let mut nonnegatives = self.nonnegatives.clone();
        let mut objective = self.objective.clone();
        // Free scalars that are Gram margins cannot be eliminated (they sit on diagonals).
        let margin_vars: Vec<VarId> = self
            .grams
            .iter()
            .filter_map(|g| match g.margin {
                Margin::Var(t) => Some(t),
                Margin::Fixed(_) => None,
            })
            .collect();
        let candidates: Vec<VarId> = (0..n)
            .filter(|&k| slot[k].is_none() && !margin_vars.contains(&k))
            .collect();
        let eliminated = eliminate_free(
            &candidates,
            &mut equalities,
            &mut nonnegatives,
            &mut objective,
        );
        for (k, _) in &eliminated {
            slot[*k] = Some(Slot::Eliminated);
        }
        let mut lp_len = 0;
        let slot: Vec<Slot> = slot
            .into_iter()
            .map(|s| {
                s.unwrap_or_else(|| {
                    lp_len += 2;
                    Slot::Free { pos: lp_len - 2 }
                })
            })
            .collect();
        let first_slack = lp_len;
        lp_len += nonnegatives.len();
        let lp_block = self.grams.len() + 1;
        // Constraint rows: (affine expression, index of its slack if any). Equalities left
        // without variables are dropped: the pivots (emptied), and any that elimination
        // reduced to a constant (if that constant is not zero the program is infeasible, and
        // the post-solve check, which tests the original constraints, rejects the answer).
        let mut rows: Vec<(&AffExpr, Option<usize>)> = equalities
            .iter()
            .filter(|e| !e.linear.is_empty())
            .map(|e| (e, None))
            .collect();
        rows.extend(
            nonnegatives
                .iter()
                .enumerate()
                .map(|(k, e)| (e, Some(first_slack + k))),
        );
        let mut w = Entries {
            map: BTreeMap::new(),
            slot: &slot,
            prog: self,
            lp_block,
        };
        let mut rhs = Vec::with_capacity(rows.len());
        for (r, (e, slack)) in rows.iter().enumerate() {
            let mut moved = 0.0;
            for (var, a) in &e.linear {
                moved += w.put(r + 1, *var, *a);
            }
            if let Some(s) = slack {
                w.add(r + 1, lp_block, *s, *s, -1.0);
            }
            rhs.push(-e.constant - moved);
        }
        for (var, c) in &objective.linear {
            w.put(0, *var, -c);
        }
        let mut blocks: Vec<i64> = self.grams.iter().map(|g| g.size() as i64).collect();
        let mut layout_blocks: Vec<usize> = self.grams.iter().map(|g| g.size()).collect();
        if lp_len > 0 {
            blocks.push(-(lp_len as i64));
            layout_blocks.push(lp_len);
        }
        (
            SdpaProblem {
                rhs,
                blocks,
                entries: w.map,
            },
            SdpaLayout {
                slots: slot,
                blocks: layout_blocks,
                eliminated,
            },
        )
    }
}

/// An SDP in SDPA's primal form `max tr(C X)  s.t.  tr(A_i X) = rhs_i,  X >= 0`, as
/// [`SosProgram::to_sdpa_problem`] builds it: what the SDPA file holds, before formatting.
pub struct SdpaProblem {
    /// The right side `rhs_i` of each constraint row `i = 1..`, in order.
    pub rhs: Vec<f64>,
    /// Block sizes in order; a negative size is a diagonal (LP) block of that length.
    pub blocks: Vec<i64>,
    /// The nonzero entries of the upper triangles, keyed by (matrix, block, i, j), all
    /// 1-based but the matrix (0 is `C`, `i` is `A_i`), in that order.
    pub entries: BTreeMap<(usize, usize, usize, usize), f64>,
}

impl SdpaProblem {
    /// The values a block of size `k` holds densely: `k^2` for a matrix block, `|k|` for a
    /// diagonal (negative `k`) one.
    pub fn dense_len(k: i64) -> usize {
        let n = k.unsigned_abs() as usize;
        if k < 0 {
            n
        } else {
            n * n
        }
    }

    /// The problem as SDPA sparse text (`.dat-s`), its title naming the Gram blocks.
    pub fn to_text(&self, gram_blocks: usize) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "\"roaguard SOS program: {gram_blocks} Gram blocks\"");
        let _ = writeln!(out, "{}", self.rhs.len());
        let _ = writeln!(out, "{}", self.blocks.len());
        let sizes: Vec<String> = self.blocks.iter().map(|k| k.to_string()).collect();
        let _ = writeln!(out, "{}", sizes.join(" "));
        let rhs: Vec<String> = self.rhs.iter().map(|v| format!("{v:.17e}")).collect();
        let _ = writeln!(out, "{}", rhs.join(" "));
        for ((mat, block, i, j), v) in &self.entries {
            let _ = writeln!(out, "{mat} {block} {i} {j} {v:.17e}");
        }
        out
    }
}

/// Relative size below which a coefficient is not taken as a pivot in [`eliminate_free`].
const PIVOT_THRESHOLD: f64 = 0.1;

/// Eliminates free scalars through the equalities `e = 0` they appear in, so that they need
/// not be split into two nonnegative parts (a split leaves a free direction `u + d, w + d`
/// that makes the dual degenerate; CSDP then stalls). For each candidate in turn (fewest
/// appearances first) the pivot is the sparsest equality whose coefficient of it is at least
/// [`PIVOT_THRESHOLD`] of that equality's largest; the variable's value from that equality is
/// substituted into every other equality, `>= 0` row and the objective, and the equality is
/// emptied. Returns the eliminated variables with their values, in elimination order.
fn eliminate_free(
    candidates: &[VarId],
    equalities: &mut [AffExpr],
    nonnegatives: &mut [AffExpr],
    objective: &mut AffExpr,
) -> Vec<(VarId, AffExpr)> {
    use std::collections::{BTreeSet, HashMap};
    let is_candidate: std::collections::HashSet<VarId> = candidates.iter().copied().collect();
    let mut occurs: HashMap<VarId, BTreeSet<usize>> = HashMap::new();
    for (r, e) in equalities.iter().enumerate() {
        for k in e.linear.keys().filter(|k| is_candidate.contains(k)) {
            occurs.entry(*k).or_default().insert(r);
        }
    }
    let mut order: Vec<VarId> = candidates.to_vec();
    order.sort_by_key(|k| occurs.get(k).map_or(0, |s| s.len()));
    let mut out = Vec::new();
    for k in order {
        let Some(rows) = occurs.get(&k).cloned() else {
            continue;
        };
        let pivot = rows
            .iter()
            .filter(|&&r| {
                let e = &equalities[r];
                let a = e.linear.get(&k).map_or(0.0, |a| a.abs());
                let big = e.linear.values().fold(0.0f64, |m, v| m.max(v.abs()));
                a > 0.0 && a >= PIVOT_THRESHOLD * big
            })
            .min_by_key(|&&r| equalities[r].linear.len())
            .copied();
        let Some(p) = pivot else {
            continue;
        };
        let row = std::mem::take(&mut equalities[p]);
        // y_k = -(row - a y_k) / a
        let mut def = AffExpr::default();
        def.add_scaled(&row, -1.0 / row.linear[&k]);
        def.linear.remove(&k);
        for r in rows.iter().copied().filter(|&r| r != p) {
            let c = equalities[r].linear.remove(&k).unwrap_or(0.0);
            equalities[r].add_scaled(&def, c);
            for j in def.linear.keys().filter(|j| is_candidate.contains(j)) {
                occurs.entry(*j).or_default().insert(r);
            }
        }
        for e in nonnegatives
            .iter_mut()
            .chain(std::iter::once(&mut *objective))
        {
            if let Some(c) = e.linear.remove(&k) {
                e.add_scaled(&def, c);
            }
        }
        for j in row.linear.keys() {
            if let Some(s) = occurs.get_mut(j) {
                s.remove(&p);
            }
        }
        occurs.remove(&k);
        out.push((k, def));
    }
    out
}

/// The entries of the SDPA matrices, keyed by (matrix, block, i, j), 1-based as SDPA wants;
/// matrix 0 is `C`.
struct Entries<'a> {
    map: BTreeMap<(usize, usize, usize, usize), f64>,
    slot: &'a [Slot],
    prog: &'a SosProgram,
    lp_block: usize,
}

impl Entries<'_> {
    /// Adds `v` at 0-based `(i, j)` of `block` (1-based) of matrix `mat`.
    fn add(&mut self, mat: usize, block: usize, i: usize, j: usize, v: f64) {
        if v != 0.0 {
            *self.map.entry((mat, block, i + 1, j + 1)).or_insert(0.0) += v;
        }
    }

    /// Adds `a y_var` to matrix `mat`; returns the constant this moves to the right side
    /// (`a margin` for a diagonal Gram entry with a fixed margin).
    fn put(&mut self, mat: usize, var: VarId, a: f64) -> f64 {
        match self.slot[var] {
            // Substituted away before writing: it appears in no row.
            Slot::Eliminated => 0.0,
            Slot::Free { pos } => {
                self.add_free(mat, pos, a);
                0.0
            }
            Slot::Gram { g, i, j } if i == j => {
                self.add(mat, g + 1, i, i, a);
                match self.prog.grams[g].margin {
                    Margin::Fixed(m) => a * m,
                    Margin::Var(t) => {
                        if let Slot::Free { pos } = self.slot[t] {
                            self.add_free(mat, pos, a);
                        }
                        0.0
                    }
                }
            }
            Slot::Gram { g, i, j } => {
                self.add(mat, g + 1, i, j, 0.5 * a);
                0.0
            }
        }
    }

    /// Adds `a (u - w)` for the free scalar at LP entries `pos`, `pos + 1`.
    fn add_free(&mut self, mat: usize, pos: usize, a: f64) {
        self.add(mat, self.lp_block, pos, pos, a);
        self.add(mat, self.lp_block, pos + 1, pos + 1, -a);
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use roaguard_models::Poly;

    #[test]
    fn writes_a_univariate_program() {
        // max t s.t. x^2 + x + 1 - t in SOS: one Gram block of size 2 (basis 1, x; the odd
        // term keeps it whole), one free t.
        let p = Poly::from_terms(1, &[(vec![2], 1.0), (vec![1], 1.0), (vec![0], 1.0)]);
        let (prog, _) = lower_bound_program(&p);
        let (s, _) = prog.to_sdpa();
        let lines: Vec<&str> = s.lines().collect();
        // 3 matching rows (1, x, x^2); t is eliminated through the first (t = 1 - Q_00),
        // so 2 rows and one block (the Gram block of size 2) are left, no LP block.
        assert_eq!(lines[1], "2");
        assert_eq!(lines[2], "1");
        assert_eq!(lines[3], "2");
        // Objective: max t = max (1 - Q_00), written as C_00 = -1.
        assert!(lines.contains(&"0 1 1 1 -1.00000000000000000e0"), "{s}");
    }
}
