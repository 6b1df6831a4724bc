//! `needle-tracker`: being written (see ARCHITECTURE.md).
