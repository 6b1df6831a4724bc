//! `dvrk-driver`: being written (see ARCHITECTURE.md).
