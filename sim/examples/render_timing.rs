//! CPU time per rendered 1280×960 stereo pair, measured on this thread's own run time (so the
//! figure holds on a loaded machine, unlike wall-clock benches).
//!
//! `cargo run -p mts-sim --release --example render_timing -- [FRAMES]`

use mts_sim::render::{Renderer, Scene, SensorModel, StereoRig};

/// This thread's CPU time, s (Linux `/proc/thread-self/schedstat`; wall time elsewhere).
fn cpu_seconds(start: &std::time::Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|t| t.parse::<f64>().ok())
        })
        .map(|ns| ns * 1e-9)
        .unwrap_or_else(|| start.elapsed().as_secs_f64())
}

fn scene() -> Scene {
    Scene::benchmark()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let frames: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(60);
    let wall = std::time::Instant::now();
    let scene = scene();
    let t0 = cpu_seconds(&wall);
    let mut r = Renderer::new(StereoRig::report_default())?;
    let mut frame = r.render(&scene, 0)?;
    let t1 = cpu_seconds(&wall);
    println!(
        "first frame (background ray cast, both cameras): {:.0} ms CPU",
        (t1 - t0) * 1e3
    );
    for (name, sc) in [
        ("full scene", scene.clone()),
        (
            "no sensor noise",
            Scene {
                sensor: SensorModel::ideal(),
                ..scene.clone()
            },
        ),
        (
            "no tools",
            Scene {
                tools: Vec::new(),
                ..scene.clone()
            },
        ),
    ] {
        let t0 = cpu_seconds(&wall);
        for k in 0..frames {
            let mut s = sc.clone();
            if let Some(n) = s.needle.as_mut() {
                // move the needle a little every frame
                n.needle_in_world.translation.x += 1e-4 * k as f64;
            }
            r.render_into(&s, k, &mut frame)?;
        }
        let t1 = cpu_seconds(&wall);
        println!(
            "{name}: {:.2} ms CPU per stereo pair ({frames} frames)",
            (t1 - t0) * 1e3 / frames as f64
        );
    }
    let t0 = cpu_seconds(&wall);
    for _ in 0..frames {
        std::hint::black_box(r.needle_visibility(&scene, 100)?);
    }
    let t1 = cpu_seconds(&wall);
    println!(
        "needle_visibility(100): {:.2} ms CPU",
        (t1 - t0) * 1e3 / frames as f64
    );
    Ok(())
}
