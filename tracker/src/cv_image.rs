//! Conversions between OpenCV's BGR `Mat`s and the HAL's RGB8 [`Image`], and reading an image
//! file into both: what the cameras and the `needle-track` CLI share.

use mts_hal::Image;
use opencv::core::{Mat, Scalar, CV_8UC3};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::path::Path;
use thiserror::Error;

/// Why an image could not be read or converted.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ImageError {
    /// The file is missing, unreadable or not an image OpenCV can decode.
    #[error("{path}: not an image OpenCV can read")]
    Unreadable {
        /// The file.
        path: String,
    },
    /// The path is not valid UTF-8 (OpenCV takes `&str` paths).
    #[error("{path}: the path is not valid UTF-8")]
    NonUtf8Path {
        /// The path, lossily converted.
        path: String,
    },
    /// A `Mat` that is not 8-bit with 1, 3 or 4 channels, or is empty.
    #[error(
        "unsupported frame: {rows} x {cols}, OpenCV type {typ} (8-bit grey, BGR or BGRA wanted)"
    )]
    UnsupportedMat {
        /// Rows.
        rows: i32,
        /// Columns.
        cols: i32,
        /// `Mat::typ()`.
        typ: i32,
    },
    /// An OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(String),
}

impl From<opencv::Error> for ImageError {
    fn from(e: opencv::Error) -> Self {
        ImageError::OpenCv(e.message)
    }
}

/// A BGR (or grey, or BGRA) 8-bit `Mat` as an RGB8 [`Image`], written into `out` (its buffer
/// reused).
///
/// # Errors
/// [`ImageError::UnsupportedMat`] for an empty or non-8-bit `Mat`; [`ImageError::OpenCv`].
pub fn bgr_into_image(m: &Mat, out: &mut Image) -> Result<(), ImageError> {
    let unsupported = || ImageError::UnsupportedMat {
        rows: m.rows(),
        cols: m.cols(),
        typ: m.typ(),
    };
    if m.empty() || m.depth() != opencv::core::CV_8U {
        return Err(unsupported());
    }
    let mut rgb = Mat::default();
    let code = match m.channels() {
        1 => imgproc::COLOR_GRAY2RGB,
        3 => imgproc::COLOR_BGR2RGB,
        4 => imgproc::COLOR_BGRA2RGB,
        _ => return Err(unsupported()),
    };
    imgproc::cvt_color_def(m, &mut rgb, code)?;
    let rgb = if rgb.is_continuous() {
        rgb
    } else {
        rgb.try_clone()?
    };
    out.width = rgb.cols() as u32;
    out.height = rgb.rows() as u32;
    out.data.clear();
    out.data.extend_from_slice(rgb.data_bytes()?);
    Ok(())
}

/// A BGR (or grey, or BGRA) 8-bit `Mat` as a new RGB8 [`Image`].
///
/// # Errors
/// As [`bgr_into_image`].
pub fn image_from_bgr(m: &Mat) -> Result<Image, ImageError> {
    let mut out = Image::default();
    bgr_into_image(m, &mut out)?;
    Ok(out)
}

/// An RGB8 [`Image`] as a BGR `Mat` (for drawing and `imwrite`).
///
/// # Errors
/// [`ImageError::UnsupportedMat`] for an image that is not well formed; [`ImageError::OpenCv`].
pub fn bgr_from_image(img: &Image) -> Result<Mat, ImageError> {
    if !img.is_well_formed() {
        return Err(ImageError::UnsupportedMat {
            rows: img.height as i32,
            cols: img.width as i32,
            typ: CV_8UC3,
        });
    }
    let mut m = Mat::new_rows_cols_with_default(
        img.height as i32,
        img.width as i32,
        CV_8UC3,
        Scalar::all(0.0),
    )?;
    for (d, s) in m
        .data_bytes_mut()?
        .chunks_exact_mut(3)
        .zip(img.data.chunks_exact(3))
    {
        d[0] = s[2];
        d[1] = s[1];
        d[2] = s[0];
    }
    Ok(m)
}

/// Reads an image file (PNG, JPEG, anything `imread` decodes) as an RGB8 [`Image`].
///
/// # Errors
/// [`ImageError::Unreadable`], [`ImageError::NonUtf8Path`].
pub fn read_image(path: &Path) -> Result<Image, ImageError> {
    let p = path.to_str().ok_or_else(|| ImageError::NonUtf8Path {
        path: path.to_string_lossy().into_owned(),
    })?;
    let bgr = imgcodecs::imread(p, imgcodecs::IMREAD_COLOR)
        .map_err(|_| ImageError::Unreadable { path: p.to_owned() })?;
    if bgr.empty() {
        return Err(ImageError::Unreadable { path: p.to_owned() });
    }
    image_from_bgr(&bgr)
}

/// Writes an RGB8 [`Image`] to a file whose extension says the format (`.png`, `.jpg`).
///
/// # Errors
/// [`ImageError::NonUtf8Path`], [`ImageError::OpenCv`] (including an unknown extension).
pub fn write_image(path: &Path, img: &Image) -> Result<(), ImageError> {
    let p = path.to_str().ok_or_else(|| ImageError::NonUtf8Path {
        path: path.to_string_lossy().into_owned(),
    })?;
    let m = bgr_from_image(img)?;
    if !imgcodecs::imwrite(p, &m, &opencv::core::Vector::new())? {
        return Err(ImageError::OpenCv(format!("{p}: imwrite wrote nothing")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_survives_a_round_trip_through_bgr() {
        let mut img = Image::new(5, 3);
        for (i, b) in img.data.iter_mut().enumerate() {
            *b = (i * 7 % 251) as u8;
        }
        let m = bgr_from_image(&img).unwrap();
        // OpenCV holds blue first
        assert_eq!(m.data_bytes().unwrap()[0], img.data[2]);
        assert_eq!(image_from_bgr(&m).unwrap(), img);
    }

    #[test]
    fn an_empty_mat_and_a_missing_file_are_typed_errors() {
        assert!(matches!(
            image_from_bgr(&Mat::default()),
            Err(ImageError::UnsupportedMat { .. })
        ));
        assert!(matches!(
            read_image(Path::new("/nonexistent/x.png")),
            Err(ImageError::Unreadable { .. })
        ));
    }
}
