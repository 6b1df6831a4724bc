//! Ground truth for occlusion experiments: which parts of the needle each camera sees, and
//! occluders that hide a chosen fraction of the arc.

use super::renderer::Renderer;
use super::rig::{Side, StereoRig};
use super::scene::{NeedleInstance, Scene, ToolShape};
use super::RenderError;
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Visibility of one point of the needle's centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcVisibility {
    /// Arc parameter, rad (0 = suture end `N_S`, `arc_angle` = tip `N_T`).
    pub s: f64,
    /// Seen by the left camera (inside the image, nothing nearer at its pixel).
    pub left: bool,
    /// Seen by the right camera.
    pub right: bool,
}

/// Visibility of the needle's arc, sampled evenly from `N_S` to `N_T`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NeedleVisibility {
    /// The samples (empty when the scene has no needle).
    pub samples: Vec<ArcVisibility>,
}

impl NeedleVisibility {
    fn frac(&self, f: impl Fn(&ArcVisibility) -> bool) -> f64 {
        if self.samples.is_empty() {
            return 0.0;
        }
        self.samples.iter().filter(|a| f(a)).count() as f64 / self.samples.len() as f64
    }

    /// Fraction of the arc visible in the camera of `side` (0 with no needle).
    pub fn visible_fraction(&self, side: Side) -> f64 {
        match side {
            Side::Left => self.frac(|a| a.left),
            Side::Right => self.frac(|a| a.right),
        }
    }

    /// Fraction of the arc hidden (occluded or outside the image) in the camera of `side`.
    pub fn occluded_fraction(&self, side: Side) -> f64 {
        if self.samples.is_empty() {
            return 0.0;
        }
        1.0 - self.visible_fraction(side)
    }

    /// Fraction of the arc visible in both cameras.
    pub fn visible_in_both_fraction(&self) -> f64 {
        self.frac(|a| a.left && a.right)
    }

    /// Mean of the two cameras' hidden fractions.
    pub fn mean_occluded_fraction(&self) -> f64 {
        0.5 * (self.occluded_fraction(Side::Left) + self.occluded_fraction(Side::Right))
    }

    /// Whether the tip (`N_T`, the last sample) is visible in `side`.
    pub fn tip_visible(&self, side: Side) -> bool {
        self.samples
            .last()
            .is_some_and(|a| if side == Side::Left { a.left } else { a.right })
    }
}

/// Where on the arc an occluder from [`Renderer::fit_arc_occluder`] sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OcclusionAnchor {
    /// Hides the arc from the tip `N_T` backwards (as a needle entering tissue).
    Tip,
    /// Hides the arc around its middle (as a tool crossing in front).
    Middle,
    /// Hides the arc from the suture end `N_S` forwards (as the holding jaw).
    SutureEnd,
}

impl OcclusionAnchor {
    fn range(self, arc: f64, f: f64) -> (f64, f64) {
        let l = arc * f.clamp(0.0, 1.0);
        match self {
            OcclusionAnchor::Tip => (arc - l, arc),
            OcclusionAnchor::SutureEnd => (0.0, l),
            OcclusionAnchor::Middle => (0.5 * (arc - l), 0.5 * (arc + l)),
        }
    }
}

/// A thin box just in front of the needle's arc `[s0, s1]` as seen from the middle of the rig,
/// covering that part of the wire (plus 0.3 mm) and nothing else of the needle. Because the two
/// cameras see it with parallax, the hidden part differs slightly between them: measure it with
/// [`Renderer::needle_visibility`] or use [`Renderer::fit_arc_occluder`].
pub fn arc_occluder(rig: &StereoRig, needle: &NeedleInstance, s0: f64, s1: f64) -> ToolShape {
    let n = 48;
    let arc = needle.needle.arc_angle;
    let (s0, s1) = (s0.clamp(0.0, arc), s1.clamp(0.0, arc));
    let mut pts: Vec<Point3<f64>> = (0..=n)
        .map(|i| needle.point_in_world(s0 + (s1 - s0) * i as f64 / n as f64))
        .collect();
    // past a free end of the needle, reach 3 mm further along the circle (no wire there), so
    // parallax between the cameras cannot uncover the end
    let reach = 3e-3 / needle.needle.radius;
    let circle = |s: f64| needle.needle_in_world * needle.needle.point_at(s);
    if s1 >= arc - 1e-9 {
        pts.push(circle(arc + reach));
    }
    if s0 <= 1e-9 {
        pts.insert(0, circle(-reach));
    }
    let n = pts.len() - 1;
    let centroid =
        Point3::from(pts.iter().map(|p| p.coords).sum::<Vector3<f64>>() / pts.len() as f64);
    let mid_cam = Point3::from(
        0.5 * (rig.camera_in_world(Side::Left).translation.vector
            + rig.camera_in_world(Side::Right).translation.vector),
    );
    let z = (mid_cam - centroid).normalize();
    let chord = pts[n] - pts[0];
    let mut x = chord - z * chord.dot(&z);
    if x.norm() < 1e-9 {
        x = z.cross(&(needle.needle_in_world.rotation * Vector3::z()));
    }
    if x.norm() < 1e-9 {
        x = z.cross(&Vector3::x());
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &pts {
        let d = p - centroid;
        for (k, a) in [x, y, z].iter().enumerate() {
            lo[k] = lo[k].min(d.dot(a));
            hi[k] = hi[k].max(d.dot(a));
        }
    }
    let margin = 0.5 * needle.needle.wire_diameter + 3e-4;
    let thickness = 1e-3;
    let front = hi[2] + margin + 1.5e-3;
    let centre_local = Vector3::new(
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        front + 0.5 * thickness,
    );
    let centre = centroid + x * centre_local.x + y * centre_local.y + z * centre_local.z;
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]));
    ToolShape::jaw(
        Isometry3::from_parts(Translation3::from(centre.coords), rot),
        Vector3::new(
            0.5 * (hi[0] - lo[0]) + margin,
            0.5 * (hi[1] - lo[1]) + margin,
            0.5 * thickness,
        ),
    )
}

impl Renderer {
    /// Which of `samples` evenly spaced points of the needle's arc (both ends included) each
    /// camera sees: inside the image and in front of the tissue, table and tools at its pixel.
    /// The needle's own wire and the thread do not count as occluders.
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] for an invalid scene or `samples < 2`.
    pub fn needle_visibility(
        &mut self,
        scene: &Scene,
        samples: usize,
    ) -> Result<NeedleVisibility, RenderError> {
        scene.validate()?;
        if samples < 2 {
            return Err(RenderError::InvalidInput {
                what: "samples",
                reason: "need at least 2",
            });
        }
        let Some(n) = &scene.needle else {
            return Ok(NeedleVisibility::default());
        };
        let mut out: Vec<ArcVisibility> = (0..samples)
            .map(|i| ArcVisibility {
                s: n.needle.arc_angle * i as f64 / (samples - 1) as f64,
                left: false,
                right: false,
            })
            .collect();
        for side in Side::BOTH {
            self.with_occluder_depth(scene, side, |view, depth| {
                let to_cam = view.world_to_cam * n.needle_in_world;
                for a in &mut out {
                    let c = to_cam * n.needle.point_at(a.s);
                    let r = n.wire_radius_at(a.s);
                    let front = c - c.coords.normalize() * r;
                    let seen = view.project(&c).is_some_and(|q| {
                        let (u, v) = (q[0].round(), q[1].round());
                        if u < 0.0 || v < 0.0 || u >= view.w as f64 || v >= view.h as f64 {
                            return false;
                        }
                        (front.z as f32) < depth.get(u as usize, v as usize)
                    });
                    match side {
                        Side::Left => a.left = seen,
                        Side::Right => a.right = seen,
                    }
                }
            });
        }
        Ok(NeedleVisibility { samples: out })
    }

    /// An occluder (a thin box in front of the needle, see [`arc_occluder`]) sized by bisection
    /// so that the mean hidden fraction of the two cameras is `fraction` (±1/`samples`), on top
    /// of whatever the scene already hides. Returns `None` for `fraction ≤ 0`, and the
    /// visibility with the occluder added.
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] for an invalid scene, no needle, or `fraction` not in
    /// `[0, 1]`.
    pub fn fit_arc_occluder(
        &mut self,
        scene: &Scene,
        fraction: f64,
        anchor: OcclusionAnchor,
    ) -> Result<(Option<ToolShape>, NeedleVisibility), RenderError> {
        const SAMPLES: usize = 181;
        if !(0.0..=1.0).contains(&fraction) {
            return Err(RenderError::InvalidInput {
                what: "fraction",
                reason: "must be in [0, 1]",
            });
        }
        let Some(needle) = scene.needle.clone() else {
            return Err(RenderError::InvalidInput {
                what: "scene.needle",
                reason: "no needle to occlude",
            });
        };
        if fraction <= 0.0 {
            return Ok((None, self.needle_visibility(scene, SAMPLES)?));
        }
        let arc = needle.needle.arc_angle;
        let rig = self.rig().clone();
        let mut trial = scene.clone();
        let (s0, s1) = anchor.range(arc, fraction);
        trial.tools.push(arc_occluder(&rig, &needle, s0, s1));
        let mut eval =
            |f: f64, r: &mut Self| -> Result<(ToolShape, NeedleVisibility), RenderError> {
                let (s0, s1) = anchor.range(arc, f);
                let occ = arc_occluder(&rig, &needle, s0, s1);
                if let Some(last) = trial.tools.last_mut() {
                    *last = occ.clone();
                }
                let vis = r.needle_visibility(&trial, SAMPLES)?;
                Ok((occ, vis))
            };
        let (mut lo, mut hi) = (0.0, 1.0);
        let mut best = eval(fraction, self)?;
        let mut best_err = (best.1.mean_occluded_fraction() - fraction).abs();
        for _ in 0..16 {
            if best_err <= 0.5 / SAMPLES as f64 {
                break;
            }
            let mid = 0.5 * (lo + hi);
            let cand = eval(mid, self)?;
            let got = cand.1.mean_occluded_fraction();
            let err = (got - fraction).abs();
            if err < best_err {
                best_err = err;
                best = cand;
            }
            if got < fraction {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok((Some(best.0), best.1))
    }
}
