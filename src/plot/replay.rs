//! `replay.svg`: the map with the ego and every agent drawn at the same sampled times, coloured
//! by one time scale (legend), the ego's closest approach marked, and panels of speed,
//! acceleration, steering and risk against time.

use plotters::prelude::*;

use super::raster::{placeholder, splice, Window};
use super::{
    closed, draw_map, drivable_mask, map_chart, pe, time_panel as panel, view_size, view_size_filling, EGO_GREEN,
};
use crate::field::Grid;
use crate::geometry::{box_corners, Aabb, Vec2};
use crate::scene::Scenario;
use crate::sim::{Report, Trace};

/// A colour map for time (dark blue - teal - green - yellow, viridis-like), s in [0, 1].
pub fn time_color(s: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    super::ramp(&STOPS, s)
}

/// The steps drawn: every `interval` seconds from 0 (at most about eleven of them).
pub fn sample_steps(trace: &Trace) -> (Vec<usize>, f64) {
    let duration = trace.steps.last().map_or(0.0, |s| s.t);
    let interval =
        [0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 60.0].into_iter().find(|i| duration / i <= 10.0).unwrap_or(120.0);
    let every = (interval / trace.dt).round().max(1.0) as usize;
    let mut ks: Vec<usize> = (0..trace.steps.len()).step_by(every).collect();
    if ks.is_empty() {
        ks.push(0);
    }
    (ks, interval)
}

/// The step of the ego's closest approach and the nearest agent then (None without agents).
pub fn closest_approach(trace: &Trace) -> Option<(usize, usize)> {
    let k = (0..trace.steps.len())
        .filter(|&k| trace.steps[k].min_distance.is_finite())
        .min_by(|&a, &b| trace.steps[a].min_distance.total_cmp(&trace.steps[b].min_distance).then(a.cmp(&b)))?;
    let c = trace.centre(k);
    let i = (0..trace.agents[k].len())
        .filter_map(|i| trace.agents[k][i].map(|s| (i, (s.pos - c).norm())))
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?
        .0;
    Some((k, i))
}

/// The view of a replay: the ego's path and the agents near it at the sampled times, with a
/// margin, and no more than 30 m past the ego's path.
pub fn fit_extent(scenario: &Scenario, trace: &Trace, samples: &[usize]) -> Aabb {
    let ego = Aabb::of(trace.centres());
    let reach = ego.expanded(30.0);
    let mut b = ego.expanded(8.0);
    for &k in samples {
        for s in trace.agents[k].iter().flatten().filter(|s| reach.contains(s.pos)) {
            b.include(s.pos);
        }
    }
    let b = b.expanded(5.0);
    let mut road = Aabb::empty();
    for p in scenario.map.drivable_polygons() {
        road.include(p.bbox().min);
        road.include(p.bbox().max);
    }
    let lim = if road.is_empty() { reach } else { road.expanded(5.0) };
    let mut out = Aabb::empty();
    out.include(Vec2::new(b.min.x.max(reach.min.x).max(lim.min.x), b.min.y.max(reach.min.y).max(lim.min.y)));
    out.include(Vec2::new(b.max.x.min(reach.max.x).min(lim.max.x), b.max.y.min(reach.max.y).min(lim.max.y)));
    if out.max.x - out.min.x < 1.0 || out.max.y - out.min.y < 1.0 {
        return ego.expanded(20.0);
    }
    out
}

/// Renders the replay picture as SVG text; `extent` overrides the fitted view.
pub fn render(scenario: &Scenario, report: &Report, trace: &Trace, extent: Option<Aabb>) -> anyhow::Result<String> {
    let (samples, interval) = sample_steps(trace);
    let ext = extent.unwrap_or_else(|| fit_extent(scenario, trace, &samples));
    let res = ((ext.max.x - ext.min.x).max(ext.max.y - ext.min.y) / 700.0).max(0.25);
    let grid = Grid {
        x0: ext.min.x,
        y0: ext.min.y,
        resolution: res,
        nx: ((ext.max.x - ext.min.x) / res).ceil().max(1.0) as usize,
        ny: ((ext.max.y - ext.min.y) / res).ceil().max(1.0) as usize,
    };
    // Wide views (a straight road) get the map on top and the panels below; others the map on
    // the left and the panels on the right.
    let wide = (ext.max.x - ext.min.x) > 1.6 * (ext.max.y - ext.min.y);
    let (w, h) = if wide { view_size(&ext, 1100.0) } else { view_size_filling(&ext, 700.0, 790.0, 1000.0) };
    let size = if wide { (w + 70, h + 70 + 2 * 240) } else { (w + 70 + 400, (h + 70).max(860)) };
    let t_end = trace.steps.last().map_or(1.0, |s| s.t).max(1e-3);
    let tcol = |k: usize| time_color(trace.steps[k].t / t_end);
    let mut svg = String::new();
    let mut pending = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (main, legend, rows) = if wide {
            let (main, below) = root.split_vertically(h + 70);
            let mut cells = below.split_evenly((2, 3));
            let legend = cells.remove(0);
            (main, legend, cells)
        } else {
            let (left, side) = root.split_horizontally(w + 70);
            let (main, _) = left.split_vertically(h + 70);
            let (legend, panels) = side.split_vertically(150);
            (main, legend, panels.split_evenly((5, 1)))
        };
        let collision = report
            .collision
            .as_ref()
            .map_or("no collision".to_string(), |c| format!("collision with {} at {:.1} s", c.agent, c.t));
        let mut chart = map_chart(&main, &ext, &format!("{}: closed loop, {collision}", scenario.name))?;
        let inside = drivable_mask(&scenario.map, &grid);
        let win = Window { i0: 0, j0: 0, nx: grid.nx, ny: grid.ny };
        let road = win.raster(&grid, |c| if inside[c] { [92, 92, 100, 255] } else { [34, 34, 40, 255] });
        pending.push(placeholder(&mut chart, &road, &win.extent(&grid), 0, "road-layer")?);
        draw_map(&mut chart, &scenario.map, &ext)?;
        super::draw_goal(&mut chart, &scenario.ego)?;
        // Paths: thin lines through every step.
        for i in 0..scenario.agents.len() {
            let pts: Vec<Vec2> = trace.agents.iter().filter_map(|s| s[i].map(|s| s.pos)).collect();
            for run in super::clip_runs(&pts, &ext) {
                chart
                    .draw_series(std::iter::once(PathElement::new(run, WHITE.mix(0.5).stroke_width(1))))
                    .map_err(pe)?;
            }
        }
        for run in super::clip_runs(&trace.centres(), &ext) {
            chart
                .draw_series(std::iter::once(PathElement::new(run, EGO_GREEN.mix(0.8).stroke_width(2))))
                .map_err(pe)?;
        }
        // Footprints at the sampled times, earlier under later.
        let mut labelled = vec![false; scenario.agents.len()];
        for &k in samples.iter() {
            let col = tcol(k);
            for (i, a) in scenario.agents.iter().enumerate() {
                let Some(s) = trace.agents[k][i] else { continue };
                if !ext.contains(s.pos) {
                    continue;
                }
                let fp = a.footprint(&s);
                chart.draw_series(std::iter::once(Polygon::new(closed(&fp), col.mix(0.9).filled()))).map_err(pe)?;
                chart.draw_series(std::iter::once(PathElement::new(closed(&fp), WHITE.stroke_width(1)))).map_err(pe)?;
                labelled[i] = true;
            }
            let fp = trace.steps[k].state.pose.corners(&trace.body);
            chart.draw_series(std::iter::once(Polygon::new(closed(&fp), col.mix(0.9).filled()))).map_err(pe)?;
            chart.draw_series(std::iter::once(PathElement::new(closed(&fp), EGO_GREEN.stroke_width(2)))).map_err(pe)?;
        }
        // Agent ids at their first sampled footprint in view.
        for (i, a) in scenario.agents.iter().enumerate().filter(|(i, _)| labelled[*i]) {
            let first = samples.iter().find_map(|&k| trace.agents[k][i].filter(|s| ext.contains(s.pos)));
            if let Some(s) = first {
                chart
                    .draw_series(std::iter::once(Text::new(
                        a.id.clone(),
                        (s.pos.x + a.length / 2.0 + 0.5, s.pos.y + a.width / 2.0 + 0.5),
                        ("sans-serif", 12).into_font().color(&WHITE),
                    )))
                    .map_err(pe)?;
            }
        }
        let c0 = trace.centre(0);
        chart
            .draw_series(std::iter::once(Text::new(
                "ego".to_string(),
                (c0.x - trace.body.length, c0.y + 2.0),
                ("sans-serif", 12).into_font().color(&EGO_GREEN),
            )))
            .map_err(pe)?;
        let mut closest_text = "no agents".to_string();
        if let Some((k, i)) = closest_approach(trace) {
            let s = trace.agents[k][i].expect("the closest approach is to an agent present at that step");
            let a = &scenario.agents[i];
            let red = RGBColor(255, 40, 40);
            let ego = trace.steps[k].state.pose.corners(&trace.body);
            let other = box_corners(s.pos, s.yaw, a.length, a.width);
            for fp in [&ego, &other] {
                chart.draw_series(std::iter::once(PathElement::new(closed(fp), red.stroke_width(3)))).map_err(pe)?;
            }
            let c = trace.centre(k);
            chart
                .draw_series(DashedLineSeries::new(vec![(c.x, c.y), (s.pos.x, s.pos.y)], 4, 3, red.stroke_width(2)))
                .map_err(pe)?;
            closest_text = format!(
                "closest approach: {:.2} m to {} at {:.1} s",
                trace.steps[k].min_distance, a.id, trace.steps[k].t
            );
            // The distance and time are in the legend: a red label over the footprints there
            // was unreadable.
        }
        if let Some(col) = &report.collision {
            if let Some(s) = trace.steps.iter().find(|s| (s.t - col.t).abs() < 1e-9) {
                let c = s.state.pose.centre(&trace.body);
                chart.draw_series(std::iter::once(Cross::new((c.x, c.y), 8, RED.stroke_width(3)))).map_err(pe)?;
            }
        }
        draw_legend(&legend, &samples.iter().map(|&k| (trace.steps[k].t, tcol(k))).collect::<Vec<_>>(), interval)?;
        legend
            .draw(&Text::new(closest_text, (10, 128), ("sans-serif", 12).into_font().color(&RGBColor(200, 20, 20))))
            .map_err(pe)?;
        let t: Vec<f64> = trace.steps.iter().map(|s| s.t).collect();
        let col = |f: &dyn Fn(&crate::sim::StepLog) -> f64| trace.steps.iter().map(f).collect::<Vec<f64>>();
        panel(&rows[0], "speed", "m/s", &t, &col(&|s| s.state.v), RGBColor(30, 90, 200))?;
        panel(&rows[1], "acceleration", "m/s^2", &t, &col(&|s| s.accel), RGBColor(200, 80, 30))?;
        panel(&rows[2], "steering angle", "rad", &t, &col(&|s| s.state.steer), RGBColor(40, 150, 60))?;
        panel(&rows[3], "footprint risk (agents)", "risk", &t, &col(&|s| s.agent_risk), RGBColor(150, 30, 150))?;
        panel(
            &rows[4],
            "distance to nearest agent",
            "m",
            &t,
            &col(&|s| s.min_distance.min(50.0)),
            RGBColor(200, 30, 30),
        )?;
        root.present().map_err(pe)?;
    }
    Ok(super::halo_labels(&splice(&svg, &pending)))
}

/// The time legend: one swatch per sampled time, and what the outlines mean.
fn draw_legend(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    samples: &[(f64, RGBColor)],
    interval: f64,
) -> anyhow::Result<()> {
    let font = ("sans-serif", 12).into_font();
    area.draw(&Text::new(format!("footprints every {interval} s, coloured by time:"), (10, 10), font.clone()))
        .map_err(pe)?;
    let n = samples.len().max(1) as i32;
    let (x0, width) = (10, 370);
    let sw = (width / n).max(8);
    for (j, (t, c)) in samples.iter().enumerate() {
        let x = x0 + j as i32 * sw;
        area.draw(&Rectangle::new([(x, 30), (x + sw - 2, 48)], c.filled())).map_err(pe)?;
        let label = if interval < 1.0 { format!("{t:.1}") } else { format!("{t:.0}") };
        area.draw(&Text::new(label, (x + 2, 52), ("sans-serif", 11).into_font())).map_err(pe)?;
    }
    area.draw(&Text::new("t [s]", (x0 + n * sw + 4, 34), ("sans-serif", 11).into_font())).map_err(pe)?;
    let grey = RGBColor(120, 120, 120);
    area.draw(&Rectangle::new([(10, 76), (34, 88)], grey.filled())).map_err(pe)?;
    area.draw(&Rectangle::new([(10, 76), (34, 88)], EGO_GREEN.stroke_width(2))).map_err(pe)?;
    area.draw(&Text::new("ego (green outline)", (40, 76), font.clone())).map_err(pe)?;
    area.draw(&Rectangle::new([(190, 76), (214, 88)], RGBColor(50, 50, 56).filled())).map_err(pe)?;
    area.draw(&Rectangle::new([(190, 76), (214, 88)], WHITE.stroke_width(1))).map_err(pe)?;
    area.draw(&Text::new("agents (white outline, id)", (220, 76), font.clone())).map_err(pe)?;
    area.draw(&Rectangle::new([(10, 100), (34, 112)], RGBColor(255, 40, 40).stroke_width(3))).map_err(pe)?;
    area.draw(&Text::new("closest approach (both footprints)", (40, 100), font)).map_err(pe)?;
    Ok(())
}
