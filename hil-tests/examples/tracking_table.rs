//! The report's Table 7.1 experiment and the occlusion accuracy table, on `mts_sim::render`
//! images (the project's renderer; the tracker never sees ground truth).
//!
//! `cargo run --release -p hil-tests --example tracking_table -- [poses_7_1=20] [poses_abs=200]`
//!
//! * Table 7.1: a needle held rigidly in a needle driver is moved to random poses; at each the
//!   tracker estimates the needle, and the needle-to-jaw pose is computed with the jaw pose from
//!   "kinematics" (exact, or with kinematic noise of 1 mm / 1° 1-σ). The standard deviations of
//!   x, y, z (mm) and yaw, pitch, roll (deg) are printed next to the report's.
//!   The whole-pipeline rows ([`table_7_1_driver`]) do it as the report did: a simulated PSM
//!   (`mts_sim::plant` with an error profile of `mts_sim::plant::errors`) driven by the dVRK
//!   driver over UDP holds the needle in its SNAP and moves to 20 random poses; the camera sees
//!   the needle where the plant truly put it, the jaw pose is what the driver reports, and the
//!   camera-to-robot registration carries the profile's error.
//! * Accuracy: free needles at random poses with 0 %, 30 % and 60 % of the arc hidden by an
//!   occluder at the tip (as in tissue); absolute tip errors against the rendered ground truth.

use mts_hal::{Arm, Clock, SutureNeedle};
use mts_sim::plant::ErrorProfile;
use mts_sim::render::{NeedleInstance, OcclusionAnchor, Renderer, Scene, StereoRig, ToolShape};
use mts_sim::run::driver::{DriverLab, LabSpec};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use needle_tracker::{Prior, TrackError, Tracker, TrackerConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The report's Table 7.1 standard deviations: x, y, z (mm); yaw, pitch, roll (deg).
pub const REPORT_7_1: [f64; 6] = [2.182, 1.23, 1.54, 2.495, 4.699, 4.329];

/// A random needle pose in the world, in front of the default rig, plane roughly facing it.
pub fn random_needle_in_world(rig: &StereoRig, rng: &mut ChaCha8Rng) -> Isometry3<f64> {
    let cam = rig.left_camera_in_world.translation.vector;
    let centre = Vector3::new(
        rng.random_range(-0.03..0.03),
        rng.random_range(-0.02..0.02),
        rng.random_range(0.025..0.045),
    );
    let to_cam = (cam - centre).normalize();
    // normal within 45° of the direction to the cameras
    let tilt = rng.random_range(0.0..45f64.to_radians());
    let az = rng.random_range(0.0..std::f64::consts::TAU);
    let perp = to_cam.cross(&Vector3::z()).normalize();
    let perp = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(to_cam), az) * perp;
    let n = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(perp), tilt) * to_cam;
    let align = UnitQuaternion::rotation_between(&Vector3::z(), &n)
        .unwrap_or_else(UnitQuaternion::identity);
    let spin = rng.random_range(0.0..std::f64::consts::TAU);
    Isometry3::from_parts(
        Translation3::from(centre),
        align * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin),
    )
}

/// Tip errors (m, deg) of an estimate against the truth, both in the left camera frame.
pub fn tip_error(
    est_tip_in_left: &Isometry3<f64>,
    truth_needle_in_left: &Isometry3<f64>,
    needle: &SutureNeedle,
) -> (f64, f64) {
    let t = truth_needle_in_left * needle.tip_in_needle();
    (
        (est_tip_in_left.translation.vector - t.translation.vector).norm(),
        est_tip_in_left.rotation.angle_to(&t.rotation).to_degrees(),
    )
}

/// Row of the occlusion table.
#[derive(Debug, Clone)]
pub struct AccuracyRow {
    /// Hidden fraction of the arc.
    pub occlusion: f64,
    /// Poses tried.
    pub tried: usize,
    /// Tip position errors, m (tracked poses only).
    pub pos: Vec<f64>,
    /// Tip orientation errors, deg.
    pub ang: Vec<f64>,
    /// Typed rejections.
    pub rejected: usize,
    /// Tracker time per pair, s.
    pub seconds: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One rendered accuracy case: the frame, the true needle and a kinematics-like prior, both in
/// the left camera frame.
pub struct Case {
    /// The rendered pair.
    pub frame: mts_hal::StereoFrame,
    /// Ground truth `N` in the left camera frame (never shown to the tracker).
    pub truth: Isometry3<f64>,
    /// The prior handed to the tracker (2 mm and ~3° off).
    pub prior: Isometry3<f64>,
}

/// How a scene differs from the default lab (for robustness rows and tests: the tracker's
/// thresholds are not tuned to one look).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Look {
    /// The renderer's default lab, lights and sensor.
    Nominal,
    /// Sensor exposure × this (1 = nominal).
    Exposure(f32),
    /// Dense clutter, with yellow-orange distractors allowed right next to the workspace.
    Clutter,
}

/// `n` rendered accuracy cases with `occlusion` of the arc hidden at the tip, in `look`.
///
/// # Errors
/// Renderer errors.
pub fn cases(
    n: usize,
    occlusion: f64,
    seed: u64,
    look: Look,
    mut each: impl FnMut(usize, Case) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), Box<dyn std::error::Error>> {
    let rig = StereoRig::report_default();
    let needle = SutureNeedle::default();
    let mut renderer = Renderer::new(rig.clone())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let world_in_left = rig.left_camera_in_world.inverse();
    for i in 0..n {
        let truth_w = random_needle_in_world(&rig, &mut rng);
        let mut scene = Scene {
            needle: Some(NeedleInstance::new(needle, truth_w)),
            ..Scene::default()
        };
        match look {
            Look::Nominal => {}
            Look::Exposure(e) => scene.sensor.exposure = e,
            Look::Clutter => {
                let c = &mut scene.backdrop.clutter;
                c.seed = seed.wrapping_add(i as u64);
                c.blobs = 60;
                c.distractors = 30;
                c.keep_out = [-0.005, 0.005, -0.005, 0.005];
            }
        }
        if occlusion > 0.0 {
            let (occ, _) = renderer.fit_arc_occluder(&scene, occlusion, OcclusionAnchor::Tip)?;
            if let Some(o) = occ {
                scene.tools.push(o);
            }
        }
        let frame = renderer.render(&scene, seed.wrapping_mul(1000) + i as u64)?;
        let truth = world_in_left * truth_w;
        // prior as from kinematics: 2 mm and ~3° off
        let mut prior = truth;
        prior.translation.vector += Vector3::new(
            rng.random_range(-0.002..0.002),
            rng.random_range(-0.002..0.002),
            rng.random_range(-0.002..0.002),
        );
        prior.rotation = UnitQuaternion::from_scaled_axis(Vector3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        )) * prior.rotation;
        each(
            i,
            Case {
                frame,
                truth,
                prior,
            },
        )?;
    }
    Ok(())
}

/// Absolute accuracy on `n` rendered poses with `occlusion` of the arc hidden at the tip.
/// Also returns the tracker's time per pair, s (wall clock of `update` only).
///
/// # Errors
/// Renderer errors.
pub fn accuracy(
    n: usize,
    occlusion: f64,
    seed: u64,
    look: Look,
) -> Result<AccuracyRow, Box<dyn std::error::Error>> {
    let rig = StereoRig::report_default();
    let needle = SutureNeedle::default();
    let mut row = AccuracyRow {
        occlusion,
        tried: n,
        pos: vec![],
        ang: vec![],
        rejected: 0,
        seconds: vec![],
    };
    cases(n, occlusion, seed, look, |_, case| {
        let mut tracker = Tracker::new(rig.calibration.clone(), needle, TrackerConfig::default())?;
        let prior = Prior::Needle {
            needle_in_left: case.prior,
            position_sigma: 0.004,
        };
        let t0 = std::time::Instant::now();
        let res = tracker.update(&case.frame, Some(&prior));
        row.seconds.push(t0.elapsed().as_secs_f64());
        match res {
            Ok(est) => {
                let (p, a) = tip_error(&est.tip_in_left, &case.truth, &needle);
                row.pos.push(p);
                row.ang.push(a);
            }
            Err(e @ TrackError::OpenCv { .. }) => return Err(Box::new(e)),
            Err(_) => row.rejected += 1,
        }
        Ok(())
    })?;
    Ok(row)
}

fn iso_text(p: &Isometry3<f64>) -> String {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    format!(
        "{:e} {:e} {:e} {:e} {:e} {:e} {:e}",
        t.x, t.y, t.z, q.x, q.y, q.z, q.w
    )
}

fn camera_text(c: &mts_hal::CameraModel) -> String {
    let k = &c.intrinsics;
    let d = c.distortion.as_opencv();
    format!(
        "{} {} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
        k.width, k.height, k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]
    )
}

/// Writes `n` cases per occlusion level (0 %, 30 %, 60 %) in `look` to `dir` for the tracker's
/// `frames_accuracy` example: `calibration.txt` (left and right camera: width height fx fy cx cy
/// k1 k2 p1 p2 k3; then `left_in_right` as tx ty tz qx qy qz qw), `cases.txt` (file, occlusion,
/// truth, prior), and `NNNN.rgb` (left then right RGB8 bytes).
///
/// # Errors
/// Renderer and I/O errors.
pub fn dump(dir: &std::path::Path, n: usize, look: Look) -> Result<(), Box<dyn std::error::Error>> {
    use std::io::Write;
    std::fs::create_dir_all(dir)?;
    let rig = StereoRig::report_default();
    let cal = &rig.calibration;
    std::fs::write(
        dir.join("calibration.txt"),
        format!(
            "{}\n{}\n{}\n",
            camera_text(&cal.left),
            camera_text(&cal.right),
            iso_text(&cal.left_in_right)
        ),
    )?;
    let mut list = std::fs::File::create(dir.join("cases.txt"))?;
    let mut k = 0usize;
    for occ in [0.0, 0.3, 0.6] {
        cases(n, occ, 17 + (occ * 10.0) as u64, look, |_, case| {
            let name = format!("{k:04}.rgb");
            let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join(&name))?);
            f.write_all(&case.frame.left.data)?;
            f.write_all(&case.frame.right.data)?;
            writeln!(
                list,
                "{name} {occ} {} {}",
                iso_text(&case.truth),
                iso_text(&case.prior)
            )?;
            k += 1;
            Ok(())
        })?;
    }
    Ok(())
}

/// Table 7.1: std devs of the estimated needle-to-jaw pose over `n` held poses.
/// Returns `[x, y, z (m), yaw, pitch, roll (rad)]` and the number of poses tracked.
///
/// # Errors
/// Renderer errors.
pub fn table_7_1(
    n: usize,
    kinematic_noise: bool,
    seed: u64,
) -> Result<([f64; 6], usize), Box<dyn std::error::Error>> {
    let rig = StereoRig::report_default();
    let needle = SutureNeedle::default();
    let mut renderer = Renderer::new(rig.clone())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let world_in_left = rig.left_camera_in_world.inverse();
    // the grasp: jaw at the suture end region, jaw z along the needle's normal-ish
    let needle_in_jaw = Isometry3::from_parts(
        Translation3::new(0.0, -needle.radius * 0.95, 0.004),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
    );
    let mut rel = Vec::new();
    for i in 0..n {
        let needle_w = random_needle_in_world(&rig, &mut rng);
        let jaw_w = needle_w * needle_in_jaw.inverse();
        let mut scene = Scene {
            needle: Some(NeedleInstance::new(needle, needle_w)),
            ..Scene::default()
        };
        scene
            .tools
            .extend(ToolShape::needle_driver(&jaw_w, 0.0, 0.08));
        let frame = renderer.render(&scene, seed.wrapping_mul(7919) + i as u64)?;
        // the jaw pose the kinematics report
        let jaw_kin = if kinematic_noise {
            let dp = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ) * 1e-3
                * 3f64.sqrt();
            let dr = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ) * 1f64.to_radians()
                * 3f64.sqrt();
            Isometry3::from_parts(Translation3::from(dp), UnitQuaternion::from_scaled_axis(dr))
                * jaw_w
        } else {
            jaw_w
        };
        let prior = Prior::Needle {
            needle_in_left: world_in_left * jaw_kin * needle_in_jaw,
            position_sigma: 0.004,
        };
        let mut tracker = Tracker::new(rig.calibration.clone(), needle, TrackerConfig::default())?;
        if let Ok(est) = tracker.update(&frame, Some(&prior)) {
            let est_in_jaw = jaw_kin.inverse() * rig.left_camera_in_world * est.needle_in_left;
            rel.push(est_in_jaw);
        }
    }
    Ok((pose_spread(&rel), rel.len()))
}

/// Sample standard deviations of poses: x, y, z (m) about their mean; yaw (z), pitch (y), roll
/// (x) (rad) of each relative to the first, about their mean.
pub fn pose_spread(rel: &[Isometry3<f64>]) -> [f64; 6] {
    let k = rel.len().max(1) as f64;
    let mean_t = rel
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.translation.vector)
        / k;
    let mean_r = rel
        .first()
        .map(|p| p.rotation)
        .unwrap_or_else(UnitQuaternion::identity);
    let mut sd = [0.0; 6];
    for p in rel {
        let d = p.translation.vector - mean_t;
        // orientation deviation from the first estimate, as yaw (z), pitch (y), roll (x)
        let (roll, pitch, yaw) = (mean_r.inverse() * p.rotation).euler_angles();
        for (j, v) in [d.x, d.y, d.z, yaw, pitch, roll].iter().enumerate() {
            sd[j] += v * v;
        }
    }
    // angles: std about their mean
    let mut means = [0.0; 3];
    for p in rel {
        let (roll, pitch, yaw) = (mean_r.inverse() * p.rotation).euler_angles();
        means[0] += yaw / k;
        means[1] += pitch / k;
        means[2] += roll / k;
    }
    for j in 0..3 {
        sd[j] = (sd[j] / (k - 1.0).max(1.0)).sqrt();
        sd[3 + j] =
            ((sd[3 + j] / k - means[j] * means[j]).max(0.0) * k / (k - 1.0).max(1.0)).sqrt();
    }
    sd
}

/// Table 7.1 through the whole pipeline on driver arms with `profile`'s errors: σ of the
/// estimated needle-to-jaw pose over `n` poses, `[x, y, z (m), yaw, pitch, roll (rad)]`, and
/// the number of poses tracked. See the module docs.
///
/// # Errors
/// Driver lab set-up, renderer and tracker set-up errors.
pub fn table_7_1_driver(
    n: usize,
    profile: ErrorProfile,
    seed: u64,
) -> Result<([f64; 6], usize), Box<dyn std::error::Error>> {
    use mts_sim::world::{PoseNoise, SeededNoise, WorldConfig};
    let rig = StereoRig::report_default();
    let needle = SutureNeedle::default();
    let levels = profile.levels();
    let wcfg = WorldConfig::default();
    let arm = &wcfg.arms[0];
    let thickness = wcfg.tissue.skin_thickness + wcfg.tissue.foam_thickness;
    let world_in_render = Isometry3::translation(0.0, 0.0, thickness);
    let base_in_render = world_in_render * arm.base_in_world;
    let left_in_render = rig.left_camera_in_world;
    // the SNAP's rest pose at the suture-end grasp the task starts with
    let grasp_s = match wcfg.initial_needle {
        mts_sim::world::InitialNeedle::InJaw { grasp_s, .. } => grasp_s,
        mts_sim::world::InitialNeedle::Resting { .. } => 0.3,
    };
    let needle_in_jaw = arm.jaw.needle_in_jaw(&needle, grasp_s)?;
    let needle_in_tip = arm.jaw_in_tip * needle_in_jaw;
    // the start poses of the task's arms: jaw axis from the base towards the workspace
    let tool_pose = |base: &Isometry3<f64>, tip: nalgebra::Point3<f64>| {
        let b = nalgebra::Point3::from(base.translation.vector);
        let z = (tip - b).normalize();
        let x = Vector3::z().cross(&z).normalize();
        let y = z.cross(&x);
        Isometry3::from_parts(
            Translation3::from(tip.coords),
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
                x, y, z,
            ])),
        )
    };
    let start_in_world = tool_pose(
        &arm.base_in_world,
        nalgebra::Point3::new(0.012, -0.012, 0.035),
    );
    let left_start = tool_pose(
        &wcfg.arms[1].base_in_world,
        nalgebra::Point3::new(-0.03, -0.012, 0.04),
    );
    let start_in_base = arm.base_in_world.inverse() * start_in_world;
    let spec = LabSpec {
        names: [wcfg.arms[0].name.clone(), wcfg.arms[1].name.clone()],
        seed,
        kinematic_error: levels.kinematic,
        arm_errors: levels.arm,
        start_in_base: [
            start_in_base,
            wcfg.arms[1].base_in_world.inverse() * left_start,
        ],
        jaws: [
            mts_hal::gripper::JAW_CLOSED_RAD,
            mts_hal::gripper::JAW_OPEN_RAD,
        ],
        speed: 0.03,
        real_time: false,
        protocol: None,
        // the repo's copies of the real PSM1/PSM2 IO files (the main job's default)
        io_configs: Vec::new(),
        port: Default::default(),
        faults: None,
        pcap: None,
        events: Vec::new(),
    };
    let mut lab = DriverLab::start_free(&spec, seed as usize)?;
    // the jaw holds the needle seated: the wire stops it in the SNAP's groove
    lab.set_jaw_obstacle(0, Some(arm.jaw.contact_angle(needle.wire_diameter, true)));
    let clock = lab.clock();
    let mut arms = lab.take_arms();
    let psm = arms.first_mut().ok_or("the driver lab has no arms")?;
    // the registration the lab estimated: the true base in the left camera, off by the
    // profile's registration error (constant over the experiment)
    let mut noise = SeededNoise::new(seed, 71);
    let reg_error = noise.pose(&PoseNoise::from_mm_deg(
        levels.registration.0 * 1e3,
        levels.registration.1.to_degrees(),
    ));
    let base_in_left = left_in_render.inverse() * base_in_render;
    let base_in_left_est = reg_error * base_in_left;
    let mut renderer = Renderer::new(rig.clone())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0074_6162_6c65_3731);
    let mut rel = Vec::new();
    for i in 0..n {
        // a random pose about the start: ±15 mm, ±25° about each tool axis
        let dp = Vector3::from_fn(|_, _| rng.random_range(-0.015..0.015));
        let dr = Vector3::from_fn(|_, _| rng.random_range(-25f64..25.0).to_radians());
        let goal = Translation3::from(dp) * start_in_base * UnitQuaternion::from_scaled_axis(dr);
        if psm.move_cp(&goal).is_err() {
            continue;
        }
        let deadline = clock.now() + std::time::Duration::from_secs(20);
        loop {
            let t = clock.now();
            clock.sleep_until(t + std::time::Duration::from_millis(20));
            let busy = psm.operating_state().map(|s| s.is_busy).unwrap_or(false);
            if !busy || clock.now() > deadline {
                break;
            }
        }
        let t = clock.now();
        clock.sleep_until(t + std::time::Duration::from_millis(300));
        let Ok(reported) = psm.measured_cp() else {
            continue;
        };
        let (true_tip, _) = lab.truth(0);
        let needle_r = base_in_render * true_tip * needle_in_tip;
        let jaw_r = base_in_render * true_tip * arm.jaw_in_tip;
        let mut scene = Scene {
            needle: Some(NeedleInstance::new(needle, needle_r)),
            ..Scene::default()
        };
        scene
            .tools
            .extend(ToolShape::needle_driver(&jaw_r, 0.0, 0.08));
        let frame = renderer.render(&scene, seed.wrapping_mul(7919) + i as u64)?;
        let jaw_kin = reported.tip_in_base * arm.jaw_in_tip;
        let prior = Prior::Needle {
            needle_in_left: base_in_left_est * jaw_kin * needle_in_jaw,
            position_sigma: 0.004,
        };
        let mut tracker = Tracker::new(rig.calibration.clone(), needle, TrackerConfig::default())?;
        if let Ok(est) = tracker.update(&frame, Some(&prior)) {
            rel.push(jaw_kin.inverse() * base_in_left_est.inverse() * est.needle_in_left);
        }
    }
    drop(arms);
    drop(lab);
    Ok((pose_spread(&rel), rel.len()))
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    if raw.first().map(String::as_str) == Some("dump") {
        let dir = raw
            .get(1)
            .ok_or("usage: tracking_table dump DIR [N] [clutter]")?;
        let n = raw.get(2).and_then(|a| a.parse().ok()).unwrap_or(30);
        let look = match raw.get(3).map(String::as_str) {
            Some("clutter") => Look::Clutter,
            _ => Look::Nominal,
        };
        return dump(std::path::Path::new(dir), n, look);
    }
    if raw.first().map(String::as_str) == Some("driver") {
        // `driver PROFILE [N] [SEEDS]`: the whole-pipeline rows of one profile only
        let profile = match raw.get(1).map(String::as_str).unwrap_or("report") {
            "none" => ErrorProfile::None,
            "today" => ErrorProfile::Today,
            "report" => ErrorProfile::Report,
            "2x-report" => ErrorProfile::TwoXReport,
            other => return Err(format!("unknown error profile {other:?}").into()),
        };
        let n = raw.get(2).and_then(|a| a.parse().ok()).unwrap_or(20);
        let seeds = raw.get(3).and_then(|a| a.parse().ok()).unwrap_or(3u64);
        for seed in 71..71 + seeds {
            let (sd, ok) = table_7_1_driver(n, profile, seed)?;
            println!(
                "driver --errors {} s{seed} ({ok}/{n}) {:7.2} {:7.2} {:7.2} | {:7.2} {:7.2} {:7.2}",
                profile.label(),
                sd[0] * 1e3,
                sd[1] * 1e3,
                sd[2] * 1e3,
                sd[3].to_degrees(),
                sd[4].to_degrees(),
                sd[5].to_degrees()
            );
        }
        return Ok(());
    }
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let n71 = args.first().copied().unwrap_or(20);
    let nabs = args.get(1).copied().unwrap_or(200);
    println!(
        "Table 7.1 (needle-to-jaw pose std dev over {n71} held poses, mts_sim::render images)"
    );
    println!(
        "{:28} {:>7} {:>7} {:>7} | {:>7} {:>7} {:>7}",
        "", "x mm", "y mm", "z mm", "yaw°", "pitch°", "roll°"
    );
    let r = REPORT_7_1;
    println!(
        "{:28} {:7.2} {:7.2} {:7.2} | {:7.2} {:7.2} {:7.2}",
        "report (dVRK)", r[0], r[1], r[2], r[3], r[4], r[5]
    );
    let row = |label: &str, sd: [f64; 6]| {
        println!(
            "{label:28} {:7.2} {:7.2} {:7.2} | {:7.2} {:7.2} {:7.2}",
            sd[0] * 1e3,
            sd[1] * 1e3,
            sd[2] * 1e3,
            sd[3].to_degrees(),
            sd[4].to_degrees(),
            sd[5].to_degrees()
        );
    };
    for profile in [
        ErrorProfile::None,
        ErrorProfile::Today,
        ErrorProfile::Report,
        ErrorProfile::TwoXReport,
    ] {
        for seed in [71, 72, 73] {
            let (sd, ok) = table_7_1_driver(n71, profile, seed)?;
            row(
                &format!("driver --errors {} s{seed} ({ok}/{n71})", profile.label()),
                sd,
            );
        }
    }
    for noise in [false, true] {
        let (sd, ok) = table_7_1(n71, noise, 71)?;
        let label = format!(
            "sim, kin. noise {} ({ok}/{n71})",
            if noise { "on " } else { "off" }
        );
        println!(
            "{label:28} {:7.2} {:7.2} {:7.2} | {:7.2} {:7.2} {:7.2}",
            sd[0] * 1e3,
            sd[1] * 1e3,
            sd[2] * 1e3,
            sd[3].to_degrees(),
            sd[4].to_degrees(),
            sd[5].to_degrees()
        );
    }
    println!();
    println!(
        "Absolute tip error vs ground truth, {nabs} rendered poses per row (occluder at the tip)"
    );
    println!(
        "{:20} {:>9} {:>10} {:>8} {:>9} {:>7} {:>12}",
        "occluded, look", "tracked", "median mm", "p90 mm", "median °", "p90 °", "wall ms med"
    );
    let rows = [
        ("0%", 0.0, Look::Nominal, nabs),
        ("30%", 0.3, Look::Nominal, nabs),
        ("60%", 0.6, Look::Nominal, nabs),
        ("0%, exposure ×0.5", 0.0, Look::Exposure(0.5), nabs / 4),
        ("0%, exposure ×1.6", 0.0, Look::Exposure(1.6), nabs / 4),
        ("0%, dense clutter", 0.0, Look::Clutter, nabs / 4),
        ("30%, dense clutter", 0.3, Look::Clutter, nabs / 4),
    ];
    for (label, occ, look, n) in rows {
        let mut row = accuracy(n.max(1), occ, 17 + (occ * 10.0) as u64, look)?;
        let tracked = row.pos.len();
        let p90 = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() * 9 / 10).copied().unwrap_or(f64::NAN)
        };
        let (mp, ma) = (median(&mut row.pos), median(&mut row.ang));
        let (pp, pa) = (p90(&mut row.pos), p90(&mut row.ang));
        let ms = median(&mut row.seconds) * 1e3;
        println!(
            "{:20} {:>5}/{:<3} {:10.3} {:8.3} {:9.2} {:7.2} {:12.2}",
            label,
            tracked,
            row.tried,
            mp * 1e3,
            pp * 1e3,
            ma,
            pa,
            ms
        );
    }
    Ok(())
}
