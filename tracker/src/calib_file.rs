//! Stereo calibration files as labs have them, read into a [`StereoCalibration`] (and written,
//! for round trips).
//!
//! Two kinds, both read with OpenCV's own `FileStorage` (YAML or XML):
//!
//! - **OpenCV `stereoCalibrate` output** (one file): `K1`, `D1`, `K2`, `D2`, `R`, `T` (the names
//!   of OpenCV's samples `M1`, `M2`, `cameraMatrix1/2`, `distCoeffs1/2` are accepted too), and
//!   the image size as `image_width` + `image_height`, `imageSize: [w, h]` or `width` +
//!   `height` (or given by the caller). Convention: OpenCV's, `p_right = R p_left + T`, which is
//!   [`StereoCalibration::left_in_right`]. `T` is in the unit of the calibration board's square
//!   size: [`Units::Auto`] takes a baseline over 1 as millimetres (no stereo rig has a 1 m
//!   baseline, none a 1 mm one), or say [`Units::Metres`] / [`Units::Millimetres`].
//! - **ROS `camera_info` YAML pair** (`camera_calibration`'s `left.yaml`, `right.yaml`):
//!   `image_width`, `image_height`, `camera_matrix`, `distortion_model` (`plumb_bob` or
//!   `rational_polynomial` with its extra terms zero), `distortion_coefficients`,
//!   `rectification_matrix` `R_i` and `projection_matrix` `P_i`, metres. The rectified frames
//!   differ by `P_i`'s last column over its focal length, so
//!   `p_right = R_rᵀ (R_l p_left + t_r − t_l)` with `t_i = (P_i[0,3] / P_i[0,0], P_i[1,3] / P_i[1,1], P_i[2,3])`.
//!
//! Distortion is OpenCV's plumb-bob `(k1, k2, p1, p2, k3)`; files with 4 coefficients are read
//! with `k3 = 0`; longer models are accepted only when their extra terms are zero. Every error
//! names the file's field.

use std::path::Path;

use mts_hal::{CameraModel, Distortion, Intrinsics, StereoCalibration};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{FileNode, FileStorage, Mat};
use opencv::prelude::*;
use thiserror::Error;

/// Why a calibration file could not be read.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CalibrationFileError {
    /// The file could not be read.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// OpenCV's `FileStorage` could not parse the text.
    #[error("not an OpenCV YAML/XML file: {message}")]
    Parse {
        /// OpenCV's message.
        message: String,
    },
    /// A field is missing.
    #[error("calibration field `{field}` is missing")]
    MissingField {
        /// The field (or the names tried).
        field: String,
    },
    /// A field has the wrong shape or value.
    #[error("calibration field `{field}`: {reason}")]
    BadField {
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// The unit of a stereoCalibrate file's `T`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Units {
    /// Millimetres if `|T| > 1`, else metres.
    #[default]
    Auto,
    /// Metres.
    Metres,
    /// Millimetres.
    Millimetres,
}

fn parse_err(e: opencv::Error) -> CalibrationFileError {
    CalibrationFileError::Parse { message: e.message }
}

fn bad(field: &str, reason: impl Into<String>) -> CalibrationFileError {
    CalibrationFileError::BadField {
        field: field.to_owned(),
        reason: reason.into(),
    }
}

fn open_text(text: &str) -> Result<FileStorage, CalibrationFileError> {
    // OpenCV's YAML reader wants its directive; ROS files have none
    let t = text.trim_start();
    let owned;
    let src = if t.starts_with('<') || t.starts_with("%YAML") || t.starts_with('{') {
        text
    } else {
        owned = format!("%YAML:1.0\n{text}");
        &owned
    };
    let fs = FileStorage::new(
        src,
        opencv::core::FileStorage_READ | opencv::core::FileStorage_MEMORY,
        "",
    )
    .map_err(parse_err)?;
    if !fs.is_opened().map_err(parse_err)? {
        return Err(CalibrationFileError::Parse {
            message: "FileStorage did not open the text".into(),
        });
    }
    Ok(fs)
}

/// The first of `names` present at the top level.
fn node(
    fs: &FileStorage,
    names: &[&str],
) -> Result<Option<(String, FileNode)>, CalibrationFileError> {
    for n in names {
        let nd = fs.get(n).map_err(parse_err)?;
        if !nd.empty().map_err(parse_err)? && !nd.is_none().map_err(parse_err)? {
            return Ok(Some(((*n).to_owned(), nd)));
        }
    }
    Ok(None)
}

fn required(fs: &FileStorage, names: &[&str]) -> Result<(String, FileNode), CalibrationFileError> {
    node(fs, names)?.ok_or_else(|| CalibrationFileError::MissingField {
        field: names.join(" / "),
    })
}

/// A node's numbers: an `opencv-matrix`, a sequence, or a ROS `{rows, cols, data}` map.
fn numbers(field: &str, nd: &FileNode) -> Result<Vec<f64>, CalibrationFileError> {
    let e = |e: opencv::Error| bad(field, e.message);
    if nd.is_seq().map_err(e)? {
        let mut v = Vec::new();
        for i in 0..nd.size().map_err(e)? {
            let x = nd.at(i as i32).map_err(e)?;
            if !(x.is_real().map_err(e)? || x.is_int().map_err(e)?) {
                return Err(bad(field, format!("element {i} is not a number")));
            }
            v.push(x.real().map_err(e)?);
        }
        return Ok(v);
    }
    if nd.is_map().map_err(e)? {
        let data = nd.get("data").map_err(e)?;
        if !data.empty().map_err(e)?
            && data.is_seq().map_err(e)?
            && nd.get("dt").map_err(e)?.empty().map_err(e)?
        {
            return numbers(&format!("{field}.data"), &data);
        }
        let m: Mat = nd.mat().map_err(e)?;
        if m.empty() {
            return Err(bad(field, "not a matrix"));
        }
        let mut f = Mat::default();
        m.convert_to(&mut f, opencv::core::CV_64F, 1.0, 0.0)
            .map_err(e)?;
        let f = f.try_clone().map_err(e)?;
        return Ok(f.data_typed::<f64>().map_err(e)?.to_vec());
    }
    if nd.is_real().map_err(e)? || nd.is_int().map_err(e)? {
        return Ok(vec![nd.real().map_err(e)?]);
    }
    Err(bad(field, "not a number, sequence or matrix"))
}

fn finite(field: &str, v: &[f64]) -> Result<(), CalibrationFileError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(bad(field, "non-finite value"))
    }
}

fn matrix3(field: &str, v: &[f64]) -> Result<Matrix3<f64>, CalibrationFileError> {
    if v.len() != 9 {
        return Err(bad(
            field,
            format!("{} values, a 3×3 matrix has 9", v.len()),
        ));
    }
    finite(field, v)?;
    Ok(Matrix3::from_row_slice(v))
}

fn intrinsics(
    field: &str,
    k: &Matrix3<f64>,
    size: (u32, u32),
) -> Result<Intrinsics, CalibrationFileError> {
    let ok = k[(0, 0)] > 0.0
        && k[(1, 1)] > 0.0
        && k[(1, 0)] == 0.0
        && k[(2, 0)] == 0.0
        && k[(2, 1)] == 0.0
        && (k[(2, 2)] - 1.0).abs() < 1e-9;
    if !ok {
        return Err(bad(
            field,
            "not a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0",
        ));
    }
    if k[(0, 1)].abs() > 1e-6 * k[(0, 0)] {
        return Err(bad(field, "skew is not supported"));
    }
    Ok(Intrinsics {
        fx: k[(0, 0)],
        fy: k[(1, 1)],
        cx: k[(0, 2)],
        cy: k[(1, 2)],
        width: size.0,
        height: size.1,
    })
}

fn distortion(field: &str, v: &[f64]) -> Result<Distortion, CalibrationFileError> {
    finite(field, v)?;
    if !matches!(v.len(), 0 | 4 | 5 | 8 | 12 | 14) {
        return Err(bad(
            field,
            format!("{} coefficients (OpenCV has 4, 5, 8, 12 or 14)", v.len()),
        ));
    }
    if v.iter().skip(5).any(|x| *x != 0.0) {
        return Err(bad(
            field,
            "rational / thin-prism / tilt terms (k4 and later) are not supported: only k1 k2 p1 p2 k3",
        ));
    }
    let g = |i: usize| v.get(i).copied().unwrap_or(0.0);
    Ok(Distortion {
        k1: g(0),
        k2: g(1),
        p1: g(2),
        p2: g(3),
        k3: g(4),
    })
}

fn rotation(field: &str, r: &Matrix3<f64>) -> Result<UnitQuaternion<f64>, CalibrationFileError> {
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-5 || r.determinant() < 0.0 {
        return Err(bad(field, "not a rotation matrix"));
    }
    Ok(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(*r),
    ))
}

fn int_field(fs: &FileStorage, names: &[&str]) -> Result<Option<u32>, CalibrationFileError> {
    match node(fs, names)? {
        Some((name, nd)) => {
            let v = numbers(&name, &nd)?;
            match v.as_slice() {
                [x] if *x >= 1.0 && x.fract() == 0.0 => Ok(Some(*x as u32)),
                _ => Err(bad(&name, "not a positive whole number")),
            }
        }
        None => Ok(None),
    }
}

fn file_image_size(
    fs: &FileStorage,
    fallback: Option<(u32, u32)>,
) -> Result<(u32, u32), CalibrationFileError> {
    if let (Some(w), Some(h)) = (
        int_field(fs, &["image_width", "width"])?,
        int_field(fs, &["image_height", "height"])?,
    ) {
        return Ok((w, h));
    }
    if let Some((name, nd)) = node(fs, &["imageSize", "image_size"])? {
        let v = numbers(&name, &nd)?;
        return match v.as_slice() {
            [w, h] if *w >= 1.0 && *h >= 1.0 => Ok((*w as u32, *h as u32)),
            _ => Err(bad(&name, "not [width, height]")),
        };
    }
    fallback.ok_or_else(|| CalibrationFileError::MissingField {
        field: "image size (image_width + image_height, or imageSize)".into(),
    })
}

/// Reads OpenCV `stereoCalibrate` output (YAML or XML text); `image_size` is used when the file
/// has none.
///
/// # Errors
/// [`CalibrationFileError`] naming the missing or bad field.
pub fn opencv_stereo_from_str(
    text: &str,
    units: Units,
    image_size: Option<(u32, u32)>,
) -> Result<StereoCalibration, CalibrationFileError> {
    let fs = open_text(text)?;
    let size = file_image_size(&fs, image_size)?;
    let cam = |kn: &[&str], dn: &[&str]| -> Result<CameraModel, CalibrationFileError> {
        let (kname, k) = required(&fs, kn)?;
        let k = matrix3(&kname, &numbers(&kname, &k)?)?;
        let (dname, d) = required(&fs, dn)?;
        Ok(CameraModel {
            intrinsics: intrinsics(&kname, &k, size)?,
            distortion: distortion(&dname, &numbers(&dname, &d)?)?,
        })
    };
    let left = cam(
        &["K1", "M1", "cameraMatrix1", "camera_matrix_1"],
        &["D1", "distCoeffs1", "dist_coeffs_1"],
    )?;
    let right = cam(
        &["K2", "M2", "cameraMatrix2", "camera_matrix_2"],
        &["D2", "distCoeffs2", "dist_coeffs_2"],
    )?;
    let (rname, r) = required(&fs, &["R"])?;
    let rot = rotation(&rname, &matrix3(&rname, &numbers(&rname, &r)?)?)?;
    let (tname, t) = required(&fs, &["T"])?;
    let t = numbers(&tname, &t)?;
    if t.len() != 3 {
        return Err(bad(
            &tname,
            format!("{} values, a translation has 3", t.len()),
        ));
    }
    finite(&tname, &t)?;
    let mut t = Vector3::new(t[0], t[1], t[2]);
    let scale = match units {
        Units::Metres => 1.0,
        Units::Millimetres => 1e-3,
        Units::Auto if t.norm() > 1.0 => 1e-3,
        Units::Auto => 1.0,
    };
    t *= scale;
    if t.norm() <= 0.0 {
        return Err(bad(&tname, "zero baseline"));
    }
    Ok(StereoCalibration {
        left,
        right,
        left_in_right: Isometry3::from_parts(Translation3::from(t), rot),
        registrations: vec![],
    })
}

/// One ROS `camera_info` file: the camera, `R` and `P`.
fn ros_camera(
    text: &str,
    side: &str,
) -> Result<(CameraModel, Matrix3<f64>, Vector3<f64>), CalibrationFileError> {
    let fs = open_text(text)?;
    let f = |n: &str| format!("{side}.{n}");
    let w =
        int_field(&fs, &["image_width"])?.ok_or_else(|| CalibrationFileError::MissingField {
            field: f("image_width"),
        })?;
    let h =
        int_field(&fs, &["image_height"])?.ok_or_else(|| CalibrationFileError::MissingField {
            field: f("image_height"),
        })?;
    let get = |n: &str| -> Result<Vec<f64>, CalibrationFileError> {
        let (_, nd) =
            required(&fs, &[n]).map_err(|_| CalibrationFileError::MissingField { field: f(n) })?;
        numbers(&f(n), &nd)
    };
    let k = matrix3(&f("camera_matrix"), &get("camera_matrix")?)?;
    if let Some((_, m)) = node(&fs, &["distortion_model"])? {
        let model = m
            .to_string()
            .map_err(|e| bad(&f("distortion_model"), e.message))?;
        if !matches!(model.as_str(), "plumb_bob" | "rational_polynomial") {
            return Err(bad(
                &f("distortion_model"),
                format!("`{model}` is not supported (plumb_bob)"),
            ));
        }
    }
    let d = distortion(
        &f("distortion_coefficients"),
        &get("distortion_coefficients")?,
    )?;
    let r = matrix3(&f("rectification_matrix"), &get("rectification_matrix")?)?;
    rotation(&f("rectification_matrix"), &r)?;
    let p = get("projection_matrix")?;
    if p.len() != 12 {
        return Err(bad(
            &f("projection_matrix"),
            format!("{} values, a 3×4 matrix has 12", p.len()),
        ));
    }
    finite(&f("projection_matrix"), &p)?;
    if !(p[0] > 0.0 && p[5] > 0.0) {
        return Err(bad(&f("projection_matrix"), "focal lengths must be > 0"));
    }
    let t = Vector3::new(p[3] / p[0], p[7] / p[5], p[11]);
    let cam = CameraModel {
        intrinsics: intrinsics(&f("camera_matrix"), &k, (w, h))?,
        distortion: d,
    };
    Ok((cam, r, t))
}

/// Reads a ROS `camera_info` pair (the texts of `left.yaml` and `right.yaml`).
///
/// # Errors
/// [`CalibrationFileError`] naming the field (prefixed `left.` or `right.`).
pub fn ros_pair_from_str(
    left: &str,
    right: &str,
) -> Result<StereoCalibration, CalibrationFileError> {
    let (lc, rl, tl) = ros_camera(left, "left")?;
    let (rc, rr, tr) = ros_camera(right, "right")?;
    let rot = rr.transpose() * rl;
    let t = rr.transpose() * (tr - tl);
    if t.norm() <= 0.0 {
        return Err(bad("right.projection_matrix", "zero baseline (P[0,3] = 0)"));
    }
    Ok(StereoCalibration {
        left: lc,
        right: rc,
        left_in_right: Isometry3::from_parts(
            Translation3::from(t),
            rotation("rectification_matrix", &rot)?,
        ),
        registrations: vec![],
    })
}

fn read(path: &Path) -> Result<String, CalibrationFileError> {
    std::fs::read_to_string(path).map_err(|e| CalibrationFileError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Reads a stereoCalibrate file (YAML or XML) from `path`.
///
/// # Errors
/// [`CalibrationFileError`]: unreadable file, or the field that is missing or bad.
pub fn load_opencv_stereo(
    path: &Path,
    units: Units,
    image_size: Option<(u32, u32)>,
) -> Result<StereoCalibration, CalibrationFileError> {
    opencv_stereo_from_str(&read(path)?, units, image_size)
}

/// Reads a ROS `camera_info` pair from two files.
///
/// # Errors
/// [`CalibrationFileError`]: unreadable file, or the field that is missing or bad.
pub fn load_ros_pair(left: &Path, right: &Path) -> Result<StereoCalibration, CalibrationFileError> {
    ros_pair_from_str(&read(left)?, &read(right)?)
}

/// Writes `cal` as stereoCalibrate output (`K1 D1 K2 D2 R T`, `T` in metres, the image size)
/// in OpenCV's YAML (`xml = false`) or XML.
///
/// # Errors
/// [`CalibrationFileError::Parse`] if OpenCV's writer fails.
pub fn opencv_stereo_to_string(
    cal: &StereoCalibration,
    xml: bool,
) -> Result<String, CalibrationFileError> {
    use opencv::core::{
        FileStorage_FORMAT_XML, FileStorage_FORMAT_YAML, FileStorage_MEMORY, FileStorage_WRITE,
    };
    let fmt = if xml {
        FileStorage_FORMAT_XML
    } else {
        FileStorage_FORMAT_YAML
    };
    let mut fs = FileStorage::new(
        if xml { ".xml" } else { ".yml" },
        FileStorage_WRITE | FileStorage_MEMORY | fmt,
        "",
    )
    .map_err(parse_err)?;
    let mat = |rows: i32, v: &[f64]| -> Result<Mat, CalibrationFileError> {
        let m = Mat::new_rows_cols_with_data(rows, v.len() as i32 / rows, v).map_err(parse_err)?;
        m.try_clone().map_err(parse_err)
    };
    let k = |c: &CameraModel| {
        let i = &c.intrinsics;
        [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0]
    };
    let i = &cal.left.intrinsics;
    fs.write_i32("image_width", i.width as i32)
        .map_err(parse_err)?;
    fs.write_i32("image_height", i.height as i32)
        .map_err(parse_err)?;
    fs.write_mat("K1", &mat(3, &k(&cal.left))?)
        .map_err(parse_err)?;
    fs.write_mat("D1", &mat(1, &cal.left.distortion.as_opencv())?)
        .map_err(parse_err)?;
    fs.write_mat("K2", &mat(3, &k(&cal.right))?)
        .map_err(parse_err)?;
    fs.write_mat("D2", &mat(1, &cal.right.distortion.as_opencv())?)
        .map_err(parse_err)?;
    let r = cal.left_in_right.rotation.to_rotation_matrix().into_inner();
    let rv: Vec<f64> = (0..9).map(|j| r[(j / 3, j % 3)]).collect();
    fs.write_mat("R", &mat(3, &rv)?).map_err(parse_err)?;
    let t = cal.left_in_right.translation.vector;
    fs.write_mat("T", &mat(3, &[t.x, t.y, t.z])?)
        .map_err(parse_err)?;
    fs.release_and_get_string().map_err(parse_err)
}

/// Writes `cal` as a ROS `camera_info` pair (left, right). Not a rectification: `R_left = I`,
/// `R_right = Rᵀ` (of `left_in_right`), and the right `P`'s last column carries `f Rᵀ T`, which
/// [`ros_pair_from_str`] reads back as the same geometry.
pub fn ros_pair_to_strings(cal: &StereoCalibration) -> (String, String) {
    let r = cal.left_in_right.rotation.to_rotation_matrix().into_inner();
    let t = r.transpose() * cal.left_in_right.translation.vector;
    let one = |c: &CameraModel, name: &str, rect: &Matrix3<f64>, tt: &Vector3<f64>| {
        let i = &c.intrinsics;
        let d = c.distortion.as_opencv();
        let m9 = |m: &Matrix3<f64>| {
            (0..9)
                .map(|j| format!("{:e}", m[(j / 3, j % 3)]))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let p = [
            i.fx,
            0.0,
            i.cx,
            i.fx * tt.x,
            0.0,
            i.fy,
            i.cy,
            i.fy * tt.y,
            0.0,
            0.0,
            1.0,
            tt.z,
        ];
        format!(
            "image_width: {}\nimage_height: {}\ncamera_name: {name}\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{:e}, 0, {:e}, 0, {:e}, {:e}, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [{}]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [{}]\n",
            i.width,
            i.height,
            i.fx,
            i.cx,
            i.fy,
            i.cy,
            d.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", "),
            m9(rect),
            p.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", "),
        )
    };
    (
        one(&cal.left, "left", &Matrix3::identity(), &Vector3::zeros()),
        one(&cal.right, "right", &r.transpose(), &t),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &StereoCalibration, b: &StereoCalibration) {
        for (x, y) in [(&a.left, &b.left), (&a.right, &b.right)] {
            assert_eq!(x.intrinsics.width, y.intrinsics.width);
            assert_eq!(x.intrinsics.height, y.intrinsics.height);
            for (p, q) in [
                (x.intrinsics.fx, y.intrinsics.fx),
                (x.intrinsics.fy, y.intrinsics.fy),
                (x.intrinsics.cx, y.intrinsics.cx),
                (x.intrinsics.cy, y.intrinsics.cy),
            ] {
                assert!((p - q).abs() < 1e-9, "{p} vs {q}");
            }
            for (p, q) in x
                .distortion
                .as_opencv()
                .iter()
                .zip(y.distortion.as_opencv())
            {
                assert!((p - q).abs() < 1e-12, "{p} vs {q}");
            }
        }
        let d = a.left_in_right.inverse() * b.left_in_right;
        assert!(d.translation.vector.norm() < 1e-12, "{d}");
        assert!(d.rotation.angle() < 1e-12);
    }

    #[test]
    fn opencv_yaml_and_xml_round_trip() {
        for cal in [
            crate::synth::report_rig(),
            crate::lab_scene::lab_rig(3, true),
        ] {
            for xml in [false, true] {
                let text = opencv_stereo_to_string(&cal, xml).unwrap();
                assert!(text.contains("K1") && text.contains("opencv-matrix"));
                let back = opencv_stereo_from_str(&text, Units::Metres, None).unwrap();
                close(&cal, &back);
            }
        }
    }

    #[test]
    fn ros_pairs_round_trip() {
        let cal = crate::lab_scene::lab_rig(5, true);
        let (l, r) = ros_pair_to_strings(&cal);
        let back = ros_pair_from_str(&l, &r).unwrap();
        close(&cal, &back);
    }

    /// The convention checked against OpenCV itself: a left-frame point projected into the right
    /// image by `cv::projectPoints(R, T, K2, D2)` and by the loaded calibration agree.
    #[test]
    fn the_loaded_extrinsics_are_opencvs_r_and_t() {
        use opencv::core::{Point2d, Point3d, Vector};
        let cal = crate::lab_scene::lab_rig(9, true);
        // millimetres, as a board in mm gives them
        let mut text = opencv_stereo_to_string(&cal, false).unwrap();
        let t = cal.left_in_right.translation.vector * 1e3;
        let t_line = format!("data: [ {:e}, {:e}, {:e} ]", t.x, t.y, t.z);
        let start = text.rfind("data:").unwrap();
        let end = text[start..].find(']').unwrap() + start + 1;
        text.replace_range(start..end, &t_line);
        let back = opencv_stereo_from_str(&text, Units::Auto, None).unwrap();
        let p = nalgebra::Point3::new(0.012, -0.008, 0.2);
        let ours = back.right.project(&(back.left_in_right * p)).unwrap();
        let r = cal.left_in_right.rotation.to_rotation_matrix().into_inner();
        let rm = Mat::new_rows_cols_with_data(
            3,
            3,
            &(0..9).map(|j| r[(j / 3, j % 3)]).collect::<Vec<_>>(),
        )
        .unwrap()
        .try_clone()
        .unwrap();
        let mut rvec = Mat::default();
        opencv::calib3d::rodrigues(&rm, &mut rvec, &mut opencv::core::no_array()).unwrap();
        let tv = Mat::new_rows_cols_with_data(3, 1, &[t.x, t.y, t.z])
            .unwrap()
            .try_clone()
            .unwrap();
        let i = &cal.right.intrinsics;
        let k =
            Mat::new_rows_cols_with_data(3, 3, &[i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0])
                .unwrap()
                .try_clone()
                .unwrap();
        let d = Mat::new_rows_cols_with_data(1, 5, &cal.right.distortion.as_opencv())
            .unwrap()
            .try_clone()
            .unwrap();
        let obj: Vector<Point3d> = vec![Point3d::new(p.x * 1e3, p.y * 1e3, p.z * 1e3)].into();
        let mut img: Vector<Point2d> = Vector::new();
        opencv::calib3d::project_points_def(&obj, &rvec, &tv, &k, &d, &mut img).unwrap();
        let q = img.get(0).unwrap();
        assert!(
            (q.x - ours.x).abs() < 1e-6 && (q.y - ours.y).abs() < 1e-6,
            "{q:?} vs {ours}"
        );
    }

    #[test]
    fn bad_files_name_the_field() {
        let cal = crate::synth::report_rig();
        let text = opencv_stereo_to_string(&cal, false).unwrap();
        let missing = text.replace("K2:", "K9:");
        match opencv_stereo_from_str(&missing, Units::Auto, None) {
            Err(CalibrationFileError::MissingField { field }) => {
                assert!(field.contains("K2"), "{field}")
            }
            other => panic!("{other:?}"),
        }
        let no_size = text
            .replace("image_width", "w_")
            .replace("image_height", "h_");
        match opencv_stereo_from_str(&no_size, Units::Auto, None) {
            Err(CalibrationFileError::MissingField { field }) => {
                assert!(field.contains("image size"))
            }
            other => panic!("{other:?}"),
        }
        assert!(opencv_stereo_from_str(&no_size, Units::Auto, Some((1280, 960))).is_ok());
        let (l, r) = ros_pair_to_strings(&cal);
        let bad_model = r.replace("plumb_bob", "equidistant");
        match ros_pair_from_str(&l, &bad_model) {
            Err(CalibrationFileError::BadField { field, .. }) => {
                assert_eq!(field, "right.distortion_model")
            }
            other => panic!("{other:?}"),
        }
        let no_p = l.replace("projection_matrix", "projection_matrix_x");
        match ros_pair_from_str(&no_p, &r) {
            Err(CalibrationFileError::MissingField { field }) => {
                assert_eq!(field, "left.projection_matrix")
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            opencv_stereo_from_str("K1: [1, 2", Units::Auto, None),
            Err(CalibrationFileError::Parse { .. })
        ));
    }
}
