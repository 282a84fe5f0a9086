//! The per-frame step of REA (Remy & Thelen 2009, eq. 12–17): the smallest weighted change
//! `δ = [δF_1; δM_1; ...; δq̈]` that makes the whole-body equations `A (x* + δ) = f` hold
//! exactly,
//!
//! ```text
//!     δ = W (A W)⁺ b = Σ Aᵀ (A Σ Aᵀ)⁻¹ b,   b = f − A x*,   Σ = W Wᵀ,
//! ```
//!
//! which minimises `δᵀ Σ⁻¹ δ` (`‖W⁻¹δ‖²` for a diagonal `W` of standard deviations; a full
//! covariance `Σ` per block may replace it, paper Discussion). The 6 x 6 Gram matrix
//! `G = A Σ Aᵀ` is equilibrated by its diagonal and factored in place with faer's Cholesky
//! (no allocation). If it is not positive definite or its estimated reciprocal condition
//! (ratio of the smallest to the largest squared pivot after equilibration) is below
//! [`RCOND_MIN`], the step is computed instead from the pseudo-inverse of `G` by a symmetric
//! eigendecomposition with small eigenvalues dropped — rank revealing, still the minimum-norm
//! least-squares solution because `B⁺ = Bᵀ (B Bᵀ)⁺` for any `B` — and the remaining
//! violation is reported. No NaN can come out of finite input.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{Mat, MatRef, Par};
use nalgebra::{Matrix6, Vector6};

/// Below this reciprocal condition estimate the rank-revealing path is used.
pub const RCOND_MIN: f64 = 1e-12;
/// Eigenvalues of the equilibrated Gram matrix below this fraction of the largest are
/// treated as zero on the rank-revealing path.
pub const EIG_TOL: f64 = 1e-13;

/// How one frame step was solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// Reciprocal condition estimate of the equilibrated Gram matrix (1 = perfect).
    pub rcond: f64,
    /// True if the rank-revealing path was taken.
    pub rank_revealing: bool,
    /// Rank used (6 unless rank-revealing).
    pub rank: usize,
    /// Max |A(x*+δ) − f| left over (0 up to round-off unless rank deficient), N or Nm.
    pub violation: f64,
}

/// Reusable solver for the frame step; sized for up to `n_max` unknowns.
pub struct FrameStep {
    /// A Σ (6 x n_max).
    as_: Mat<f64>,
    g: Mat<f64>,
    y: Mat<f64>,
    stack: MemBuffer,
    /// The multipliers `y = G⁻¹ b` of the last solve (`δ = Σ Aᵀ y`), for the tangent-linear
    /// sensitivities of the simulation ([`super::tangent`]).
    pub(crate) last_y: [f64; 6],
}

impl std::fmt::Debug for FrameStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameStep")
            .field("n_max", &self.as_.ncols())
            .finish()
    }
}

impl FrameStep {
    /// A solver for at most `n_max` unknowns (6 per contact + nq).
    pub fn new(n_max: usize) -> Self {
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(6, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(6, 1, Par::Seq),
        ]);
        Self {
            as_: Mat::zeros(6, n_max),
            g: Mat::zeros(6, 6),
            y: Mat::zeros(6, 1),
            stack: MemBuffer::new(req),
            last_y: [0.0; 6],
        }
    }

    /// Solves with a diagonal `Σ = diag(variances)` (variances = SD², one per unknown).
    /// `a` is 6 x n, `delta` has length n. Allocation-free.
    pub fn solve_diagonal(
        &mut self,
        a: MatRef<'_, f64>,
        variances: &[f64],
        b: &[f64; 6],
        delta: &mut [f64],
    ) -> StepInfo {
        let n = a.ncols();
        for j in 0..n {
            let s = variances[j];
            for r in 0..6 {
                self.as_[(r, j)] = a[(r, j)] * s;
            }
        }
        self.finish(a, b, delta)
    }

    /// Solves with a block-diagonal covariance: per contact a 6 x 6 block (column-major
    /// slices of 36) and a dense nq x nq block for the accelerations (column-major).
    pub fn solve_blocks(
        &mut self,
        a: MatRef<'_, f64>,
        contact_cov: &[[f64; 36]],
        qdd_cov: &[f64],
        b: &[f64; 6],
        delta: &mut [f64],
    ) -> StepInfo {
        let n = a.ncols();
        let nc = contact_cov.len();
        let nq = n - 6 * nc;
        for r in 0..6 {
            for (k, cov) in contact_cov.iter().enumerate() {
                for j in 0..6 {
                    let mut s = 0.0;
                    for i in 0..6 {
                        s += a[(r, 6 * k + i)] * cov[i + 6 * j];
                    }
                    self.as_[(r, 6 * k + j)] = s;
                }
            }
            for j in 0..nq {
                let mut s = 0.0;
                for i in 0..nq {
                    s += a[(r, 6 * nc + i)] * qdd_cov[i + nq * j];
                }
                self.as_[(r, 6 * nc + j)] = s;
            }
        }
        self.finish(a, b, delta)
    }

    /// The step from `A Σ` (in `self.as_`, written by the caller): the equilibrated Gram
    /// matrix, its multipliers `y = G⁻¹ b` by Cholesky or, when `G` is degenerate or
    /// ill-conditioned, by the pseudo-inverse, then `δ = (A Σ)ᵀ y` and the violation left.
    fn finish(&mut self, a: MatRef<'_, f64>, b: &[f64; 6], delta: &mut [f64]) -> StepInfo {
        let (d, geq, degenerate) = self.equilibrated_gram(a, b);
        let mut info = StepInfo {
            rcond: 0.0,
            rank_revealing: false,
            rank: 6,
            violation: 0.0,
        };
        let ok = !degenerate && self.cholesky_solve(&mut info);
        let yv = if ok {
            std::array::from_fn(|r| self.y[(r, 0)] * d[r])
        } else {
            pseudo_inverse_multipliers(&geq, b, &d, &mut info)
        };
        self.last_y = yv;
        self.step_from_multipliers(&yv, a.ncols(), delta);
        info.violation = violation(a, b, delta);
        info
    }

    /// `G = (A Σ) Aᵀ` (from `self.as_` and `a`), equilibrated: `G~ = D G D`,
    /// `D = diag(1/sqrt(G_ii))`, into `self.g`, and `D b` into `self.y`. Returns `D`'s
    /// diagonal, `G~` and whether a diagonal element was not positive and finite (its `D`
    /// is then 1).
    fn equilibrated_gram(
        &mut self,
        a: MatRef<'_, f64>,
        b: &[f64; 6],
    ) -> ([f64; 6], Matrix6<f64>, bool) {
        let n = a.ncols();
        let mut d = [0.0f64; 6];
        for r in 0..6 {
            for c in 0..=r {
                let mut s = 0.0;
                for j in 0..n {
                    s += self.as_[(r, j)] * a[(c, j)];
                }
                self.g[(r, c)] = s;
                self.g[(c, r)] = s;
            }
        }
        let mut degenerate = false;
        for r in 0..6 {
            let gii = self.g[(r, r)];
            if gii.is_finite() && gii > 0.0 {
                d[r] = 1.0 / gii.sqrt();
            } else {
                d[r] = 1.0;
                degenerate = true;
            }
        }
        let mut geq = Matrix6::<f64>::zeros();
        for r in 0..6 {
            for c in 0..6 {
                geq[(r, c)] = self.g[(r, c)] * d[r] * d[c];
                self.g[(r, c)] = geq[(r, c)];
            }
            self.y[(r, 0)] = b[r] * d[r];
        }
        (d, geq, degenerate)
    }

    /// Factors `self.g` (the equilibrated Gram matrix) in place by Cholesky and, if its
    /// reciprocal condition estimate (into `info.rcond`) is at least [`RCOND_MIN`], solves
    /// `self.y` in place. Returns whether it did (`false`: not positive definite or too
    /// ill-conditioned; the rank-revealing path must take over).
    fn cholesky_solve(&mut self, info: &mut StepInfo) -> bool {
        let stack = MemStack::new(&mut self.stack);
        let factored = llt::factor::cholesky_in_place(
            self.g.as_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        );
        if factored.is_err() {
            return false;
        }
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for r in 0..6 {
            let p = self.g[(r, r)] * self.g[(r, r)];
            lo = lo.min(p);
            hi = hi.max(p);
        }
        info.rcond = if hi > 0.0 { lo / hi } else { 0.0 };
        if info.rcond < RCOND_MIN {
            return false;
        }
        let stack = MemStack::new(&mut self.stack);
        llt::solve::solve_in_place(self.g.as_ref(), self.y.as_mut(), Par::Seq, stack);
        true
    }

    /// `δ = (A Σ)ᵀ y` into `delta[..n]`.
    fn step_from_multipliers(&self, yv: &[f64; 6], n: usize, delta: &mut [f64]) {
        for j in 0..n {
            let mut s = 0.0;
            for r in 0..6 {
                s += self.as_[(r, j)] * yv[r];
            }
            delta[j] = s;
        }
    }
}

/// The rank-revealing path: the multipliers `y = D G~⁺ D b` from the pseudo-inverse of the
/// equilibrated Gram matrix `geq` (symmetric eigendecomposition, eigenvalues below
/// [`EIG_TOL`] of the largest dropped). Sets `info`'s `rank_revealing`, `rank` and `rcond`
/// (smallest over largest |eigenvalue|); a non-finite multiplier becomes 0.
fn pseudo_inverse_multipliers(
    geq: &Matrix6<f64>,
    b: &[f64; 6],
    d: &[f64; 6],
    info: &mut StepInfo,
) -> [f64; 6] {
    info.rank_revealing = true;
    let eig = nalgebra::SymmetricEigen::new(*geq);
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let rhs = Vector6::from_fn(|r, _| b[r] * d[r]);
    let mut z = Vector6::<f64>::zeros();
    let mut rank = 0;
    for k in 0..6 {
        let l = eig.eigenvalues[k];
        if lmax > 0.0 && l > EIG_TOL * lmax && l.is_finite() {
            let u = eig.eigenvectors.column(k);
            z += u * (u.dot(&rhs) / l);
            rank += 1;
        }
    }
    info.rank = rank;
    if lmax > 0.0 {
        info.rcond = eig
            .eigenvalues
            .iter()
            .fold(f64::INFINITY, |m, v| m.min(v.abs()))
            / lmax;
    }
    std::array::from_fn(|r| if z[r].is_finite() { z[r] * d[r] } else { 0.0 })
}

/// The violation left over: `max_r |(A δ − b)_r|`.
fn violation(a: MatRef<'_, f64>, b: &[f64; 6], delta: &[f64]) -> f64 {
    let mut viol = 0.0f64;
    for r in 0..6 {
        let mut s = -b[r];
        for j in 0..a.ncols() {
            s += a[(r, j)] * delta[j];
        }
        viol = viol.max(s.abs());
    }
    viol
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use faer::linalg::solvers::Solve;

    fn random_problem(seed: u64, n: usize) -> (Mat<f64>, Vec<f64>, [f64; 6]) {
        let mut r = Rng::new(seed);
        let a = Mat::from_fn(6, n, |_, _| r.normal());
        let var: Vec<f64> = (0..n).map(|_| r.range(0.1, 10.0)).collect();
        let mut b = [0.0; 6];
        for v in b.iter_mut() {
            *v = r.normal();
        }
        (a, var, b)
    }

    #[test]
    fn satisfies_the_constraint_and_matches_the_closed_form() {
        let (a, var, b) = random_problem(1, 20);
        let mut fs = FrameStep::new(20);
        let mut delta = vec![0.0; 20];
        let info = fs.solve_diagonal(a.as_ref(), &var, &b, &mut delta);
        assert!(!info.rank_revealing);
        assert!(info.violation < 1e-12, "{info:?}");
        // Closed form with faer's high-level API: δ = Σ Aᵀ (A Σ Aᵀ)⁻¹ b.
        let sigma = Mat::from_fn(20, 20, |i, j| if i == j { var[i] } else { 0.0 });
        let g = &a * &sigma * a.transpose();
        let bm = Mat::from_fn(6, 1, |i, _| b[i]);
        let y = g.llt(faer::Side::Lower).expect("spd").solve(&bm);
        let d2 = &sigma * a.transpose() * &y;
        for j in 0..20 {
            assert!((delta[j] - d2[(j, 0)]).abs() < 1e-12);
        }
    }

    #[test]
    fn matches_the_svd_pseudo_inverse() {
        // δ = W (A W)⁺ b with the pseudo-inverse from faer's SVD (paper eq. 17 literally).
        let (a, var, b) = random_problem(5, 33);
        let mut fs = FrameStep::new(33);
        let mut delta = vec![0.0; 33];
        fs.solve_diagonal(a.as_ref(), &var, &b, &mut delta);
        let w = Mat::from_fn(33, 33, |i, j| if i == j { var[i].sqrt() } else { 0.0 });
        let aw = &a * &w;
        let svd = aw.thin_svd().expect("svd");
        let (u, s, v) = (svd.U(), svd.S(), svd.V());
        let bm = Mat::from_fn(6, 1, |i, _| b[i]);
        let utb = u.transpose() * &bm;
        let sinv_utb = Mat::from_fn(6, 1, |i, _| utb[(i, 0)] / s[i]);
        let d2 = &w * (v * &sinv_utb);
        for j in 0..33 {
            assert!(
                (delta[j] - d2[(j, 0)]).abs() < 1e-10 * (1.0 + d2[(j, 0)].abs()),
                "{j}: {} vs {}",
                delta[j],
                d2[(j, 0)]
            );
        }
    }

    #[test]
    fn is_the_minimum_weighted_norm_over_the_feasible_set() {
        // Any feasible δ + z with A z = 0 has a larger weighted norm.
        let (a, var, b) = random_problem(2, 15);
        let mut fs = FrameStep::new(15);
        let mut delta = vec![0.0; 15];
        fs.solve_diagonal(a.as_ref(), &var, &b, &mut delta);
        let norm = |d: &[f64]| d.iter().zip(&var).map(|(x, v)| x * x / v).sum::<f64>();
        let base = norm(&delta);
        let svd = a.svd().expect("svd");
        let v = svd.V();
        let mut r = Rng::new(9);
        for _ in 0..50 {
            // Null-space direction: combination of V's columns 6..n.
            let mut z = vec![0.0; 15];
            for k in 6..15 {
                let c = r.normal();
                for j in 0..15 {
                    z[j] += c * v[(j, k)];
                }
            }
            let cand: Vec<f64> = delta.iter().zip(&z).map(|(d, z)| d + 0.1 * z).collect();
            assert!(norm(&cand) >= base - 1e-12);
        }
    }

    #[test]
    fn rank_deficient_is_least_squares_without_nan() {
        // Two identical rows: rank 5, inconsistent right-hand side.
        let (mut a, var, mut b) = random_problem(3, 10);
        for j in 0..10 {
            a[(5, j)] = a[(4, j)];
        }
        b[5] = b[4] + 1.0;
        let mut fs = FrameStep::new(10);
        let mut delta = vec![0.0; 10];
        let info = fs.solve_diagonal(a.as_ref(), &var, &b, &mut delta);
        assert!(info.rank_revealing && info.rank == 5, "{info:?}");
        assert!(delta.iter().all(|d| d.is_finite()));
        // Least squares in the equilibrated metric: rows 4 and 5 split the difference.
        assert!((info.violation - 0.5).abs() < 1e-6, "{info:?}");
    }

    #[test]
    fn zero_matrix_gives_zero_step() {
        let a = Mat::<f64>::zeros(6, 4);
        let mut fs = FrameStep::new(4);
        let mut delta = vec![1.0; 4];
        let info = fs.solve_diagonal(
            a.as_ref(),
            &[1.0; 4],
            &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &mut delta,
        );
        assert!(info.rank_revealing && info.rank == 0);
        assert!(delta.iter().all(|d| *d == 0.0));
    }

    #[test]
    fn block_covariance_equals_diagonal_when_diagonal() {
        let (a, var, b) = random_problem(4, 6 * 2 + 7);
        let mut cc = [[0.0; 36]; 2];
        for (k, c) in cc.iter_mut().enumerate() {
            for i in 0..6 {
                c[i + 6 * i] = var[6 * k + i];
            }
        }
        let nq = 7;
        let mut qc = vec![0.0; nq * nq];
        for i in 0..nq {
            qc[i + nq * i] = var[12 + i];
        }
        let mut fs = FrameStep::new(19);
        let mut d1 = vec![0.0; 19];
        let mut d2 = vec![0.0; 19];
        fs.solve_diagonal(a.as_ref(), &var, &b, &mut d1);
        fs.solve_blocks(a.as_ref(), &cc, &qc, &b, &mut d2);
        for j in 0..19 {
            assert!((d1[j] - d2[j]).abs() < 1e-12);
        }
    }
}
