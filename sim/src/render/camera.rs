//! [`SimStereoCamera`]: a renderer and a scene behind `mts_hal::StereoCamera`, live or as a lab
//! camera delivers it: exposed at a fixed frame rate and handed over a latency later.

use super::colour::mix64;
use super::renderer::Renderer;
use super::rig::StereoRig;
use super::scene::Scene;
use super::RenderError;
use mts_hal::{Clock, ErrorType, StereoCalibration, StereoCamera, StereoFrame};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A scene shared between the simulated world (which writes it) and the camera (which renders
/// it on every capture).
pub type SharedScene = Arc<Mutex<Scene>>;

/// A [`SceneFeed`] shared between the world (which offers it the scene every step) and the
/// camera (which renders the newest delivered exposure on capture).
pub type SharedFeed = Arc<Mutex<SceneFeed>>;

/// The scenes a free-running camera exposed, waiting out the transport latency.
///
/// The world offers its scene every step ([`Self::offer`]); at each exposure instant (every
/// `1 / frame_rate`) the feed keeps a copy stamped with the world time it shows. A capture at
/// time `t` gets the newest exposure stamped at or before `t − latency`: a frame is between
/// `latency` and `latency + 1 / frame_rate` old when the stack sees it, and its time stamp says
/// when it was exposed (as a lab camera's hardware time stamp does).
#[derive(Debug, Clone)]
pub struct SceneFeed {
    period: Duration,
    latency: Duration,
    next: Option<Duration>,
    exposed: VecDeque<(Duration, Scene)>,
}

impl SceneFeed {
    /// A feed exposing at `frame_rate` Hz and delivering `latency` s after the exposure.
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] for a frame rate that is not finite and positive, or a
    /// latency that is negative or not finite.
    pub fn new(frame_rate: f64, latency: f64) -> Result<Self, RenderError> {
        super::check_positive("feed.frame_rate", frame_rate)?;
        if !(latency.is_finite() && latency >= 0.0) {
            return Err(RenderError::InvalidInput {
                what: "feed.latency",
                reason: "must be finite and >= 0",
            });
        }
        Ok(Self {
            period: Duration::from_secs_f64(1.0 / frame_rate),
            latency: Duration::from_secs_f64(latency),
            next: None,
            exposed: VecDeque::new(),
        })
    }

    /// The lab's default: 30 frames per second, delivered one frame (1/30 s) late.
    pub fn lab_default() -> Self {
        Self {
            period: Duration::from_secs_f64(1.0 / 30.0),
            latency: Duration::from_secs_f64(1.0 / 30.0),
            next: None,
            exposed: VecDeque::new(),
        }
    }

    /// Time between exposures.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Time from an exposure to its delivery.
    pub fn latency(&self) -> Duration {
        self.latency
    }

    /// Offers the scene as it is at world time `now`: kept (stamped `now`) if an exposure instant
    /// has come since the last one kept. Exposures no capture can be handed any more (a newer
    /// one is already delivered) are dropped.
    pub fn offer(&mut self, now: Duration, scene: &Scene) {
        if self.next.is_none_or(|n| now >= n) {
            self.exposed.push_back((now, scene.clone()));
            // the next exposure instant after `now` on the camera's grid
            let k = (now.as_secs_f64() / self.period.as_secs_f64()).floor() + 1.0;
            self.next = Some(self.period.mul_f64(k));
        }
        while self.exposed.len() >= 2
            && self
                .exposed
                .get(1)
                .is_some_and(|(t, _)| *t + self.latency <= now)
        {
            self.exposed.pop_front();
        }
    }

    /// The exposure a capture at `now` receives: the newest stamped at or before
    /// `now − latency`, or, before any is due, the first one (the stream's first frame).
    pub fn delivered(&self, now: Duration) -> Option<&(Duration, Scene)> {
        self.exposed
            .iter()
            .rev()
            .find(|(t, _)| *t + self.latency <= now)
            .or_else(|| self.exposed.front())
    }
}

/// Where a [`SimStereoCamera`] takes its scene from.
enum Source {
    /// The scene as it is now, time stamps from an optional clock.
    Live {
        scene: SharedScene,
        clock: Option<Arc<dyn Clock>>,
    },
    /// The newest exposure a lab camera would have delivered by the clock's now.
    Delayed {
        feed: SharedFeed,
        clock: Arc<dyn Clock>,
    },
}

/// A simulated stereo camera: each [`StereoCamera::capture_into`] renders a scene with a
/// per-frame seed derived from the camera's seed and the frame number.
///
/// Live ([`Self::new`]): the current shared scene, time stamped by the clock if one is given
/// ([`Self::with_clock`]), else `frame_number × period` (33 fps). Delayed ([`Self::delayed`]):
/// the newest exposure of a [`SceneFeed`] delivered by now, time stamped when it was exposed.
///
/// The calibration the camera reports is whatever it is given: the renderer draws with the
/// rig's, which no user of the `StereoCamera` trait sees.
pub struct SimStereoCamera {
    renderer: Renderer,
    source: Source,
    seed: u64,
    frames: u64,
    period: Duration,
    reported: StereoCalibration,
    tap: Option<FrameTap>,
}

/// Where a camera leaves a copy of each frame it captures ([`SimStereoCamera::with_tap`]):
/// the newest, until taken.
pub type FrameTap = Arc<Mutex<Option<StereoFrame>>>;

impl std::fmt::Debug for SimStereoCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimStereoCamera")
            .field("seed", &self.seed)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl SimStereoCamera {
    /// A live camera over `rig` rendering `scene`, with noise seeded by `seed`, reporting
    /// `reported` as its calibration.
    ///
    /// # Errors
    /// [`RenderError`] if the rig is invalid.
    pub fn new(
        rig: StereoRig,
        scene: SharedScene,
        seed: u64,
        reported: StereoCalibration,
    ) -> Result<Self, RenderError> {
        Ok(Self {
            renderer: Renderer::new(rig)?,
            source: Source::Live { scene, clock: None },
            seed,
            frames: 0,
            period: Duration::from_secs_f64(1.0 / 33.0),
            reported,
            tap: None,
        })
    }

    /// A lab camera over `rig`: renders the exposures of `feed` as they are delivered by
    /// `clock`, noise seeded by `seed`, reporting `reported` as its calibration.
    ///
    /// # Errors
    /// [`RenderError`] if the rig is invalid.
    pub fn delayed(
        rig: StereoRig,
        feed: SharedFeed,
        clock: Arc<dyn Clock>,
        seed: u64,
        reported: StereoCalibration,
    ) -> Result<Self, RenderError> {
        Ok(Self {
            renderer: Renderer::new(rig)?,
            source: Source::Delayed { feed, clock },
            seed,
            frames: 0,
            period: Duration::from_secs_f64(1.0 / 30.0),
            reported,
            tap: None,
        })
    }

    /// Time stamps a live camera's frames with `clock.now()` (no effect on a delayed camera,
    /// whose stamps are its exposures').
    pub fn with_clock(mut self, clock: Arc<dyn Clock>) -> Self {
        if let Source::Live { clock: c, .. } = &mut self.source {
            *c = Some(clock);
        }
        self
    }

    /// Reports `calibration` from now on (e.g. once the lab has registered the cameras to the
    /// robots); the renderer keeps the rig's.
    pub fn with_reported_calibration(mut self, calibration: StereoCalibration) -> Self {
        self.reported = calibration;
        self
    }

    /// Leaves a copy of every frame captured from now on in `tap` (a recording of the run:
    /// `mts-sim run --record`); the frames themselves are unchanged.
    pub fn with_tap(mut self, tap: FrameTap) -> Self {
        self.tap = Some(tap);
        self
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
        frame.timestamp = match &self.source {
            Source::Live { scene, clock } => {
                let scene = scene.lock().map_err(|_| RenderError::ScenePoisoned)?;
                self.renderer.render_into(&scene, seed, frame)?;
                match clock {
                    Some(c) => c.now(),
                    None => self.period * (self.frames as u32),
                }
            }
            Source::Delayed { feed, clock } => {
                let feed = feed.lock().map_err(|_| RenderError::ScenePoisoned)?;
                let Some((stamp, scene)) = feed.delivered(clock.now()) else {
                    return Err(RenderError::NoExposure);
                };
                self.renderer.render_into(scene, seed, frame)?;
                *stamp
            }
        };
        self.frames += 1;
        if let Some(t) = &self.tap {
            *t.lock().unwrap_or_else(|e| e.into_inner()) = Some(frame.clone());
        }
        Ok(())
    }

    fn calibration(&self) -> &StereoCalibration {
        &self.reported
    }
}
