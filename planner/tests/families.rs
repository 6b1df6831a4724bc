//! A few seeded wounds of every `random_throws` family, each planned and then checked by the
//! independent `verify_plan` (not the solver's own flag). The benchmark runs hundreds; these
//! keep each family working in seconds.

use needle_planner::families::Family;
use needle_planner::{plan_throw, throw_specs, verify_plan, NeedleModel, Settings};

/// Uniform numbers from a tiny deterministic generator (SplitMix64), seeded per family.
fn draws(seed: u64) -> [f64; Family::DRAWS] {
    let mut x = seed;
    let mut out = [0.0; Family::DRAWS];
    for u in &mut out {
        x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = x;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        *u = (z >> 11) as f64 / (1u64 << 53) as f64;
    }
    out
}

fn family_plans_and_verifies(family: Family) {
    let set = Settings::default();
    for k in 0..3u64 {
        let wound = family.wound(&draws(1000 * k + family as u64));
        let mut spec = throw_specs(&wound)
            .unwrap_or_else(|e| panic!("{} #{k}: {e}", family.name()))
            .remove(0);
        spec.needle = NeedleModel::Continuous {
            arc_fraction: 0.5,
            min_radius: 0.002,
            max_radius: 0.05,
        };
        let plan =
            plan_throw(&spec, &set).unwrap_or_else(|e| panic!("{} #{k}: {e}", family.name()));
        let v = verify_plan(&plan, 50);
        assert!(v.max() <= 1e-6, "{} #{k}: {v:?}", family.name());
        // the path dips below the wound bottom (depth + margin under the surface)
        let n = nalgebra::Vector3::from(wound.surface_normal).normalize();
        let deepest = plan
            .poses
            .iter()
            .map(|p| -n.dot(&p.translation.vector))
            .fold(f64::MIN, f64::max);
        assert!(
            deepest >= wound.depth + wound.safety_margin - 1e-6,
            "{} #{k}: reaches {deepest} m, wound {} m",
            family.name(),
            wound.depth
        );
    }
}

#[test]
fn baseline_family() {
    family_plans_and_verifies(Family::Baseline);
}

#[test]
fn straight_family() {
    family_plans_and_verifies(Family::Straight);
}

#[test]
fn curved_family() {
    family_plans_and_verifies(Family::Curved);
}

#[test]
fn s_shaped_family() {
    family_plans_and_verifies(Family::SShaped);
}

#[test]
fn tilted_family() {
    family_plans_and_verifies(Family::Tilted);
}

#[test]
fn deep_family() {
    family_plans_and_verifies(Family::Deep);
}
