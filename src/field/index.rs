//! A bucket index over every tube segment of a field (all MAF modes and RPF lanes), so that a
//! point query tests only the few segments whose rectangles reach its bucket instead of every
//! segment of every mode. Results are identical to the per-tube search: a bucket lists every
//! segment whose rectangle meets it, in (tube, segment) order.

use crate::geometry::{Aabb, Vec2};

use super::grid::Grid;
use super::tube::{Foot, Seg, Tube};

/// Bucket size [m]: smaller buckets list fewer segments that do not reach the query, larger
/// ones are faster to fill (3 m: with the buckets cut to the ego's reach, a planning cycle on the
/// corpus' dense highway and MONA files took a fifth less time than at 1.5 m, and the same on
/// small scenes; 5 m was slower on small scenes).
const BUCKET: f64 = 3.0;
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
    /// Whether the buckets cover every segment (no query window cut them): a point outside
    /// them then lies in no tube.
    complete: bool,
}

impl SegmentIndex {
    /// The index of `tubes`, its buckets cut to `window` when one is given (the area the
    /// queries will come from: a planning cycle asks only near the ego, and a scene's tubes
    /// can span kilometres); [`SegmentIndex::covers`] tells which points it answers.
    pub fn new<'a>(tubes: impl Iterator<Item = &'a Tube> + Clone, window: Option<Aabb>) -> SegmentIndex {
        let mut all = Aabb::empty();
        for t in tubes.clone() {
            if !t.segs.is_empty() {
                all.include(t.aabb().min);
                all.include(t.aabb().max);
            }
        }
        let ext = window.map_or(all, |w| all.intersection(&w));
        let complete = window.is_none_or(|w| all.is_empty() || (w.contains(all.min) && w.contains(all.max)));
        if ext.is_empty() {
            return SegmentIndex {
                buckets: Grid { x0: 0.0, y0: 0.0, resolution: BUCKET, nx: 0, ny: 0 },
                start: vec![0],
                items: vec![],
                segs: vec![],
                first: vec![],
                complete,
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
        // The segments reaching the buckets (all of them without a window), grown; the buckets
        // reach less than two bucket sizes beyond `ext`. One scan gives (bucket, segment) pairs
        // in segment order, and a stable counting sort by bucket keeps each bucket's list in
        // (tube, segment) order.
        let reached = ext.expanded(2.0 * size);
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(16 * segs.len());
        for (g, sg) in segs.iter().enumerate() {
            let sg = sg.grown(half_diagonal);
            if complete || sg.aabb().meets(&reached) {
                sg.scan(&buckets, |i, j| {
                    let b = j * nx + i;
                    count[b + 1] += 1;
                    pairs.push((b as u32, g as u32));
                });
            }
        }
        for b in 0..buckets.len() {
            count[b + 1] += count[b];
        }
        let mut fill = count.clone();
        let mut items = vec![(0, 0); pairs.len()];
        for &(b, g) in &pairs {
            items[fill[b as usize] as usize] = (owner[g as usize], g);
            fill[b as usize] += 1;
        }
        SegmentIndex { buckets, start: count, items, segs, first, complete }
    }

    /// Whether [`SegmentIndex::for_each_foot`] answers at `p`: inside the buckets, or anywhere
    /// when no window cut them.
    #[inline]
    pub fn covers(&self, p: Vec2) -> bool {
        self.complete || self.bucket(p).is_some()
    }

    #[inline]
    fn bucket(&self, p: Vec2) -> Option<usize> {
        let g = &self.buckets;
        let (fx, fy) = ((p.x - g.x0) / g.resolution, (p.y - g.y0) / g.resolution);
        if !(fx >= 0.0 && fy >= 0.0) || fx >= g.nx as f64 || fy >= g.ny as f64 {
            return None;
        }
        Some(fy as usize * g.nx + fx as usize)
    }

    /// Calls `f(tube, foot)` for every tube covering `p`, with the foot `Tube::nearest` gives
    /// (ties to the earlier segment); only where [`SegmentIndex::covers`] `p`.
    #[inline]
    pub fn for_each_foot(&self, p: Vec2, mut f: impl FnMut(usize, &Foot)) {
        let Some(b) = self.bucket(p) else { return };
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
