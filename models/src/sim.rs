//! Simulation: an adaptive Dormand-Prince 5(4) integrator with error control and a
//! fixed-step RK4 for frame-rate loops, over any [`Dynamics`], with divergence detection.

use crate::mono::Mono;
use crate::poly::Poly;

/// A continuous-time vector field `xdot = f(x)` (polynomial or not).
pub trait Dynamics {
    /// State dimension.
    fn dim(&self) -> usize;
    /// Writes `f(x)` into `dx`.
    fn rhs(&self, x: &[f64], dx: &mut [f64]);
}

/// A polynomial vector field compiled for fast evaluation: the distinct monomials are
/// evaluated once from a table of powers, then combined per output.
#[derive(Clone, Debug)]
pub struct PolyField {
    n: usize,
    monos: Vec<Vec<u32>>,
    /// `(output, monomial index, coefficient)`.
    terms: Vec<(usize, usize, f64)>,
    max_exp: u32,
}

impl PolyField {
    /// Compiles the field `f` (one polynomial per state).
    pub fn new(f: &[Poly]) -> PolyField {
        let n = f.len();
        let mut index: std::collections::BTreeMap<Mono, usize> = Default::default();
        let mut monos = Vec::new();
        let mut terms = Vec::new();
        let mut max_exp = 0;
        for (i, p) in f.iter().enumerate() {
            assert_eq!(p.nvars(), n, "field must be square");
            for (m, c) in p.terms() {
                let k = *index.entry(m).or_insert_with(|| {
                    monos.push(m.exponents(n));
                    monos.len() - 1
                });
                max_exp = max_exp.max((0..n).map(|v| m.exp(v)).max().unwrap_or(0));
                terms.push((i, k, c));
            }
        }
        PolyField {
            n,
            monos,
            terms,
            max_exp,
        }
    }
}

impl Dynamics for PolyField {
    fn dim(&self) -> usize {
        self.n
    }
    fn rhs(&self, x: &[f64], dx: &mut [f64]) {
        // Small tables live on the stack (no allocation per evaluation); large ones fall
        // back to the heap.
        const POW_CAP: usize = crate::mono::MAX_VARS * 16;
        const VAL_CAP: usize = 512;
        let n = self.n;
        let stride = self.max_exp as usize + 1;
        let mut pow_stack = [0.0f64; POW_CAP];
        let mut pow_heap = Vec::new();
        let pow: &mut [f64] = if n * stride <= POW_CAP {
            &mut pow_stack[..n * stride]
        } else {
            pow_heap.resize(n * stride, 0.0);
            &mut pow_heap
        };
        for i in 0..n {
            pow[i * stride] = 1.0;
            for e in 1..stride {
                pow[i * stride + e] = pow[i * stride + e - 1] * x[i];
            }
        }
        let mut val_stack = [0.0f64; VAL_CAP];
        let mut val_heap = Vec::new();
        let vals: &mut [f64] = if self.monos.len() <= VAL_CAP {
            &mut val_stack[..self.monos.len()]
        } else {
            val_heap.resize(self.monos.len(), 0.0);
            &mut val_heap
        };
        for (v, m) in vals.iter_mut().zip(&self.monos) {
            *v = m
                .iter()
                .enumerate()
                .map(|(i, &e)| pow[i * stride + e as usize])
                .product();
        }
        dx.iter_mut().for_each(|d| *d = 0.0);
        for &(i, k, c) in &self.terms {
            dx[i] += c * vals[k];
        }
    }
}

/// How a simulation ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The state entered the convergence ball and stayed there to the end.
    Converged,
    /// The state left the escape region (or the escape test fired): a divergent trajectory.
    Diverged,
    /// The state became NaN or infinite, or the step size collapsed: treated as divergent.
    Blowup,
    /// The final time was reached without converging or diverging.
    Undecided,
}

/// Options for [`simulate`].
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// Final time (s).
    pub t_end: f64,
    /// Relative error tolerance per step.
    pub rtol: f64,
    /// Absolute error tolerance per step.
    pub atol: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// Escape: the run is divergent once `max_i |x_i| / escape_radius_i > 1`.
    pub escape_radius: Vec<f64>,
    /// Convergence: the run has converged once `max_i |x_i| / converge_radius_i < 1`.
    pub converge_radius: Vec<f64>,
    /// Convergence also once `x'Px < c` for this `(P row-major, c)` (a level set known to
    /// lie in the region of attraction, for example).
    pub converge_level_set: Option<(Vec<f64>, f64)>,
    /// Record every accepted step.
    pub record: bool,
    /// Give up (outcome [`Outcome::Undecided`]) after this many attempted steps: bounds the
    /// cost of stiff runs that neither converge nor escape.
    pub max_steps: usize,
}

impl SimOptions {
    /// Defaults for an `n`-state model: 30 s, rtol 1e-6, atol 1e-9, escape at 1e3,
    /// convergence at 1e-6 (in the model's own units), at most 200,000 steps.
    pub fn new(n: usize) -> SimOptions {
        SimOptions {
            t_end: 30.0,
            rtol: 1e-6,
            atol: 1e-9,
            h_max: 0.1,
            escape_radius: vec![1e3; n],
            converge_radius: vec![1e-6; n],
            converge_level_set: None,
            record: false,
            max_steps: 200_000,
        }
    }
}

/// The result of a simulation.
#[derive(Clone, Debug)]
pub struct SimResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Time reached.
    pub t: f64,
    /// Final state.
    pub x: Vec<f64>,
    /// Accepted steps `(t, x)` when recording (the initial point included).
    pub trajectory: Vec<(f64, Vec<f64>)>,
    /// Number of right-hand-side evaluations.
    pub evaluations: usize,
}

/// `x'Px` for a row-major `P`.
fn quadratic(p: &[f64], x: &[f64]) -> f64 {
    let n = x.len();
    let mut s = 0.0;
    for i in 0..n {
        let mut row = 0.0;
        for j in 0..n {
            row += p[i * n + j] * x[j];
        }
        s += x[i] * row;
    }
    s
}

fn scaled_max(x: &[f64], r: &[f64]) -> f64 {
    x.iter()
        .zip(r)
        .map(|(a, b)| a.abs() / b)
        .fold(0.0, f64::max)
}

// Dormand-Prince 5(4) tableau.
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
const B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

/// One recorded upset of a polynomial field, as `roaguard simulate` and the Python
/// interface give it: from the deviation `dx0` for `t_end` seconds, every accepted step
/// recorded, converged once within 1e-9 of trim in every state.
pub fn trajectory(f: &[Poly], dx0: &[f64], t_end: f64) -> SimResult {
    let n = dx0.len();
    let mut opt = SimOptions::new(n);
    opt.t_end = t_end;
    opt.record = true;
    opt.converge_radius = vec![1e-9; n];
    simulate(&PolyField::new(f), dx0, &opt)
}

/// Integrates `xdot = f(x)` from `x0` with Dormand-Prince 5(4) and step-size control,
/// stopping early on convergence or divergence.
#[allow(clippy::needless_range_loop)]
pub fn simulate(f: &dyn Dynamics, x0: &[f64], opt: &SimOptions) -> SimResult {
    let n = f.dim();
    assert_eq!(x0.len(), n, "initial state dimension");
    let mut x = x0.to_vec();
    let mut t = 0.0;
    let mut h = 1e-3f64.min(opt.h_max);
    let mut k = vec![vec![0.0; n]; 7];
    let mut tmp = vec![0.0; n];
    let mut xnew = vec![0.0; n];
    let mut evaluations = 0;
    let mut steps = 0usize;
    let mut traj = Vec::new();
    if opt.record {
        traj.push((t, x.clone()));
    }
    f.rhs(&x, &mut k[0]);
    evaluations += 1;
    let outcome = loop {
        if x.iter().any(|v| !v.is_finite()) {
            break Outcome::Blowup;
        }
        if scaled_max(&x, &opt.escape_radius) > 1.0 {
            break Outcome::Diverged;
        }
        if scaled_max(&x, &opt.converge_radius) < 1.0
            || opt
                .converge_level_set
                .as_ref()
                .is_some_and(|(p, c)| quadratic(p, &x) < *c)
        {
            break Outcome::Converged;
        }
        if t >= opt.t_end || steps >= opt.max_steps {
            break Outcome::Undecided;
        }
        steps += 1;
        h = h.min(opt.t_end - t).min(opt.h_max);
        if h < 1e-12 {
            break Outcome::Blowup;
        }
        for s in 1..7 {
            for i in 0..n {
                let mut acc = x[i];
                for (j, kj) in k.iter().enumerate().take(s) {
                    acc += h * A[s][j] * kj[i];
                }
                tmp[i] = acc;
            }
            let (_, rest) = k.split_at_mut(s);
            f.rhs(&tmp, &mut rest[0]);
        }
        evaluations += 6;
        // 5th-order solution is the last stage point (FSAL); error from B5 - B4.
        let mut err: f64 = 0.0;
        for i in 0..n {
            let mut y5 = x[i];
            let mut e = 0.0;
            for s in 0..7 {
                y5 += h * B5[s] * k[s][i];
                e += h * (B5[s] - B4[s]) * k[s][i];
            }
            xnew[i] = y5;
            let sc = opt.atol + opt.rtol * x[i].abs().max(y5.abs());
            err = err.max((e / sc).abs());
        }
        if err <= 1.0 {
            t += h;
            std::mem::swap(&mut x, &mut xnew);
            let (first, rest) = k.split_at_mut(1);
            first[0].copy_from_slice(&rest[5]);
            if opt.record {
                traj.push((t, x.clone()));
            }
        }
        let factor = if err.is_finite() && err > 0.0 {
            0.9 * err.powf(-0.2)
        } else if err == 0.0 {
            5.0
        } else {
            0.1
        };
        h *= factor.clamp(0.1, 5.0);
    };
    SimResult {
        outcome,
        t,
        x,
        trajectory: traj,
        evaluations,
    }
}

/// One classical fixed-step RK4 step of size `h` from `x` (in place); for frame-rate loops.
pub fn rk4_step(f: &dyn Dynamics, x: &mut [f64], h: f64) {
    let n = x.len();
    let mut k1 = vec![0.0; n];
    let mut k2 = vec![0.0; n];
    let mut k3 = vec![0.0; n];
    let mut k4 = vec![0.0; n];
    let mut tmp = vec![0.0; n];
    f.rhs(x, &mut k1);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    f.rhs(&tmp, &mut k2);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    f.rhs(&tmp, &mut k3);
    for i in 0..n {
        tmp[i] = x[i] + h * k3[i];
    }
    f.rhs(&tmp, &mut k4);
    for i in 0..n {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Decay;
    impl Dynamics for Decay {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, x: &[f64], dx: &mut [f64]) {
            dx[0] = -x[0];
        }
    }

    #[test]
    fn dopri_matches_exponential() {
        let mut o = SimOptions::new(1);
        o.t_end = 2.0;
        o.converge_radius = vec![1e-12];
        o.rtol = 1e-10;
        o.atol = 1e-12;
        let r = simulate(&Decay, &[1.0], &o);
        assert_eq!(r.outcome, Outcome::Undecided);
        assert!((r.x[0] - (-2.0f64).exp()).abs() < 1e-8, "{}", r.x[0]);
    }

    #[test]
    fn rk4_matches_exponential() {
        let mut x = [1.0];
        for _ in 0..100 {
            rk4_step(&Decay, &mut x, 0.01);
        }
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn detects_divergence_and_convergence() {
        // xdot = -x + x^3: unstable beyond |x| = 1.
        let f = PolyField::new(&[Poly::from_terms(1, &[(vec![1], -1.0), (vec![3], 1.0)])]);
        let o = SimOptions::new(1);
        assert_eq!(simulate(&f, &[0.9], &o).outcome, Outcome::Converged);
        let r = simulate(&f, &[1.1], &o);
        assert!(matches!(r.outcome, Outcome::Diverged | Outcome::Blowup));
    }
}
