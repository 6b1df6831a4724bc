//! `mts-sim`: being written (see ARCHITECTURE.md).
