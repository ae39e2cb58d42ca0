//! The legend and the time-series panels (speed, acceleration) of `replay-animated.svg`, with a
//! cursor that moves with the animation's clock.

use std::fmt::Write;

use super::colormap;
use super::raster::Raster;
use crate::sim::Trace;

/// The legend bar at the top, right of the clock.
pub fn legend(svg: &mut String, vmax: f64, width: f64) {
    let x = 130.0;
    let item = |svg: &mut String, x: f64, fill: &str, stroke: &str, text: &str| {
        let _ = write!(
            svg,
            r#"<rect x="{}" y="10" width="18" height="10" fill="{fill}" stroke="{stroke}" stroke-width="1"/><text x="{}" y="19" fill="white" font-family="sans-serif" font-size="12">{text}</text>"#,
            f(x),
            f(x + 24.0)
        );
    };
    item(svg, x, "#00ff8c", "black", "ego");
    item(svg, x + 60.0, "#ffffff", "black", "car");
    item(svg, x + 120.0, "#b4dcff", "black", "truck/bus");
    item(svg, x + 210.0, "#78ff78", "black", "pedestrian/cyclist");
    let _ = write!(
        svg,
        r##"<line x1="{}" y1="15" x2="{}" y2="15" stroke="#00ffff" stroke-width="2"/><text x="{}" y="19" fill="white" font-family="sans-serif" font-size="12">current plan</text>"##,
        f(x + 360.0),
        f(x + 380.0),
        f(x + 386.0)
    );
    // Heat scale of the field frames.
    let n = 64;
    let mut bar = Raster::new(n, 1);
    for i in 0..n {
        let c = colormap((i as f64 + 0.5) / n as f64);
        bar.set(i, 0, [c.0, c.1, c.2, 255]);
    }
    let (bx, bw) = (x, (width - x - 300.0).clamp(120.0, 320.0));
    svg.push_str(&bar.element(bx, 34.0, bw, 10.0, "legend-heat"));
    let _ = write!(
        svg,
        r#"<text x="{}" y="58" fill="white" font-family="sans-serif" font-size="11">0</text><text x="{}" y="58" fill="white" font-family="sans-serif" font-size="11" text-anchor="end">{:.1}</text><text x="{}" y="44" fill="white" font-family="sans-serif" font-size="12">agents' risk, MAF + VRF [-] (current plan's field)</text>"#,
        f(bx),
        f(bx + bw),
        vmax,
        f(bx + bw + 8.0)
    );
}

/// Tick values for a range: about `n` round numbers.
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-9);
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut out = Vec::new();
    let mut v = (lo / step).ceil() * step;
    while v <= hi + 1e-9 {
        out.push(if v.abs() < 1e-12 { 0.0 } else { v });
        v += step;
    }
    out
}

/// One panel of `y` against the step times at (x, y0, w, h), with axis titles clear of the
/// tick labels and a cursor moving from t = 0 to the end over `dur` seconds.
#[allow(clippy::too_many_arguments)]
fn panel(svg: &mut String, t: &[f64], y: &[f64], title: &str, unit: &str, color: &str, rect: [f64; 4], dur: f64) {
    let [x0, y0, w, h] = rect;
    // Plot area inside the panel: room for the y tick labels and title on the left, x ticks and
    // title below.
    let (px0, py0, pw, ph) = (x0 + 62.0, y0 + 20.0, w - 74.0, h - 58.0);
    let t_end = dur;
    let (mut lo, mut hi) = y.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    } else if hi - lo < 1e-6 {
        (lo, hi) = (lo - 1.0, hi + 1.0);
    }
    let pad = 0.08 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let sx = |t: f64| px0 + t / t_end * pw;
    let sy = |v: f64| py0 + ph - (v - lo) / (hi - lo) * ph;
    let _ = write!(
        svg,
        r##"<g class="panel"><rect x="{}" y="{}" width="{}" height="{}" fill="#2a2a32" stroke="#777"/><text x="{}" y="{}" fill="white" font-family="sans-serif" font-size="12" text-anchor="middle">{title}</text>"##,
        f(px0),
        f(py0),
        f(pw),
        f(ph),
        f(px0 + pw / 2.0),
        f(y0 + 13.0)
    );
    for v in ticks(lo, hi, 4) {
        let _ = write!(
            svg,
            r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#444"/><text x="{}" y="{}" fill="#ddd" font-family="sans-serif" font-size="10" text-anchor="end">{}</text>"##,
            f(px0),
            f(sy(v)),
            f(px0 + pw),
            f(sy(v)),
            f(px0 - 4.0),
            f(sy(v) + 3.5),
            trim(v)
        );
    }
    for v in ticks(0.0, t_end, 6) {
        let _ = write!(
            svg,
            r##"<text x="{}" y="{}" fill="#ddd" font-family="sans-serif" font-size="10" text-anchor="middle">{}</text>"##,
            f(sx(v)),
            f(py0 + ph + 13.0),
            trim(v)
        );
    }
    let _ = write!(
        svg,
        r##"<text x="{}" y="{}" fill="#ddd" font-family="sans-serif" font-size="11" text-anchor="middle">t [s]</text><text transform="translate({},{}) rotate(-90)" fill="#ddd" font-family="sans-serif" font-size="11" text-anchor="middle">{unit}</text>"##,
        f(px0 + pw / 2.0),
        f(py0 + ph + 30.0),
        f(x0 + 14.0),
        f(py0 + ph / 2.0)
    );
    let pts: Vec<String> = t.iter().zip(y).map(|(t, v)| format!("{},{}", f(sx(*t)), f(sy(*v)))).collect();
    let _ = write!(svg, r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="2"/>"#, pts.join(" "));
    let _ = write!(
        svg,
        r##"<line class="cursor" x1="{}" y1="{}" x2="{}" y2="{}" stroke="#ff3030" stroke-width="2"><animateTransform attributeName="transform" type="translate" values="0,0;{},0" dur="{dur}s" repeatCount="indefinite"/></line></g>"##,
        f(px0),
        f(py0),
        f(px0),
        f(py0 + ph),
        f(pw)
    );
}

fn trim(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Speed and acceleration side by side from height `y0`.
pub fn panels(svg: &mut String, trace: &Trace, y0: f64, width: f64, h: f64, dur: f64) {
    let t: Vec<f64> = trace.steps.iter().map(|s| s.t).collect();
    let v: Vec<f64> = trace.steps.iter().map(|s| s.state.v).collect();
    let a: Vec<f64> = trace.steps.iter().map(|s| s.accel).collect();
    let half = width / 2.0;
    panel(svg, &t, &v, "speed", "m/s", "#5aa0ff", [0.0, y0, half, h], dur);
    panel(svg, &t, &a, "acceleration", "m/s²", "#ff9a50", [half, y0, half, h], dur);
}

/// A number with two decimals, as the animation's SVG attributes write them.
pub(super) fn f(v: f64) -> String {
    format!("{v:.2}")
}
