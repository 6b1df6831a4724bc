//! The tracker on the project's renderer (`mts_sim::render`): a few poses of the accuracy and
//! Table 7.1 experiments (the full tables: `cargo run --release -p hil-tests --example
//! tracking_table`).

#[allow(dead_code, unreachable_pub)]
#[path = "../examples/tracking_table.rs"]
mod table;

#[test]
fn tracks_rendered_needles_with_and_without_occlusion() {
    let row = table::accuracy(6, 0.0, 5).unwrap();
    assert!(row.pos.len() >= 4, "tracked {} of 6", row.pos.len());
    let mut p = row.pos.clone();
    p.sort_by(f64::total_cmp);
    assert!(p[p.len() / 2] < 3e-3, "median tip error {p:?}");
    let occ = table::accuracy(4, 0.3, 6).unwrap();
    assert!(!occ.pos.is_empty(), "30 % occluded: none tracked");
}

#[test]
fn held_needle_relative_pose_spread_is_bounded() {
    let (sd, ok) = table::table_7_1(5, false, 3).unwrap();
    assert!(ok >= 3, "tracked {ok} of 5");
    // spread of the needle-to-jaw estimate: within a few times the report's figures
    for (j, v) in sd.iter().take(3).enumerate() {
        assert!(*v < 4.0 * table::REPORT_7_1[j] * 1e-3, "axis {j}: {v} m");
    }
}
