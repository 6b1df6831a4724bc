//! Planner benches: being written.
fn main() {}
