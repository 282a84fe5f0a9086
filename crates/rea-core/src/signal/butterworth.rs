//! Butterworth low-pass filters as second-order sections, and the zero-lag (forward-backward)
//! application used in biomechanics.
//!
//! Design: analog Butterworth prototype poles `p_k = exp(iπ(2k + N + 1) / (2N))`, cutoff
//! pre-warped to `Ωc = 2 fs tan(π fc / fs)`, bilinear transform `z = (2fs + s) / (2fs - s)`,
//! conjugate pole pairs grouped into biquads with the `N` zeros at `z = -1`, each section
//! normalised to unit DC gain. This is the design of `scipy.signal.butter(N, fc, fs=fs,
//! output='sos')` (up to section order and gain distribution, i.e. rounding); checked against
//! it in `tests/rust/signal.rs`.
//!
//! Filtering: transposed direct form II per section (as `scipy.signal.sosfilt`). Zero-lag
//! filtering follows `scipy.signal.sosfiltfilt` exactly: odd extension of `padlen` samples at
//! both ends (`2 x[0] - x[padlen..1]`), initial conditions of the step response steady state
//! (`sosfilt_zi`) scaled by the first sample, a forward pass, a backward pass started from the
//! steady state of the last forward output, and the padding cut off.

use crate::error::{Error, Result, check_finite};

/// One second-order section `[b0, b1, b2, a0, a1, a2]` (`a0 = 1`), scipy's `sos` row layout.
pub type Section = [f64; 6];

/// A causal Butterworth low-pass filter of order `order` (one pass), as second-order sections.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    order: usize,
    cutoff_hz: f64,
    sample_rate_hz: f64,
    sections: Vec<Section>,
}

fn check_rates(cutoff_hz: f64, sample_rate_hz: f64) -> Result<()> {
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(Error::invalid(
            "sample rate (Hz)",
            "a finite number > 0",
            sample_rate_hz,
        ));
    }
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < 0.5 * sample_rate_hz) {
        return Err(Error::invalid(
            "cutoff frequency (Hz)",
            format!(
                "0 < fc < fs/2 = {} Hz (the Nyquist frequency)",
                0.5 * sample_rate_hz
            ),
            cutoff_hz,
        ));
    }
    Ok(())
}

impl Butterworth {
    /// Designs an order-`order` low-pass with -3 dB at `cutoff_hz` for samples at
    /// `sample_rate_hz` (scipy's `butter(order, cutoff_hz, fs=sample_rate_hz)`).
    ///
    /// # Errors
    /// [`Error::InvalidValue`] unless `order >= 1` and `0 < cutoff_hz < sample_rate_hz / 2`.
    pub fn lowpass(order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self> {
        check_rates(cutoff_hz, sample_rate_hz)?;
        let warped = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        Self::from_warped(order, warped, cutoff_hz, sample_rate_hz)
    }

    /// Design from the pre-warped normalised cutoff `w = tan(π fc / fs)`.
    pub(crate) fn from_warped(
        order: usize,
        warped: f64,
        cutoff_hz: f64,
        sample_rate_hz: f64,
    ) -> Result<Self> {
        if order == 0 {
            return Err(Error::invalid("Butterworth order", "at least 1", order));
        }
        // With fs normalised to 1/2 (so 2 fs = 1), Ωc = w and z = (1 + w p) / (1 - w p).
        let mut sections = Vec::with_capacity(order.div_ceil(2));
        let nf = order as f64;
        for k in 0..order / 2 {
            let theta = std::f64::consts::PI * (2.0 * k as f64 + nf + 1.0) / (2.0 * nf);
            let (pr, pi) = (warped * theta.cos(), warped * theta.sin());
            // z = (1 + p) / (1 - p) for the scaled pole p = pr + i pi.
            let den = (1.0 - pr) * (1.0 - pr) + pi * pi;
            let zr = ((1.0 + pr) * (1.0 - pr) - pi * pi) / den;
            let zi = (2.0 * pi) / den;
            let a1 = -2.0 * zr;
            let a2 = zr * zr + zi * zi;
            let g = (1.0 + a1 + a2) / 4.0;
            sections.push([g, 2.0 * g, g, 1.0, a1, a2]);
        }
        if order % 2 == 1 {
            // Real pole at p = -w.
            let z = (1.0 - warped) / (1.0 + warped);
            let g = (1.0 - z) / 2.0;
            sections.push([g, g, 0.0, 1.0, -z, 0.0]);
        }
        Ok(Self {
            order,
            cutoff_hz,
            sample_rate_hz,
            sections,
        })
    }

    /// Filter order (one pass).
    pub fn order(&self) -> usize {
        self.order
    }

    /// Cutoff (-3 dB of one pass) in Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Sample rate in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// The second-order sections (`ceil(order / 2)` rows of `[b0, b1, b2, 1, a1, a2]`).
    pub fn sections(&self) -> &[Section] {
        &self.sections
    }

    /// Magnitude of the frequency response of one pass at `f_hz`
    /// (`|H(exp(2πi f / fs))|`).
    pub fn gain_at(&self, f_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f_hz / self.sample_rate_hz;
        let (c1, s1, c2, s2) = (w.cos(), w.sin(), (2.0 * w).cos(), (2.0 * w).sin());
        self.sections
            .iter()
            .map(|s| {
                // Evaluate at z^-1 = exp(-iw).
                let (nr, ni) = (s[0] + s[1] * c1 + s[2] * c2, -(s[1] * s1 + s[2] * s2));
                let (dr, di) = (s[3] + s[4] * c1 + s[5] * c2, -(s[4] * s1 + s[5] * s2));
                ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt()
            })
            .product()
    }

    /// Steady-state section states for a unit step input (scipy's `sosfilt_zi`):
    /// `[z0, z1]` per section.
    pub fn step_state(&self) -> Vec<[f64; 2]> {
        let mut scale = 1.0;
        self.sections
            .iter()
            .map(|s| {
                let [b0, b1, b2, _, a1, a2] = *s;
                // lfilter_zi for a biquad in transposed direct form II.
                let z0 = (b1 + b2 - b0 * (a1 + a2)) / (1.0 + a1 + a2);
                let z1 = b2 - a2 * b0 - a2 * z0;
                let out = [scale * z0, scale * z1];
                scale *= (b0 + b1 + b2) / (1.0 + a1 + a2);
                out
            })
            .collect()
    }

    /// Runs the filter over `x` in place from section states `state` (updated).
    pub fn filter_in_place(&self, x: &mut [f64], state: &mut [[f64; 2]]) {
        for (s, z) in self.sections.iter().zip(state.iter_mut()) {
            let [b0, b1, b2, _, a1, a2] = *s;
            let (mut z0, mut z1) = (z[0], z[1]);
            for v in x.iter_mut() {
                let xi = *v;
                let yi = b0 * xi + z0;
                z0 = b1 * xi - a1 * yi + z1;
                z1 = b2 * xi - a2 * yi;
                *v = yi;
            }
            *z = [z0, z1];
        }
    }

    /// scipy's default edge padding for `sosfiltfilt`: `3 (2 n_sections + 1 - k)` samples,
    /// `k` = number of sections with `b2 = a2 = 0` (the first-order section of an odd order);
    /// equal to `3 (order + 1)` for every order, which is also `filtfilt`'s `3 max(len(a),
    /// len(b))`.
    pub fn default_pad_len(&self) -> usize {
        3 * (self.order + 1)
    }

    /// Zero-phase forward-backward filtering (scipy's `sosfiltfilt(sos, x, padtype='odd',
    /// padlen=pad_len)`), into `y` (same length as `x`). `work` is resized to
    /// `x.len() + 2 pad_len` and reused.
    ///
    /// The effective filter has order `2 order`, gain `|H|²` (-6 dB at the cutoff) and zero
    /// phase.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming the first non-finite sample;
    /// [`Error::ShapeMismatch`] if `x.len() <= pad_len` (scipy's condition) or `y` has another
    /// length.
    pub fn filtfilt_into(
        &self,
        x: &[f64],
        y: &mut [f64],
        pad_len: usize,
        work: &mut Vec<f64>,
    ) -> Result<()> {
        let n = x.len();
        if y.len() != n {
            return Err(Error::shape("filter output", n, y.len()));
        }
        if n <= pad_len || n < 2 {
            return Err(Error::shape(
                "signal length",
                format!("more than {} samples (the edge padding)", pad_len.max(1)),
                n,
            ));
        }
        check_finite("signal", x)?;
        let p = pad_len;
        work.clear();
        work.reserve(n + 2 * p);
        // Odd extension: 2 x[0] - x[p], ..., 2 x[0] - x[1].
        work.extend((1..=p).rev().map(|i| 2.0 * x[0] - x[i]));
        work.extend_from_slice(x);
        work.extend((1..=p).map(|i| 2.0 * x[n - 1] - x[n - 1 - i]));

        let zi = self.step_state();
        let mut state: Vec<[f64; 2]> = zi
            .iter()
            .map(|z| [z[0] * work[0], z[1] * work[0]])
            .collect();
        self.filter_in_place(work, &mut state);
        work.reverse();
        let y0 = work[0];
        for (s, z) in state.iter_mut().zip(&zi) {
            *s = [z[0] * y0, z[1] * y0];
        }
        self.filter_in_place(work, &mut state);
        // work is reversed: output sample i is work[len - 1 - (p + i)].
        let len = work.len();
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = work[len - 1 - p - i];
        }
        Ok(())
    }

    /// [`Self::filtfilt_into`] with scipy's default padding, returning a new vector.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>> {
        let mut y = vec![0.0; x.len()];
        self.filtfilt_into(x, &mut y, self.default_pad_len(), &mut Vec::new())?;
        Ok(y)
    }
}

/// A zero-lag (forward-backward) Butterworth low-pass whose `order` is the order of the
/// **effective** filter after both passes (the biomechanics convention of Winter 2009,
/// "Biomechanics and Motor Control of Human Movement", 4th ed., section 3.4.4: "a
/// second-order filter run twice is a fourth-order zero-lag filter"). Each pass is a
/// Butterworth of order `order / 2`.
///
/// Other conventions map as: `scipy.signal.filtfilt(*butter(N, ...))` and `sosfiltfilt` =
/// `order = 2N`; OpenSim's `Signal::LowpassIIR` (3rd order per pass, forward and backward) =
/// `order = 6`.
///
/// Gain at the cutoff: without correction each pass is -3 dB at `fc`, so the cascade is
/// `1/2` (-6.02 dB). With `cutoff_correction`, each pass is designed at the frequency `fd`
/// with `tan(π fd / fs) = tan(π fc / fs) / C`, `C = (√2 - 1)^(1 / order)`, which puts the
/// cascade's -3 dB exactly at `fc` (the correction of Winter 2009, eq. 3.20, and Robertson &
/// Dowling 2003, J. Electromyogr. Kinesiol. 13:569, applied to the pre-warped frequency so it
/// is exact for the digital filter).
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroLagLowpass {
    order: usize,
    cutoff_hz: f64,
    pass: Butterworth,
    pad_len: usize,
}

impl ZeroLagLowpass {
    /// Designs the zero-lag filter.
    ///
    /// - `order`: effective order after both passes, even, >= 2 (4 = 2nd order per pass).
    /// - `cutoff_hz`, `sample_rate_hz`: `0 < fc < fs / 2`.
    /// - `pad_len`: odd-extension length in samples at each end; `None` = scipy's default
    ///   `3 (order / 2 + 1)`.
    /// - `cutoff_correction`: see the type documentation.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for an odd or zero order or a cutoff outside `(0, fs/2)`.
    pub fn new(
        order: usize,
        cutoff_hz: f64,
        sample_rate_hz: f64,
        pad_len: Option<usize>,
        cutoff_correction: bool,
    ) -> Result<Self> {
        if order == 0 || order % 2 == 1 {
            return Err(Error::invalid(
                "zero-lag filter order",
                "an even number >= 2 (the order after the forward and backward passes)",
                order,
            ));
        }
        check_rates(cutoff_hz, sample_rate_hz)?;
        let pass_order = order / 2;
        let mut warped = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let mut design_hz = cutoff_hz;
        if cutoff_correction {
            let c = (std::f64::consts::SQRT_2 - 1.0).powf(1.0 / order as f64);
            warped /= c;
            design_hz = warped.atan() * sample_rate_hz / std::f64::consts::PI;
        }
        let pass = Butterworth::from_warped(pass_order, warped, design_hz, sample_rate_hz)?;
        let pad_len = pad_len.unwrap_or_else(|| pass.default_pad_len());
        Ok(Self {
            order,
            cutoff_hz,
            pass,
            pad_len,
        })
    }

    /// Effective order (both passes).
    pub fn order(&self) -> usize {
        self.order
    }

    /// Requested cutoff in Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// The one-pass filter (its cutoff is the design frequency, corrected or not).
    pub fn pass(&self) -> &Butterworth {
        &self.pass
    }

    /// Edge padding in samples at each end.
    pub fn pad_len(&self) -> usize {
        self.pad_len
    }

    /// Gain of the zero-lag cascade at `f_hz` (`|H(f)|²` of one pass).
    pub fn gain_at(&self, f_hz: f64) -> f64 {
        self.pass.gain_at(f_hz).powi(2)
    }

    /// Filters `x` into `y` (same length); `work` is scratch reused between calls.
    ///
    /// # Errors
    /// As [`Butterworth::filtfilt_into`].
    pub fn apply_into(&self, x: &[f64], y: &mut [f64], work: &mut Vec<f64>) -> Result<()> {
        self.pass.filtfilt_into(x, y, self.pad_len, work)
    }

    /// Filters `x`, returning a new vector.
    ///
    /// # Errors
    /// As [`Butterworth::filtfilt_into`].
    pub fn apply(&self, x: &[f64]) -> Result<Vec<f64>> {
        let mut y = vec![0.0; x.len()];
        self.apply_into(x, &mut y, &mut Vec::new())?;
        Ok(y)
    }

    /// Filters every channel of `data`, a row-major `(n_frames, n_channels)` array (time axis
    /// first), returning an array of the same shape.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if `data.len()` is not a multiple of `n_channels`;
    /// [`Error::InvalidValue`] naming frame and channel of the first non-finite sample; as
    /// [`Butterworth::filtfilt_into`] otherwise.
    pub fn apply_channels(&self, data: &[f64], n_channels: usize) -> Result<Vec<f64>> {
        if n_channels == 0 || !data.len().is_multiple_of(n_channels) {
            return Err(Error::shape(
                "filter input (n_frames x n_channels)",
                format!("a multiple of {n_channels}"),
                data.len(),
            ));
        }
        if let Some((i, v)) = data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::invalid(
                format!(
                    "signal[frame {}, channel {}]",
                    i / n_channels,
                    i % n_channels
                ),
                "a finite number",
                v,
            ));
        }
        let n_frames = data.len() / n_channels;
        let mut out = vec![0.0; data.len()];
        let mut col = vec![0.0; n_frames];
        let mut filtered = vec![0.0; n_frames];
        let mut work = Vec::new();
        for c in 0..n_channels {
            for (f, v) in col.iter_mut().enumerate() {
                *v = data[f * n_channels + c];
            }
            self.apply_into(&col, &mut filtered, &mut work)?;
            for (f, v) in filtered.iter().enumerate() {
                out[f * n_channels + c] = *v;
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_pass_is_minus_3db_at_cutoff_and_unity_at_dc() {
        for order in 1..=8 {
            let f = Butterworth::lowpass(order, 6.0, 100.0).expect("valid");
            assert!((f.gain_at(0.0) - 1.0).abs() < 1e-13);
            assert!((f.gain_at(6.0) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
            assert!(f.gain_at(50.0) < 1e-10); // zeros at z = -1
        }
    }

    #[test]
    fn corrected_cascade_is_minus_3db_at_cutoff() {
        let f = ZeroLagLowpass::new(4, 6.0, 100.0, None, true).expect("valid");
        assert!((f.gain_at(6.0) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        let g = ZeroLagLowpass::new(4, 6.0, 100.0, None, false).expect("valid");
        assert!((g.gain_at(6.0) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_design() {
        assert!(Butterworth::lowpass(2, 50.0, 100.0).is_err());
        assert!(Butterworth::lowpass(2, 0.0, 100.0).is_err());
        assert!(Butterworth::lowpass(0, 5.0, 100.0).is_err());
        assert!(ZeroLagLowpass::new(3, 5.0, 100.0, None, false).is_err());
    }

    #[test]
    fn step_state_is_steady() {
        let f = Butterworth::lowpass(5, 10.0, 100.0).expect("valid");
        let mut state = f.step_state();
        let mut x = vec![1.0; 50];
        f.filter_in_place(&mut x, &mut state);
        assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-14));
    }
}
