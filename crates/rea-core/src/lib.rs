//! rea-core: articulated-body dynamics and the Residual Elimination Algorithm.
pub mod error;
pub use error::{Error, Result};
pub mod io;
