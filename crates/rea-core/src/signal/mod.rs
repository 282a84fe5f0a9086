//! Signal processing for measured gait data: zero-lag Butterworth filtering, interpolating
//! splines with analytic derivatives, and resampling.
//!
//! Nothing here knows about gait: the REA defaults (6 Hz for coordinates, 50 Hz for the
//! residual reactions; Remy & Thelen 2009, section 2.8) live only in [`FilterSettings`].
//!
//! | need | use |
//! |---|---|
//! | zero-lag low-pass of a signal or of `(n_frames, n_channels)` data | [`ZeroLagLowpass`] (from [`FilterSettings`]) |
//! | a causal Butterworth, its sections or its response | [`Butterworth`] |
//! | `q, q̇, q̈` at any time from sampled coordinates | [`MultiSpline`] ([`SplineKind::QuinticNotAKnot`] for smooth second derivatives) |
//! | one channel | [`CubicSpline`], [`QuinticSpline`] |
//! | values on another time grid | [`resample_linear`], [`resample_spline`] |
//! | a cutoff chosen from the data (Winter's residual analysis) | [`residual_analysis`] |
//!
//! Independent checks (`tests/rust/signal.rs`): scipy 1.17.1 (`sosfiltfilt`, `filtfilt`,
//! `CubicSpline`, `make_interp_spline(k=5)`) through committed fixtures to 1e-10, closed-form
//! gains, exact reproduction of polynomials, finite differences of the derivatives.

mod banded;
mod butterworth;
mod resample;
mod residual;
mod spline;

pub use butterworth::{Butterworth, Section, ZeroLagLowpass};
pub use resample::{resample_linear, resample_spline};
pub use residual::{ResidualAnalysis, residual_analysis};
pub use spline::{CubicSpline, MultiSpline, QuinticSpline, SplineKind};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Low-pass filter settings for measured data. TOML example:
///
/// ```toml
/// coordinate_cutoff_hz = 6.0
/// coordinate_cutoff = "auto"
/// reaction_cutoff_hz = 50.0
/// order = 4
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSettings {
    /// Cutoff for generalised coordinates (and markers), Hz. Default 6 Hz (Remy & Thelen
    /// 2009, section 2.8; also the usual choice for walking kinematics, Winter 2009,
    /// section 3.4.4).
    pub coordinate_cutoff_hz: f64,
    /// How the lab pipeline ([`crate::pipeline`]) chooses the coordinate cutoff; see
    /// [`CutoffRule`]. Default [`CutoffRule::Auto`]. The filters made by
    /// [`Self::coordinate_filter`] always use `coordinate_cutoff_hz`.
    pub coordinate_cutoff: CutoffRule,
    /// Cutoff for the residual reactions / ground reaction data, Hz. Default 50 Hz (Remy &
    /// Thelen 2009, section 2.8). Must be below half the sample rate of that data.
    pub reaction_cutoff_hz: f64,
    /// Order of the **effective** zero-lag filter after the forward and backward passes
    /// (even, >= 2). Default 4: a 2nd-order Butterworth run forward and backward, the
    /// biomechanics convention of Winter (2009, section 3.4.4). scipy's
    /// `filtfilt(*butter(N))` is `order = 2N`; OpenSim's `Signal::LowpassIIR` is `order = 6`.
    pub order: usize,
    /// Odd-reflection padding at each end, in samples; `None` (default) = scipy's default
    /// `3 (order / 2 + 1)` (9 for order 4). OpenSim pads half the signal length.
    pub pad_samples: Option<usize>,
    /// Design each pass so that the cascade is -3 dB at the cutoff (Winter's correction,
    /// exact for the digital filter; see [`ZeroLagLowpass`]). Default `false`: each pass is
    /// -3 dB at the cutoff, the cascade -6 dB, as scipy and OpenSim do.
    pub cutoff_correction: bool,
}

/// How the coordinate cutoff of the lab pipeline is chosen.
///
/// Why not always 6 Hz: the paper's 6 Hz (section 2.8) is a walking cutoff. Running has
/// impacts and flight phases whose motion lies above it; on the BMClab running trial
/// (docs/running.md) 6 Hz moved seven joint angles 1.0-1.8 deg RMS (up to 6.7 deg) away from
/// the IK that REA is meant to keep, where the cutoff found by residual analysis kept every
/// angle within 1 deg. Why not always residual analysis: it is sensitive to the sample rate
/// and to how the noise line is fitted, and on walking it gives a higher cutoff (8.75 Hz on
/// Gait2354 subject01 at 60 Hz) than the 6 Hz of the paper and of OpenSim's example set-ups,
/// against which the walking results are checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CutoffRule {
    /// Always `coordinate_cutoff_hz`.
    Fixed,
    /// Winter's residual analysis ([`residual_analysis`]) of every free coordinate of the
    /// trial's IK; the median of their cutoffs, never below `coordinate_cutoff_hz`.
    ResidualAnalysis,
    /// `coordinate_cutoff_hz` unless the analysed window has a flight phase (frames with no
    /// measured contact, i.e. running or jumping), then as `ResidualAnalysis`.
    Auto,
}

impl Default for FilterSettings {
    fn default() -> Self {
        Self {
            coordinate_cutoff_hz: 6.0,
            coordinate_cutoff: CutoffRule::Auto,
            reaction_cutoff_hz: 50.0,
            order: 4,
            pad_samples: None,
            cutoff_correction: false,
        }
    }
}

impl FilterSettings {
    /// Checks the settings that do not depend on the sample rate.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("coordinate_cutoff_hz", self.coordinate_cutoff_hz),
            ("reaction_cutoff_hz", self.reaction_cutoff_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Settings {
                    name: name.into(),
                    msg: format!("must be a finite frequency > 0 Hz, got {v}"),
                });
            }
        }
        if self.order == 0 || self.order % 2 == 1 {
            return Err(Error::Settings {
                name: "order".into(),
                msg: format!(
                    "must be even and >= 2 (the order after the forward and backward passes), got {}",
                    self.order
                ),
            });
        }
        Ok(())
    }

    /// The coordinate filter for data sampled at `sample_rate_hz`.
    ///
    /// # Errors
    /// [`Error::Settings`] from [`Self::validate`]; [`Error::InvalidValue`] if the cutoff is
    /// not below `sample_rate_hz / 2`.
    pub fn coordinate_filter(&self, sample_rate_hz: f64) -> Result<ZeroLagLowpass> {
        self.validate()?;
        ZeroLagLowpass::new(
            self.order,
            self.coordinate_cutoff_hz,
            sample_rate_hz,
            self.pad_samples,
            self.cutoff_correction,
        )
    }

    /// The reaction filter for data sampled at `sample_rate_hz`. Errors as
    /// [`Self::coordinate_filter`].
    pub fn reaction_filter(&self, sample_rate_hz: f64) -> Result<ZeroLagLowpass> {
        self.validate()?;
        ZeroLagLowpass::new(
            self.order,
            self.reaction_cutoff_hz,
            sample_rate_hz,
            self.pad_samples,
            self.cutoff_correction,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let s = FilterSettings::default();
        s.validate().expect("valid");
        let text = toml::to_string(&s).expect("serialise");
        let back: FilterSettings = toml::from_str(&text).expect("parse");
        assert_eq!(s, back);
        let f = s.coordinate_filter(100.0).expect("valid");
        assert_eq!(f.order(), 4);
        assert_eq!(f.pass().order(), 2);
        assert_eq!(f.pad_len(), 9);
        assert!(s.reaction_filter(100.0).is_err()); // 50 Hz is the Nyquist frequency
        assert!(s.reaction_filter(1000.0).is_ok());
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let s = FilterSettings {
            order: 3,
            ..Default::default()
        };
        assert!(matches!(s.validate(), Err(Error::Settings { name, .. }) if name == "order"));
        let s = FilterSettings {
            coordinate_cutoff_hz: -1.0,
            ..Default::default()
        };
        assert!(
            matches!(s.validate(), Err(Error::Settings { name, .. }) if name == "coordinate_cutoff_hz")
        );
    }
}
