//! A stereo renderer for the simulated lab, in pure Rust (no OpenCV, so the simulated world does
//! not depend on the tracker it feeds).
//!
//! The world fills a [`Scene`] each frame (the needle and its pose, the suture thread, the tissue
//! phantom, the tools as cylinders and boxes, lights, background clutter, the sensor model); a
//! [`Renderer`] built once per [`StereoRig`] turns it into a [`StereoFrame`] of two RGB8 images.
//! [`SimStereoCamera`] wraps a renderer and a shared scene as an `mts_hal::StereoCamera`, so the
//! tracker and the state machine see the simulated cameras exactly as they would see real ones:
//! a [`SceneFeed`] makes it a lab camera (30 fps, frames delivered a frame late, stamped with
//! their exposure time), and it reports only the calibration it is given, never the rig's.
//!
//! ## How an image is made
//! - **Cameras**: pinhole with OpenCV plumb-bob distortion; every 3D point is projected with
//!   [`mts_hal::CameraModel::project`], so renderer and tracker agree on projection to the bit.
//! - **Static background** (table drape, clutter blobs, tissue phantom with its wound, key-light
//!   shadows): ray cast once per pixel and cached per rig, with 4× supersampling on object edges;
//!   each frame copies it. It is rebuilt only when the backdrop, tissue or lighting change.
//! - **Tools** (shafts as cylinders, jaws as boxes): tessellated and rasterised with a z-buffer,
//!   per-pixel Blinn–Phong shading.
//! - **Needle and thread**: tubes of their real wire radius, rasterised segment by segment as
//!   screen-space capsules with exact 1-px box-filter coverage (a 0.9 mm wire is ~5 px wide at
//!   0.3 m), shaded with the normal of the tube's cross-section (Lambert + specular), z-tested
//!   against tools and tissue (a needle inside tissue is hidden).
//! - **Sensor**: per-frame gain jitter around the exposure, vignetting, read and shot noise, all
//!   from the seed passed in: the same seed gives the same bytes.
//!
//! Colours ([`Rgb`]) are sRGB in `[0, 1]`; shading happens in linear light.
//!
//! ## Ground truth for experiments
//! [`Renderer::needle_visibility`] says which arc parameters of the needle are visible (inside
//! the image and not behind a tool or tissue) in each camera; [`Renderer::fit_arc_occluder`]
//! places a box that hides a requested fraction of the arc (0 %, 30 %, 60 % occlusion
//! experiments).
//!
//! ## Example
//! ```
//! use mts_sim::render::{NeedleInstance, Renderer, Scene, StereoRig};
//! use mts_hal::SutureNeedle;
//! use nalgebra::{Isometry3, Vector3};
//!
//! let rig = StereoRig::report_default();
//! let mut scene = Scene::default();
//! // the needle 2 cm above the tissue, its plane facing the cameras
//! let pose = Isometry3::new(Vector3::new(0.0, 0.0, 0.02), Vector3::new(1.2, 0.0, 0.0));
//! scene.needle = Some(NeedleInstance::new(SutureNeedle::default(), pose));
//! let mut renderer = Renderer::new(rig)?;
//! let frame = renderer.render(&scene, 7)?;
//! assert_eq!((frame.left.width, frame.left.height), (1280, 960));
//! let vis = renderer.needle_visibility(&scene, 50)?;
//! assert!(vis.visible_fraction(mts_sim::render::Side::Left) > 0.9);
//! # Ok::<(), mts_sim::render::RenderError>(())
//! ```

mod background;
mod camera;
mod colour;
mod io;
mod post;
mod raster;
mod renderer;
mod rig;
mod scene;
mod visibility;

#[cfg(test)]
mod tests;

pub use camera::{FrameTap, SceneFeed, SharedFeed, SharedScene, SimStereoCamera};
pub use colour::rgb8_to_hsv_opencv;
pub use io::{write_png, write_stereo_png};
pub use renderer::{render, Renderer};
pub use rig::{Side, StereoRig};
pub use scene::{
    Backdrop, Clutter, DirectionalLight, Lighting, Material, NeedleInstance, Rgb, Scene,
    SensorModel, Thread, TissuePhantom, ToolShape,
};
pub use visibility::{arc_occluder, ArcVisibility, NeedleVisibility, OcclusionAnchor};

pub use mts_hal::{StereoCamera, StereoFrame};

/// What can go wrong when rendering.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A scene or rig value is unusable (NaN, negative size, empty image).
    #[error("invalid {what}: {reason}")]
    InvalidInput {
        /// The offending field.
        what: &'static str,
        /// Why it is unusable.
        reason: &'static str,
    },
    /// The two cameras of a rig have different image sizes than their buffers, or zero size.
    #[error("bad image size {width}x{height}")]
    ImageSize {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// The shared scene's lock was poisoned by a panicking writer.
    #[error("the shared scene lock is poisoned")]
    ScenePoisoned,
    /// A delayed camera was asked for a frame before the world offered its feed any scene.
    #[error("no exposure in the camera's feed yet")]
    NoExposure,
    /// Writing a file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("PNG encoding of {path}: {source}")]
    Png {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: png::EncodingError,
    },
}

impl mts_hal::Error for RenderError {
    fn kind(&self) -> mts_hal::ErrorKind {
        match self {
            RenderError::InvalidInput { .. } | RenderError::ImageSize { .. } => {
                mts_hal::ErrorKind::InvalidArgument
            }
            RenderError::ScenePoisoned => mts_hal::ErrorKind::Fault,
            RenderError::NoExposure => mts_hal::ErrorKind::NotReady,
            _ => mts_hal::ErrorKind::Other,
        }
    }
}

pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<(), RenderError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(RenderError::InvalidInput {
            what,
            reason: "not finite",
        })
    }
}

pub(crate) fn check_positive(what: &'static str, v: f64) -> Result<(), RenderError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(RenderError::InvalidInput {
            what,
            reason: "must be finite and > 0",
        })
    }
}

pub(crate) fn check_pose(
    what: &'static str,
    pose: &nalgebra::Isometry3<f64>,
) -> Result<(), RenderError> {
    let q = pose.rotation.quaternion();
    check_finite(
        what,
        &[
            pose.translation.x,
            pose.translation.y,
            pose.translation.z,
            q.i,
            q.j,
            q.k,
            q.w,
        ],
    )
}
