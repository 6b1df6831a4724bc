//! `paths.svg` of a run: the first trial's wound and tip paths drawn on its phantom, in a top
//! view and a side view, in the phantom's surface frame `P` (so a tilted or moved phantom, and
//! a curved wound, are drawn as the tissue sees them).
//!
//! - **Top view**: `P`'s `x` to the right, `y` up; the phantom's outline, the wound's centre line
//!   and cleft, and every throw's planned tip path (blue), the path the state machine believes it
//!   drove (orange) and the channel the needle truly cut (the world's record, dark red) with its
//!   entry (circle) and exit (square).
//! - **Side view**: looking along `P`'s `x`: `y` to the right, depth up (the skin surface is the
//!   top line, the cleft the gap below it), the same paths.

use super::trial::{RunOptions, TrialResult};
use crate::world::tissue::TissueModel;
use nalgebra::{Isometry3, Point3};
use std::fmt::Write as _;

const PLANNED: &str = "#1f77b4";
const BELIEVED: &str = "#ff7f0e";
const TRUE: &str = "#8b0000";

/// One panel: a box of the plane mapped to pixels.
struct Panel {
    /// Pixel origin of the panel.
    at: (f64, f64),
    /// Panel size, px.
    size: f64,
    lo: [f64; 2],
    scale: f64,
}

impl Panel {
    fn fit(at: (f64, f64), size: f64, pts: &[[f64; 2]], margin: f64) -> Self {
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in pts {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if pts.is_empty() {
            (lo, hi) = ([-0.01; 2], [0.01; 2]);
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3) + 2.0 * margin;
        // centre the content in the square
        let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        Self {
            at,
            size,
            lo: [c[0] - 0.5 * span, c[1] - 0.5 * span],
            scale: size / span,
        }
    }

    fn px(&self, p: [f64; 2]) -> (f64, f64) {
        (
            self.at.0 + (p[0] - self.lo[0]) * self.scale,
            self.at.1 + self.size - (p[1] - self.lo[1]) * self.scale,
        )
    }

    fn polyline(&self, svg: &mut String, pts: &[[f64; 2]], colour: &str, width: f64, dash: bool) {
        if pts.len() < 2 {
            return;
        }
        let d: Vec<String> = pts
            .iter()
            .map(|p| {
                let (x, y) = self.px(*p);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = writeln!(
            svg,
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"{width}\"{} points=\"{}\"/>",
            if dash { " stroke-dasharray=\"4 3\"" } else { "" },
            d.join(" ")
        );
    }

    fn mark(&self, svg: &mut String, p: [f64; 2], colour: &str, square: bool) {
        let (x, y) = self.px(p);
        if square {
            let _ = writeln!(
                svg,
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"7\" height=\"7\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>",
                x - 3.5,
                y - 3.5
            );
        } else {
            let _ = writeln!(
                svg,
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>"
            );
        }
    }
}

/// The paths of one throw in `P`: planned, believed, true channel, entry and exit.
struct ThrowPaths {
    planned: Vec<Point3<f64>>,
    believed: Vec<Point3<f64>>,
    channel: Vec<Point3<f64>>,
    entry: Option<Point3<f64>>,
    exit: Option<Point3<f64>>,
}

/// The SVG of the first trial of `results` (an empty drawing if there is none).
pub fn svg(opts: &RunOptions, results: &[TrialResult]) -> String {
    let Some(r) = results.first() else {
        return "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"/>\n".into();
    };
    let scenario = opts.scenario_of(r.trial);
    let tissue = scenario.tissue_translated(r.translation);
    let line: Vec<Point3<f64>> = match TissueModel::new(tissue.clone()) {
        Ok(m) => m.centre_line_on_surface().collect(),
        Err(_) => Vec::new(),
    };
    let world_to_p: Isometry3<f64> = tissue.surface_in_world.inverse();
    let camera_to_p = world_to_p * r.camera_in_world;
    let from_task = |v: &[[f64; 3]]| -> Vec<Point3<f64>> {
        v.iter().map(|p| camera_to_p * Point3::from(*p)).collect()
    };
    let throws: Vec<ThrowPaths> = (0..r.task.throws.len().max(r.world_throws.len()))
        .map(|k| {
            let t = r.task.throws.get(k);
            let w = r.world_throws.get(k);
            ThrowPaths {
                planned: t
                    .map(|t| from_task(&t.planned_tip_path))
                    .unwrap_or_default(),
                believed: t
                    .map(|t| from_task(&t.executed_tip_path))
                    .unwrap_or_default(),
                channel: w
                    .map(|w| w.channel.iter().map(|p| world_to_p * p).collect())
                    .unwrap_or_default(),
                entry: w.and_then(|w| w.entry).map(|e| world_to_p * e.point),
                exit: w.and_then(|w| w.exit).map(|e| world_to_p * e.point),
            }
        })
        .collect();
    let top = |p: &Point3<f64>| [p.x, p.y];
    let side = |p: &Point3<f64>| [p.y, p.z];
    // fit each view to the wound and the paths in tissue (the approach above it is clipped)
    let mut top_pts: Vec<[f64; 2]> = line.iter().map(top).collect();
    let mut side_pts: Vec<[f64; 2]> = vec![[0.0, 0.0], [0.0, -tissue.wound.depth]];
    for t in &throws {
        for p in t.planned.iter().chain(&t.channel) {
            top_pts.push(top(p));
            side_pts.push(side(p));
        }
    }
    let (size, pad) = (460.0, 40.0);
    let tp = Panel::fit((pad, 60.0), size, &top_pts, 4e-3);
    let sp = Panel::fit((2.0 * pad + size, 60.0), size, &side_pts, 4e-3);
    let (w, h) = (3.0 * pad + 2.0 * size, 60.0 + size + 70.0);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{pad}\" y=\"20\" font-size=\"14\">trial {} ({}): {}/{} throws; tip paths on the phantom (its surface frame, tilt {:.1} deg)</text>\n\
         <text x=\"{pad}\" y=\"40\" font-size=\"12\"><tspan fill=\"{PLANNED}\">planned</tspan>, <tspan fill=\"{BELIEVED}\">believed driven (kinematics + grasp belief)</tspan>, <tspan fill=\"{TRUE}\">true channel (world), entry o, exit square</tspan>; scale bars 5 mm</text>\n",
        r.trial + 1,
        r.scenario,
        r.throws_completed,
        r.throws_attempted,
        scenario.phantom.tilt.to_degrees(),
    );
    for (panel, title) in [
        (&tp, "top view (x right, y up)"),
        (&sp, "side view along x (y right, depth up)"),
    ] {
        let _ = writeln!(
            svg,
            "<rect x=\"{}\" y=\"{}\" width=\"{size}\" height=\"{size}\" fill=\"#fafafa\" stroke=\"#999\"/>\n<text x=\"{}\" y=\"{}\" font-size=\"12\">{title}</text>",
            panel.at.0,
            panel.at.1,
            panel.at.0,
            panel.at.1 + size + 18.0
        );
        let bar = 5e-3 * panel.scale;
        let (bx, by) = (panel.at.0 + size - bar - 10.0, panel.at.1 + size - 10.0);
        let _ = writeln!(
            svg,
            "<line x1=\"{bx:.1}\" y1=\"{by:.1}\" x2=\"{:.1}\" y2=\"{by:.1}\" stroke=\"black\" stroke-width=\"2\"/>",
            bx + bar
        );
    }
    // the phantom: top outline, and the slab and cleft seen from the side
    let (hx, hy) = (0.5 * tissue.size_x, 0.5 * tissue.size_y);
    let outline = [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]];
    tp.polyline(&mut svg, &outline, "#c08070", 1.5, false);
    let thick = tissue.skin_thickness + tissue.foam_thickness;
    let slab = [
        [-hy, 0.0],
        [hy, 0.0],
        [hy, -thick],
        [-hy, -thick],
        [-hy, 0.0],
    ];
    sp.polyline(&mut svg, &slab, "#c08070", 1.5, false);
    let skin = [[-hy, -tissue.skin_thickness], [hy, -tissue.skin_thickness]];
    sp.polyline(&mut svg, &skin, "#e0b0a0", 1.0, true);
    let g = 0.5 * tissue.wound.gap.max(2e-4);
    let d = tissue.wound.depth;
    sp.polyline(
        &mut svg,
        &[[-g, 0.0], [-g, -d], [g, -d], [g, 0.0]],
        "#802020",
        1.0,
        false,
    );
    let centre: Vec<[f64; 2]> = line.iter().map(top).collect();
    tp.polyline(
        &mut svg,
        &centre,
        "#802020",
        (2.0 * g * tp.scale).max(1.5),
        false,
    );
    for t in &throws {
        for (panel, f) in [
            (&tp, &top as &dyn Fn(&Point3<f64>) -> [f64; 2]),
            (&sp, &side),
        ] {
            let pl = |v: &[Point3<f64>]| v.iter().map(f).collect::<Vec<_>>();
            panel.polyline(&mut svg, &pl(&t.planned), PLANNED, 1.5, false);
            panel.polyline(&mut svg, &pl(&t.believed), BELIEVED, 1.2, true);
            panel.polyline(&mut svg, &pl(&t.channel), TRUE, 1.5, false);
            if let Some(e) = &t.entry {
                panel.mark(&mut svg, f(e), TRUE, false);
            }
            if let Some(x) = &t.exit {
                panel.mark(&mut svg, f(x), TRUE, true);
            }
        }
    }
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_keep_the_aspect_and_put_up_up() {
        let p = Panel::fit((0.0, 0.0), 100.0, &[[0.0, 0.0], [0.02, 0.01]], 0.0);
        let (x0, y0) = p.px([0.0, 0.0]);
        let (x1, y1) = p.px([0.02, 0.01]);
        assert!((x1 - x0 - 100.0).abs() < 1e-9, "{x0} {x1}");
        assert!((y0 - y1 - 50.0).abs() < 1e-9, "{y0} {y1}");
    }
}
