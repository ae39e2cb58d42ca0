//! SVG pictures with plotters (no system fonts needed): shared pieces for the map view,
//! heatmaps with a colour bar, agents and predicted modes. Axes always have equal scales.

pub mod animation;
mod animation_panels;
pub mod field;
pub mod heat;
pub mod plan;
pub mod raster;
pub mod replay;
pub mod risk;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::field::Grid;
use crate::geometry::{Aabb, Vec2};
use crate::predict::Prediction;
use crate::scene::{Agent, AgentClass, Ego, GoalShape, Map};

/// The chart type every map view draws on.
pub type MapChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Turns a plotters error into an anyhow error.
pub fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e:?}")
}

/// Pixel size of a map view of `extent` whose longer side is `long_px`, with equal axis scales.
pub fn view_size(extent: &Aabb, long_px: f64) -> (u32, u32) {
    let (w, h) = (extent.max.x - extent.min.x, extent.max.y - extent.min.y);
    let scale = long_px / w.max(h);
    ((w * scale).round() as u32, (h * scale).round() as u32)
}

/// Pixel size of a map view of `extent` with equal axis scales: `long_px` on its longer side,
/// grown (up to `max_w` wide) until it is `fill_h` tall, so that a map beside a column of panels
/// `fill_h` tall leaves no blank below it.
pub fn view_size_filling(extent: &Aabb, long_px: f64, fill_h: f64, max_w: f64) -> (u32, u32) {
    let (w, h) = (extent.max.x - extent.min.x, extent.max.y - extent.min.y);
    let scale = (long_px / w.max(h)).max((fill_h / h).min(max_w / w));
    ((w * scale).round() as u32, (h * scale).round() as u32)
}

/// Whether a map view of `extent` is at least `ratio` times as wide as tall: such a map goes
/// above its panels, not beside them (beside them it would leave a blank below it).
pub fn is_wide(extent: &Aabb, ratio: f64) -> bool {
    extent.max.x - extent.min.x > ratio * (extent.max.y - extent.min.y)
}

/// A perceptually ordered colour map (dark blue - purple - orange - yellow), t in [0, 1].
pub fn colormap(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 6] = [
        (0.0, [13.0, 8.0, 135.0]),
        (0.2, [84.0, 2.0, 163.0]),
        (0.4, [156.0, 23.0, 158.0]),
        (0.6, [205.0, 74.0, 104.0]),
        (0.8, [244.0, 136.0, 73.0]),
        (1.0, [240.0, 249.0, 33.0]),
    ];
    ramp(&STOPS, t)
}

/// The colour at `t` in [0, 1] (clamped; not finite gives the first) of a ramp linear between
/// `stops` (position, RGB), whose positions rise from 0 to 1.
pub fn ramp(stops: &[(f64, [f64; 3])], t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let k = stops.iter().position(|s| s.0 >= t).unwrap_or(stops.len() - 1).max(1);
    let ((t0, c0), (t1, c1)) = (stops[k - 1], stops[k]);
    let w = (t - t0) / (t1 - t0);
    let c = |i: usize| (c0[i] + (c1[i] - c0[i]) * w).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

/// Maps a value to [0, 1] for colouring: square-root scale up to `vmax`, so that both the
/// ridges and their tails show.
pub fn color_scale(v: f64, vmax: f64) -> f64 {
    if vmax <= 0.0 {
        0.0
    } else {
        (v / vmax).clamp(0.0, 1.0).sqrt()
    }
}

/// Which cell centres of `grid` are on the drivable area (all of them without a map).
pub fn drivable_mask(map: &Map, grid: &Grid) -> Vec<bool> {
    if map.is_empty() {
        return vec![true; grid.len()];
    }
    (0..grid.len()).map(|c| map.is_drivable(grid.center(c % grid.nx, c / grid.nx))).collect()
}

/// Runs of consecutive `points` inside `view` (a little enlarged), so that lines leaving the
/// view end at its edge instead of running over the axes.
pub fn clip_runs(points: &[Vec2], view: &Aabb) -> Vec<Vec<(f64, f64)>> {
    let v = view.expanded(0.5);
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if v.contains(*p) {
            run.push((p.x, p.y));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs.retain(|r| r.len() > 1);
    runs
}

/// Draws lane centerlines (with a chevron for the driving direction) and crosswalks inside
/// `view`; the drivable area itself is the road raster under them.
pub fn draw_map(chart: &mut MapChart<'_, '_>, map: &Map, view: &Aabb) -> anyhow::Result<()> {
    let line = WHITE.mix(0.4).stroke_width(1);
    for lane in &map.lanes {
        for run in clip_runs(lane.centerline.points(), view) {
            chart.draw_series(std::iter::once(PathElement::new(run, line))).map_err(pe)?;
        }
        let c = &lane.centerline;
        let (tip, t) = (c.point_at(c.length() - 0.5), c.tangent_at(c.length()));
        if !view.contains(tip) {
            continue;
        }
        let n = crate::geometry::left_normal(t);
        let (a, b) = (tip - t * 1.2 + n * 0.7, tip - t * 1.2 - n * 0.7);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(a.x, a.y), (tip.x, tip.y), (b.x, b.y)],
                WHITE.mix(0.6).stroke_width(1),
            )))
            .map_err(pe)?;
    }
    for cw in &map.crosswalks {
        let mut pts = cw.points().to_vec();
        pts.push(pts[0]);
        for run in clip_runs(&pts, view) {
            chart.draw_series(std::iter::once(PathElement::new(run, WHITE.mix(0.8).stroke_width(1)))).map_err(pe)?;
        }
    }
    Ok(())
}

/// Colour of an agent class in pictures.
pub fn class_color(c: AgentClass) -> RGBColor {
    match c {
        AgentClass::Car => RGBColor(255, 255, 255),
        AgentClass::Truck | AgentClass::Bus => RGBColor(180, 220, 255),
        AgentClass::Motorcycle => RGBColor(255, 200, 120),
        AgentClass::Bicycle => RGBColor(150, 255, 150),
        AgentClass::Pedestrian => RGBColor(120, 255, 120),
    }
}

/// Distinct line colours for series of several actors (Tableau 10 without its grey and its red,
/// which would read as a threshold or a flag), readable on white.
pub const SERIES: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

pub fn closed(corners: &[Vec2]) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = corners.iter().map(|p| (p.x, p.y)).collect();
    v.push(v[0]);
    v
}

/// Draws predicted modes (line opacity by probability) and the agents' footprints at time `t`
/// with their ids, inside `view`.
pub fn draw_agents(
    chart: &mut MapChart<'_, '_>,
    agents: &[Agent],
    predictions: &[Prediction],
    t: f64,
    view: &Aabb,
) -> anyhow::Result<()> {
    for pr in predictions {
        let color = class_color(agents[pr.agent].class);
        for m in &pr.modes {
            let pts: Vec<Vec2> = m.points.iter().map(|p| p.pos).collect();
            let alpha = 0.3 + 0.7 * m.probability;
            for run in clip_runs(&pts, view) {
                chart
                    .draw_series(std::iter::once(PathElement::new(run, color.mix(alpha).stroke_width(1))))
                    .map_err(pe)?;
            }
        }
    }
    for a in agents {
        let Some(s) = a.track.state_at(t) else {
            continue;
        };
        if !view.contains(s.pos) {
            continue;
        }
        let color = class_color(a.class);
        let fp = a.footprint(&s);
        chart.draw_series(std::iter::once(Polygon::new(closed(&fp), color.mix(0.7).filled()))).map_err(pe)?;
        chart.draw_series(std::iter::once(PathElement::new(closed(&fp), BLACK.stroke_width(1)))).map_err(pe)?;
        let label = (s.pos.x + a.length.max(a.width) / 2.0 + 0.3, s.pos.y + a.width.max(1.0));
        chart
            .draw_series(std::iter::once(Text::new(a.id.clone(), label, ("sans-serif", 12).into_font().color(&WHITE))))
            .map_err(pe)?;
    }
    Ok(())
}

/// Outlines the ego's goal region (gold), when it has one with a place.
pub fn draw_goal(chart: &mut MapChart<'_, '_>, ego: &Ego) -> anyhow::Result<()> {
    let Some(goal) = &ego.goal else { return Ok(()) };
    let gold = RGBColor(255, 200, 40);
    for shape in goal.states.iter().flat_map(|g| &g.shapes) {
        let pts: Vec<Vec2> = match shape {
            GoalShape::Circle { center, radius } => (0..32)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 32.0;
                    center + Vec2::new(a.cos(), a.sin()) * *radius
                })
                .collect(),
            GoalShape::Polygon(p) => p.points().to_vec(),
        };
        chart.draw_series(std::iter::once(PathElement::new(closed(&pts), gold.stroke_width(2)))).map_err(pe)?;
    }
    if let Some(c) = ego.target().filter(|g| !g.shapes.is_empty()).map(|g| g.center()) {
        chart
            .draw_series(std::iter::once(Text::new(
                "goal".to_string(),
                (c.x + 1.0, c.y + 1.0),
                ("sans-serif", 12).into_font().color(&gold),
            )))
            .map_err(pe)?;
    }
    Ok(())
}

/// The ego's colour in pictures.
pub const EGO_GREEN: RGBColor = RGBColor(0, 255, 140);

/// Draws the ego footprint and its reference path (inside `view`).
pub fn draw_ego(chart: &mut MapChart<'_, '_>, ego: &Ego, view: &Aabb) -> anyhow::Result<()> {
    let green = EGO_GREEN;
    for run in clip_runs(ego.reference.points(), view) {
        chart.draw_series(std::iter::once(PathElement::new(run, green.mix(0.7).stroke_width(2)))).map_err(pe)?;
    }
    let fp = ego.start.pose.corners(&ego.body);
    let c = ego.start_centre();
    chart.draw_series(std::iter::once(Polygon::new(closed(&fp), green.mix(0.8).filled()))).map_err(pe)?;
    chart.draw_series(std::iter::once(PathElement::new(closed(&fp), BLACK.stroke_width(1)))).map_err(pe)?;
    chart
        .draw_series(std::iter::once(Text::new(
            "ego".to_string(),
            (c.x + ego.body.length / 2.0 + 0.3, c.y + 1.5),
            ("sans-serif", 12).into_font().color(&green),
        )))
        .map_err(pe)?;
    Ok(())
}

/// The label colours drawn over the map (agents' ids, the ego, the goal).
const MAP_LABELS: [&str; 3] = ["#FFFFFF", "#00FF8C", "#FFC828"];

/// Gives the map labels of a finished SVG a dark outline under their fill, so that they stay
/// readable over bright heat, footprints and each other (plotters' text has no stroke).
pub fn halo_labels(svg: &str) -> String {
    let mut out = svg.to_string();
    for c in MAP_LABELS {
        out = out.replace(
            &format!(r#"fill="{c}">"#),
            &format!(r##"fill="{c}" stroke="#000000" stroke-opacity="0.75" stroke-width="2.5" paint-order="stroke">"##),
        );
    }
    out
}

/// A time-series panel: `y` against `t` with a title and unit.
pub fn time_panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    title: &str,
    unit: &str,
    t: &[f64],
    y: &[f64],
    color: RGBColor,
) -> anyhow::Result<()> {
    let (mut lo, mut hi) = y.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    } else if hi - lo <= 1e-6 {
        (lo, hi) = (lo - 1.0, hi + 1.0);
    }
    let pad = 0.1 * (hi - lo);
    let t_end = t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .margin(6)
        .margin_right(12)
        .caption(title, ("sans-serif", 12))
        .x_label_area_size(34)
        .y_label_area_size(58)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
        .map_err(pe)?;
    // Label areas wide enough for the tick labels and the axis title side by side.
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(unit)
        .x_labels(6)
        .y_labels(5)
        .label_style(("sans-serif", 10))
        .axis_desc_style(("sans-serif", 11))
        .draw()
        .map_err(pe)?;
    chart.draw_series(LineSeries::new(t.iter().zip(y).map(|(a, b)| (*a, *b)), color.stroke_width(2))).map_err(pe)?;
    Ok(())
}

/// A map view over `extent` in `area` with a caption and metre axes (equal scales when the area
/// was sized by [`view_size`]).
pub fn map_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    extent: &Aabb,
    title: &str,
) -> anyhow::Result<MapChart<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .caption(title, ("sans-serif", 14))
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(extent.min.x..extent.max.x, extent.min.y..extent.max.y)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 10))
        .draw()
        .map_err(pe)?;
    Ok(chart)
}
