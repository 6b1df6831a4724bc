//! The tracker on the project's renderer (`mts_sim::render`): a few poses of the accuracy and
//! Table 7.1 experiments (the full tables: `cargo run --release -p hil-tests --features tracking
//! --example tracking_table`). Ground truth comes from the renderer's scene, never from the
//! tracker; the looks vary (exposure, dense clutter) so that no threshold is tuned to one scene.

#[allow(dead_code, unreachable_pub)]
#[path = "../examples/tracking_table.rs"]
mod table;

use table::Look;

fn median(v: &[f64]) -> f64 {
    let mut p = v.to_vec();
    p.sort_by(f64::total_cmp);
    p[p.len() / 2]
}

#[test]
fn tracks_rendered_needles_with_and_without_occlusion() {
    let row = table::accuracy(6, 0.0, 5, Look::Nominal).unwrap();
    assert!(row.pos.len() >= 5, "tracked {} of 6", row.pos.len());
    // sub-millimetre on the renderer (the aim is 0.3 mm; the example measures it on 200 poses)
    assert!(median(&row.pos) < 0.6e-3, "median tip error {:?}", row.pos);
    assert!(
        median(&row.ang) < 2.0,
        "median tip angle error {:?}",
        row.ang
    );
    let occ = table::accuracy(4, 0.3, 6, Look::Nominal).unwrap();
    assert!(
        occ.pos.len() >= 3,
        "30 % occluded: tracked {}",
        occ.pos.len()
    );
    assert!(median(&occ.pos) < 1.5e-3, "30 %: {:?}", occ.pos);
}

#[test]
fn exposure_changes_and_clutter_need_no_retuning() {
    for look in [Look::Exposure(0.5), Look::Exposure(1.7), Look::Clutter] {
        let row = table::accuracy(4, 0.0, 8, look).unwrap();
        assert!(
            row.pos.len() >= 3,
            "{look:?}: tracked {} of 4",
            row.pos.len()
        );
        assert!(median(&row.pos) < 1e-3, "{look:?}: {:?}", row.pos);
    }
}

#[test]
fn held_needle_relative_pose_spread_is_bounded() {
    let (sd, ok) = table::table_7_1(5, false, 3).unwrap();
    assert!(ok >= 4, "tracked {ok} of 5");
    // spread of the needle-to-jaw estimate without kinematic noise: below the report's figures
    // (which include the arm's and the registration's errors)
    for (j, v) in sd.iter().take(3).enumerate() {
        assert!(*v < table::REPORT_7_1[j] * 1e-3, "axis {j}: {v} m");
    }
}
