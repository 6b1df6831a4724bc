//! `hil-tests`: being written (see ARCHITECTURE.md).
