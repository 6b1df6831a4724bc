//! `mts-fsm`: being written (see ARCHITECTURE.md).
