//! Banded LU factorisation with partial pivoting (the algorithm of LAPACK `dgbtrf`/`dgbtrs`,
//! Golub & Van Loan 2013, section 4.3.5), for the spline systems: factor once per time grid,
//! solve once per channel.

// Index loops mirror the LAPACK algorithm and keep the band arithmetic readable.
#![allow(clippy::needless_range_loop)]

/// An `n × n` matrix with `kl` sub- and `ku` super-diagonals, factorised in place.
///
/// Row `i` stores columns `i - kl .. i + kl + ku` (the extra `kl` columns hold the fill-in of
/// pivoting); the multipliers of step `k` stay in column `k` of the rows below it.
#[derive(Debug, Clone)]
pub(crate) struct BandedLu {
    n: usize,
    kl: usize,
    ku: usize,
    w: usize,
    a: Vec<f64>,
    piv: Vec<usize>,
}

impl BandedLu {
    /// A zero matrix.
    pub fn zeros(n: usize, kl: usize, ku: usize) -> Self {
        let w = 2 * kl + ku + 1;
        Self {
            n,
            kl,
            ku,
            w,
            a: vec![0.0; n * w],
            piv: (0..n).collect(),
        }
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        debug_assert!(j + self.kl >= i && j + self.kl < i + self.w);
        i * self.w + (j + self.kl - i)
    }

    /// Adds `v` to entry `(i, j)`, which must lie within the band (`i - kl <= j <= i + ku`).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let k = self.idx(i, j);
        self.a[k] += v;
    }

    /// Factorises in place. Returns the column of a zero pivot if the matrix is singular.
    pub fn factor(&mut self) -> Result<(), usize> {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            let last_col = (k + kl + ku).min(n - 1);
            let mut p = k;
            let mut best = self.a[self.idx(k, k)].abs();
            for r in k + 1..=last_row {
                let v = self.a[self.idx(r, k)].abs();
                if v > best {
                    best = v;
                    p = r;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return Err(k);
            }
            self.piv[k] = p;
            if p != k {
                for c in k..=last_col {
                    let (i1, i2) = (self.idx(k, c), self.idx(p, c));
                    self.a.swap(i1, i2);
                }
            }
            let pivot = self.a[self.idx(k, k)];
            for r in k + 1..=last_row {
                let irk = self.idx(r, k);
                let l = self.a[irk] / pivot;
                self.a[irk] = l;
                if l != 0.0 {
                    for c in k + 1..=last_col {
                        let (irc, ikc) = (self.idx(r, c), self.idx(k, c));
                        self.a[irc] -= l * self.a[ikc];
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = b` in place (after [`Self::factor`]).
    pub fn solve(&self, b: &mut [f64]) {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        for k in 0..n {
            let p = self.piv[k];
            if p != k {
                b.swap(k, p);
            }
            let bk = b[k];
            if bk != 0.0 {
                for r in k + 1..=(k + kl).min(n - 1) {
                    b[r] -= self.a[self.idx(r, k)] * bk;
                }
            }
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for c in i + 1..=(i + kl + ku).min(n - 1) {
                s -= self.a[self.idx(i, c)] * b[c];
            }
            b[i] = s / self.a[self.idx(i, i)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pivoting_banded_system() {
        // A 7x7 matrix with kl = 2, ku = 1 and a zero leading diagonal entry (needs pivoting).
        let n = 7;
        let (kl, ku) = (2, 1);
        let mut dense = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in i.saturating_sub(kl)..=(i + ku).min(n - 1) {
                dense[i][j] = ((i * 7 + j * 3) % 5) as f64 - 1.5 + if i == j { 0.0 } else { 0.3 };
            }
        }
        dense[0][0] = 0.0;
        let mut lu = BandedLu::zeros(n, kl, ku);
        for i in 0..n {
            for j in i.saturating_sub(kl)..=(i + ku).min(n - 1) {
                lu.add(i, j, dense[i][j]);
            }
        }
        lu.factor().expect("nonsingular");
        let x_true: Vec<f64> = (0..n).map(|i| 1.0 + i as f64 * 0.25).collect();
        let mut b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| dense[i][j] * x_true[j]).sum())
            .collect();
        lu.solve(&mut b);
        for (u, v) in b.iter().zip(&x_true) {
            assert!((u - v).abs() < 1e-12, "{b:?}");
        }
    }
}
