//! `mts-sim`: the simulated lab (see ARCHITECTURE.md).
//!
//! - [`boards`]: simulated QLA/DQLA boards serving the dVRK protocol on real sockets.
//! - [`scenario`]: scenario files (what the main job sutures) and the random-scenario generator.

pub mod boards;
pub mod plant;
pub mod render;
pub mod run;
pub mod scenario;
pub mod world;
