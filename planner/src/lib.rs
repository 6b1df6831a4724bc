//! `needle-planner`: suture needle path planning (being written).
pub mod lie;
