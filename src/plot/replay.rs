//! `replay.svg`: the map with the driven ego path (footprints every second), the other agents'
//! paths, a collision marker if any, and panels of speed, acceleration, steering, risk and
//! compute time against time.

use plotters::prelude::*;

use super::{class_color, draw_map, drivable_mask, map_chart, pe, time_panel as panel, view_size};
use crate::field::Grid;
use crate::geometry::Aabb;
use crate::scene::Scenario;
use crate::sim::{Report, Trace};

/// Renders the replay picture as SVG text.
pub fn render(scenario: &Scenario, report: &Report, trace: &Trace) -> anyhow::Result<String> {
    let mut ext = Aabb::empty();
    for c in trace.centres() {
        ext.include(c);
    }
    let ext = ext.expanded(20.0);
    let grid = Grid {
        x0: ext.min.x,
        y0: ext.min.y,
        resolution: 0.5,
        nx: ((ext.max.x - ext.min.x) / 0.5) as usize,
        ny: ((ext.max.y - ext.min.y) / 0.5) as usize,
    };
    let extent = grid.extent();
    let (w, h) = view_size(&extent, 700.0);
    let size = (w + 70 + 380, (h + 70).max(760));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (main, side) = root.split_horizontally(w + 70);
        let collision = report
            .collision
            .as_ref()
            .map_or("no collision".to_string(), |c| format!("collision with {} at {:.1} s", c.agent, c.t));
        let mut chart = map_chart(&main, &extent, &format!("{}: closed loop, {collision}", scenario.name))?;
        let inside = drivable_mask(&scenario.map, &grid);
        let mut rects = Vec::new();
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let c = j * grid.nx + i;
                let (x0, y0) = (grid.x0 + i as f64 * 0.5, grid.y0 + j as f64 * 0.5);
                let col = if inside[c] { RGBColor(70, 70, 80) } else { RGBColor(30, 30, 35) };
                rects.push(Rectangle::new([(x0, y0), (x0 + 0.5, y0 + 0.5)], col.filled()));
            }
        }
        chart.draw_series(rects).map_err(pe)?;
        draw_map(&mut chart, &scenario.map, &grid, &inside)?;
        super::draw_goal(&mut chart, &scenario.ego)?;
        for (i, a) in scenario.agents.iter().enumerate() {
            let pts: Vec<(f64, f64)> = trace.agents.iter().filter_map(|s| s[i].map(|s| (s.pos.x, s.pos.y))).collect();
            let color = class_color(a.class);
            chart
                .draw_series(std::iter::once(PathElement::new(pts.clone(), color.mix(0.6).stroke_width(1))))
                .map_err(pe)?;
            if let Some(&(x, y)) = pts.last() {
                chart
                    .draw_series(std::iter::once(Text::new(
                        a.id.clone(),
                        (x + 1.0, y + 1.0),
                        ("sans-serif", 11).into_font().color(&color),
                    )))
                    .map_err(pe)?;
            }
        }
        let green = RGBColor(0, 255, 140);
        let path: Vec<(f64, f64)> = trace.centres().iter().map(|c| (c.x, c.y)).collect();
        chart.draw_series(std::iter::once(PathElement::new(path, green.stroke_width(2)))).map_err(pe)?;
        let every = (1.0 / trace.dt).round().max(1.0) as usize;
        for s in trace.steps.iter().step_by(every) {
            let mut c: Vec<(f64, f64)> = s.state.pose.corners(&trace.body).iter().map(|p| (p.x, p.y)).collect();
            c.push(c[0]);
            chart.draw_series(std::iter::once(PathElement::new(c, green.mix(0.8).stroke_width(1)))).map_err(pe)?;
        }
        if let Some(col) = &report.collision {
            if let Some(s) = trace.steps.iter().find(|s| (s.t - col.t).abs() < 1e-9) {
                let c = s.state.pose.centre(&trace.body);
                chart.draw_series(std::iter::once(Cross::new((c.x, c.y), 8, RED.stroke_width(3)))).map_err(pe)?;
            }
        }
        let rows = side.split_evenly((5, 1));
        let t: Vec<f64> = trace.steps.iter().map(|s| s.t).collect();
        let col = |f: &dyn Fn(&crate::sim::StepLog) -> f64| trace.steps.iter().map(f).collect::<Vec<f64>>();
        panel(&rows[0], "speed", "m/s", &t, &col(&|s| s.state.v), RGBColor(30, 90, 200))?;
        panel(&rows[1], "acceleration", "m/s^2", &t, &col(&|s| s.accel), RGBColor(200, 80, 30))?;
        panel(&rows[2], "steering angle", "rad", &t, &col(&|s| s.state.steer), RGBColor(40, 150, 60))?;
        panel(&rows[3], "footprint risk (agents)", "risk", &t, &col(&|s| s.agent_risk), RGBColor(150, 30, 150))?;
        panel(&rows[4], "footprint risk (total)", "risk", &t, &col(&|s| s.risk), RGBColor(90, 90, 90))?;
        root.present().map_err(pe)?;
    }
    Ok(svg)
}
