//! A bucket index over every tube segment of a field (all MAF modes and RPF lanes), so that a
//! point query tests only the few segments whose rectangles reach its bucket instead of every
//! segment of every mode. Results are identical to the per-tube search: a bucket lists every
//! segment whose rectangle meets it, in (tube, segment) order.

use crate::geometry::Vec2;

use super::grid::Grid;
use super::tube::{Foot, Seg, Tube};

/// Bucket size [m]: smaller buckets list fewer segments that do not reach the query (1.5 m: a
/// tenth fewer instructions per planning cycle than 3 m, at four times the buckets).
const BUCKET: f64 = 1.5;
/// Most buckets: a field over a larger area (a map of many kilometres) gets larger buckets, so
/// the index stays within a few tens of megabytes; the results do not depend on the size.
const MAX_BUCKETS: f64 = 4e6;

/// The segments reaching each bucket, in compressed rows.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentIndex {
    buckets: Grid,
    /// `items[start[b]..start[b + 1]]` are bucket b's (tube, global segment) pairs.
    start: Vec<u32>,
    items: Vec<(u32, u32)>,
    /// Copies of every tube's segments, tube after tube, so a query reads them contiguously.
    segs: Vec<Seg>,
    /// Global index of each tube's first segment.
    first: Vec<u32>,
}

impl SegmentIndex {
    pub fn new<'a>(tubes: impl Iterator<Item = &'a Tube> + Clone) -> SegmentIndex {
        let mut ext = crate::geometry::Aabb::empty();
        for t in tubes.clone() {
            if !t.segs.is_empty() {
                ext.include(t.aabb().min);
                ext.include(t.aabb().max);
            }
        }
        if ext.is_empty() {
            return SegmentIndex {
                buckets: Grid { x0: 0.0, y0: 0.0, resolution: BUCKET, nx: 0, ny: 0 },
                start: vec![0],
                items: vec![],
                segs: vec![],
                first: vec![],
            };
        }
        let (w, h) = (ext.max.x - ext.min.x, ext.max.y - ext.min.y);
        let size = BUCKET.max(((w + BUCKET) * (h + BUCKET) / MAX_BUCKETS).sqrt());
        let nx = (w / size).ceil() as usize + 1;
        let ny = (h / size).ceil() as usize + 1;
        let buckets = Grid { x0: ext.min.x, y0: ext.min.y, resolution: size, nx, ny };
        // A bucket meets a rectangle only if its centre lies within half a diagonal of it.
        let half_diagonal = size * std::f64::consts::FRAC_1_SQRT_2;
        let mut segs = Vec::new();
        let mut first = Vec::new();
        for t in tubes {
            first.push(segs.len() as u32);
            segs.extend_from_slice(&t.segs);
        }
        let mut owner = Vec::with_capacity(segs.len());
        for (t, w) in first.iter().enumerate() {
            let end = first.get(t + 1).copied().unwrap_or(segs.len() as u32);
            owner.extend(std::iter::repeat_n(t as u32, (end - w) as usize));
        }
        let mut count = vec![0u32; buckets.len() + 1];
        let each = |f: &mut dyn FnMut(usize, u32, u32)| {
            for (g, sg) in segs.iter().enumerate() {
                sg.grown(half_diagonal).scan(&buckets, |i, j| f(j * nx + i, owner[g], g as u32));
            }
        };
        each(&mut |b, _, _| count[b + 1] += 1);
        for b in 0..buckets.len() {
            count[b + 1] += count[b];
        }
        let mut fill = count.clone();
        let mut items = vec![(0, 0); count[buckets.len()] as usize];
        each(&mut |b, t, k| {
            items[fill[b] as usize] = (t, k);
            fill[b] += 1;
        });
        SegmentIndex { buckets, start: count, items, segs, first }
    }

    /// Calls `f(tube, foot)` for every tube covering `p`, with the foot `Tube::nearest` gives
    /// (ties to the earlier segment).
    #[inline]
    pub fn for_each_foot(&self, p: Vec2, mut f: impl FnMut(usize, &Foot)) {
        let g = &self.buckets;
        let (fx, fy) = ((p.x - g.x0) / g.resolution, (p.y - g.y0) / g.resolution);
        if !(fx >= 0.0 && fy >= 0.0) || fx >= g.nx as f64 || fy >= g.ny as f64 {
            return;
        }
        let b = fy as usize * g.nx + fx as usize;
        let items = &self.items[self.start[b] as usize..self.start[b + 1] as usize];
        let mut current: Option<(u32, Foot)> = None;
        for &(t, k) in items {
            if let Some((ct, foot)) = current.take_if(|(ct, _)| *ct != t) {
                f(ct as usize, &foot);
            }
            if let Some((along, d2)) = self.segs[k as usize].foot(p) {
                let seg = (k - self.first[t as usize]) as usize;
                match &mut current {
                    Some((_, best)) if d2 >= best.d2 => {}
                    _ => current = Some((t, Foot { seg, along, d2 })),
                }
            }
        }
        if let Some((ct, foot)) = current {
            f(ct as usize, &foot);
        }
    }
}
