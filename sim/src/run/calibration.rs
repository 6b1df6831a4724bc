//! Stereo calibration as a lab does it: a checkerboard held in front of the cameras at a few
//! dozen poses, rendered by the simulated cameras (sensor noise on), its corners found with
//! OpenCV (`findChessboardCorners`, `cornerSubPix`), each camera calibrated
//! (`calibrateCamera`) and then the pair (`stereoCalibrate`). The result is what the stack is
//! told about its cameras; the renderer keeps drawing with the rig's own parameters, which the
//! stack never sees.
//!
//! Also here: [`triangulate`], OpenCV's `undistortPoints` + `triangulatePoints` with an
//! estimated calibration (the surgeon's clicked wound line and the registration markers).
//!
//! An estimate takes a few seconds (40 renders, 40 corner searches, the solvers); it is cached
//! per rig and seed in the process ([`calibrate_cached`]): computed once, never copied from the
//! rig.

use crate::render::{Material, Renderer, Scene, Side, StereoRig, ToolShape};
use crate::world::SeededNoise;
use mts_hal::{CameraModel, Distortion, Image, Intrinsics, StereoCalibration};
use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};
use opencv::core::{self, Mat, Point2f, Point3f, Scalar, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// Why a calibration could not be estimated.
#[derive(Debug, Clone, thiserror::Error)]
pub enum CalibrationError {
    /// OpenCV refused a call.
    #[error("OpenCV {call}: {message}")]
    OpenCv {
        /// The OpenCV function.
        call: &'static str,
        /// Its message.
        message: String,
    },
    /// The board was found in both images in too few views.
    #[error("checkerboard found in both images in {found} views, {needed} needed")]
    TooFewViews {
        /// Views found in both images.
        found: usize,
        /// Views needed.
        needed: usize,
    },
    /// The renderer refused the board scene.
    #[error("render: {0}")]
    Render(String),
    /// Bad input (empty point lists, mismatched lengths, a point that does not triangulate).
    #[error("{what}: {reason}")]
    Input {
        /// The input.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

fn cv(call: &'static str) -> impl Fn(opencv::Error) -> CalibrationError {
    move |e| CalibrationError::OpenCv {
        call,
        message: e.message,
    }
}

/// A printed checkerboard on a stiff plate: `inner` corners (columns, rows) `square` m apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkerboard {
    /// Inner corners along the board's `x` and `y`.
    pub inner: (usize, usize),
    /// Square side, m.
    pub square: f64,
}

impl Checkerboard {
    /// 9 × 6 inner corners (10 × 7 squares: one side even, one odd, so OpenCV orders the corners
    /// the same way in both images) of 8 mm.
    pub fn lab_default() -> Self {
        Self {
            inner: (9, 6),
            square: 0.008,
        }
    }

    /// The inner corners in the board frame (origin at the first corner, `z = 0` the printed
    /// face), in OpenCV's order: row by row.
    pub fn object_points(&self) -> Vec<Point3<f64>> {
        let (nx, ny) = self.inner;
        (0..ny)
            .flat_map(|j| {
                (0..nx)
                    .map(move |i| Point3::new(i as f64 * self.square, j as f64 * self.square, 0.0))
            })
            .collect()
    }

    /// The board's centre in its own frame.
    pub fn centre(&self) -> Point3<f64> {
        let (nx, ny) = self.inner;
        Point3::new(
            0.5 * (nx as f64 - 1.0) * self.square,
            0.5 * (ny as f64 - 1.0) * self.square,
            0.0,
        )
    }

    /// The board as renderable boxes at `board_in_world`: a matte white plate with a square
    /// margin and matte black squares whose top faces are the plane `z = 0` of the board frame.
    pub fn shapes(&self, board_in_world: &Isometry3<f64>) -> Vec<ToolShape> {
        let (nx, ny) = self.inner;
        let s = self.square;
        let white = Material::new([0.92, 0.92, 0.90], 0.0, 1.0);
        let black = Material::new([0.04, 0.04, 0.05], 0.0, 1.0);
        let c = self.centre();
        let plate = Isometry3::translation(c.x, c.y, -0.6e-3);
        let mut out = vec![ToolShape::Cuboid {
            pose: board_in_world * plate,
            half_extents: Vector3::new(
                0.5 * (nx as f64 + 3.0) * s,
                0.5 * (ny as f64 + 3.0) * s,
                0.5e-3,
            ),
            material: white,
        }];
        // squares (i, j) span [(i − 1) s, i s] × [(j − 1) s, j s]; black where i + j is even
        for j in 0..=ny {
            for i in 0..=nx {
                if (i + j) % 2 == 1 {
                    continue;
                }
                let centre =
                    Isometry3::translation((i as f64 - 0.5) * s, (j as f64 - 0.5) * s, -0.05e-3);
                out.push(ToolShape::Cuboid {
                    pose: board_in_world * centre,
                    half_extents: Vector3::new(0.5 * s, 0.5 * s, 0.05e-3),
                    material: black,
                });
            }
        }
        out
    }
}

/// How the lab calibrates: the board, the number of poses it is held at, and the seed of the
/// poses and of the sensor noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationSession {
    /// The board.
    pub board: Checkerboard,
    /// Poses the board is shown at (views without the board in both images are dropped).
    pub views: usize,
    /// Fewest usable views.
    pub min_views: usize,
    /// Seed of the poses and the images' noise.
    pub seed: u64,
}

impl CalibrationSession {
    /// The lab's default for `seed`: the 9 × 6 board at 20 poses, at least 10 usable.
    pub fn lab_default(seed: u64) -> Self {
        Self {
            board: Checkerboard::lab_default(),
            views: 20,
            min_views: 10,
            seed,
        }
    }
}

/// An estimated stereo calibration and how well it fits its own views.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationEstimate {
    /// Intrinsics, distortion and `left_in_right` as estimated (no registrations).
    pub calibration: StereoCalibration,
    /// RMS reprojection error of the left camera's calibration, px.
    pub rms_left: f64,
    /// RMS reprojection error of the right camera's calibration, px.
    pub rms_right: f64,
    /// RMS reprojection error of the stereo calibration, px.
    pub rms_stereo: f64,
    /// Views used.
    pub views: usize,
}

/// The point where the two optical axes pass closest (the cameras' common target), in the
/// rig's world frame.
fn convergence(rig: &StereoRig) -> Point3<f64> {
    let l = rig.camera_in_world(Side::Left);
    let r = rig.camera_in_world(Side::Right);
    let (o1, d1) = (l.translation.vector, l.rotation * Vector3::z());
    let (o2, d2) = (r.translation.vector, r.rotation * Vector3::z());
    let w0 = o1 - o2;
    let (a, b, c, d, e) = (
        d1.dot(&d1),
        d1.dot(&d2),
        d2.dot(&d2),
        d1.dot(&w0),
        d2.dot(&w0),
    );
    let den = a * c - b * b;
    let s = if den.abs() > 1e-9 {
        ((b * e - c * d) / den).max(0.05)
    } else {
        0.3
    };
    Point3::from(o1 + s * d1)
}

/// Where the operator holds the board for view `k`: around the cameras' common target, facing
/// the cameras within ±25°, its `x` along the rig's baseline within ±15°, ±20 mm / ±15 mm across
/// the view and 6 ± 2 cm towards the cameras (clear of the table).
fn board_pose(rig: &StereoRig, board: &Checkerboard, noise: &mut SeededNoise) -> Isometry3<f64> {
    let target = convergence(rig);
    let l = rig.camera_in_world(Side::Left);
    let r = rig.camera_in_world(Side::Right);
    let mid = Point3::from(0.5 * (l.translation.vector + r.translation.vector));
    // board z towards the cameras, x along the baseline (left → right camera)
    let z = (mid - target).normalize();
    let baseline = r.translation.vector - l.translation.vector;
    let x = (baseline - baseline.dot(&z) * z).normalize();
    let y = z.cross(&x);
    let facing = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]));
    let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(
        noise.uniform(25f64.to_radians()),
        noise.uniform(25f64.to_radians()),
        noise.uniform(15f64.to_radians()),
    ));
    let rotation = facing * tilt;
    // held 6 cm in front of the target (clear of the table the cameras look down on)
    let shift =
        x * noise.uniform(0.02) + y * noise.uniform(0.015) + z * (0.06 + noise.uniform(0.02));
    let centre = target + shift;
    // place the board's centre (not its first corner) there
    let origin = centre - rotation * board.centre().coords;
    Isometry3::from_parts(Translation3::from(origin.coords), rotation)
}

fn image_to_gray(img: &Image) -> Result<Mat, CalibrationError> {
    let (w, h) = (img.width as i32, img.height as i32);
    let mut rgb = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0))
        .map_err(cv("Mat::new"))?;
    let bytes = rgb.data_bytes_mut().map_err(cv("Mat::data_bytes_mut"))?;
    if bytes.len() != img.data.len() {
        return Err(CalibrationError::Input {
            what: "image",
            reason: format!("{} bytes for {}×{}", img.data.len(), w, h),
        });
    }
    bytes.copy_from_slice(&img.data);
    let mut gray = Mat::default();
    imgproc::cvt_color_def(&rgb, &mut gray, imgproc::COLOR_RGB2GRAY).map_err(cv("cvtColor"))?;
    Ok(gray)
}

/// The board's inner corners in `img`, refined to sub-pixel, in the board's order, or `None`
/// if the board is not found. The operator holds the board upright (its `x` to the right in
/// the image): a detection that starts at the other end is reversed.
fn find_corners(
    img: &Image,
    board: &Checkerboard,
) -> Result<Option<Vector<Point2f>>, CalibrationError> {
    let gray = image_to_gray(img)?;
    let size = Size::new(board.inner.0 as i32, board.inner.1 as i32);
    let mut corners: Vector<Point2f> = Vector::new();
    let flags = calib3d::CALIB_CB_ADAPTIVE_THRESH
        | calib3d::CALIB_CB_NORMALIZE_IMAGE
        | calib3d::CALIB_CB_FAST_CHECK;
    let found = calib3d::find_chessboard_corners(&gray, size, &mut corners, flags)
        .map_err(cv("findChessboardCorners"))?;
    if !found || corners.len() != board.inner.0 * board.inner.1 {
        return Ok(None);
    }
    let criteria = TermCriteria::new(
        core::TermCriteria_Type::COUNT as i32 + core::TermCriteria_Type::EPS as i32,
        40,
        1e-3,
    )
    .map_err(cv("TermCriteria"))?;
    imgproc::corner_sub_pix(
        &gray,
        &mut corners,
        Size::new(5, 5),
        Size::new(-1, -1),
        criteria,
    )
    .map_err(cv("cornerSubPix"))?;
    let first = corners.get(0).map_err(cv("Vector::get"))?;
    let last = corners.get(corners.len() - 1).map_err(cv("Vector::get"))?;
    if first.x > last.x {
        let mut v = corners.to_vec();
        v.reverse();
        corners = Vector::from_iter(v);
    }
    Ok(Some(corners))
}

fn camera_matrix_to_model(
    k: &Mat,
    d: &Mat,
    width: u32,
    height: u32,
) -> Result<CameraModel, CalibrationError> {
    let at = |m: &Mat, r: i32, c: i32| -> Result<f64, CalibrationError> {
        m.at_2d::<f64>(r, c).copied().map_err(cv("Mat::at_2d"))
    };
    let dist = |i: i32| -> Result<f64, CalibrationError> {
        if d.rows() == 1 {
            at(d, 0, i)
        } else {
            at(d, i, 0)
        }
    };
    Ok(CameraModel {
        intrinsics: Intrinsics {
            fx: at(k, 0, 0)?,
            fy: at(k, 1, 1)?,
            cx: at(k, 0, 2)?,
            cy: at(k, 1, 2)?,
            width,
            height,
        },
        distortion: Distortion {
            k1: dist(0)?,
            k2: dist(1)?,
            p1: dist(2)?,
            p2: dist(3)?,
            k3: dist(4)?,
        },
    })
}

fn model_to_mats(cam: &CameraModel) -> Result<(Mat, Mat), CalibrationError> {
    let k = &cam.intrinsics;
    let km = Mat::from_slice_2d(&[[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
        .map_err(cv("Mat::from_slice_2d"))?;
    let dm = Mat::from_slice_2d(&[cam.distortion.as_opencv()]).map_err(cv("Mat::from_slice_2d"))?;
    Ok((km, dm))
}

/// Calibrates the stereo pair of `rig` as a lab would (see the module docs): the board of
/// `session` shown at `session.views` poses, rendered by the rig's cameras with the default
/// sensor noise.
///
/// # Errors
/// [`CalibrationError`] if the board is found in both images in fewer than
/// `session.min_views` views, or OpenCV or the renderer fails.
pub fn calibrate(
    rig: &StereoRig,
    session: &CalibrationSession,
) -> Result<CalibrationEstimate, CalibrationError> {
    let board = &session.board;
    let mut renderer =
        Renderer::new(rig.clone()).map_err(|e| CalibrationError::Render(e.to_string()))?;
    let mut noise = SeededNoise::new(session.seed, 0x63_616c_6962);
    let mut scene = Scene {
        tissue: None,
        ..Scene::default()
    };
    let object: Vector<Point3f> = board
        .object_points()
        .iter()
        .map(|p| Point3f::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let mut objects: Vector<Vector<Point3f>> = Vector::new();
    let mut lefts: Vector<Vector<Point2f>> = Vector::new();
    let mut rights: Vector<Vector<Point2f>> = Vector::new();
    for k in 0..session.views {
        let pose = board_pose(rig, board, &mut noise);
        scene.tools = board.shapes(&pose);
        let frame = renderer
            .render(&scene, session.seed ^ (0x9e37_79b9 * (k as u64 + 1)))
            .map_err(|e| CalibrationError::Render(e.to_string()))?;
        let (Some(l), Some(r)) = (
            find_corners(&frame.left, board)?,
            find_corners(&frame.right, board)?,
        ) else {
            continue;
        };
        objects.push(object.clone());
        lefts.push(l);
        rights.push(r);
    }
    if objects.len() < session.min_views {
        return Err(CalibrationError::TooFewViews {
            found: objects.len(),
            needed: session.min_views,
        });
    }
    let criteria = TermCriteria::new(
        core::TermCriteria_Type::COUNT as i32 + core::TermCriteria_Type::EPS as i32,
        100,
        1e-7,
    )
    .map_err(cv("TermCriteria"))?;
    let mut models = Vec::with_capacity(2);
    let mut rms = [0.0; 2];
    for (i, (side, points)) in [(Side::Left, &lefts), (Side::Right, &rights)]
        .into_iter()
        .enumerate()
    {
        let k = &rig.camera(side).intrinsics;
        let size = Size::new(k.width as i32, k.height as i32);
        let mut km = Mat::default();
        let mut dm = Mat::default();
        let mut rvecs: Vector<Mat> = Vector::new();
        let mut tvecs: Vector<Mat> = Vector::new();
        rms[i] = calib3d::calibrate_camera(
            &objects,
            points,
            size,
            &mut km,
            &mut dm,
            &mut rvecs,
            &mut tvecs,
            calib3d::CALIB_FIX_K3,
            criteria,
        )
        .map_err(cv("calibrateCamera"))?;
        models.push(camera_matrix_to_model(&km, &dm, k.width, k.height)?);
    }
    let (mut k1, mut d1) = model_to_mats(&models[0])?;
    let (mut k2, mut d2) = model_to_mats(&models[1])?;
    let size = Size::new(
        rig.calibration.left.intrinsics.width as i32,
        rig.calibration.left.intrinsics.height as i32,
    );
    let (mut r, mut t, mut e, mut f) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    let rms_stereo = calib3d::stereo_calibrate(
        &objects,
        &lefts,
        &rights,
        &mut k1,
        &mut d1,
        &mut k2,
        &mut d2,
        size,
        &mut r,
        &mut t,
        &mut e,
        &mut f,
        calib3d::CALIB_FIX_INTRINSIC,
        criteria,
    )
    .map_err(cv("stereoCalibrate"))?;
    let at = |m: &Mat, i: i32, j: i32| -> Result<f64, CalibrationError> {
        m.at_2d::<f64>(i, j).copied().map_err(cv("Mat::at_2d"))
    };
    let mut rm = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            rm[(i, j)] = at(&r, i as i32, j as i32)?;
        }
    }
    let tv = Vector3::new(at(&t, 0, 0)?, at(&t, 1, 0)?, at(&t, 2, 0)?);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&rm));
    let calibration = StereoCalibration {
        left: models[0],
        right: models[1],
        left_in_right: Isometry3::from_parts(Translation3::from(tv), rotation),
        registrations: Vec::new(),
    };
    Ok(CalibrationEstimate {
        calibration,
        rms_left: rms[0],
        rms_right: rms[1],
        rms_stereo,
        views: objects.len(),
    })
}

/// [`calibrate`], computed once per rig and session in this process (trials of one run share
/// the work when they share a seed).
///
/// # Errors
/// As [`calibrate`].
pub fn calibrate_cached(
    rig: &StereoRig,
    session: &CalibrationSession,
) -> Result<CalibrationEstimate, CalibrationError> {
    static CACHE: OnceLock<Mutex<HashMap<String, CalibrationEstimate>>> = OnceLock::new();
    let key = format!("{rig:?}|{session:?}");
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(hit) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
        return Ok(hit.clone());
    }
    let estimate = calibrate(rig, session)?;
    cache
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(key, estimate.clone());
    Ok(estimate)
}

/// How an estimated calibration maps space where the task works, against the rig's own
/// cameras ([`workspace_residual`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceFit {
    /// The rigid transform that best carries points triangulated with the estimate (the frame
    /// the task works in) onto the true left camera frame: what the camera-to-robot
    /// registration absorbs.
    pub estimated_in_camera: Isometry3<f64>,
    /// RMS residual beyond that transform, m.
    pub rms: f64,
    /// Largest residual beyond that transform, m.
    pub worst: f64,
}

/// How far an estimated calibration bends space where the task works: a grid of 5 × 5 × 3
/// points in a box of `half` (m) around `centre` (both in the rig's world frame) is projected
/// by the rig's own cameras, triangulated with `calibration`, and fitted to the true points
/// (in the left camera's frame) by a rigid transform; returns that transform with the fit's
/// RMS and largest residual, m. The rigid part is what the camera-to-robot registration
/// absorbs; the residual is what every estimate of the tracker carries on top of its own error.
///
/// # Errors
/// [`CalibrationError::Input`] if a grid point does not project into both images (a box
/// outside the view), or triangulation fails.
pub fn workspace_residual(
    rig: &StereoRig,
    calibration: &StereoCalibration,
    centre: &Point3<f64>,
    half: f64,
) -> Result<WorkspaceFit, CalibrationError> {
    let mut truth = Vec::new();
    let (mut left, mut right) = (Vec::new(), Vec::new());
    let steps = [-1.0, -0.5, 0.0, 0.5, 1.0];
    for x in steps {
        for y in steps {
            for z in [-0.5, 0.0, 0.5] {
                let p = centre + Vector3::new(x, y, z) * half;
                let (Some(l), Some(r)) =
                    (rig.project(Side::Left, &p), rig.project(Side::Right, &p))
                else {
                    return Err(CalibrationError::Input {
                        what: "workspace_residual",
                        reason: format!("grid point {p} is behind a camera"),
                    });
                };
                truth.push(rig.camera_in_world(Side::Left).inverse_transform_point(&p));
                left.push(l);
                right.push(r);
            }
        }
    }
    let seen = triangulate(calibration, &left, &right)?;
    let (fit, rms) =
        super::hand_eye::rigid_fit(&seen, &truth).ok_or_else(|| CalibrationError::Input {
            what: "workspace_residual",
            reason: "degenerate grid".into(),
        })?;
    let worst = seen
        .iter()
        .zip(&truth)
        .map(|(a, b)| (fit * a - b).norm())
        .fold(0.0, f64::max);
    Ok(WorkspaceFit {
        estimated_in_camera: fit,
        rms,
        worst,
    })
}

/// Triangulates matching pixels of the left and right images with `calibration` (OpenCV
/// `undistortPoints` then `triangulatePoints`): points in the left camera frame, m.
///
/// # Errors
/// [`CalibrationError::Input`] for lists of different lengths, an empty list or a point at
/// infinity; [`CalibrationError::OpenCv`] if OpenCV fails.
pub fn triangulate(
    calibration: &StereoCalibration,
    left_px: &[Point2<f64>],
    right_px: &[Point2<f64>],
) -> Result<Vec<Point3<f64>>, CalibrationError> {
    if left_px.len() != right_px.len() || left_px.is_empty() {
        return Err(CalibrationError::Input {
            what: "triangulate",
            reason: format!("{} left and {} right points", left_px.len(), right_px.len()),
        });
    }
    if left_px
        .iter()
        .chain(right_px)
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(CalibrationError::Input {
            what: "triangulate",
            reason: "a pixel is not finite".into(),
        });
    }
    let normalised = |cam: &CameraModel, px: &[Point2<f64>]| -> Result<Mat, CalibrationError> {
        let (km, dm) = model_to_mats(cam)?;
        let src: Vector<Point2f> = px
            .iter()
            .map(|p| Point2f::new(p.x as f32, p.y as f32))
            .collect();
        let mut dst: Vector<Point2f> = Vector::new();
        calib3d::undistort_points_def(&src, &mut dst, &km, &dm).map_err(cv("undistortPoints"))?;
        // 2 × N for triangulatePoints
        let rows: Vec<Vec<f64>> = vec![
            dst.iter().map(|p| p.x as f64).collect(),
            dst.iter().map(|p| p.y as f64).collect(),
        ];
        Mat::from_slice_2d(&rows).map_err(cv("Mat::from_slice_2d"))
    };
    let nl = normalised(&calibration.left, left_px)?;
    let nr = normalised(&calibration.right, right_px)?;
    let m = calibration.left_in_right.to_homogeneous();
    let p1 = Mat::from_slice_2d(&[
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ])
    .map_err(cv("Mat::from_slice_2d"))?;
    let p2 = Mat::from_slice_2d(&[
        [m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(0, 3)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)], m[(1, 3)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)], m[(2, 3)]],
    ])
    .map_err(cv("Mat::from_slice_2d"))?;
    let mut out = Mat::default();
    calib3d::triangulate_points(&p1, &p2, &nl, &nr, &mut out).map_err(cv("triangulatePoints"))?;
    let mut points = Vec::with_capacity(left_px.len());
    for i in 0..left_px.len() as i32 {
        let h = |r: i32| -> Result<f64, CalibrationError> {
            out.at_2d::<f64>(r, i).copied().map_err(cv("Mat::at_2d"))
        };
        let w = h(3)?;
        if w.abs() < 1e-12 {
            return Err(CalibrationError::Input {
                what: "triangulate",
                reason: format!("point {i} is at infinity"),
            });
        }
        points.push(Point3::new(h(0)? / w, h(1)? / w, h(2)? / w));
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_geometry_is_in_opencv_order() {
        let b = Checkerboard::lab_default();
        let p = b.object_points();
        assert_eq!(p.len(), 54);
        assert_eq!(p[1], Point3::new(0.008, 0.0, 0.0));
        assert_eq!(p[9], Point3::new(0.0, 0.008, 0.0));
        // 10 × 7 squares, half black, and the plate
        assert_eq!(b.shapes(&Isometry3::identity()).len(), 1 + 35);
    }

    #[test]
    fn triangulation_inverts_projection() {
        let rig = StereoRig::report_default();
        let cal = &rig.calibration;
        let pts = [
            Point3::new(0.01, -0.02, 0.3),
            Point3::new(-0.03, 0.01, 0.28),
        ];
        let proj = |side: Side| -> Vec<Point2<f64>> {
            let cam = if side == Side::Left {
                &cal.left
            } else {
                &cal.right
            };
            let to = if side == Side::Left {
                Isometry3::identity()
            } else {
                cal.left_in_right
            };
            pts.iter()
                .map(|p| cam.project(&(to * p)).expect("in front"))
                .collect()
        };
        let got = triangulate(cal, &proj(Side::Left), &proj(Side::Right)).expect("triangulates");
        for (g, p) in got.iter().zip(pts.iter()) {
            // float32 pixels in OpenCV: micrometres
            assert!((g - p).norm() < 2e-5, "{g} vs {p}");
        }
        assert!(matches!(
            triangulate(cal, &proj(Side::Left), &[]),
            Err(CalibrationError::Input { .. })
        ));
    }

    #[test]
    fn the_workspace_residual_sees_a_bent_calibration_and_not_an_exact_one() {
        let rig = StereoRig::report_default();
        // a point 0.3 m in front of the left camera, in the rig's world
        let centre = rig.left_camera_in_world * Point3::new(0.0, 0.0, 0.3);
        let exact = workspace_residual(&rig, &rig.calibration, &centre, 0.02).expect("in view");
        assert!(exact.rms < 2e-5 && exact.worst < 5e-5, "{exact:?}");
        assert!(
            exact.estimated_in_camera.translation.vector.norm() < 2e-5,
            "{exact:?}"
        );
        // a left camera whose principal point is 3 px off turns space: rigid, absorbed
        let mut turned = rig.calibration.clone();
        turned.left.intrinsics.cx += 3.0;
        turned.right.intrinsics.cx += 3.0;
        let fit = workspace_residual(&rig, &turned, &centre, 0.02).expect("in view");
        let angle = fit.estimated_in_camera.rotation.angle();
        assert!(angle > 3.0 / turned.left.intrinsics.fx * 0.5, "{fit:?}");
        // a baseline 2 % long scales depth, which no rigid transform undoes
        let mut bent = rig.calibration.clone();
        bent.left_in_right.translation.vector *= 1.02;
        let fit = workspace_residual(&rig, &bent, &centre, 0.02).expect("in view");
        assert!(fit.rms > 1e-4 && fit.worst >= fit.rms, "{fit:?}");
        // a box behind the camera is refused
        let behind = rig.left_camera_in_world * Point3::new(0.0, 0.0, -0.3);
        assert!(workspace_residual(&rig, &rig.calibration, &behind, 0.02).is_err());
    }
}
