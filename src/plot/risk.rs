//! `risk.svg`: a snapshot at the riskiest frame (field heatmap, agents, flagged actors boxed) and
//! every actor's score against time with the threshold, like the paper's qualitative figure.

use plotters::prelude::*;

use super::heat::{draw_colorbars, draw_field, fit_extent};
use super::raster::splice;
use super::{
    closed, draw_agents, draw_map, drivable_mask, is_wide, map_chart, pe, view_size, view_size_filling, EGO_GREEN,
    SERIES,
};
use crate::field::Layers;
use crate::geometry::box_corners;
use crate::risk::scene::FrameRisk;
use crate::scene::Scenario;
use crate::sim::Trace;

/// The score line of actors past the coloured ones.
const OTHERS: RGBColor = RGBColor(190, 190, 190);

/// Renders the risk picture; `layers` is the field at frame `k`.
pub fn render(
    scenario: &Scenario,
    trace: &Trace,
    frames: &[FrameRisk],
    k: usize,
    layers: &Layers,
    threshold: f64,
) -> anyhow::Result<String> {
    let grid = layers.grid;
    let inside = drivable_mask(&scenario.map, &grid);
    let t = frames[k].t;
    let mut pts = vec![trace.centre(k)];
    pts.extend(scenario.agents.iter().filter_map(|a| a.track.state_at(t)).map(|s| s.pos));
    let view = fit_extent(&grid, &inside, &pts, super::field::MARGIN);
    // A wide map (a straight road) goes above the colour bars and the score panel; others
    // beside them, grown to their height.
    let wide = is_wide(&view, 2.2);
    let (w, h) = if wide { view_size(&view, 1200.0) } else { view_size_filling(&view, 640.0, 350.0, 900.0) };
    let (bar_w, row_h) = (150u32, 320u32);
    let size = if wide { (w + 70, h + 70 + row_h) } else { (w + 70 + bar_w + 520, (h + 70).max(420)) };
    let mut svg = String::new();
    let mut pending = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (main, bars, side) = if wide {
            let (main, below) = root.split_vertically(h + 70);
            let (bars, side) = below.split_horizontally(2 * bar_w);
            (main, bars, side)
        } else {
            let (left, rest) = root.split_horizontally(w + 70);
            let (main, _) = left.split_vertically(h + 70);
            let (bars, side) = rest.split_horizontally(bar_w);
            (main, bars, side)
        };
        let boxed =
            if frames[k].actors.iter().any(|a| a.flagged) { "flagged actors boxed in red" } else { "no actor flagged" };
        let mut chart = map_chart(&main, &view, &format!("{}: risk at t = {t:.1} s ({})", scenario.name, boxed))?;
        let scales = draw_field(&mut chart, layers, &inside, &view, &mut pending)?;
        draw_map(&mut chart, &scenario.map, &view)?;
        draw_agents(&mut chart, &scenario.agents, &[], t, &view)?;
        // The ego as in the other pictures: filled green, outlined, labelled.
        let ego = closed(&trace.steps[k].state.pose.corners(&trace.body));
        let c = trace.centre(k);
        chart.draw_series(std::iter::once(Polygon::new(ego.clone(), EGO_GREEN.mix(0.8).filled()))).map_err(pe)?;
        chart.draw_series(std::iter::once(PathElement::new(ego, BLACK.stroke_width(1)))).map_err(pe)?;
        chart
            .draw_series(std::iter::once(Text::new(
                "ego".to_string(),
                (c.x + trace.body.length / 2.0 + 0.3, c.y - 1.5),
                ("sans-serif", 12).into_font().color(&EGO_GREEN),
            )))
            .map_err(pe)?;
        for (i, a) in frames[k].actors.iter().enumerate() {
            if let (true, Some(st)) = (a.flagged, trace.agents[k][i]) {
                let ag = &scenario.agents[i];
                let mut c: Vec<(f64, f64)> =
                    box_corners(st.pos, st.yaw, ag.length + 1.0, ag.width + 1.0).iter().map(|p| (p.x, p.y)).collect();
                c.push(c[0]);
                chart.draw_series(std::iter::once(PathElement::new(c, RED.stroke_width(3)))).map_err(pe)?;
            }
        }
        let t_end = frames.last().map_or(1.0, |f| f.t).max(1e-3);
        let top = frames.iter().flat_map(|f| f.actors.iter().filter_map(|a| a.score)).fold(threshold * 1.5, f64::max);
        let mut ts = ChartBuilder::on(&side)
            .margin(12)
            .caption("actor scores (flag threshold dashed red)", ("sans-serif", 13))
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_end, 0.0..top * 1.05)
            .map_err(pe)?;
        ts.configure_mesh()
            .x_desc("t [s]")
            .y_desc("score [-]")
            .label_style(("sans-serif", 10))
            .axis_desc_style(("sans-serif", 11))
            .draw()
            .map_err(pe)?;
        // The riskiest actors (peaks of at least 2 % of the largest) get a colour and a legend
        // entry each, the others one grey entry; the riskiest are drawn last, on top.
        let scores = |i: usize| -> Vec<(f64, f64)> {
            frames.iter().filter_map(|f| f.actors[i].score.map(|v| (f.t, v))).collect()
        };
        let mut order: Vec<(usize, f64)> = (0..scenario.agents.len())
            .map(|i| (i, scores(i).iter().map(|p| p.1).fold(0.0, f64::max)))
            .filter(|(_, peak)| *peak > 0.0)
            .collect();
        order.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let highest = order.first().map_or(0.0, |o| o.1);
        let n_coloured = order.iter().take(SERIES.len()).filter(|o| o.1 >= 0.02 * highest).count();
        let others: Vec<usize> = order.iter().skip(n_coloured).map(|(i, _)| *i).collect();
        for &i in &others {
            ts.draw_series(std::iter::once(PathElement::new(scores(i), OTHERS.stroke_width(1)))).map_err(pe)?;
        }
        for (&(i, _), color) in order.iter().zip(SERIES).take(n_coloured).rev() {
            ts.draw_series(std::iter::once(PathElement::new(scores(i), color.stroke_width(2)))).map_err(pe)?;
        }
        // The legend in the order of risk (entries of empty series: the lines are drawn above).
        for (&(i, _), color) in order.iter().zip(SERIES).take(n_coloured) {
            ts.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(pe)?
                .label(scenario.agents[i].id.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color.stroke_width(2)));
        }
        if !others.is_empty() {
            ts.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(pe)?
                .label(format!("{} other actors", others.len()))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], OTHERS.stroke_width(2)));
        }
        ts.draw_series(DashedLineSeries::new(vec![(0.0, threshold), (t_end, threshold)], 6, 4, RED.stroke_width(1)))
            .map_err(pe)?;
        ts.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .draw()
            .map_err(pe)?;
        draw_colorbars(&bars, scales, &mut pending)?;
        root.present().map_err(pe)?;
    }
    Ok(super::halo_labels(&splice(&svg, &pending)))
}
