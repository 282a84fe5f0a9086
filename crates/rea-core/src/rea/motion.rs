//! The measured motion q'(t), q̇'(t), q̈'(t) between frames (paper eq. 13 needs it at RK4's
//! intermediate times). The default representation is the piecewise quintic Hermite
//! interpolant of the frame values of q', q̇' and q̈': C², and its first and second
//! derivatives are exactly the interpolants of q̇' and q̈' at the frames, so the three stay
//! one smooth representation. A pipeline that produced q̇', q̈' from its own spline can
//! supply that spline instead by implementing [`MeasuredMotion`].

/// A measured motion, evaluated in interval `k` (between frames k and k+1) at the fraction
/// `tau` in [0, 1].
pub trait MeasuredMotion: Sync {
    /// Writes q', q̇', q̈' (each nq) at interval `k`, fraction `tau`.
    fn eval(&self, k: usize, tau: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]);
}

/// Piecewise quintic Hermite interpolation of frame values (see the module docs).
#[derive(Clone, Debug)]
pub struct QuinticHermiteMotion<'a> {
    time: &'a [f64],
    q: &'a [f64],
    qd: &'a [f64],
    qdd: &'a [f64],
    nq: usize,
}

impl<'a> QuinticHermiteMotion<'a> {
    /// From row-major (n_frames x nq) arrays; shapes must have been validated.
    pub fn new(time: &'a [f64], q: &'a [f64], qd: &'a [f64], qdd: &'a [f64], nq: usize) -> Self {
        Self {
            time,
            q,
            qd,
            qdd,
            nq,
        }
    }
}

impl MeasuredMotion for QuinticHermiteMotion<'_> {
    fn eval(&self, k: usize, tau: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let nq = self.nq;
        let k = k.min(self.time.len().saturating_sub(2));
        let h = self.time[k + 1] - self.time[k];
        let t = tau;
        let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
        // Basis for p0, v0 h, a0 h², a1 h², v1 h, p1 and their first and second derivatives
        // with respect to tau.
        let b = [
            1.0 - 10.0 * t3 + 15.0 * t4 - 6.0 * t5,
            t - 6.0 * t3 + 8.0 * t4 - 3.0 * t5,
            0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5,
            0.5 * t3 - t4 + 0.5 * t5,
            -4.0 * t3 + 7.0 * t4 - 3.0 * t5,
            10.0 * t3 - 15.0 * t4 + 6.0 * t5,
        ];
        let d = [
            -30.0 * t2 + 60.0 * t3 - 30.0 * t4,
            1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t4,
            t - 4.5 * t2 + 6.0 * t3 - 2.5 * t4,
            1.5 * t2 - 4.0 * t3 + 2.5 * t4,
            -12.0 * t2 + 28.0 * t3 - 15.0 * t4,
            30.0 * t2 - 60.0 * t3 + 30.0 * t4,
        ];
        let dd = [
            -60.0 * t + 180.0 * t2 - 120.0 * t3,
            -36.0 * t + 96.0 * t2 - 60.0 * t3,
            1.0 - 9.0 * t + 18.0 * t2 - 10.0 * t3,
            3.0 * t - 12.0 * t2 + 10.0 * t3,
            -24.0 * t + 84.0 * t2 - 60.0 * t3,
            60.0 * t - 180.0 * t2 + 120.0 * t3,
        ];
        let (r0, r1) = (k * nq, (k + 1) * nq);
        for i in 0..nq {
            let c = [
                self.q[r0 + i],
                self.qd[r0 + i] * h,
                self.qdd[r0 + i] * h * h,
                self.qdd[r1 + i] * h * h,
                self.qd[r1 + i] * h,
                self.q[r1 + i],
            ];
            let (mut p, mut v, mut a) = (0.0, 0.0, 0.0);
            for j in 0..6 {
                p += b[j] * c[j];
                v += d[j] * c[j];
                a += dd[j] * c[j];
            }
            q[i] = p;
            qd[i] = v / h;
            qdd[i] = a / (h * h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_quintic_polynomials_and_frame_values() {
        // p(t) = 1 + 2t - t^2 + 0.5 t^3 - 0.3 t^4 + 0.1 t^5 on an uneven grid.
        let p =
            |t: f64| 1.0 + 2.0 * t - t * t + 0.5 * t.powi(3) - 0.3 * t.powi(4) + 0.1 * t.powi(5);
        let dp = |t: f64| 2.0 - 2.0 * t + 1.5 * t * t - 1.2 * t.powi(3) + 0.5 * t.powi(4);
        let ddp = |t: f64| -2.0 + 3.0 * t - 3.6 * t * t + 2.0 * t.powi(3);
        let time = vec![0.0, 0.3, 0.5, 1.1];
        let q: Vec<f64> = time.iter().map(|&t| p(t)).collect();
        let qd: Vec<f64> = time.iter().map(|&t| dp(t)).collect();
        let qdd: Vec<f64> = time.iter().map(|&t| ddp(t)).collect();
        let m = QuinticHermiteMotion::new(&time, &q, &qd, &qdd, 1);
        let (mut a, mut b, mut c) = ([0.0], [0.0], [0.0]);
        for k in 0..3 {
            for tau in [0.0, 0.25, 0.5, 0.9, 1.0] {
                m.eval(k, tau, &mut a, &mut b, &mut c);
                let t = time[k] + tau * (time[k + 1] - time[k]);
                assert!((a[0] - p(t)).abs() < 1e-12);
                assert!((b[0] - dp(t)).abs() < 1e-11);
                assert!((c[0] - ddp(t)).abs() < 1e-10);
            }
        }
    }
}
