//! Resampling multi-channel signals onto new times, linearly or by interpolating splines.
//!
//! Signals are row-major `(n_frames, n_channels)` arrays (time axis first). Target times must
//! lie inside the source time range: extrapolation is refused, with the distance reported.
//! A target time outside the range by at most `1e-9` of the source duration (rounding in
//! frame-time arithmetic) is accepted and clamped.

use super::spline::{MultiSpline, SplineKind, check_grid};
use crate::error::{Error, Result, check_finite};

/// Checks the target times against `[t0, t1]`; returns them clamped into it.
fn check_targets(t_src: &[f64], t_dst: &[f64]) -> Result<Vec<f64>> {
    check_finite("t_dst", t_dst)?;
    let (t0, t1) = (t_src[0], t_src[t_src.len() - 1]);
    let slack = 1e-9 * (t1 - t0);
    t_dst
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            if t < t0 - slack {
                Err(Error::invalid(
                    format!("t_dst[{i}]"),
                    format!("within the source times [{t0}, {t1}]"),
                    format!("{t} ({} s before the first source time)", t0 - t),
                ))
            } else if t > t1 + slack {
                Err(Error::invalid(
                    format!("t_dst[{i}]"),
                    format!("within the source times [{t0}, {t1}]"),
                    format!("{t} ({} s after the last source time)", t - t1),
                ))
            } else {
                Ok(t.clamp(t0, t1))
            }
        })
        .collect()
}

fn check_values(t_src: &[f64], y_src: &[f64], n_channels: usize) -> Result<()> {
    if n_channels == 0 || y_src.len() != t_src.len() * n_channels {
        return Err(Error::shape(
            "source values (n_frames x n_channels)",
            format!("{} x {n_channels}", t_src.len()),
            y_src.len(),
        ));
    }
    check_finite("source values", y_src)
}

/// Linear interpolation of `y_src` (`(t_src.len(), n_channels)`) at `t_dst`; returns a
/// `(t_dst.len(), n_channels)` array.
///
/// # Errors
/// [`Error::InvalidValue`] for a target time outside the source range (naming the index and
/// the distance), non-finite values, or source times that do not strictly increase;
/// [`Error::ShapeMismatch`] for a `y_src` of the wrong size or fewer than 2 source samples.
pub fn resample_linear(
    t_src: &[f64],
    y_src: &[f64],
    n_channels: usize,
    t_dst: &[f64],
) -> Result<Vec<f64>> {
    check_grid(t_src, 2)?;
    check_values(t_src, y_src, n_channels)?;
    let targets = check_targets(t_src, t_dst)?;
    let n = t_src.len();
    let mut out = Vec::with_capacity(t_dst.len() * n_channels);
    for t in targets {
        let i = t_src
            .partition_point(|&tk| tk <= t)
            .saturating_sub(1)
            .min(n - 2);
        let w = (t - t_src[i]) / (t_src[i + 1] - t_src[i]);
        let (a, b) = (
            &y_src[i * n_channels..][..n_channels],
            &y_src[(i + 1) * n_channels..][..n_channels],
        );
        out.extend(a.iter().zip(b).map(|(ya, yb)| ya + w * (yb - ya)));
    }
    Ok(out)
}

/// Spline interpolation of `y_src` at `t_dst` with splines of `kind`; returns a
/// `(t_dst.len(), n_channels)` array. Errors as [`resample_linear`] and [`MultiSpline::new`].
pub fn resample_spline(
    kind: SplineKind,
    t_src: &[f64],
    y_src: &[f64],
    n_channels: usize,
    t_dst: &[f64],
) -> Result<Vec<f64>> {
    check_grid(t_src, kind.min_points())?;
    check_values(t_src, y_src, n_channels)?;
    let targets = check_targets(t_src, t_dst)?;
    let spline = MultiSpline::new(kind, t_src, y_src, n_channels)?;
    let mut out = vec![0.0; t_dst.len() * n_channels];
    let mut dy = vec![0.0; n_channels];
    let mut ddy = vec![0.0; n_channels];
    for (t, row) in targets.iter().zip(out.chunks_exact_mut(n_channels)) {
        spline.eval_all(*t, row, &mut dy, &mut ddy)?;
    }
    Ok(out)
}
