//! `needle-plan`: being written.
fn main() {}
