//! The random-scenario generator: [`random_scenario`] draws a [`Scenario`] from a seed, the
//! same one for the same seed on every machine (ChaCha8).
//!
//! What it draws (uniformly in each range unless said otherwise):
//!
//! | part | draw |
//! |---|---|
//! | phantom | size 70–100 × 50–70 mm (1 mm skin over 19 mm foam); top centre within ±10 mm in `x` and `y` and ±5 mm in `z` of the default; yaw ±15°; tilt 0–25° about a horizontal axis of any direction |
//! | wound | straight, arc or S (one in three each); arc and S radius 25–60 mm, turning either way; centre within ±3 mm of the top's centre, heading ±15°; gap 0.5–1.5 mm |
//! | suture | 4–8 throws, pitch 2.5–3.5 mm; wound length = the throws' span + 6–10 mm |
//! | needle | one of [`NEEDLES`] |
//! | bite | the needle's natural arc reaches 3.2–4.0 mm deep (`d`); the bite width is that arc's chord, the suture depth `d − 0.4 mm`, the cleft 4 mm to `min(6, (d − 0.3) / 0.6)` mm deep (a throw must reach 0.6 × the cleft's depth) |
//! | camera | looks at 10 mm below the phantom's top centre from 0.28–0.32 m, 50–60° up, azimuth ±10°, 0.20 m baseline |
//! | errors | today's (1 mm / 1° kinematic and registration) |
//!
//! A draw that does not validate (a bite that leaves the phantom's top) is drawn again from the
//! same stream, so every seed gives a valid scenario.

use super::{
    CameraPlacement, ErrorLevels, NeedleChoice, PhantomPlacement, Scenario, SuturePlan,
    WoundLayout, WoundShape,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The catalogue needles the generator draws from: (length m, circle fraction). The SNAP jaw
/// of the world fits each of them.
pub const NEEDLES: [(f64, f64); 3] = [(0.036, 0.375), (0.039, 0.375), (0.042, 0.375)];

/// Largest tilt the generator draws, rad (25°).
pub const MAX_RANDOM_TILT: f64 = 25.0 * std::f64::consts::PI / 180.0;

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn draw(rng: &mut ChaCha8Rng, seed: u64) -> Scenario {
    let deg = std::f64::consts::PI / 180.0;
    let phantom = PhantomPlacement {
        size: [uniform(rng, 0.070, 0.100), uniform(rng, 0.050, 0.070)],
        position: [
            uniform(rng, -0.010, 0.010),
            uniform(rng, -0.010, 0.010),
            uniform(rng, -0.005, 0.005),
        ],
        yaw: uniform(rng, -15.0, 15.0) * deg,
        tilt: uniform(rng, 0.0, MAX_RANDOM_TILT),
        tilt_axis: uniform(rng, 0.0, std::f64::consts::TAU),
        ..PhantomPlacement::default()
    };
    let throws = rng.random_range(4..=8usize);
    let pitch = uniform(rng, 2.5e-3, 3.5e-3);
    let length = (throws - 1) as f64 * pitch + uniform(rng, 6e-3, 10e-3);
    let shape = match rng.random_range(0..3u32) {
        0 => WoundShape::Straight,
        1 => WoundShape::Arc,
        _ => WoundShape::S,
    };
    let radius = uniform(rng, 0.025, 0.060) * if rng.random::<bool>() { 1.0 } else { -1.0 };
    let (nl, nf) = NEEDLES[rng.random_range(0..NEEDLES.len())];
    let needle = NeedleChoice {
        length: nl,
        arc_fraction: nf,
    };
    let r = needle.needle().radius;
    let natural = uniform(rng, 3.2e-3, 4.0e-3);
    let bite_width = 2.0 * (r * r - (r - natural) * (r - natural)).sqrt();
    let cleft_max = ((natural - 0.3e-3) / 0.6).min(6e-3);
    let wound = WoundLayout {
        shape,
        length,
        radius: (shape != WoundShape::Straight).then_some(radius),
        points: None,
        centre: [uniform(rng, -0.003, 0.003), uniform(rng, -0.003, 0.003)],
        heading: uniform(rng, -15.0, 15.0) * deg,
        gap: uniform(rng, 0.5e-3, 1.5e-3),
        depth: uniform(rng, 4e-3, cleft_max.max(4e-3)),
    };
    let camera = CameraPlacement {
        target: [
            phantom.position[0],
            phantom.position[1],
            phantom.position[2] - 0.01,
        ],
        distance: uniform(rng, 0.28, 0.32),
        elevation: uniform(rng, 50.0, 60.0) * deg,
        azimuth: uniform(rng, -10.0, 10.0) * deg,
        baseline: 0.20,
    };
    let shape_name = match shape {
        WoundShape::Straight => "straight".to_string(),
        WoundShape::Arc => format!("arc r={:.0} mm", radius.abs() * 1e3),
        WoundShape::S => format!("S r={:.0} mm", radius.abs() * 1e3),
        WoundShape::Points => "points".to_string(),
    };
    Scenario {
        name: format!("random-{seed}"),
        description: format!(
            "generated from seed {seed}: {shape_name}, {:.1} mm long, {throws} throws at {:.2} mm, \
             tilt {:.1} deg, needle {:.0} mm",
            length * 1e3,
            pitch * 1e3,
            phantom.tilt / deg,
            nl * 1e3
        ),
        phantom,
        wound,
        needle,
        suture: SuturePlan {
            pitch,
            bite_width,
            depth: natural - 0.4e-3,
            throws,
        },
        camera,
        errors: ErrorLevels::default(),
    }
}

/// The random scenario of `seed` (see the module docs).
pub fn random_scenario(seed: u64) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7363_656e_6172_696f);
    let mut s = draw(&mut rng, seed);
    for _ in 0..100 {
        if s.validate().is_ok() {
            break;
        }
        s = draw(&mut rng, seed);
    }
    s
}
