//! The needle size chosen from the catalogue when the caller does not give it
//! (`needle_catalogue::choose_needle`), on the second scene generator's images of two
//! catalogue needles of different sizes (seeds 720.., not used for tuning).

use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use needle_tracker::{choose_needle, common_needles, ChooseNeedleError, TrackerConfig};

fn check(seed: u64, name: &str, distorted: bool) {
    let catalogue = common_needles();
    let truth = catalogue.iter().find(|c| c.name == name).unwrap();
    let cal = lab_rig(seed, distorted);
    let mut scene = random_lab_scene(&cal, seed, 0.0);
    scene.needle = truth.needle;
    let frame = render_lab(&cal, &scene).unwrap();
    let needles: Vec<_> = catalogue.iter().map(|c| c.needle).collect();
    let choice = choose_needle(&cal, &frame, &needles, &TrackerConfig::default()).unwrap();
    assert_eq!(
        catalogue[choice.index].name, name,
        "seed {seed}: chose {} (tried {:?})",
        catalogue[choice.index].name, choice.tried
    );
    let err = (choice.estimate.needle_in_left.translation.vector
        - scene.needle_in_left.translation.vector)
        .norm();
    assert!(err < 2e-3, "seed {seed}: centre {err} m off");
    assert_eq!(choice.tracker.needle(), &truth.needle);
}

#[test]
fn a_small_half_circle_needle_is_told_from_the_catalogue() {
    check(720, "SH", false);
}

#[test]
fn the_reports_large_three_eighths_needle_is_told_from_the_catalogue() {
    check(721, "report 39 mm 3/8", true);
}

#[test]
fn no_candidates_is_a_typed_error() {
    let cal = lab_rig(722, false);
    let scene = random_lab_scene(&cal, 722, 0.0);
    let frame = render_lab(&cal, &scene).unwrap();
    assert_eq!(
        choose_needle(&cal, &frame, &[], &TrackerConfig::default()).unwrap_err(),
        ChooseNeedleError::NoCandidates
    );
    // a blank pair: every candidate fails, the error says why
    let mut blank = frame.clone();
    blank.left.data.fill(0);
    blank.right.data.fill(0);
    let needles: Vec<_> = common_needles().iter().map(|c| c.needle).collect();
    assert!(matches!(
        choose_needle(&cal, &blank, &needles, &TrackerConfig::default()),
        Err(ChooseNeedleError::Track(
            needle_tracker::TrackError::NoNeedle { .. }
        ))
    ));
}
