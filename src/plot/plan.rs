//! `plan.svg`: the plan's footprints over the field heatmap with lanes and agents, and panels of
//! speed, acceleration, steering and footprint risk over time.

use plotters::prelude::*;

use super::heat::{draw_colorbars, draw_field, fit_extent};
use super::raster::splice;
use super::{
    draw_agents, draw_ego, draw_map, drivable_mask, is_wide, map_chart, pe, time_panel as panel, view_size,
    view_size_filling,
};
use crate::field::Layers;
use crate::geometry::{Aabb, Vec2};
use crate::plan::footprint::Footprint;
use crate::plan::Plan;
use crate::predict::Prediction;
use crate::scene::Scenario;

/// Renders the plan picture as SVG text.
pub fn render(
    scenario: &Scenario,
    predictions: &[Prediction],
    layers: &Layers,
    footprint: &Footprint,
    plan: &Plan,
    dt: f64,
    extent: Option<Aabb>,
) -> anyhow::Result<String> {
    let grid = layers.grid;
    let inside = drivable_mask(&scenario.map, &grid);
    let path: Vec<Vec2> =
        plan.states.iter().map(|s| footprint.center(s.pose.rear_axle.x, s.pose.rear_axle.y, s.pose.yaw)).collect();
    let view = extent.unwrap_or_else(|| {
        let mut pts = super::field::key_points(scenario, predictions, 0.0);
        pts.extend(&path);
        fit_extent(&grid, &inside, &pts, super::field::MARGIN)
    });
    // A wide map (a straight road) goes above the colour bars and panels, in one row below it;
    // others beside them, grown to the panels' height.
    let wide = is_wide(&view, 2.2);
    let (w, h) = if wide { view_size(&view, 1300.0) } else { view_size_filling(&view, 760.0, 560.0, 1100.0) };
    let (bar_w, panels_w, row_h) = (150u32, 420u32, 260u32);
    let size = if wide { (w + 80, h + 80 + row_h) } else { (w + 80 + bar_w + panels_w, (h + 80).max(640)) };
    let mut svg = String::new();
    let mut pending = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (main, bars, rows) = if wide {
            let (main, below) = root.split_vertically(h + 80);
            let (bars, side) = below.split_horizontally(2 * bar_w);
            (main, bars, side.split_evenly((1, 4)))
        } else {
            let (left, rest) = root.split_horizontally(w + 80);
            let (main, _) = left.split_vertically(h + 80);
            let (bars, side) = rest.split_horizontally(bar_w);
            let bars = bars.margin(0, size.1.saturating_sub(480), 0, 0);
            (main, bars, side.split_evenly((4, 1)))
        };
        let title = format!("{}: plan ({:?}, {} SCP iterations)", scenario.name, plan.status, plan.iterations);
        let mut chart = map_chart(&main, &view, &title)?;
        let scales = draw_field(&mut chart, layers, &inside, &view, &mut pending)?;
        draw_map(&mut chart, &scenario.map, &view)?;
        super::draw_goal(&mut chart, &scenario.ego)?;
        draw_agents(&mut chart, &scenario.agents, predictions, 0.0, &view)?;
        draw_ego(&mut chart, &scenario.ego, &view)?;
        let cyan = RGBColor(0, 255, 255);
        for run in super::clip_runs(&path, &view) {
            chart.draw_series(std::iter::once(PathElement::new(run, cyan.stroke_width(2)))).map_err(pe)?;
        }
        draw_colorbars(&bars, scales, &mut pending)?;
        for s in plan.states.iter().step_by(5) {
            let mut c: Vec<(f64, f64)> = footprint
                .corners(s.pose.rear_axle.x, s.pose.rear_axle.y, s.pose.yaw)
                .iter()
                .map(|p| (p.x, p.y))
                .collect();
            c.push(c[0]);
            chart.draw_series(std::iter::once(PathElement::new(c, cyan.mix(0.9).stroke_width(1)))).map_err(pe)?;
        }
        let t: Vec<f64> = (0..plan.states.len()).map(|k| k as f64 * dt).collect();
        let tu: Vec<f64> = (0..plan.inputs.len()).map(|k| k as f64 * dt).collect();
        let speed: Vec<f64> = plan.states.iter().map(|s| s.v).collect();
        let accel: Vec<f64> = plan.inputs.iter().map(|u| u[0]).collect();
        let steer: Vec<f64> = plan.states.iter().map(|s| s.steer).collect();
        panel(&rows[0], "speed", "m/s", &t, &speed, RGBColor(30, 90, 200))?;
        panel(&rows[1], "acceleration", "m/s^2", &tu, &accel, RGBColor(200, 80, 30))?;
        panel(&rows[2], "steering angle", "rad", &t, &steer, RGBColor(40, 150, 60))?;
        panel(&rows[3], "footprint risk (peak sample)", "risk", &t, &plan.peak_risk, RGBColor(150, 30, 150))?;
        root.present().map_err(pe)?;
    }
    Ok(super::halo_labels(&splice(&svg, &pending)))
}
