//! `needle-planner`: being written (see ARCHITECTURE.md).
