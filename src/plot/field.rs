//! `field.svg`: the total field as a heatmap with the map, agents, predicted modes, the ego and
//! a colour bar.

use plotters::prelude::*;

use super::{draw_agents, draw_colorbar, draw_ego, draw_heatmap, draw_map, drivable_mask, on_road_max, pe, view_size};
use crate::field::Layers;
use crate::predict::Prediction;
use crate::scene::Scenario;

/// Renders the field picture as SVG text.
pub fn render(
    scenario: &Scenario,
    predictions: &[Prediction],
    layers: &Layers,
    t: f64,
    title: &str,
) -> anyhow::Result<String> {
    let grid = layers.grid;
    let extent = grid.extent();
    let (w, h) = view_size(&extent, 900.0);
    let (label_left, label_bottom, top, bar) = (55u32, 40u32, 30u32, 110u32);
    let size = (w + label_left + bar + 20, h + label_bottom + top + 10);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (main, side) = root.split_horizontally(w + label_left + 20);
        let inside = drivable_mask(&scenario.map, &grid);
        let vmax = on_road_max(&layers.total, &inside);
        let mut chart = ChartBuilder::on(&main)
            .margin_top(top)
            .margin_right(20)
            .margin_bottom(10)
            .x_label_area_size(label_bottom)
            .y_label_area_size(label_left)
            .caption(title, ("sans-serif", 16))
            .build_cartesian_2d(extent.min.x..extent.max.x, extent.min.y..extent.max.y)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(pe)?;
        draw_heatmap(&mut chart, &grid, &layers.total, vmax)?;
        draw_map(&mut chart, &scenario.map, &grid, &inside)?;
        super::draw_goal(&mut chart, &scenario.ego)?;
        draw_agents(&mut chart, &scenario.agents, predictions, t)?;
        draw_ego(&mut chart, &scenario.ego)?;
        draw_colorbar(&side, vmax, "risk R (off-road saturates)")?;
        root.present().map_err(pe)?;
    }
    Ok(svg)
}
