//! Adapters from the real planner and tracker crates to the state machine's traits.
//!
//! - `planner`: `needle-planner` as a [`crate::ThrowPlanner`].
//! - `tracker` (feature `tracker`): `needle-tracker` as a [`crate::NeedlePerception`].

pub mod planner;
#[cfg(feature = "tracker")]
pub mod tracker;
