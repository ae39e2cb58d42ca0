//! `replay-animated.svg`: the closed loop as an SVG animation (SMIL, no scripts, no network):
//! ego, agents and the current plan moving over the map, with a clock. Plays in any browser.

use std::fmt::Write;

use crate::geometry::{Aabb, Vec2};
use crate::scene::Scenario;
use crate::sim::Trace;

fn f(v: f64) -> String {
    format!("{v:.2}")
}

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

/// A box moving through `poses` (centre, yaw; None = absent) over `dur` seconds.
fn moving_box(svg: &mut String, poses: &[Option<(Vec2, f64)>], length: f64, width: f64, fill: &str, dur: f64) {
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
    // The first frame is also written as plain attributes, for renderers that do not animate.
    let _ = write!(
        svg,
        r#"<g transform="translate({})"><animateTransform attributeName="transform" type="translate" values="{}" dur="{dur}s" repeatCount="indefinite"/><g transform="rotate({})"><animateTransform attributeName="transform" type="rotate" values="{}" dur="{dur}s" repeatCount="indefinite"/><rect x="{}" y="{}" width="{}" height="{}" fill="{fill}" stroke="black" stroke-width="0.15" opacity="{}"><animate attributeName="opacity" values="{}" dur="{dur}s" calcMode="discrete" repeatCount="indefinite"/></rect></g></g>"#,
        translate[0],
        translate.join(";"),
        rotate[0],
        rotate.join(";"),
        f(-length / 2.0),
        f(-width / 2.0),
        f(length),
        f(width),
        opacity[0],
        opacity.join(";")
    );
}

/// Renders the animation as SVG text.
pub fn render(scenario: &Scenario, trace: &Trace) -> String {
    let mut ext = Aabb::empty();
    for c in trace.centres() {
        ext.include(c);
    }
    let ext = ext.expanded(25.0);
    let (w, h) = (ext.max.x - ext.min.x, ext.max.y - ext.min.y);
    let n = trace.steps.len();
    let dur = (n as f64 * trace.dt).max(trace.dt);
    let px = 900.0 / w.max(h);
    let mut svg = String::new();
    let _ = write!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {} {}">"#,
        f(w * px),
        f(h * px + 40.0),
        f(w * px),
        f(h * px + 40.0)
    );
    let _ = write!(
        svg,
        r##"<title>{}: closed-loop replay</title><rect width="100%" height="100%" fill="#1e1e24"/>"##,
        scenario.name
    );
    // World group: metres, y up.
    let _ = write!(
        svg,
        r#"<g transform="translate(0,{}) scale({},{}) translate({},{})">"#,
        f(h * px + 40.0),
        f(px),
        f(-px),
        f(-ext.min.x),
        f(-ext.min.y)
    );
    for poly in scenario.map.drivable_polygons() {
        let pts: Vec<String> = poly.points.iter().map(|p| format!("{},{}", f(p.x), f(p.y))).collect();
        let _ = write!(svg, r##"<polygon points="{}" fill="#484852" stroke="none"/>"##, pts.join(" "));
    }
    for lane in &scenario.map.lanes {
        let pts: Vec<String> = lane.centerline.points().iter().map(|p| format!("{},{}", f(p.x), f(p.y))).collect();
        let _ = write!(
            svg,
            r##"<polyline points="{}" fill="none" stroke="#8a8a96" stroke-width="0.12" stroke-dasharray="1,1"/>"##,
            pts.join(" ")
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
        r##"<polyline class="plan" points="{}" fill="none" stroke="#00ffff" stroke-width="0.25"><animate attributeName="points" values="{}" dur="{dur}s" calcMode="discrete" repeatCount="indefinite"/></polyline>"##,
        plans.first().cloned().unwrap_or_default(),
        plans.join(";")
    );
    for (i, a) in scenario.agents.iter().enumerate() {
        let poses: Vec<Option<(Vec2, f64)>> = trace.agents.iter().map(|s| s[i].map(|s| (s.pos, s.yaw))).collect();
        let fill = if a.class.is_vru() { "#7cff7c" } else { "#f0f0f0" };
        moving_box(&mut svg, &poses, a.length, a.width, fill, dur);
    }
    let ego: Vec<Option<(Vec2, f64)>> =
        trace.steps.iter().map(|s| Some((s.state.pose.centre(&trace.body), s.state.pose.yaw))).collect();
    moving_box(&mut svg, &ego, trace.footprint.length, trace.footprint.width, "#00ff8c", dur);
    svg.push_str("</g>");
    // The clock: one label per step, each visible during its own step.
    for (k, s) in trace.steps.iter().enumerate() {
        let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
        let (values, times) = if k == 0 {
            ("1;0".to_string(), format!("0;{b:.6}"))
        } else {
            ("0;1;0".to_string(), format!("0;{a:.6};{b:.6}"))
        };
        let _ = write!(
            svg,
            r#"<text class="clock" x="10" y="28" fill="white" font-family="sans-serif" font-size="20" opacity="{}">t = {:.1} s<animate attributeName="opacity" values="{values}" keyTimes="{times}" dur="{dur}s" calcMode="discrete" repeatCount="indefinite"/></text>"#,
            if k == 0 { 1 } else { 0 },
            s.t
        );
    }
    svg.push_str("</svg>\n");
    svg
}
