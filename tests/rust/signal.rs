//! Signal tests (to come).
