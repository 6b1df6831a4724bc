//! PNG output (the `png` crate).

use super::RenderError;
use mts_hal::{Image, StereoFrame};
use std::path::{Path, PathBuf};

/// Writes an RGB8 image as a PNG file.
///
/// # Errors
/// [`RenderError::ImageSize`] for a malformed image, [`RenderError::Io`] / [`RenderError::Png`]
/// when the file cannot be written.
pub fn write_png(path: impl AsRef<Path>, image: &Image) -> Result<(), RenderError> {
    let path = path.as_ref();
    if !image.is_well_formed() {
        return Err(RenderError::ImageSize {
            width: image.width,
            height: image.height,
        });
    }
    let file = std::fs::File::create(path).map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let png_err = |source| RenderError::Png {
        path: path.to_path_buf(),
        source,
    };
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), image.width, image.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(png_err)?;
    writer.write_image_data(&image.data).map_err(png_err)?;
    writer.finish().map_err(png_err)
}

/// Writes `<prefix>_left.png` and `<prefix>_right.png`; returns their paths.
///
/// # Errors
/// As [`write_png`].
pub fn write_stereo_png(
    prefix: impl AsRef<Path>,
    frame: &StereoFrame,
) -> Result<(PathBuf, PathBuf), RenderError> {
    let p = prefix.as_ref();
    let name = |side: &str| {
        let mut s = p.as_os_str().to_owned();
        s.push(format!("_{side}.png"));
        PathBuf::from(s)
    };
    let (l, r) = (name("left"), name("right"));
    write_png(&l, &frame.left)?;
    write_png(&r, &frame.right)?;
    Ok((l, r))
}
