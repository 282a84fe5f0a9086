//! Winter's residual analysis: the cutoff of a zero-lag low-pass filter chosen from the data.
//!
//! Winter (2009), *Biomechanics and Motor Control of Human Movement*, 4th ed., section
//! 3.4.4.3: filter the signal at a range of cutoffs `fc` and plot the RMS residual
//! `R(fc) = sqrt(mean((x - x̂_fc)²))`. Where only noise is removed (high `fc`) the residual
//! falls on a straight line; its intercept at `fc = 0` estimates the RMS of the noise. The
//! cutoff is where the residual curve comes down to that level: below it the filter starts
//! removing signal, above it it passes noise.
//!
//! The noise line is fitted over `[0.25, 0.5] f_N` (`f_N` the Nyquist frequency) and the
//! grid runs from 1 Hz to `0.9 f_N` in steps of 0.25 Hz. The fitted range is a choice the
//! method leaves open and the cutoff depends on it; this one was chosen on two real trials'
//! raw markers, where it gives the cutoffs their labs chose (Gait2354 subject01 walking,
//! 60 Hz: median 6.25 Hz, OpenSim's set-ups and the paper use 6 Hz; BMClab running, 150 Hz:
//! 15.25 Hz, the lab's RRA set-up uses 15 Hz), where `[0.5, 0.9] f_N` gives 7.25 and
//! 26.25 Hz (measurements: docs/running.md).

use super::ZeroLagLowpass;
use crate::error::Result;

/// Lowest cutoff of the grid, Hz.
const GRID_START_HZ: f64 = 1.0;
/// Step of the grid, Hz.
const GRID_STEP_HZ: f64 = 0.25;
/// The noise line is fitted over `[FIT_FROM, FIT_TO] f_N`.
const FIT_FROM: f64 = 0.25;
const FIT_TO: f64 = 0.5;
/// The grid ends at `GRID_END f_N`.
const GRID_END: f64 = 0.9;

/// The result of [`residual_analysis`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResidualAnalysis {
    /// The chosen cutoff, Hz (a point of the grid).
    pub cutoff_hz: f64,
    /// The noise RMS estimate (the fitted line's intercept), in the signal's unit.
    pub noise_rms: f64,
}

/// Winter's residual analysis of one signal sampled at `sample_rate_hz`, with the zero-lag
/// filter of effective `order` and edge padding `pad_len` (as [`ZeroLagLowpass::new`]).
///
/// `Ok(None)` when the data do not determine a cutoff: a constant signal, fewer than 4 grid
/// points in the fitted range (a sample rate below about 20 Hz), a noise line with a
/// non-positive intercept, or a residual that never comes down to the noise level. (A
/// noise-free signal still gives a cutoff: the filter's edge effects are the "noise".)
///
/// # Errors
/// As [`ZeroLagLowpass::new`] and [`ZeroLagLowpass::apply_into`] (non-finite samples, a
/// signal not longer than the padding).
pub fn residual_analysis(
    x: &[f64],
    sample_rate_hz: f64,
    order: usize,
    pad_len: Option<usize>,
) -> Result<Option<ResidualAnalysis>> {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    if !(hi > lo) {
        return Ok(None);
    }
    let nyquist = 0.5 * sample_rate_hz;
    let n_grid = ((GRID_END * nyquist - GRID_START_HZ) / GRID_STEP_HZ).floor();
    if !(n_grid >= 1.0) {
        return Ok(None);
    }
    let mut y = vec![0.0; x.len()];
    let mut work = Vec::new();
    let mut grid = Vec::with_capacity(n_grid as usize + 1);
    for i in 0..=n_grid as usize {
        let fc = GRID_START_HZ + GRID_STEP_HZ * i as f64;
        ZeroLagLowpass::new(order, fc, sample_rate_hz, pad_len, false)?
            .apply_into(x, &mut y, &mut work)?;
        let ms = x.iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / x.len() as f64;
        grid.push((fc, ms.sqrt()));
    }
    let fit: Vec<(f64, f64)> = grid
        .iter()
        .copied()
        .filter(|(fc, _)| *fc >= FIT_FROM * nyquist && *fc <= FIT_TO * nyquist)
        .collect();
    if fit.len() < 4 {
        return Ok(None);
    }
    // Least-squares line R = a + b fc over the noise region.
    let n = fit.len() as f64;
    let mf = fit.iter().map(|p| p.0).sum::<f64>() / n;
    let mr = fit.iter().map(|p| p.1).sum::<f64>() / n;
    let sff = fit.iter().map(|p| (p.0 - mf).powi(2)).sum::<f64>();
    let sfr = fit.iter().map(|p| (p.0 - mf) * (p.1 - mr)).sum::<f64>();
    let noise = mr - sfr / sff * mf;
    if !(noise > 0.0) {
        return Ok(None);
    }
    Ok(grid
        .iter()
        .find(|(_, r)| *r <= noise)
        .map(|(fc, _)| ResidualAnalysis {
            cutoff_hz: *fc,
            noise_rms: noise,
        }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A 1.5 Hz + 3 Hz signal with white noise, 10 s at `fs`.
    fn noisy(fs: f64, sd: f64, seed: u64) -> Vec<f64> {
        let mut rng = Rng::new(seed);
        (0..(10.0 * fs) as usize)
            .map(|i| {
                let t = i as f64 / fs;
                let w = 2.0 * std::f64::consts::PI;
                (w * 1.5 * t).sin() + 0.3 * (w * 3.0 * t).cos() + sd * rng.normal()
            })
            .collect()
    }

    #[test]
    fn the_noise_level_and_a_cutoff_above_the_signal_are_found() {
        for fs in [60.0, 120.0, 240.0] {
            let r = residual_analysis(&noisy(fs, 0.01, 7), fs, 4, None)
                .expect("analysed")
                .expect("a cutoff");
            // The noise RMS is estimated (sampled white noise of SD 0.01) and the cutoff sits
            // above the signal's 3 Hz and well below the Nyquist frequency.
            assert!((r.noise_rms / 0.01 - 1.0).abs() < 0.2, "{fs} Hz: {r:?}");
            assert!(
                r.cutoff_hz > 3.0 && r.cutoff_hz < 0.5 * fs / 2.0,
                "{fs} Hz: {r:?}"
            );
        }
    }

    #[test]
    fn more_noise_gives_a_lower_cutoff() {
        let fs = 120.0;
        let low = residual_analysis(&noisy(fs, 0.002, 3), fs, 4, None)
            .expect("analysed")
            .expect("a cutoff");
        let high = residual_analysis(&noisy(fs, 0.05, 3), fs, 4, None)
            .expect("analysed")
            .expect("a cutoff");
        assert!(high.cutoff_hz < low.cutoff_hz, "{low:?} {high:?}");
    }

    #[test]
    fn no_cutoff_for_a_constant_and_a_tiny_noise_level_without_noise() {
        let fs = 100.0;
        assert_eq!(
            residual_analysis(&[1.0; 300], fs, 4, None).expect("analysed"),
            None
        );
        // Without noise what is left at high cutoffs is the filter's edge effect: the
        // "noise" found is 1e-3 of the signal, the cutoff above the signal's 3 Hz.
        if let Some(r) = residual_analysis(&noisy(fs, 0.0, 1), fs, 4, None).expect("analysed") {
            assert!(r.noise_rms < 2e-3 && r.cutoff_hz > 3.0, "{r:?}");
        }
    }
}
