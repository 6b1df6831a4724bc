//! The needle's size chosen from the catalogue ([`needle_tracker::choose_needle`] over
//! [`needle_tracker::common_needles`]) on the second scene generator's pairs, each drawn with
//! catalogue needle `seed % 9` in place of the generator's random size.
//!
//! `cargo run --release -p needle-tracker --example catalogue_accuracy -- [N] [FIRST_SEED]`
//!
//! Prints, by rig and occlusion: pairs with a pose, how many had the right size chosen, and the
//! median tip error (mm) of the found (tip or suture end, whichever is nearer when the end is
//! unresolved, as the size question is separate from the end's).

use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use needle_tracker::{choose_needle, common_needles, TipSource, TrackerConfig};

fn main() {
    let a: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|s| s.parse().ok())
        .collect();
    let n = a.first().copied().unwrap_or(18);
    let first = a.get(1).copied().unwrap_or(0);
    let catalogue = common_needles();
    let needles: Vec<_> = catalogue.iter().map(|c| c.needle).collect();
    let config = TrackerConfig::default();
    println!("seeds {first}..{}", first + n);
    println!("| rig | occluded | found | right size | median tip mm | wrong sizes chosen |");
    println!("|---|---|---|---|---|---|");
    for distorted in [false, true] {
        for occ in [0u32, 30, 60] {
            let (mut found, mut right, mut tips, mut wrong) = (0, 0, Vec::new(), Vec::new());
            for seed in first..first + n {
                let cal = lab_rig(seed, distorted);
                let mut scene = random_lab_scene(&cal, seed, occ as f64 / 100.0);
                let truth = (seed % catalogue.len() as u64) as usize;
                scene.needle = catalogue[truth].needle;
                let Ok(frame) = render_lab(&cal, &scene) else {
                    continue;
                };
                let Ok(c) = choose_needle(&cal, &frame, &needles, &config) else {
                    continue;
                };
                found += 1;
                if c.index == truth {
                    right += 1;
                } else {
                    wrong.push(format!(
                        "{}->{}",
                        catalogue[truth].name, catalogue[c.index].name
                    ));
                }
                let nd = catalogue[truth].needle;
                let tip = (scene.needle_in_left * nd.tip_in_needle())
                    .translation
                    .vector;
                let tail = (scene.needle_in_left * nd.suture_end_in_needle())
                    .translation
                    .vector;
                let got = c.estimate.tip_in_left.translation.vector;
                let e = if c.estimate.tip_source == TipSource::Unresolved {
                    (got - tip).norm().min((got - tail).norm())
                } else {
                    (got - tip).norm()
                };
                tips.push(e * 1e3);
            }
            tips.sort_by(f64::total_cmp);
            let med = tips.get(tips.len() / 2).copied().unwrap_or(f64::NAN);
            println!(
                "| {} | {occ} % | {found}/{n} | {right}/{found} | {med:.3} | {} |",
                if distorted { "distorted" } else { "plain" },
                wrong.join(", ")
            );
        }
    }
}
