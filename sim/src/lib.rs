//! `mts-sim`: the simulated lab (see ARCHITECTURE.md).
//!
//! - [`boards`]: simulated QLA/DQLA boards serving the dVRK protocol on real sockets.

pub mod boards;
pub mod plant;
pub mod render;
pub mod run;
pub mod world;
