//! `field.svg`: the agents' risk as the heat over the muted road field, with the map, agents,
//! predicted modes, the ego and colour bars.

use plotters::prelude::*;

use super::heat::{draw_colorbars, draw_field, fit_extent};
use super::raster::splice;
use super::{draw_agents, draw_ego, draw_map, drivable_mask, pe, view_size_filling};
use crate::field::Layers;
use crate::geometry::{Aabb, Vec2};
use crate::predict::Prediction;
use crate::scene::Scenario;

/// Margin around the road and the agents in fitted views [m].
pub const MARGIN: f64 = 6.0;

/// The points a field view must show: the agents at `t`, their predicted modes and the ego.
pub fn key_points(scenario: &Scenario, predictions: &[Prediction], t: f64) -> Vec<Vec2> {
    let mut pts = vec![scenario.ego.start_centre()];
    pts.extend(scenario.agents.iter().filter_map(|a| a.track.state_at(t)).map(|s| s.pos));
    pts.extend(predictions.iter().flat_map(|p| &p.modes).flat_map(|m| m.points.iter().map(|p| p.pos)));
    pts
}

/// Renders the field picture as SVG text; `extent` overrides the fitted view.
pub fn render(
    scenario: &Scenario,
    predictions: &[Prediction],
    layers: &Layers,
    t: f64,
    title: &str,
    extent: Option<Aabb>,
) -> anyhow::Result<String> {
    let grid = layers.grid;
    let inside = drivable_mask(&scenario.map, &grid);
    let view = extent.unwrap_or_else(|| fit_extent(&grid, &inside, &key_points(scenario, predictions, t), MARGIN));
    // A narrow road gets a wider map rather than a blank under it (the colour bars need 300 px).
    let (w, h) = view_size_filling(&view, 900.0, 240.0, 1300.0);
    let (label_left, label_bottom, top, bar) = (55u32, 40u32, 30u32, 150u32);
    let size = (w + label_left + bar + 20, (h + label_bottom + top + 10).max(320));
    let mut svg = String::new();
    let mut pending = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (left, side) = root.split_horizontally(w + label_left + 20);
        // The map keeps equal axis scales: it gets its own height, the colour bars the rest.
        let (main, _) = left.split_vertically(h + label_bottom + top + 10);
        let mut chart = ChartBuilder::on(&main)
            .margin_top(top)
            .margin_right(20)
            .margin_bottom(10)
            .x_label_area_size(label_bottom)
            .y_label_area_size(label_left)
            .caption(title, ("sans-serif", 16))
            .build_cartesian_2d(view.min.x..view.max.x, view.min.y..view.max.y)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(pe)?;
        let scales = draw_field(&mut chart, layers, &inside, &view, &mut pending)?;
        draw_map(&mut chart, &scenario.map, &view)?;
        super::draw_goal(&mut chart, &scenario.ego)?;
        draw_agents(&mut chart, &scenario.agents, predictions, t, &view)?;
        draw_ego(&mut chart, &scenario.ego, &view)?;
        draw_colorbars(&side, scales, &mut pending)?;
        root.present().map_err(pe)?;
    }
    Ok(super::halo_labels(&splice(&svg, &pending)))
}
