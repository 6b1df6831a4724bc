//! [`SimStereoCamera`]: a renderer and a shared scene behind `mts_hal::StereoCamera`.

use super::colour::mix64;
use super::renderer::Renderer;
use super::rig::StereoRig;
use super::scene::Scene;
use super::RenderError;
use mts_hal::{Clock, ErrorType, StereoCalibration, StereoCamera, StereoFrame};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A scene shared between the simulated world (which writes it) and the camera (which renders
/// it on every capture).
pub type SharedScene = Arc<Mutex<Scene>>;

/// A simulated stereo camera: each [`StereoCamera::capture_into`] renders the current shared
/// scene with a per-frame seed derived from the camera's seed and the frame number.
///
/// Time stamps come from the clock if one is given (the world's virtual clock), else they are
/// `frame_number × period` (33 fps by default).
pub struct SimStereoCamera {
    renderer: Renderer,
    scene: SharedScene,
    seed: u64,
    frames: u64,
    clock: Option<Arc<dyn Clock>>,
    period: Duration,
    reported: StereoCalibration,
}

impl std::fmt::Debug for SimStereoCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimStereoCamera")
            .field("seed", &self.seed)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl SimStereoCamera {
    /// A camera over `rig` rendering `scene`, with noise seeded by `seed`. It reports the rig's
    /// true calibration unless [`Self::with_reported_calibration`] says otherwise.
    ///
    /// # Errors
    /// [`RenderError`] if the rig is invalid.
    pub fn new(rig: StereoRig, scene: SharedScene, seed: u64) -> Result<Self, RenderError> {
        let reported = rig.calibration.clone();
        Ok(Self {
            renderer: Renderer::new(rig)?,
            scene,
            seed,
            frames: 0,
            clock: None,
            period: Duration::from_secs_f64(1.0 / 33.0),
            reported,
        })
    }

    /// Time stamps frames with `clock.now()`.
    pub fn with_clock(mut self, clock: Arc<dyn Clock>) -> Self {
        self.clock = Some(clock);
        self
    }

    /// Reports `calibration` to users (e.g. a perturbed one, to model calibration error) while
    /// still rendering with the rig's true calibration.
    pub fn with_reported_calibration(mut self, calibration: StereoCalibration) -> Self {
        self.reported = calibration;
        self
    }

    /// The shared scene.
    pub fn scene(&self) -> &SharedScene {
        &self.scene
    }

    /// The renderer (for ground-truth queries such as [`Renderer::needle_visibility`]).
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// Frames captured so far.
    pub fn frames_captured(&self) -> u64 {
        self.frames
    }
}

impl ErrorType for SimStereoCamera {
    type Error = RenderError;
}

impl StereoCamera for SimStereoCamera {
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), RenderError> {
        let seed = mix64(self.seed ^ mix64(self.frames));
        {
            let scene = self.scene.lock().map_err(|_| RenderError::ScenePoisoned)?;
            self.renderer.render_into(&scene, seed, frame)?;
        }
        frame.timestamp = match &self.clock {
            Some(c) => c.now(),
            None => self.period * (self.frames as u32),
        };
        self.frames += 1;
        Ok(())
    }

    fn calibration(&self) -> &StereoCalibration {
        &self.reported
    }
}
