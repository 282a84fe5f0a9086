//! rea-core: articulated-body dynamics and the Residual Elimination Algorithm of
//! Remy & Thelen (2009), *J. Biomech. Eng.* 131(3):031005.
//!
//! Layout (Pinocchio's model/data split): an immutable [`model::Model`], a per-evaluation
//! [`data::Data`] that owns every buffer, and one algorithm per module written as
//! `algo(&model, &mut data, ...)`.
//!
//! ```
//! use rea_core::{builtin, data::Data, dynamics};
//! let model = builtin::full_body(1.70, 70.0).unwrap();
//! let mut data = Data::new(&model);
//! let q = model.default_q();
//! let zero = vec![0.0; model.nq()];
//! let tau = dynamics::rnea(&model, &mut data, &q, &zero, &zero, &[]);
//! // Standing still in the air, the pelvis must be held up by its whole weight.
//! let ty = model.coordinate_id("pelvis_ty").unwrap().0;
//! assert!((tau[ty] - model.total_mass() * 9.80665).abs() < 1e-9);
//! ```
pub mod adjust;
pub mod assign;
pub mod builtin;
pub mod com;
pub mod data;
pub mod dynamics;
pub mod error;
pub mod fidelity;
pub mod function;
pub mod gait;
pub mod ik;
pub mod io;
pub mod jacobian;
pub(crate) mod joint;
pub mod kinematics;
pub mod model;
pub mod optimize;
pub mod paper;
pub mod pipeline;
pub mod rea;
pub mod rng;
pub mod signal;
pub mod spatial;
pub mod synth;
pub mod testing;
pub mod time_base;
pub mod whole_body;

pub use error::{Error, Result};
