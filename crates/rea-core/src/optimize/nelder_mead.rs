//! Nelder-Mead simplex method.
//!
//! The algorithm of Lagarias, Reeds, Wright & Wright (1998, SIAM J. Optim. 9:112), section 2:
//! reflection, expansion, outside and inside contraction, shrink, with coefficients
//! `(ρ, χ, γ, σ) = (1, 2, 1/2, 1/2)`, or the adaptive ones of Gao & Han (2012, Comput. Optim.
//! Appl. 51:259) `(1, 1 + 2/n, 3/4 - 1/(2n), 1 - 1/n)`.
//!
//! - Initial simplex: `x0` and `x0 ± step_i e_i` (the minus sign where the plus step leaves
//!   the box), evaluated as one batch.
//! - Bounds: a trial point outside the box is reflected back across the violated bound once
//!   and then clamped, which keeps the simplex from collapsing onto a face.
//! - One iteration = one reflection step (with its expansion or contraction) or one shrink.
//! - Convergence (as MATLAB's `fminsearch`): the spread of the vertex costs
//!   `f_worst - f_best <= f_tol (1 + |f_best|)` and the simplex size
//!   `max_j max_i |v_j,i - v_best,i| / step_i <= x_tol`.
//! - Optional restarts rebuild the simplex around the best vertex with the initial steps.
//! - A simplex whose every vertex has a non-finite cost cannot move (every trial is a tie
//!   with the worst): the run ends at once with `Stalled`.

use std::ops::ControlFlow;

use super::{COST_BARRIER, CostFunction, Observer, Setup, Status, Tracker};

struct Coefficients {
    reflection: f64,
    expansion: f64,
    contraction: f64,
    shrink: f64,
}

impl Coefficients {
    fn new(n: usize, adaptive: bool) -> Self {
        if adaptive {
            let n = n as f64;
            Self {
                reflection: 1.0,
                expansion: 1.0 + 2.0 / n,
                contraction: 0.75 - 0.5 / n,
                shrink: 1.0 - 1.0 / n,
            }
        } else {
            Self {
                reflection: 1.0,
                expansion: 2.0,
                contraction: 0.5,
                shrink: 0.5,
            }
        }
    }
}

/// Reflect once across a violated bound, then clamp.
fn fold_into_box(x: &mut [f64], setup: &Setup<'_>) {
    if !setup.has_bounds {
        return;
    }
    for ((v, l), h) in x.iter_mut().zip(&setup.lower).zip(&setup.upper) {
        if *v < *l {
            *v = *l + (*l - *v);
        }
        if *v > *h {
            *v = *h - (*v - *h);
        }
        *v = v.clamp(*l, *h);
    }
}

struct Simplex {
    /// `n + 1` vertices, sorted by cost after [`Simplex::sort`].
    vertices: Vec<Vec<f64>>,
    costs: Vec<f64>,
}

impl Simplex {
    /// Sorts vertices by cost (stable, so ties keep their order: a new point goes after
    /// older points of equal cost, Lagarias et al. tie-breaking rule).
    fn sort(&mut self) {
        if self.costs.windows(2).all(|w| w[0] <= w[1]) {
            return;
        }
        let mut pairs: Vec<(f64, Vec<f64>)> =
            self.costs.drain(..).zip(self.vertices.drain(..)).collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        (self.costs, self.vertices) = pairs.into_iter().unzip();
    }

    fn size(&self, scale: &[f64]) -> f64 {
        let best = &self.vertices[0];
        self.vertices[1..]
            .iter()
            .flat_map(|v| {
                v.iter()
                    .zip(best)
                    .zip(scale)
                    .map(|((a, b), s)| (a - b).abs() / s)
            })
            .fold(0.0, f64::max)
    }

    fn spread(&self) -> f64 {
        self.costs[self.costs.len() - 1] - self.costs[0]
    }
}

/// Evaluates a batch of points through the problem's batch hook, then records them in order.
/// Evaluates at most `tracker.remaining()` points; returns how many were evaluated.
fn eval_batch<P, O>(
    problem: &mut P,
    tracker: &mut Tracker<'_, O>,
    points: &[Vec<f64>],
    out: &mut [f64],
) -> usize
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let k = points.len().min(tracker.remaining());
    if k == 0 {
        return 0;
    }
    let mut raw = vec![0.0; k];
    problem.cost_batch(&points[..k], &mut raw);
    for i in 0..k {
        out[i] = tracker.record(&points[i], raw[i]);
    }
    k
}

fn eval_one<P, O>(problem: &mut P, tracker: &mut Tracker<'_, O>, x: &[f64]) -> f64
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let raw = problem.cost(x);
    tracker.record(x, raw)
}

/// Vertices `base` and `base ± step_i e_i`.
fn initial_vertices(base: &[f64], setup: &Setup<'_>, scale_factor: f64) -> Vec<Vec<f64>> {
    let mut vs = vec![base.to_vec()];
    for i in 0..setup.n {
        let mut v = base.to_vec();
        let s = setup.scale[i] * scale_factor;
        let (lo, hi) = (setup.lower[i], setup.upper[i]);
        if base[i] + s <= hi {
            v[i] = base[i] + s;
        } else if base[i] - s >= lo {
            v[i] = base[i] - s;
        } else if hi - base[i] >= base[i] - lo {
            v[i] = hi;
        } else {
            v[i] = lo;
        }
        vs.push(v);
    }
    vs
}

/// Runs Nelder-Mead; returns the status and the number of iterations.
pub(crate) fn run<P: CostFunction + ?Sized, O: Observer + ?Sized>(
    problem: &mut P,
    setup: &Setup<'_>,
    tracker: &mut Tracker<'_, O>,
) -> (Status, usize) {
    let settings = setup.settings;
    let c = Coefficients::new(setup.n, settings.adaptive);
    let Some(mut s) = initial_simplex(problem, setup, tracker) else {
        return (Status::MaxEvaluations, 0);
    };
    let mut iteration = 0usize;
    let mut restarts = Restarts {
        left: settings.max_restarts,
        cost_at_restart: None,
    };
    let mut trials = Trials::new(setup.n);

    loop {
        s.sort();
        let size = s.size(&setup.scale);
        if let ControlFlow::Break(()) = tracker.report(iteration, size) {
            return (Status::Cancelled, iteration);
        }
        if s.costs[0] >= COST_BARRIER {
            // Every vertex is non-finite: nothing to go on.
            return (Status::Stalled, iteration);
        }
        if super::small_change(s.spread(), s.costs[0], settings.f_tol) && size <= settings.x_tol {
            if !restarts.begin(s.costs[0], settings.f_tol) {
                return (Status::Converged, iteration);
            }
            if !restart_simplex(problem, setup, tracker, &mut s) {
                return (Status::MaxEvaluations, iteration);
            }
            continue;
        }
        if settings.max_iterations.is_some_and(|m| iteration >= m) {
            return (Status::MaxIterations, iteration);
        }
        if tracker.remaining() == 0 {
            return (Status::MaxEvaluations, iteration);
        }
        iteration += 1;

        let n = setup.n;
        match reflection_step(problem, setup, tracker, &c, &s, &mut trials) {
            Step::Replace(x, f) => {
                s.vertices[n] = x;
                s.costs[n] = f;
            }
            Step::Shrink => {
                if !shrink_towards_best(problem, tracker, &mut s, c.shrink) {
                    return (Status::MaxEvaluations, iteration);
                }
            }
            Step::OutOfEvaluations => return (Status::MaxEvaluations, iteration),
        }
    }
}

/// Evaluates the initial simplex `x0`, `x0 ± step_i e_i` as one batch; `None` when the
/// evaluation budget cannot cover all `n + 1` vertices.
fn initial_simplex<P, O>(
    problem: &mut P,
    setup: &Setup<'_>,
    tracker: &mut Tracker<'_, O>,
) -> Option<Simplex>
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let vertices = initial_vertices(&setup.x0, setup, 1.0);
    let mut costs = vec![COST_BARRIER; setup.n + 1];
    if eval_batch(problem, tracker, &vertices, &mut costs) < setup.n + 1 {
        return None;
    }
    Some(Simplex { vertices, costs })
}

/// The restart budget and the best cost when the last restart began.
struct Restarts {
    left: usize,
    /// Best cost when the last restart began (None: no restart yet).
    cost_at_restart: Option<f64>,
}

impl Restarts {
    /// Called when the simplex has converged with best cost `best`: `true` (and one restart
    /// used) when a restart should follow, `false` when the run has converged: no restarts
    /// left, or the last restart did not lower the cost by more than `f_tol`.
    fn begin(&mut self, best: f64, f_tol: f64) -> bool {
        if let Some(before) = self.cost_at_restart
            && super::small_change(before - best, best, f_tol)
        {
            return false;
        }
        if self.left == 0 {
            return false;
        }
        self.left -= 1;
        self.cost_at_restart = Some(best);
        true
    }
}

/// Rebuilds the simplex around its best vertex with the initial steps (the best vertex keeps
/// its cost, the `n` others are evaluated as one batch); `false` when the budget ran out.
fn restart_simplex<P, O>(
    problem: &mut P,
    setup: &Setup<'_>,
    tracker: &mut Tracker<'_, O>,
    s: &mut Simplex,
) -> bool
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let n = setup.n;
    let best = s.vertices[0].clone();
    let best_cost = s.costs[0];
    let vs = initial_vertices(&best, setup, 1.0);
    let mut cs = vec![COST_BARRIER; n + 1];
    cs[0] = best_cost;
    if eval_batch(problem, tracker, &vs[1..], &mut cs[1..]) < n {
        return false;
    }
    *s = Simplex {
        vertices: vs,
        costs: cs,
    };
    true
}

/// The centroid of the `n` best vertices and the trial points along the line from the worst
/// vertex through it (reflection, expansion, contraction), allocated once per run.
struct Trials {
    centroid: Vec<f64>,
    reflected: Vec<f64>,
    expanded: Vec<f64>,
    contracted: Vec<f64>,
}

impl Trials {
    fn new(n: usize) -> Self {
        Self {
            centroid: vec![0.0; n],
            reflected: vec![0.0; n],
            expanded: vec![0.0; n],
            contracted: vec![0.0; n],
        }
    }
}

/// What one reflection step decided for the worst vertex.
enum Step {
    /// Replace the worst vertex by this point and cost.
    Replace(Vec<f64>, f64),
    /// No trial point was good enough: shrink the simplex.
    Shrink,
    /// The budget ran out with no acceptable point.
    OutOfEvaluations,
}

/// One step of Lagarias et al. (1998) section 2 on a sorted simplex: reflect the worst vertex
/// through the centroid of the others, then expand, contract outside or inside by the
/// reflected cost. Trial points are folded into the box.
fn reflection_step<P, O>(
    problem: &mut P,
    setup: &Setup<'_>,
    tracker: &mut Tracker<'_, O>,
    c: &Coefficients,
    s: &Simplex,
    trials: &mut Trials,
) -> Step
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let n = setup.n;
    let Trials {
        centroid,
        reflected: xr,
        expanded: xe,
        contracted: xc,
    } = trials;
    // Centroid of the n best vertices.
    centroid.fill(0.0);
    for v in &s.vertices[..n] {
        for (ci, vi) in centroid.iter_mut().zip(v) {
            *ci += vi;
        }
    }
    for ci in centroid.iter_mut() {
        *ci /= n as f64;
    }
    let worst = &s.vertices[n];
    let (f_best, f_second_worst, f_worst) = (s.costs[0], s.costs[n - 1], s.costs[n]);
    let along = |out: &mut Vec<f64>, t: f64| {
        for ((o, m), w) in out.iter_mut().zip(centroid.iter()).zip(worst) {
            *o = m + t * (m - w);
        }
        fold_into_box(out, setup);
    };

    along(xr, c.reflection);
    let fr = eval_one(problem, tracker, xr);
    if fr < f_best {
        if tracker.remaining() == 0 {
            return Step::Replace(xr.clone(), fr);
        }
        along(xe, c.reflection * c.expansion);
        let fe = eval_one(problem, tracker, xe);
        return if fe < fr {
            Step::Replace(xe.clone(), fe)
        } else {
            Step::Replace(xr.clone(), fr)
        };
    }
    if fr < f_second_worst {
        return Step::Replace(xr.clone(), fr);
    }
    if tracker.remaining() == 0 {
        return if fr < f_worst {
            Step::Replace(xr.clone(), fr)
        } else {
            Step::OutOfEvaluations
        };
    }
    if fr < f_worst {
        // Outside contraction.
        along(xc, c.reflection * c.contraction);
        let fc = eval_one(problem, tracker, xc);
        if fc <= fr {
            return Step::Replace(xc.clone(), fc);
        }
    } else {
        // Inside contraction.
        along(xc, -c.contraction);
        let fcc = eval_one(problem, tracker, xc);
        if fcc < f_worst {
            return Step::Replace(xc.clone(), fcc);
        }
    }
    Step::Shrink
}

/// Shrinks every vertex but the best towards it by `shrink`, the `n` new vertices evaluated
/// as one batch; `false` when the budget ran out (the vertices evaluated are kept).
fn shrink_towards_best<P, O>(
    problem: &mut P,
    tracker: &mut Tracker<'_, O>,
    s: &mut Simplex,
    shrink: f64,
) -> bool
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let n = s.vertices.len() - 1;
    let best = s.vertices[0].clone();
    let shrunk: Vec<Vec<f64>> = s.vertices[1..]
        .iter()
        .map(|v| {
            best.iter()
                .zip(v)
                .map(|(b, vi)| b + shrink * (vi - b))
                .collect()
        })
        .collect();
    let mut cs = vec![COST_BARRIER; n];
    let done = eval_batch(problem, tracker, &shrunk, &mut cs);
    for (j, (v, f)) in shrunk.into_iter().zip(cs).take(done).enumerate() {
        s.vertices[j + 1] = v;
        s.costs[j + 1] = f;
    }
    done == n
}
