//! Small dense kernels of the reduction: an in-place Cholesky factorisation with its
//! condition estimate, and the two triangular solves.

// Dense kernels on small matrices index rows and columns explicitly, as in `frame`.
#![allow(clippy::needless_range_loop)]

use faer::Mat;

/// Copies the leading `n x n` block of `from` into `to`.
pub(super) fn copy_square(from: &Mat<f64>, to: &mut Mat<f64>, n: usize) {
    for i in 0..n {
        for k in 0..n {
            to[(i, k)] = from[(i, k)];
        }
    }
}

/// Cholesky factor `L` (`A = L Lᵀ`) of the leading `n x n` block of `a`, in place in its
/// lower triangle (the upper triangle is not read). Returns the smallest over the largest
/// pivot (`L_jj²`), a cheap reciprocal condition estimate, or `None` when a pivot is not
/// positive and finite. Checked by solving against the original matrix (tests below).
pub(super) fn cholesky(a: &mut Mat<f64>, n: usize) -> Option<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..n {
        let mut s = a[(j, j)];
        for k in 0..j {
            s -= a[(j, k)] * a[(j, k)];
        }
        if !s.is_finite() || s <= 0.0 {
            return None;
        }
        let l = s.sqrt();
        a[(j, j)] = l;
        lo = lo.min(s);
        hi = hi.max(s);
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / l;
        }
    }
    Some(if hi > 0.0 { lo / hi } else { 0.0 })
}

/// Solves `L y = x` in place (`L` the lower triangle of the leading `n x n` block of `l`).
pub(super) fn solve_lower(l: &Mat<f64>, n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
}

/// Solves `Lᵀ y = x` in place (`L` as in [`solve_lower`]).
pub(super) fn solve_upper_t(l: &Mat<f64>, n: usize, x: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_cholesky_solves() {
        let mut a = Mat::from_fn(3, 3, |i, j| if i == j { 4.0 } else { 1.0 });
        let a0 = a.clone();
        cholesky(&mut a, 3).expect("spd");
        let mut x = vec![1.0, 2.0, 3.0];
        solve_lower(&a, 3, &mut x);
        solve_upper_t(&a, 3, &mut x);
        for i in 0..3 {
            let s: f64 = (0..3).map(|j| a0[(i, j)] * x[j]).sum();
            assert!((s - (i + 1) as f64).abs() < 1e-12);
        }
    }
}
