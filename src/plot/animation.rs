//! `replay-animated.svg`: the closed loop as an SVG animation (SMIL, no scripts, no network):
//! the agents' risk of the current plan's field behind the scene (one raster frame per sampled
//! replan), ego, labelled agents and the current plan moving over the map, a clock, a legend,
//! and speed / acceleration panels with a moving cursor. Plays in any browser.

use std::fmt::Write;

use super::animation_panels::f;
use super::heat::{agents_risk, heat_rgba, OFF_ROAD};
use super::raster::{Raster, Window};
use super::{class_color, color_scale, drivable_mask};
use crate::config::Config;
use crate::field::{Grid, Layers, Scratch};
use crate::geometry::{Aabb, Vec2};
use crate::plan::Observer;
use crate::scene::Scenario;
use crate::sim::Trace;

/// Height of the legend bar above the map and of the panels below it [px].
const TOP: f64 = 64.0;
const PANEL_H: f64 = 150.0;

/// Unwraps a heading sequence so that interpolated rotations never spin the long way round.
fn unwrap(yaws: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(yaws.len());
    for &y in yaws {
        let v = match out.last() {
            Some(&p) => p + crate::geometry::wrap_angle(y - p),
            None => y,
        };
        out.push(v);
    }
    out
}

/// An element visible from step `k` to step `k_next` of `n` (discrete opacity animation).
pub(super) fn visible_during(k: usize, k_next: usize, n: usize, dur: f64) -> String {
    let (a, b) = (k as f64 / n as f64, k_next as f64 / n as f64);
    let (values, times) = if k == 0 && k_next >= n {
        ("1;1".to_string(), "0;1".to_string())
    } else if k == 0 {
        ("1;0".to_string(), format!("0;{b:.6}"))
    } else if k_next >= n {
        ("0;1".to_string(), format!("0;{a:.6}"))
    } else {
        ("0;1;0".to_string(), format!("0;{a:.6};{b:.6}"))
    };
    format!(
        r#"<animate attributeName="opacity" values="{values}" keyTimes="{times}" dur="{dur}s" calcMode="discrete" repeatCount="indefinite"/>"#
    )
}

/// A box moving through `poses` (centre, yaw; None = absent) over `dur` seconds, with a label
/// that moves with it (upright). `px` is the pixels per metre of the world group.
#[allow(clippy::too_many_arguments)]
fn moving_box(
    svg: &mut String,
    poses: &[Option<(Vec2, f64)>],
    size: (f64, f64),
    fill: &str,
    label: &str,
    px: f64,
    dur: f64,
    class: &str,
) {
    let (length, width) = size;
    let first = poses.iter().flatten().next().copied().unwrap_or((Vec2::zeros(), 0.0));
    let filled: Vec<(Vec2, f64)> = {
        let mut last = first;
        poses
            .iter()
            .map(|p| {
                if let Some(p) = p {
                    last = *p;
                }
                last
            })
            .collect()
    };
    let yaws = unwrap(&filled.iter().map(|p| p.1).collect::<Vec<_>>());
    let translate: Vec<String> = filled.iter().map(|p| format!("{},{}", f(p.0.x), f(p.0.y))).collect();
    let rotate: Vec<String> = yaws.iter().map(|y| f(y.to_degrees())).collect();
    let opacity: Vec<&str> = poses.iter().map(|p| if p.is_some() { "1" } else { "0" }).collect();
    let fs = 12.0 / px;
    // The first frame is also written as plain attributes, for renderers that do not animate.
    let _ = write!(
        svg,
        r#"<g class="{class}" transform="translate({})" opacity="{}"><animateTransform attributeName="transform" type="translate" values="{}" dur="{dur}s" repeatCount="indefinite"/><animate attributeName="opacity" values="{}" dur="{dur}s" calcMode="discrete" repeatCount="indefinite"/><g transform="rotate({})"><animateTransform attributeName="transform" type="rotate" values="{}" dur="{dur}s" repeatCount="indefinite"/><rect x="{}" y="{}" width="{}" height="{}" fill="{fill}" stroke="black" stroke-width="{}"/></g><text transform="scale(1,-1)" x="{}" y="{}" font-family="sans-serif" font-size="{}" fill="white" stroke="black" stroke-width="{}" paint-order="stroke">{label}</text></g>"#,
        translate[0],
        opacity[0],
        translate.join(";"),
        opacity.join(";"),
        rotate[0],
        rotate.join(";"),
        f(-length / 2.0),
        f(-width / 2.0),
        f(length),
        f(width),
        f(1.0 / px),
        f(length.max(width) / 2.0 + 0.5),
        f(-width / 2.0 - 0.6),
        f(fs),
        f(2.5 / px),
    );
}

/// The agents' risk of the plan in force at each sampled step, on `grid` (one frame per
/// sampled step: from the kept perceptions, else observed afresh from the logged agents).
pub fn field_frames(
    scenario: &Scenario,
    trace: &Trace,
    cfg: &Config,
    grid: &Grid,
    every: usize,
) -> Vec<(usize, Vec<f64>)> {
    let mut scratch = Scratch::default();
    let observer = Observer::new(scenario, cfg);
    let mut out = Vec::new();
    for k in (0..trace.steps.len()).step_by(every.max(1)) {
        let fresh;
        let p = match trace.perception_at(k) {
            Some(p) => p,
            None => {
                fresh = observer.at(trace.steps[k].t);
                &fresh
            }
        };
        let mut layers = Layers::new(*grid);
        p.field.rasterize(&mut layers, &mut scratch);
        out.push((k, agents_risk(&layers)));
    }
    out
}

/// The grid of the animation's field frames over `ext` (about 240 cells along the longer side,
/// no finer than the field's own resolution).
pub fn frame_grid(ext: &Aabb, resolution: f64) -> Grid {
    let (w, h) = (ext.max.x - ext.min.x, ext.max.y - ext.min.y);
    let r = (w.max(h) / 240.0).max(resolution);
    Grid { x0: ext.min.x, y0: ext.min.y, resolution: r, nx: (w / r).ceil() as usize, ny: (h / r).ceil() as usize }
}

/// Renders the animation as SVG text: `frames` are the agents' risk on `grid` from the step
/// of each frame on (see [`field_frames`]); `extent` overrides the fitted view.
pub fn render(
    scenario: &Scenario,
    trace: &Trace,
    grid: &Grid,
    frames: &[(usize, Vec<f64>)],
    extent: Option<Aabb>,
) -> String {
    let (samples, _) = super::replay::sample_steps(trace);
    let ext = extent.unwrap_or_else(|| super::replay::fit_extent(scenario, trace, &samples));
    let (w, h) = (ext.max.x - ext.min.x, ext.max.y - ext.min.y);
    let n = trace.steps.len();
    let dur = (n as f64 * trace.dt).max(trace.dt);
    // At most 900 x 560 px, or as wide as the panels (760 px) if it stays within 720 px tall.
    let px = (900.0 / w).min(560.0 / h).max((760.0 / w).min(720.0 / h));
    let (mw, mh) = (w * px, h * px);
    let total_w = mw.max(760.0);
    // A map narrower than the panels is centred above them.
    let dx = (total_w - mw) / 2.0;
    let total_h = TOP + mh + PANEL_H + 10.0;
    let mut svg = String::new();
    let _ = write!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {} {}">"#,
        f(total_w),
        f(total_h),
        f(total_w),
        f(total_h)
    );
    let _ = write!(
        svg,
        r##"<title>{}: closed-loop replay</title><rect width="100%" height="100%" fill="#1e1e24"/>"##,
        scenario.name
    );
    // Rasters in pixels: the road, then the field frames.
    let vmax = frames.iter().flat_map(|(_, v)| v.iter()).copied().fold(0.0, f64::max);
    let win = Window { i0: 0, j0: 0, nx: grid.nx, ny: grid.ny };
    let cells = win.extent(grid);
    let (ix, iy) = ((cells.min.x - ext.min.x) * px, TOP + (ext.max.y - cells.max.y) * px);
    let (iw, ih) = ((cells.max.x - cells.min.x) * px, (cells.max.y - cells.min.y) * px);
    // The map is clipped with a clip path, not a nested <svg>: a nested <svg> would be a time
    // container of its own, which players seeking the animation do not move.
    let _ = write!(
        svg,
        r#"<defs><clipPath id="map-clip"><rect x="0" y="{}" width="{}" height="{}"/></clipPath></defs><g transform="translate({},0)"><g clip-path="url(#map-clip)"><g transform="translate(0,{})">"#,
        f(TOP),
        f(mw),
        f(mh),
        f(dx),
        f(TOP)
    );
    let inside = drivable_mask(&scenario.map, grid);
    let road: Raster =
        win.raster(grid, |c| if inside[c] { [92, 92, 100, 255] } else { [OFF_ROAD[0], OFF_ROAD[1], OFF_ROAD[2], 255] });
    let (ox, oy) = (ix, iy - TOP);
    let _ = write!(
        svg,
        "{}",
        road.element(ox, oy, iw, ih, "road-layer").replacen(
            "<image",
            &format!(
                r#"<image data-world="{:.3} {:.3} {:.3} {:.3}" data-px="{} {} {} {}""#,
                cells.min.x,
                cells.min.y,
                cells.max.x,
                cells.max.y,
                f(ix + dx),
                f(iy),
                f(ix + dx + iw),
                f(iy + ih)
            ),
            1
        )
    );
    for (j, (k, values)) in frames.iter().enumerate() {
        let next = frames.get(j + 1).map_or(n, |x| x.0);
        let heat = win.raster(grid, |c| heat_rgba(color_scale(values[c], vmax)));
        let el = heat.element(ox, oy, iw, ih, "field-frame");
        let first = if *k == 0 { "1" } else { "0" };
        let el = el.replacen("/>", &format!(r#" opacity="{first}">{}</image>"#, visible_during(*k, next, n, dur)), 1);
        svg.push_str(&el);
    }
    svg.push_str("</g>");
    // World group: metres, y up.
    let _ = write!(
        svg,
        r#"<g transform="translate(0,{}) scale({},{}) translate({},{})">"#,
        f(TOP + mh),
        f(px),
        f(-px),
        f(-ext.min.x),
        f(-ext.min.y)
    );
    for lane in &scenario.map.lanes {
        let pts: Vec<String> = lane.centerline.points().iter().map(|p| format!("{},{}", f(p.x), f(p.y))).collect();
        let _ = write!(
            svg,
            r##"<polyline points="{}" fill="none" stroke="#8a8a96" stroke-width="{}" stroke-dasharray="{},{}"/>"##,
            pts.join(" "),
            f(1.0 / px),
            f(1.0),
            f(1.0)
        );
    }
    // The plan in force at each step.
    let plans: Vec<String> = trace
        .plans
        .iter()
        .map(|p| p.iter().map(|c| format!("{},{}", f(c.x), f(c.y))).collect::<Vec<_>>().join(" "))
        .collect();
    let _ = write!(
        svg,
        r##"<polyline class="plan" points="{}" fill="none" stroke="#00ffff" stroke-width="{}"><animate attributeName="points" values="{}" dur="{dur}s" calcMode="discrete" repeatCount="indefinite"/></polyline>"##,
        plans.first().cloned().unwrap_or_default(),
        f(2.0 / px),
        plans.join(";")
    );
    for (i, a) in scenario.agents.iter().enumerate() {
        let poses: Vec<Option<(Vec2, f64)>> = trace.agents.iter().map(|s| s[i].map(|s| (s.pos, s.yaw))).collect();
        if !poses.iter().flatten().any(|p| ext.expanded(10.0).contains(p.0)) {
            continue;
        }
        let c = class_color(a.class);
        let fill = format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2);
        moving_box(&mut svg, &poses, (a.length, a.width), &fill, &a.id, px, dur, "agent");
    }
    let ego: Vec<Option<(Vec2, f64)>> =
        trace.steps.iter().map(|s| Some((s.state.pose.centre(&trace.body), s.state.pose.yaw))).collect();
    moving_box(&mut svg, &ego, (trace.footprint.length, trace.footprint.width), "#00ff8c", "ego", px, dur, "ego");
    svg.push_str("</g></g></g>");
    // The clock: one label per step, each visible during its own step.
    for (k, s) in trace.steps.iter().enumerate() {
        let _ = write!(
            svg,
            r#"<text class="clock" x="10" y="26" fill="white" font-family="sans-serif" font-size="20" opacity="{}">t = {:.1} s{}</text>"#,
            if k == 0 { 1 } else { 0 },
            s.t,
            visible_during(k, k + 1, n, dur)
        );
    }
    super::animation_panels::legend(&mut svg, vmax, total_w);
    super::animation_panels::panels(&mut svg, trace, TOP + mh + 6.0, total_w, PANEL_H - 6.0, dur);
    svg.push_str("</svg>\n");
    svg
}
