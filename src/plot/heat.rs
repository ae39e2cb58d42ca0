//! The field as a reader wants it: the agents' risk (MAF + VRF) as the heat, the road field
//! (RPF) as a muted grey layer under it, each one raster; colour bars with units; and the map
//! extent fitted to the road and the agents.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::raster::{placeholder, Pending, Raster, Window};
use super::{colormap, pe, MapChart};
use crate::field::{Grid, Layers};
use crate::geometry::{Aabb, Vec2};

/// Grey of off-road cells (the road field saturates there).
pub const OFF_ROAD: [u8; 3] = [34, 34, 40];
/// Greys of on-road cells, from no road field to the on-road maximum.
const ROAD_LOW: f64 = 112.0;
const ROAD_HIGH: f64 = 66.0;

/// Fraction of the colour scale over which the heat fades in from transparent.
const FADE: f64 = 0.3;

/// The grey of road field `v` on a scale topping at `vmax` (on-road).
pub fn road_grey(v: f64, vmax: f64) -> u8 {
    let s = if vmax > 0.0 { (v / vmax).clamp(0.0, 1.0) } else { 0.0 };
    (ROAD_LOW + (ROAD_HIGH - ROAD_LOW) * s).round() as u8
}

/// The heat colour of colour-scale position `s` in [0, 1] with its opacity (transparent at 0,
/// opaque from [`FADE`] on).
pub fn heat_rgba(s: f64) -> [u8; 4] {
    let c = colormap(s);
    let a = (s / FADE).clamp(0.0, 1.0);
    [c.0, c.1, c.2, (a * 255.0).round() as u8]
}

/// The agents' risk of every cell (MAF + VRF).
pub fn agents_risk(layers: &Layers) -> Vec<f64> {
    layers.maf.iter().zip(&layers.vrf).map(|(a, b)| a + b).collect()
}

/// The largest value of `values` on cells with `keep`.
pub fn max_where(values: &[f64], keep: &[bool]) -> f64 {
    values.iter().zip(keep).filter(|(_, &k)| k).map(|(v, _)| *v).fold(0.0, f64::max)
}

/// The colour-scale tops of one field picture.
#[derive(Debug, Clone, Copy)]
pub struct Scales {
    /// Top of the agents' risk scale (its largest value in view).
    pub heat: f64,
    /// Top of the road field's grey scale (its largest on-road value in view).
    pub road: f64,
}

/// The road layer: off-road cells dark, on-road cells grey by the road field.
pub fn road_raster(grid: &Grid, win: &Window, rpf: &[f64], inside: &[bool], vmax: f64) -> Raster {
    win.raster(grid, |c| {
        if inside[c] {
            let g = road_grey(rpf[c], vmax);
            [g, g, g.saturating_add(6), 255]
        } else {
            [OFF_ROAD[0], OFF_ROAD[1], OFF_ROAD[2], 255]
        }
    })
}

/// The heat layer of the agents' risk `values` (transparent where there is none).
pub fn heat_raster(grid: &Grid, win: &Window, values: &[f64], vmax: f64) -> Raster {
    win.raster(grid, |c| heat_rgba(super::color_scale(values[c], vmax)))
}

/// Draws the road layer and the agents' heat of `layers` (placeholders; see
/// [`super::raster::splice`]) over the part of the grid in `view`, and returns them with the
/// colour-scale tops.
pub fn draw_field(
    chart: &mut MapChart<'_, '_>,
    layers: &Layers,
    inside: &[bool],
    view: &Aabb,
    pending: &mut Vec<Pending>,
) -> anyhow::Result<Scales> {
    let grid = &layers.grid;
    let win = Window::of(grid, view);
    let keep: Vec<bool> = (0..grid.len())
        .map(|c| {
            let (i, j) = (c % grid.nx, c / grid.nx);
            i >= win.i0 && i < win.i0 + win.nx && j >= win.j0 && j < win.j0 + win.ny
        })
        .collect();
    let risk = agents_risk(layers);
    let on_road: Vec<bool> = keep.iter().zip(inside).map(|(k, i)| *k && *i).collect();
    let scales = Scales { heat: max_where(&risk, &keep), road: max_where(&layers.rpf, &on_road) };
    let world = win.extent(grid);
    let road = road_raster(grid, &win, &layers.rpf, inside, scales.road);
    let k = pending.len();
    pending.push(placeholder(chart, &road, &world, k, "road-layer")?);
    let heat = heat_raster(grid, &win, &risk, scales.heat);
    pending.push(placeholder(chart, &heat, &world, k + 1, "heat-layer")?);
    Ok(scales)
}

/// The view of a field picture: the road and the agents (`points`) inside `grid`, with a margin,
/// within the grid; the whole grid without a map or when nothing is in it.
pub fn fit_extent(grid: &Grid, inside: &[bool], points: &[Vec2], margin: f64) -> Aabb {
    let full = grid.extent();
    let mut b = Aabb::empty();
    for (c, _) in inside.iter().enumerate().filter(|(_, &i)| i) {
        b.include(grid.center(c % grid.nx, c / grid.nx));
    }
    if b.is_empty() || inside.iter().all(|&i| i) {
        return full;
    }
    for p in points.iter().filter(|p| full.contains(**p)) {
        b.include(*p);
    }
    let b = b.expanded(margin);
    let mut out = Aabb::empty();
    out.include(Vec2::new(b.min.x.max(full.min.x), b.min.y.max(full.min.y)));
    out.include(Vec2::new(b.max.x.min(full.max.x), b.max.y.min(full.max.y)));
    out
}

/// `[xmin, ymin, xmax, ymax]` as a box.
pub fn extent_of(e: [f64; 4]) -> Aabb {
    Aabb::of([Vec2::new(e[0], e[1]), Vec2::new(e[2], e[3])])
}

/// Colour bars for the agents' risk (square-root scale, 0 to `scales.heat`) and the road field
/// (grey, 0 to `scales.road`) in `area`, one above the other or, in an area at least 280 px
/// wide, side by side.
pub fn draw_colorbars(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    scales: Scales,
    pending: &mut Vec<Pending>,
) -> anyhow::Result<()> {
    // Stacked in a narrow column, side by side in a wide cell.
    let (w, h) = area.dim_in_pixel();
    let (top, bottom) =
        if w >= 280 { area.split_horizontally(w / 2) } else { area.split_vertically((h as f64 * 0.62) as u32) };
    let n = 128;
    let heat = {
        let mut r = Raster::new(1, n);
        for y in 0..n {
            let s = 1.0 - (y as f64 + 0.5) / n as f64;
            let c = colormap(s);
            r.set(0, y, [c.0, c.1, c.2, 255]);
        }
        r
    };
    // Square-root scale: bar position s shows value vmax * s^2.
    bar(&top, "agents' risk", "MAF + VRF [-]", scales.heat, true, &heat, pending)?;
    let road = {
        let mut r = Raster::new(1, n);
        for y in 0..n {
            let g = road_grey(1.0 - (y as f64 + 0.5) / n as f64, 1.0);
            r.set(0, y, [g, g, g.saturating_add(6), 255]);
        }
        r
    };
    bar(&bottom, "road field", "RPF [-], off-road dark", scales.road, false, &road, pending)?;
    Ok(())
}

fn bar(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    title: &str,
    unit: &str,
    vmax: f64,
    sqrt: bool,
    raster: &Raster,
    pending: &mut Vec<Pending>,
) -> anyhow::Result<()> {
    let top = vmax.max(1e-9);
    let (lo, hi) = if sqrt { (0.0, top.sqrt()) } else { (0.0, top) };
    // The title with room below it for the top tick label (a chart caption sits on it).
    let (aw, _) = area.dim_in_pixel();
    let centre = Pos::new(HPos::Center, VPos::Top);
    area.draw(&Text::new(title, (aw as i32 / 2, 6), ("sans-serif", 13).into_font().color(&BLACK).pos(centre)))
        .map_err(pe)?;
    let mut chart = ChartBuilder::on(area)
        .margin_top(30)
        .margin_bottom(12)
        .margin_right(52)
        .margin_left(4)
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(pe)?;
    let digits = if top < 10.0 {
        2
    } else if top < 100.0 {
        1
    } else {
        0
    };
    let fmt = move |v: &f64| {
        let x = if sqrt { v * v } else { *v };
        format!("{x:.digits$}")
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_style(("sans-serif", 11))
        .y_label_formatter(&fmt)
        .y_desc(unit)
        .axis_desc_style(("sans-serif", 11))
        .draw()
        .map_err(pe)?;
    let world = Aabb::of([Vec2::new(0.0, lo), Vec2::new(1.0, hi)]);
    let k = pending.len();
    pending.push(placeholder(&mut chart, raster, &world, k, "colorbar")?);
    Ok(())
}
