//! Renders one stereo pair of the simulated lab and writes it as PNGs.
//!
//! `cargo run -p mts-sim --release --example render_pair -- [OUT_PREFIX] [SEED]`
//! writes `OUT_PREFIX_left.png` and `OUT_PREFIX_right.png` (default prefix `render_pair`).
//!
//! The scene: a 3/8-circle yellow needle held at its suture end by a needle driver above the
//! tissue phantom, the violet thread running from the needle to a stitch in the wound, a second
//! needle driver waiting on the other side, clutter on the drape.

use mts_hal::{Image, SutureNeedle};
use mts_sim::render::{
    NeedleInstance, OcclusionAnchor, Renderer, Scene, Side, StereoRig, ToolShape,
};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

fn frame_from(z: Vector3<f64>, x_hint: Vector3<f64>, origin: Point3<f64>) -> Isometry3<f64> {
    let z = z.normalize();
    let x = (x_hint - z * x_hint.dot(&z)).normalize();
    let y = z.cross(&x);
    Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z])),
    )
}

/// A `zoom`× nearest-neighbour enlargement of the `w`×`h` region of `img` centred on `(cu, cv)`.
fn zoomed(img: &Image, cu: f64, cv: f64, w: u32, h: u32, zoom: u32) -> Image {
    let u0 = (cu - w as f64 / 2.0).clamp(0.0, (img.width - w) as f64) as u32;
    let v0 = (cv - h as f64 / 2.0).clamp(0.0, (img.height - h) as f64) as u32;
    let mut out = Image::new(w * zoom, h * zoom);
    for y in 0..h * zoom {
        for x in 0..w * zoom {
            if let Some(p) = img.pixel(u0 + x / zoom, v0 + y / zoom) {
                let i = ((y * w * zoom + x) * 3) as usize;
                out.data[i..i + 3].copy_from_slice(&p);
            }
        }
    }
    out
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let prefix = args.next().unwrap_or_else(|| "render_pair".to_string());
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);

    let rig = StereoRig::report_default();
    let mut scene = Scene::default();

    // the needle: plane tilted 30° away from facing the cameras, centre 25 mm above the wound
    let to_cams = Vector3::new(0.0, -(55f64.to_radians().cos()), 55f64.to_radians().sin());
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
    let needle_in_world = frame_from(
        tilt * to_cams,
        Vector3::new(1.0, 0.0, -0.3),
        Point3::new(0.005, 0.0, 0.035),
    );
    let needle = NeedleInstance::new(SutureNeedle::default(), needle_in_world);

    // the right needle driver holds the needle near its suture end: jaw frame z along the jaw,
    // the shaft coming from the upper right
    let grasp = needle.needle.frame_at(0.25);
    let grasp_in_world = needle_in_world * grasp;
    let jaw_z = Vector3::new(-0.55, 0.25, -0.8);
    let jaw_in_world = frame_from(
        jaw_z,
        grasp_in_world.rotation * Vector3::z(),
        Point3::from(grasp_in_world.translation.vector),
    );
    scene
        .tools
        .extend(ToolShape::needle_driver(&jaw_in_world, 0.0, 0.25));

    // the left needle driver waits, open, on the other side
    let left_jaw = frame_from(
        Vector3::new(0.6, 0.3, -0.7),
        Vector3::new(0.0, 0.0, 1.0),
        Point3::new(-0.035, 0.01, 0.03),
    );
    scene
        .tools
        .extend(ToolShape::needle_driver(&left_jaw, 0.6, 0.25));

    // the thread from N_S down to a stitch in the wound and along the tissue
    let ns = needle.point_in_world(0.0);
    let stitch = Point3::new(-0.02, 0.0, 0.0102);
    let mut thread = Vec::new();
    for i in 0..=20 {
        let t = i as f64 / 20.0;
        let mut p = ns + (stitch - ns) * t;
        p.z -= 0.012 * (std::f64::consts::PI * t).sin(); // sag
        p.z = p.z.max(0.0103);
        thread.push(p);
    }
    thread.push(Point3::new(-0.03, -0.012, 0.0102));
    thread.push(Point3::new(-0.045, -0.02, 0.0102));
    scene.thread.points_in_world = thread;
    scene.needle = Some(needle);

    let mut renderer = Renderer::new(rig)?;
    let t0 = std::time::Instant::now();
    let frame = renderer.render(&scene, seed)?;
    let first = t0.elapsed();
    let t1 = std::time::Instant::now();
    let frame2 = renderer.render(&scene, seed + 1)?;
    let cached = t1.elapsed();
    let (l, r) = mts_sim::render::write_stereo_png(&prefix, &frame)?;
    let vis = renderer.needle_visibility(&scene, 100)?;
    println!(
        "wrote {} and {} (first frame {:.0} ms incl. background, next {:.1} ms)",
        l.display(),
        r.display(),
        first.as_secs_f64() * 1e3,
        cached.as_secs_f64() * 1e3
    );
    println!(
        "needle visible: left {:.0} %, right {:.0} %",
        100.0 * vis.visible_fraction(Side::Left),
        100.0 * vis.visible_fraction(Side::Right)
    );
    let _ = frame2;
    // a 4× crop around the needle, to judge the wire's edges and shading
    if let Some(q) = renderer.rig().project(
        Side::Left,
        &scene
            .needle
            .as_ref()
            .map(|n| n.point_in_world(1.2))
            .unwrap_or_default(),
    ) {
        let z = zoomed(&frame.left, q.x, q.y, 200, 150, 4);
        let path = format!("{prefix}_left_zoom.png");
        mts_sim::render::write_png(&path, &z)?;
        println!("wrote {path}");
    }

    // the same scene with 30 % of the arc hidden at the tip
    let (occ, vis) = renderer.fit_arc_occluder(&scene, 0.3, OcclusionAnchor::Tip)?;
    if let Some(occ) = occ {
        let mut occluded = scene.clone();
        occluded.tools.push(occ);
        let f = renderer.render(&occluded, seed)?;
        let (l, r) = mts_sim::render::write_stereo_png(format!("{prefix}_occluded30"), &f)?;
        println!(
            "wrote {} and {} (hidden: left {:.0} %, right {:.0} %)",
            l.display(),
            r.display(),
            100.0 * vis.occluded_fraction(Side::Left),
            100.0 * vis.occluded_fraction(Side::Right)
        );
    }
    Ok(())
}
