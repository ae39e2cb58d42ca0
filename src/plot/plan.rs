//! `plan.svg`: the plan's footprints over the field heatmap with lanes and agents, and panels of
//! speed, acceleration, steering and footprint risk over time.

use plotters::prelude::*;

use super::{
    draw_agents, draw_ego, draw_heatmap, draw_map, drivable_mask, map_chart, on_road_max, pe, time_panel as panel,
    view_size,
};
use crate::field::Layers;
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
) -> anyhow::Result<String> {
    let grid = layers.grid;
    let extent = grid.extent();
    let (w, h) = view_size(&extent, 760.0);
    let panels_w = 420u32;
    let size = (w + 80 + panels_w, (h + 80).max(640));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (main, side) = root.split_horizontally(w + 80);
        let inside = drivable_mask(&scenario.map, &grid);
        let vmax = on_road_max(&layers.total, &inside);
        let title = format!("{}: plan ({:?}, {} SCP iterations)", scenario.name, plan.status, plan.iterations);
        let mut chart = map_chart(&main, &extent, &title)?;
        draw_heatmap(&mut chart, &grid, &layers.total, vmax)?;
        draw_map(&mut chart, &scenario.map, &grid, &inside)?;
        super::draw_goal(&mut chart, &scenario.ego)?;
        draw_agents(&mut chart, &scenario.agents, predictions, 0.0)?;
        draw_ego(&mut chart, &scenario.ego)?;
        let path: Vec<(f64, f64)> = plan
            .states
            .iter()
            .map(|s| {
                let c = footprint.center(s.pose.rear_axle.x, s.pose.rear_axle.y, s.pose.yaw);
                (c.x, c.y)
            })
            .collect();
        let cyan = RGBColor(0, 255, 255);
        chart.draw_series(std::iter::once(PathElement::new(path, cyan.stroke_width(2)))).map_err(pe)?;
        for s in plan.states.iter().step_by(5) {
            let mut c: Vec<(f64, f64)> = footprint
                .corners(s.pose.rear_axle.x, s.pose.rear_axle.y, s.pose.yaw)
                .iter()
                .map(|p| (p.x, p.y))
                .collect();
            c.push(c[0]);
            chart.draw_series(std::iter::once(PathElement::new(c, cyan.mix(0.9).stroke_width(1)))).map_err(pe)?;
        }
        let rows = side.split_evenly((4, 1));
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
    Ok(svg)
}
