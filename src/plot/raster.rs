//! Raster layers embedded in the SVGs: a grid of cells becomes one PNG (exact cell colours, one
//! pixel per cell) inside an `<image>` drawn with `image-rendering: pixelated`, so browsers show
//! no seams between cells and the files stay small. Vector overlays are drawn by plotters on top.
//!
//! plotters has no raster element of its own that we can style, so a layer is drawn as a
//! placeholder text at its place in the drawing order ([`placeholder`]) and the finished SVG
//! text has the placeholders replaced by the images ([`splice`]).

use plotters::prelude::*;

use super::{pe, MapChart};
use crate::field::Grid;
use crate::geometry::Aabb;

/// An RGBA image, rows from the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    pub width: usize,
    pub height: usize,
    pub rgba: Vec<u8>,
}

impl Raster {
    /// A transparent image.
    pub fn new(width: usize, height: usize) -> Raster {
        Raster { width, height, rgba: vec![0; width * height * 4] }
    }

    /// Sets pixel (x, y from the top).
    pub fn set(&mut self, x: usize, y: usize, c: [u8; 4]) {
        let k = (y * self.width + x) * 4;
        self.rgba[k..k + 4].copy_from_slice(&c);
    }

    /// The image as PNG bytes (RGBA, 8 bit; deterministic: the same image gives the same bytes).
    pub fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width.max(1) as u32, self.height.max(1) as u32);
            enc.set_color(png::ColorType::Rgba);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::High);
            let mut w = enc.write_header().expect("PNG header into memory");
            if self.width == 0 || self.height == 0 {
                w.write_image_data(&[0, 0, 0, 0]).expect("PNG data into memory");
            } else {
                w.write_image_data(&self.rgba).expect("PNG data into memory");
            }
        }
        out
    }

    /// An SVG `<image>` showing this raster over the pixel rectangle (x, y, w, h).
    pub fn element(&self, x: f64, y: f64, w: f64, h: f64, class: &str) -> String {
        format!(
            r#"<image class="{class}" x="{x:.2}" y="{y:.2}" width="{w:.2}" height="{h:.2}" preserveAspectRatio="none" style="image-rendering:pixelated" image-rendering="pixelated" href="data:image/png;base64,{}"/>"#,
            base64(&self.png())
        )
    }
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// The cells of `grid` inside `extent` (whole cells, at least one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub i0: usize,
    pub j0: usize,
    pub nx: usize,
    pub ny: usize,
}

impl Window {
    pub fn of(grid: &Grid, extent: &Aabb) -> Window {
        let r = grid.resolution;
        let clamp = |v: f64, n: usize| (v.max(0.0) as usize).min(n);
        let i0 = clamp(((extent.min.x - grid.x0) / r + 1e-9).floor(), grid.nx - 1);
        let j0 = clamp(((extent.min.y - grid.y0) / r + 1e-9).floor(), grid.ny - 1);
        let i1 = clamp(((extent.max.x - grid.x0) / r - 1e-9).ceil(), grid.nx).max(i0 + 1);
        let j1 = clamp(((extent.max.y - grid.y0) / r - 1e-9).ceil(), grid.ny).max(j0 + 1);
        Window { i0, j0, nx: i1 - i0, ny: j1 - j0 }
    }

    /// The world rectangle the window's cells cover.
    pub fn extent(&self, grid: &Grid) -> Aabb {
        let r = grid.resolution;
        let mut a = Aabb::empty();
        a.include(crate::geometry::Vec2::new(grid.x0 + self.i0 as f64 * r, grid.y0 + self.j0 as f64 * r));
        a.include(crate::geometry::Vec2::new(
            grid.x0 + (self.i0 + self.nx) as f64 * r,
            grid.y0 + (self.j0 + self.ny) as f64 * r,
        ));
        a
    }

    /// The raster of the window, `color(cell index)` per cell (image rows from the top).
    pub fn raster(&self, grid: &Grid, color: impl Fn(usize) -> [u8; 4]) -> Raster {
        let mut img = Raster::new(self.nx, self.ny);
        for y in 0..self.ny {
            let j = self.j0 + self.ny - 1 - y;
            for x in 0..self.nx {
                img.set(x, y, color(j * grid.nx + self.i0 + x));
            }
        }
        img
    }
}

fn marker(k: usize) -> String {
    format!("@@raster-{k}@@")
}

/// A raster waiting to be spliced into the SVG text.
pub struct Pending {
    pub element: String,
}

/// Draws a placeholder for `raster` covering the world rectangle `world` of `chart` and returns
/// what [`splice`] puts there. `k` numbers the placeholders of one picture.
pub fn placeholder(
    chart: &mut MapChart<'_, '_>,
    raster: &Raster,
    world: &Aabb,
    k: usize,
    class: &str,
) -> anyhow::Result<Pending> {
    let (x0, y0) = chart.backend_coord(&(world.min.x, world.max.y));
    let (x1, y1) = chart.backend_coord(&(world.max.x, world.min.y));
    // The plotting area clips the image: the window may reach a little past the view.
    let (px, py) = chart.plotting_area().get_pixel_range();
    let (cx0, cx1) = (x0.max(px.start), x1.min(px.end));
    let (cy0, cy1) = (y0.max(py.start), y1.min(py.end));
    let area = chart.plotting_area().strip_coord_spec();
    area.draw(&Text::new(marker(k), (0, 0), ("sans-serif", 1))).map_err(pe)?;
    // Where the raster's world rectangle lies in pixels, for readers of the picture (the tests
    // map world points to screenshot pixels with it).
    let at = format!(
        r#" data-world="{:.3} {:.3} {:.3} {:.3}" data-px="{x0} {y0} {x1} {y1}""#,
        world.min.x, world.min.y, world.max.x, world.max.y
    );
    let element = if (cx0, cx1, cy0, cy1) == (x0, x1, y0, y1) {
        raster.element(x0 as f64, y0 as f64, (x1 - x0) as f64, (y1 - y0) as f64, class).replacen(
            "<image",
            &format!("<image{at}"),
            1,
        )
    } else {
        format!(
            r#"<svg{at} x="{cx0}" y="{cy0}" width="{}" height="{}" viewBox="{} {} {} {}" overflow="hidden">{}</svg>"#,
            cx1 - cx0,
            cy1 - cy0,
            cx0 - x0,
            cy0 - y0,
            cx1 - cx0,
            cy1 - cy0,
            raster.element(0.0, 0.0, (x1 - x0) as f64, (y1 - y0) as f64, class)
        )
    };
    Ok(Pending { element })
}

/// Replaces placeholder `k` with `pending[k]` in the SVG text plotters wrote.
pub fn splice(svg: &str, pending: &[Pending]) -> String {
    let mut out = svg.to_string();
    for (k, p) in pending.iter().enumerate() {
        let m = marker(k);
        let Some(at) = out.find(&m) else { continue };
        let start = out[..at].rfind("<text").unwrap_or(at);
        let end = out[at..].find("</text>").map_or(at + m.len(), |e| at + e + "</text>".len());
        out.replace_range(start..end, &p.element);
    }
    out
}
