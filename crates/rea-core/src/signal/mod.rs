//! Signal processing (placeholder).
