//! A bucket index over every tube segment of a field (all MAF modes and RPF lanes), so that a
//! point query tests only the few segments whose rectangles reach its bucket instead of every
//! segment of every mode. Results are identical to the per-tube search: a bucket lists every
//! segment whose rectangle meets it, in (tube, segment) order.
//!
//! An index cut to a window (a planning cycle's, around the ego) fills a bucket's list on the
//! bucket's first query: the cycle's queries follow the ego's candidate paths and touch a few
//! hundred buckets, while filling every bucket of the window scanned every segment of every
//! predicted mode (a quarter of a cycle on the corpus' dense highway files). The lazy lists are
//! found from coarse cells of chunks of consecutive segments, and hold the same segments in the
//! same order as the eager ones, so both answer alike.
//!
//! A list is kept as runs, one per tube, each with the largest end station of its segments: a
//! query that counts a tube's feet only from some station on (a MAF mode at a prediction time
//! starts where its agent has got to) passes over a run that ends before it without testing its
//! segments. The nearest foot of such a run lies behind that station too, so the answers are
//! the same as testing it.

use std::sync::OnceLock;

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
/// Consecutive segments of a tube grouped under one box for finding a lazy bucket's segments.
const CHUNK: usize = 8;
/// Side of a coarse cell of the lazy index, in buckets.
const COARSE: usize = 8;

/// The segments reaching each bucket, in compressed rows.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentIndex {
    buckets: Grid,
    lists: Lists,
    /// Copies of every tube's segments, tube after tube, so a query reads them contiguously.
    segs: Vec<Seg>,
    /// Global index of each tube's first segment.
    first: Vec<u32>,
    /// Whether the buckets cover every segment (no query window cut them): a point outside
    /// them then lies in no tube.
    complete: bool,
}

/// A bucket's (tube, global segment) pairs.
type Entry = (u32, u32);

/// One tube's entries in a bucket's list: the list's segment ids up to `end` (from the previous
/// run's end), and the largest end station (`s0 + len`) among those segments.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    tube: u32,
    end: u32,
    max_end: f64,
}

/// Each bucket's runs.
#[derive(Debug, Clone, PartialEq)]
enum Lists {
    /// Filled at build: `runs[start[b]..start[b + 1]]` are bucket b's, their ends indexing `segs`
    /// (the buckets' segment ids one after another).
    Eager { start: Vec<u32>, runs: Vec<Run>, segs: Vec<u32> },
    /// Filled on each bucket's first query.
    Lazy(Box<Lazy>),
}

/// A lazily filled bucket's runs, their ends indexing its `segs`.
#[derive(Debug, Clone, PartialEq)]
struct List {
    runs: Box<[Run]>,
    segs: Box<[u32]>,
}

/// The lazy lists, and the coarse cells their fill searches.
#[derive(Debug, Clone, PartialEq)]
struct Lazy {
    lists: Vec<OnceLock<List>>,
    /// Coarse cells over the buckets ([`COARSE`] buckets a side).
    cells: Grid,
    /// `chunk_ids[start[c]..start[c + 1]]`: the chunks whose box meets cell c, in chunk order.
    start: Vec<u32>,
    chunk_ids: Vec<u32>,
    chunks: Vec<Chunk>,
    /// Half a bucket's diagonal: a bucket meets a rectangle only if its centre lies this close.
    half_diagonal: f64,
}

/// Up to [`CHUNK`] consecutive segments of one tube (global indices `first..end`), with the box
/// of their rectangles grown by half a bucket's diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Chunk {
    tube: u32,
    first: u32,
    end: u32,
    aabb: Aabb,
}

impl SegmentIndex {
    /// The index of `tubes`, its buckets cut to `window` when one is given (the area the
    /// queries will come from: a planning cycle asks only near the ego, and a scene's tubes
    /// can span kilometres) and then filled lazily; [`SegmentIndex::covers`] tells which points
    /// it answers.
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
                lists: Lists::Eager { start: vec![0], runs: vec![], segs: vec![] },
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
        let lists = if window.is_some() {
            Lists::Lazy(Box::new(Lazy::new(&buckets, &segs, &first, ext.expanded(2.0 * size), half_diagonal)))
        } else {
            eager_lists(&buckets, &segs, &first, half_diagonal)
        };
        SegmentIndex { buckets, lists, segs, first, complete }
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

    /// Calls `f(tube, foot, from)` for every tube covering `p`, with the foot `Tube::nearest`
    /// gives (ties to the earlier segment), in tube order; only where [`SegmentIndex::covers`]
    /// `p`. `from(tube)` is the station before which the caller counts the tube's feet for
    /// nothing (`f64::NEG_INFINITY`: none): a tube whose segments here all end before it is
    /// passed over, since its nearest foot lies there too.
    #[inline]
    pub fn for_each_foot(&self, p: Vec2, mut from: impl FnMut(usize) -> f64, mut f: impl FnMut(usize, &Foot, f64)) {
        let Some(b) = self.bucket(p) else { return };
        let (runs, ids, mut begin) = match &self.lists {
            Lists::Eager { start, runs, segs } => {
                let (lo, hi) = (start[b] as usize, start[b + 1] as usize);
                (&runs[lo..hi], &segs[..], if lo == 0 { 0 } else { runs[lo - 1].end })
            }
            Lists::Lazy(lazy) => {
                let list = lazy.list(&self.buckets, &self.segs, b);
                (&list.runs[..], &list.segs[..], 0)
            }
        };
        for run in runs {
            let ks = &ids[begin as usize..run.end as usize];
            begin = run.end;
            let t = run.tube as usize;
            let station = from(t);
            if run.max_end < station {
                continue;
            }
            let first = self.first[t];
            let mut best: Option<Foot> = None;
            for &k in ks {
                if let Some((along, d2)) = self.segs[k as usize].foot(p) {
                    if best.is_none_or(|b| d2 < b.d2) {
                        best = Some(Foot { seg: (k - first) as usize, along, d2 });
                    }
                }
            }
            if let Some(foot) = best {
                f(t, &foot, station);
            }
        }
    }
}

/// Appends the runs of one bucket's `entries` (in (tube, segment) order) to `runs` and their
/// segment ids to `ids` (the runs' ends index `ids`).
fn push_runs(segs: &[Seg], entries: impl Iterator<Item = Entry>, runs: &mut Vec<Run>, ids: &mut Vec<u32>) {
    let start = runs.len();
    for (t, k) in entries {
        let sg = &segs[k as usize];
        // A foot's station is at most s0 + len (its distance along is clamped to the segment).
        let end = sg.s0 + sg.len;
        ids.push(k);
        let offset = ids.len() as u32;
        let ours = runs.len() > start;
        match runs.last_mut() {
            Some(r) if ours && r.tube == t => {
                r.end = offset;
                r.max_end = r.max_end.max(end);
            }
            _ => runs.push(Run { tube: t, end: offset, max_end: end }),
        }
    }
}

/// Every bucket's list (an index without a window: every segment reaches some bucket). One scan
/// of the grown segments gives (bucket, segment) pairs in segment order, and a stable counting
/// sort by bucket keeps each bucket's list in (tube, segment) order.
fn eager_lists(buckets: &Grid, segs: &[Seg], first: &[u32], half_diagonal: f64) -> Lists {
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(16 * segs.len());
    for (g, sg) in segs.iter().enumerate() {
        sg.grown(half_diagonal).scan(buckets, |i, j| pairs.push(((j * buckets.nx + i) as u32, g as u32)));
    }
    let (start, by_bucket) = by_bin(buckets.len(), &pairs);
    let owner: Vec<u32> = tube_ranges(first, segs.len()).flat_map(|(t, r)| r.map(move |_| t)).collect();
    let (mut run_start, mut runs, mut ids) = (Vec::with_capacity(buckets.len() + 1), Vec::new(), Vec::new());
    run_start.push(0);
    for b in 0..buckets.len() {
        let items = &by_bucket[start[b] as usize..start[b + 1] as usize];
        push_runs(segs, items.iter().map(|&g| (owner[g as usize], g)), &mut runs, &mut ids);
        run_start.push(runs.len() as u32);
    }
    Lists::Eager { start: run_start, runs, segs: ids }
}

/// A stable counting sort of (bin, value) pairs by bin: `values[start[b]..start[b + 1]]` are bin
/// b's values, in the pairs' order.
fn by_bin(bins: usize, pairs: &[(u32, u32)]) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; bins + 1];
    for &(b, _) in pairs {
        start[b as usize + 1] += 1;
    }
    for b in 0..bins {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut values = vec![0; pairs.len()];
    for &(b, v) in pairs {
        values[fill[b as usize] as usize] = v;
        fill[b as usize] += 1;
    }
    (start, values)
}

/// Each tube with the global indices of its segments (`first` the tubes' first, `n` segments in all).
fn tube_ranges(first: &[u32], n: usize) -> impl Iterator<Item = (u32, std::ops::Range<u32>)> + '_ {
    first.iter().enumerate().map(move |(t, &w)| (t as u32, w..first.get(t + 1).copied().unwrap_or(n as u32)))
}

impl Lazy {
    /// Empty lists for `buckets`, and the coarse cells of the chunks of `segs` (tubes starting
    /// at `first`) that reach `reached` (where the buckets can be met).
    fn new(buckets: &Grid, segs: &[Seg], first: &[u32], reached: Aabb, half_diagonal: f64) -> Lazy {
        let mut chunks = Vec::new();
        for (t, range) in tube_ranges(first, segs.len()) {
            let (mut k, end) = (range.start, range.end);
            while k < end {
                let stop = (k + CHUNK as u32).min(end);
                let mut aabb = Aabb::empty();
                for sg in &segs[k as usize..stop as usize] {
                    let b = sg.grown(half_diagonal).aabb();
                    aabb.include(b.min);
                    aabb.include(b.max);
                }
                if aabb.meets(&reached) {
                    chunks.push(Chunk { tube: t, first: k, end: stop, aabb });
                }
                k = stop;
            }
        }
        let res = buckets.resolution * COARSE as f64;
        let cells = Grid {
            x0: buckets.x0,
            y0: buckets.y0,
            resolution: res,
            nx: buckets.nx.div_ceil(COARSE),
            ny: buckets.ny.div_ceil(COARSE),
        };
        // The cells a box meets (clamped to the grid), as column and row ranges.
        let span = |lo: f64, hi: f64, origin: f64, n: usize| {
            let a = ((lo - origin) / res).floor().max(0.0) as usize;
            let b = (((hi - origin) / res).floor().max(-1.0) + 1.0).min(n as f64) as usize;
            a.min(n)..b
        };
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(4 * chunks.len());
        for (c, ch) in chunks.iter().enumerate() {
            for j in span(ch.aabb.min.y, ch.aabb.max.y, cells.y0, cells.ny) {
                for i in span(ch.aabb.min.x, ch.aabb.max.x, cells.x0, cells.nx) {
                    pairs.push(((j * cells.nx + i) as u32, c as u32));
                }
            }
        }
        let (start, chunk_ids) = by_bin(cells.len(), &pairs);
        let lists = (0..buckets.len()).map(|_| OnceLock::new()).collect();
        Lazy { lists, cells, start, chunk_ids, chunks, half_diagonal }
    }

    /// Bucket `b`'s list: the segments of the chunks of its centre's coarse cell whose grown
    /// rectangle holds that centre, in (tube, segment) order.
    fn list(&self, buckets: &Grid, segs: &[Seg], b: usize) -> &List {
        self.lists[b].get_or_init(|| {
            let (i, j) = (b % buckets.nx, b / buckets.nx);
            let c = buckets.center(i, j);
            // The coarse cells share the buckets' origin: bucket (i, j) lies in cell (i, j) / COARSE.
            let cell = (j / COARSE) * self.cells.nx + i / COARSE;
            // Plain loops into a list: the same as a filter/flat_map chain straight into
            // `push_runs`, which cost 3 % more instructions per closed-loop cycle (callgrind).
            let mut out = Vec::new();
            for &k in &self.chunk_ids[self.start[cell] as usize..self.start[cell + 1] as usize] {
                let ch = &self.chunks[k as usize];
                if !ch.aabb.contains(c) {
                    continue;
                }
                for g in ch.first..ch.end {
                    if segs[g as usize].grown(self.half_diagonal).foot(c).is_some() {
                        out.push((ch.tube, g));
                    }
                }
            }
            let (mut runs, mut ids) = (Vec::new(), Vec::new());
            push_runs(segs, out.into_iter(), &mut runs, &mut ids);
            List { runs: runs.into_boxed_slice(), segs: ids.into_boxed_slice() }
        })
    }
}
