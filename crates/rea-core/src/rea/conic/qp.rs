//! The reduced QP of the conic frame step, `min ½uᵀPu + qᵀu` s.t. `Au + s = b`, `s ∈ K`
//! (K: nonnegative rows, then one 3-D second-order cone per contact), handed to rea's dense
//! interior-point solver (module `ipm`, warm-started from the previous frame) or to Clarabel
//! (one set-up solver per set of active contacts, updated in place frame after frame).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{ConicProblem, ConicStatus, ConicStep, ipm};

/// A set-up Clarabel solver for one set of active contacts and its data vectors.
pub(super) struct CachedSolver {
    key: u64,
    solver: DefaultSolver<f64>,
    p_nz: Vec<f64>,
    a_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
}

impl ConicStep {
    /// The constraint rows of every active contact into `self.rows`; returns the key of the
    /// set of active contacts and each contact's number of nonnegative rows (its three cone
    /// rows follow them if friction is on).
    fn build_rows(&mut self) -> (u64, [usize; 64]) {
        let na = self.na;
        let key = (0..na).fold(0u64, |k, j| k | (1u64 << (self.geom[j].index % 64)));
        self.rows.clear();
        let mut nn = [0usize; 64];
        for (j, n) in nn.iter_mut().enumerate().take(na) {
            *n = self.constraint_rows(j);
        }
        (key, nn)
    }

    /// Solves the reduced QP with the dense interior-point solver; on success `self.u` holds
    /// the solution. `None` if it did not converge (the caller falls back to Clarabel).
    /// Allocation-free.
    pub(super) fn solve_dense(&mut self, p: &ConicProblem<'_>) -> Option<(ConicStatus, u32)> {
        let na = self.na;
        let nr = 6 * na;
        let (key, nn) = self.build_rows();
        let friction = self.settings.friction;
        let per = |j: usize| nn[j] + if friction { 3 } else { 0 };
        let n_nonneg: usize = nn[..na].iter().sum();
        let k = if friction { na } else { 0 };
        self.ipm.set_shape(nr, n_nonneg, k);
        if key != self.ipm_key {
            self.ipm.forget();
            self.ipm_key = key;
        }
        for c in 0..nr {
            for r in 0..nr {
                self.ipm.p[r + nr * c] = 2.0 * self.mm[(r, c)];
            }
            self.ipm.q[c] = -2.0 * self.rhs[c];
        }
        // Rows: every contact's nonnegative rows first, then the cones (Clarabel's order).
        // Row `row` of contact j: s = row·(x* + S u) = h − G u with h = row·x*, G = −row S.
        let (mut base, mut out) = (0, 0);
        for j in 0..na {
            let xs = &p.x_star[6 * j..6 * j + 6];
            for kk in 0..per(j) {
                let row = self.rows[base + kk];
                let o = if kk < nn[j] {
                    out + kk
                } else {
                    n_nonneg + 3 * j + (kk - nn[j])
                };
                self.ipm.block[o] = j;
                let zero = row.iter().all(|v| *v == 0.0);
                self.ipm.h[o] = if zero {
                    1.0
                } else {
                    row.iter().zip(xs).map(|(a, x)| a * x).sum()
                };
                for i in 0..6 {
                    self.ipm.g[o][i] = -row[i] * self.scale[6 * j + i];
                }
            }
            base += per(j);
            out += nn[j];
        }
        let s = &self.settings;
        let (st, it) = self
            .ipm
            .solve(s.solver_tolerance, s.max_iterations, s.warm_start);
        let status = match st {
            ipm::IpmStatus::Solved => ConicStatus::Solved,
            ipm::IpmStatus::AlmostSolved => ConicStatus::AlmostSolved,
            ipm::IpmStatus::Failed => return None,
        };
        self.u[..nr].copy_from_slice(self.ipm.solution());
        Some((status, it))
    }

    /// Sets up (or updates) Clarabel for the active contacts and solves the reduced QP; on
    /// success `self.u` holds the solution.
    pub(super) fn solve_qp(&mut self, p: &ConicProblem<'_>) -> Option<(ConicStatus, u32)> {
        let na = self.na;
        let nr = 6 * na;
        // Rows: per contact nonnegative rows, then (friction) three SOC rows.
        let (key, nn) = self.build_rows();
        let friction = self.settings.friction;
        let n_nonneg: usize = nn[..na].iter().sum();
        let n_rows = n_nonneg + if friction { 3 * na } else { 0 };
        // Row index of the k-th row of contact j in Clarabel's order, and of its SOC rows.
        let per = |j: usize| nn[j] + if friction { 3 } else { 0 };
        let row_start = |j: usize| (0..j).map(per).sum::<usize>();
        let pos = self.cache.iter().position(|c| c.key == key);
        let Some(idx) = pos else {
            // Fill real data before the setup so the equilibration sees real values.
            let data = self.qp_data_into(
                p,
                &nn,
                &row_start,
                n_rows,
                friction,
                Vec::new(),
                Vec::new(),
                Vec::new(),
                Vec::new(),
            );
            let solver = self.new_clarabel(key, &nn, n_nonneg, n_rows, data)?;
            self.cache.push(solver);
            let i = self.cache.len() - 1;
            return self.run_cached(i, nr);
        };
        let (p_nz, q, a_nz, b) = {
            let e = &mut self.cache[idx];
            (
                std::mem::take(&mut e.p_nz),
                std::mem::take(&mut e.q),
                std::mem::take(&mut e.a_nz),
                std::mem::take(&mut e.b),
            )
        };
        let (p_nz, q, a_nz, b) =
            self.qp_data_into(p, &nn, &row_start, n_rows, friction, p_nz, q, a_nz, b);
        let e = &mut self.cache[idx];
        e.p_nz = p_nz;
        e.q = q;
        e.a_nz = a_nz;
        e.b = b;
        let upd = e.solver.update_P(&e.p_nz).is_ok()
            && e.solver.update_q(&e.q).is_ok()
            && e.solver.update_A(&e.a_nz).is_ok()
            && e.solver.update_b(&e.b).is_ok();
        if !upd {
            return None;
        }
        self.run_cached(idx, nr)
    }

    /// A Clarabel solver set up for the set of active contacts `key` (`nn`: nonnegative rows
    /// per contact) on the QP data `(P, q, A, b)` of [`Self::qp_data_into`]: the sparsity
    /// pattern keeps explicit zeros so later frames only update values. `None` if Clarabel
    /// refuses the settings or the data.
    fn new_clarabel(
        &self,
        key: u64,
        nn: &[usize; 64],
        n_nonneg: usize,
        n_rows: usize,
        (p_nz, q, a_nz, b): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>),
    ) -> Option<CachedSolver> {
        let na = self.na;
        let nr = 6 * na;
        let friction = self.settings.friction;
        let nn_off = |j: usize| nn[..j].iter().sum::<usize>();
        let soc_off = |j: usize| n_nonneg + 3 * j;
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        for c in 0..nr {
            rowval.extend(0..=c);
            colptr.push(rowval.len());
        }
        let (p_col, p_row) = (colptr, rowval);
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        for c in 0..nr {
            let j = c / 6;
            rowval.extend(nn_off(j)..nn_off(j) + nn[j]);
            if friction {
                rowval.extend(soc_off(j)..soc_off(j) + 3);
            }
            colptr.push(rowval.len());
        }
        let mut cones = Vec::new();
        if n_nonneg > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_nonneg));
        }
        if friction {
            for _ in 0..na {
                cones.push(SupportedConeT::SecondOrderConeT(3));
            }
        }
        let tol = self.settings.solver_tolerance;
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .max_iter(self.settings.max_iterations)
            .build()
            .ok()?;
        let pm = CscMatrix::new(nr, nr, p_col, p_row, p_nz.clone());
        let am = CscMatrix::new(n_rows, nr, colptr, rowval, a_nz.clone());
        let solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).ok()?;
        Some(CachedSolver {
            key,
            solver,
            p_nz,
            a_nz,
            q,
            b,
        })
    }

    fn run_cached(&mut self, idx: usize, nr: usize) -> Option<(ConicStatus, u32)> {
        let e = &mut self.cache[idx];
        e.solver.solve();
        let st = match e.solver.solution.status {
            SolverStatus::Solved => ConicStatus::Solved,
            SolverStatus::AlmostSolved => ConicStatus::AlmostSolved,
            _ => return None,
        };
        let x = &e.solver.solution.x;
        if x.len() != nr || x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        self.u[..nr].copy_from_slice(x);
        Some((st, e.solver.solution.iterations))
    }

    /// P (upper, column-major), q, A (pattern order), b of the reduced QP in Clarabel's form
    /// `min ½uᵀPu + qᵀu, Au + s = b, s ∈ K`, written into the given vectors (cleared first;
    /// no allocation once they have their capacity).
    #[allow(clippy::too_many_arguments)]
    fn qp_data_into(
        &self,
        p: &ConicProblem<'_>,
        nn: &[usize; 64],
        row_start: &dyn Fn(usize) -> usize,
        n_rows: usize,
        friction: bool,
        mut p_nz: Vec<f64>,
        mut q: Vec<f64>,
        mut a_nz: Vec<f64>,
        mut b: Vec<f64>,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let na = self.na;
        let nr = 6 * na;
        p_nz.clear();
        for c in 0..nr {
            for r in 0..=c {
                p_nz.push(2.0 * self.mm[(r, c)]);
            }
        }
        q.clear();
        q.extend((0..nr).map(|a| -2.0 * self.rhs[a]));
        // b in Clarabel's row order: all nonnegative rows (contact order), then SOC blocks.
        b.clear();
        b.resize(n_rows, 0.0);
        let n_nonneg: usize = nn[..na].iter().sum();
        let mut nn_off = 0;
        for j in 0..na {
            let base = row_start(j);
            let xs = &p.x_star[6 * j..6 * j + 6];
            let value = |row: &[f64; 6]| row.iter().zip(xs).map(|(a, x)| a * x).sum::<f64>();
            for k in 0..nn[j] {
                let row = &self.rows[base + k];
                b[nn_off + k] = if row.iter().all(|v| *v == 0.0) {
                    1.0
                } else {
                    value(row)
                };
            }
            if friction {
                for k in 0..3 {
                    b[n_nonneg + 3 * j + k] = value(&self.rows[base + nn[j] + k]);
                }
            }
            nn_off += nn[j];
        }
        a_nz.clear();
        for c in 0..nr {
            let j = c / 6;
            let i = c % 6;
            let base = row_start(j);
            let total = nn[j] + if friction { 3 } else { 0 };
            for k in 0..total {
                a_nz.push(-self.rows[base + k][i] * self.scale[c]);
            }
        }
        (p_nz, q, a_nz, b)
    }
}
