//! The MC-Risk field `R(x, y) = sum_i MAF_i + sum_k VRF_k + RPF`, composed from per-agent
//! components that stay addressable (risk identification needs actor i's own field).

pub mod exp;
pub mod grid;
pub mod index;
pub mod maf;
pub mod rpf;
pub mod tube;
pub mod vrf;

use crate::config::Config;
use crate::geometry::{Aabb, Mat2, Polyline, Vec2};
use crate::predict::Prediction;
use crate::scene::{AgentClass, Map};

pub use grid::{Grid, Stats};
pub use maf::ModeField;
pub use rpf::RpfField;
pub use tube::Scratch;
pub use vrf::VrfField;

/// The field of one agent.
#[derive(Debug, Clone, PartialEq)]
pub enum Component {
    /// Motorized agents (and VRUs under the "without VRF" ablation): one field per mode.
    Maf(Vec<ModeField>),
    Vrf(VrfField),
}

/// One agent's contribution.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentField {
    /// Index of the agent in the scenario.
    pub agent: usize,
    pub id: String,
    pub class: AgentClass,
    pub component: Component,
}

impl AgentField {
    pub fn value(&self, p: Vec2) -> f64 {
        match &self.component {
            Component::Maf(modes) => modes.iter().map(|m| m.value(p)).sum(),
            Component::Vrf(v) => v.value(p),
        }
    }

    pub fn value_grad(&self, p: Vec2) -> (f64, Vec2) {
        match &self.component {
            Component::Maf(modes) => modes.iter().fold((0.0, Vec2::zeros()), |(v, g), m| {
                let (mv, mg) = m.value_grad(p);
                (v + mv, g + mg)
            }),
            Component::Vrf(v) => v.value_grad(p),
        }
    }

    /// This agent's field at `p`, `tau` seconds into the prediction when given (as
    /// [`Field::value_grad_split_at`] moves it).
    pub fn value_at(&self, p: Vec2, tau: Option<f64>) -> f64 {
        match (&self.component, tau) {
            (_, None) => self.value(p),
            (Component::Maf(modes), Some(t)) => modes
                .iter()
                .map(|m| match m.tube.nearest(p) {
                    Some(f) if m.foot_station(&f) >= m.station_at(t) => m.value_at(&f),
                    _ => 0.0,
                })
                .sum(),
            (Component::Vrf(v), Some(t)) => v.at_time(t).value(p),
        }
    }

    /// Adds this agent's field to `out`.
    pub fn raster_add(&self, grid: &Grid, scratch: &mut Scratch, out: &mut [f64]) {
        match &self.component {
            Component::Maf(modes) => modes.iter().for_each(|m| m.raster_add(grid, scratch, out)),
            Component::Vrf(v) => v.raster_add(grid, out),
        }
    }

    pub fn is_vrf(&self) -> bool {
        matches!(self.component, Component::Vrf(_))
    }

    /// Whether the field can be non-zero somewhere in `area`: a motion-aware field where a
    /// mode's tube (its cutoff included) meets it; a VRU's field everywhere (its kernel has no
    /// cutoff).
    pub fn reaches(&self, area: &Aabb) -> bool {
        match &self.component {
            Component::Maf(modes) => modes.iter().any(|m| m.tube.aabb().meets(area)),
            Component::Vrf(_) => true,
        }
    }
}

/// The road term of a field, shared between the fields of one ego's closed loop.
pub type Road = Option<std::sync::Arc<RpfField>>;

/// What the ego contributes to the road field: its route and reference path.
#[derive(Debug, Clone, Copy)]
pub struct EgoRoute<'a> {
    pub route: &'a [usize],
    pub reference: &'a Polyline,
}

/// The composed scene field at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub agents: Vec<AgentField>,
    /// The road term; `None` without a map or under the "without RPF" ablation.
    pub road: Road,
    /// Point-query acceleration, built on the first whole-scene query.
    index: std::sync::OnceLock<PointIndex>,
}

/// Which tube an index entry refers to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TubeRef {
    Mode { agent: u32, mode: u32 },
    Lane(u32),
}

impl TubeRef {
    /// Where this MAF mode starts `tau` s into the prediction ([`ModeField::station_at`]);
    /// `f64::NEG_INFINITY` (every foot counts) for a lane or without `tau`.
    #[inline]
    fn start(self, field: &Field, tau: Option<f64>) -> f64 {
        let (TubeRef::Mode { agent, mode }, Some(tau)) = (self, tau) else { return f64::NEG_INFINITY };
        match &field.agents[agent as usize].component {
            Component::Maf(modes) => modes.get(mode as usize).map_or(f64::NEG_INFINITY, |m| m.station_at(tau)),
            Component::Vrf(_) => f64::NEG_INFINITY,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct PointIndex {
    tubes: Vec<TubeRef>,
    segments: index::SegmentIndex,
}

/// Where each MAF mode starts at one prediction time (see [`ModeField::station_at`]), by the
/// mode's number in the point index: none kept, or computed on a mode's first query.
enum Starts {
    None,
    Cached(Vec<f64>),
}

impl Starts {
    #[inline]
    fn get(&mut self, i: usize, compute: impl FnOnce() -> f64) -> f64 {
        match self {
            Starts::None => compute(),
            Starts::Cached(v) => {
                if v[i].is_nan() {
                    v[i] = compute();
                }
                v[i]
            }
        }
    }
}

/// The field at a point split into agents (MAF + VRF) and road (RPF): (value, gradient) each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Split {
    pub agents: (f64, Vec2),
    /// Agents left out by a selection (zero without one).
    pub others: (f64, Vec2),
    pub road: (f64, Vec2),
    /// The road and every agent at its cost weight (1 without weights).
    pub cost: (f64, Vec2),
}

/// The rasterised field, by component.
#[derive(Debug, Clone, PartialEq)]
pub struct Layers {
    pub grid: Grid,
    pub maf: Vec<f64>,
    pub vrf: Vec<f64>,
    pub rpf: Vec<f64>,
    pub total: Vec<f64>,
}

impl Layers {
    pub fn new(grid: Grid) -> Layers {
        let n = grid.len();
        Layers { grid, maf: vec![0.0; n], vrf: vec![0.0; n], rpf: vec![0.0; n], total: vec![0.0; n] }
    }
}

impl Field {
    /// Builds the field from predictions. VRUs get a VRF (or, under the ablation, an MAF over
    /// their predicted modes); motorized agents an MAF.
    pub fn build(
        map: &Map,
        agents: &[crate::scene::Agent],
        predictions: &[Prediction],
        ego: Option<EgoRoute<'_>>,
        cfg: &Config,
    ) -> Field {
        Field::build_on(Field::road_for(map, ego, cfg), agents, predictions, cfg)
    }

    /// The road term of `map` seen from `ego`'s route (none without a route or a map, or under
    /// the "without RPF" ablation). It depends on neither time nor traffic: a closed loop builds
    /// it once and shares it between its fields ([`Field::build_on`]).
    pub fn road_for(map: &Map, ego: Option<EgoRoute<'_>>, cfg: &Config) -> Road {
        match ego {
            Some(e) if !cfg.field.ablation.no_rpf && !map.is_empty() => {
                Some(std::sync::Arc::new(RpfField::new(map, e.route, e.reference, &cfg.field.rpf)))
            }
            _ => None,
        }
    }

    /// As [`Field::build`], on a road term already built ([`Field::road_for`]).
    pub fn build_on(road: Road, agents: &[crate::scene::Agent], predictions: &[Prediction], cfg: &Config) -> Field {
        let maf = cfg.effective_maf();
        let ab = &cfg.field.ablation;
        let fields = predictions
            .iter()
            .map(|pr| {
                let a = &agents[pr.agent];
                let component = if a.class.is_vru() && !ab.no_vrf {
                    Component::Vrf(VrfField::new(&pr.state, a.class, &cfg.field.vrf))
                } else {
                    let (m, t) = (maf.mass.get(a.class), maf.type_factor.get(a.class));
                    Component::Maf(pr.modes.iter().filter_map(|mode| ModeField::new(mode, m, t, &maf)).collect())
                };
                AgentField { agent: pr.agent, id: a.id.clone(), class: a.class, component }
            })
            .collect();
        Field { agents: fields, road, index: std::sync::OnceLock::new() }
    }

    /// The field of `scenario` for `agents` (its own, or a simulated version of them) under
    /// `predictions`, with the road seen from the scenario's ego route.
    pub fn of_scenario(
        scenario: &crate::scene::Scenario,
        agents: &[crate::scene::Agent],
        predictions: &[Prediction],
        cfg: &Config,
    ) -> Field {
        let ego = &scenario.ego;
        Field::build(
            &scenario.map,
            agents,
            predictions,
            Some(EgoRoute { route: &ego.route, reference: &ego.reference }),
            cfg,
        )
    }

    fn tube(&self, r: TubeRef) -> &tube::Tube {
        match r {
            TubeRef::Mode { agent, mode } => match &self.agents[agent as usize].component {
                Component::Maf(modes) => &modes[mode as usize].tube,
                Component::Vrf(_) => unreachable!("index entries point at MAF modes"),
            },
            TubeRef::Lane(l) => &self.road.as_ref().expect("lane entries need a road").lanes[l as usize].tube,
        }
    }

    fn point_index(&self) -> &PointIndex {
        self.point_index_within(None)
    }

    fn point_index_within(&self, window: Option<Aabb>) -> &PointIndex {
        self.index.get_or_init(|| {
            let mut tubes = Vec::new();
            for (a, af) in self.agents.iter().enumerate() {
                if let Component::Maf(modes) = &af.component {
                    tubes.extend((0..modes.len()).map(|m| TubeRef::Mode { agent: a as u32, mode: m as u32 }));
                }
            }
            if let Some(r) = &self.road {
                tubes.extend((0..r.lanes.len()).map(|l| TubeRef::Lane(l as u32)));
            }
            let segments = index::SegmentIndex::new(tubes.iter().map(|&t| self.tube(t)), window);
            PointIndex { tubes, segments }
        })
    }

    /// Calls `f(i, tube, foot, from(i, tube))` for every MAF mode and RPF lane covering `p`, `i`
    /// being the tube's number in the index, in index order: from the index's buckets where
    /// they reach, else by searching every tube (the same feet). `from` is the station before
    /// which the caller counts a tube's feet for nothing; the buckets pass over a tube whose
    /// segments there all end before it ([`index::SegmentIndex::for_each_foot`]).
    #[inline]
    fn for_each_foot(
        &self,
        p: Vec2,
        mut from: impl FnMut(usize, TubeRef) -> f64,
        mut f: impl FnMut(usize, TubeRef, &tube::Foot, f64),
    ) {
        let idx = self.point_index();
        if idx.segments.covers(p) {
            idx.segments.for_each_foot(p, |t| from(t, idx.tubes[t]), |t, foot, s| f(t, idx.tubes[t], foot, s));
        } else {
            for (i, &t) in idx.tubes.iter().enumerate() {
                if let Some(foot) = self.tube(t).nearest(p) {
                    f(i, t, &foot, from(i, t));
                }
            }
        }
    }

    /// Builds the point-query index now (it is otherwise built on the first query).
    pub fn prepare_point_queries(&self) {
        self.point_index();
    }

    /// Builds the point-query index now with its buckets only over `window`, where the queries
    /// are expected (a planning cycle's: around the ego). Values are the same everywhere;
    /// outside the window a query searches every tube, which is slower on a large scene.
    /// Without effect once the index is built.
    pub fn prepare_point_queries_within(&self, window: Aabb) {
        self.point_index_within(Some(window));
    }

    /// R(p).
    pub fn value(&self, p: Vec2) -> f64 {
        self.value_grad(p).0
    }

    /// R(p) and its analytic gradient.
    pub fn value_grad(&self, p: Vec2) -> (f64, Vec2) {
        let s = self.value_grad_split(p);
        (s.agents.0 + s.others.0 + s.road.0, s.agents.1 + s.others.1 + s.road.1)
    }

    /// R(p) split into the agents' part (MAF and VRF) and the road's (RPF), with gradients.
    pub fn value_grad_split(&self, p: Vec2) -> Split {
        self.value_grad_split_at(p, None)
    }

    /// As [`Field::value_grad_split`], `tau` seconds into the prediction when given: each MAF
    /// starts where its mode has brought the agent by then (zero behind that point; height and
    /// width along the path unchanged, so this is the field of the remaining prediction up to a
    /// wider, conservative sigma), and each VRF kernel moves along its VRU's velocity. The road
    /// does not move. `None` is the paper's field at the prediction time.
    pub fn value_grad_split_at(&self, p: Vec2, tau: Option<f64>) -> Split {
        self.value_grad_split_masked(p, tau, None, None)
    }

    /// As [`Field::value_grad_split_at`], with the agents split by `selected` (indexed like
    /// `self.agents`): selected agents go to `agents`, the rest to `others`; `cost` weighs each
    /// agent by `cost_weights` (same indexing; 1 without).
    pub fn value_grad_split_masked(
        &self,
        p: Vec2,
        tau: Option<f64>,
        selected: Option<&[bool]>,
        cost_weights: Option<&[f64]>,
    ) -> Split {
        self.split_with(p, tau, selected, cost_weights, &mut Starts::None)
    }

    /// [`Field::value_grad_split_masked`] at each of `points` (one footprint's samples): the
    /// same values, with each mode's start at `tau` computed once for all the points.
    pub fn value_grad_split_masked_at_points<'a>(
        &'a self,
        points: impl Iterator<Item = Vec2> + 'a,
        tau: Option<f64>,
        selected: Option<&'a [bool]>,
        cost_weights: Option<&'a [f64]>,
    ) -> impl Iterator<Item = Split> + 'a {
        let mut starts = match tau {
            Some(_) => Starts::Cached(vec![f64::NAN; self.point_index().tubes.len()]),
            None => Starts::None,
        };
        points.map(move |p| self.split_with(p, tau, selected, cost_weights, &mut starts))
    }

    #[inline]
    fn split_with(
        &self,
        p: Vec2,
        tau: Option<f64>,
        selected: Option<&[bool]>,
        cost_weights: Option<&[f64]>,
        starts: &mut Starts,
    ) -> Split {
        let mut agents = (0.0, Vec2::zeros());
        let mut others = (0.0, Vec2::zeros());
        let mut weighted = (0.0, Vec2::zeros());
        let pick = |i: usize| selected.is_none_or(|m| m.get(i).copied().unwrap_or(true));
        let weight = |i: usize| cost_weights.map_or(1.0, |w| w.get(i).copied().unwrap_or(1.0));
        let mut road = (self.road.as_ref().map_or(0.0, |r| r.off_road(p)), Vec2::zeros());
        for (i, a) in self.agents.iter().enumerate() {
            if let Component::Vrf(f) = &a.component {
                let (fv, fg) = match tau {
                    Some(t) => f.at_time(t).value_grad(p),
                    None => f.value_grad(p),
                };
                let acc = if pick(i) { &mut agents } else { &mut others };
                acc.0 += fv;
                acc.1 += fg;
                weighted.0 += weight(i) * fv;
                weighted.1 += fg * weight(i);
            }
        }
        let from = |i: usize, t: TubeRef| match t {
            TubeRef::Mode { .. } if tau.is_some() => starts.get(i, || t.start(self, tau)),
            _ => f64::NEG_INFINITY,
        };
        self.for_each_foot(p, from, |_, t, foot, from| match t {
            TubeRef::Mode { agent, mode } => {
                if let Component::Maf(modes) = &self.agents[agent as usize].component {
                    let m = &modes[mode as usize];
                    if tau.is_none() || m.foot_station(foot) >= from {
                        let (fv, fg) = m.value_grad_at(p, foot);
                        let acc = if pick(agent as usize) { &mut agents } else { &mut others };
                        acc.0 += fv;
                        acc.1 += fg;
                        weighted.0 += weight(agent as usize) * fv;
                        weighted.1 += fg * weight(agent as usize);
                    }
                }
            }
            TubeRef::Lane(l) => {
                let r = self.road.as_ref().expect("lane entries need a road");
                let (fv, fg) = r.lane_value_grad_at(&r.lanes[l as usize], p, foot);
                road.0 += fv;
                road.1 += fg;
            }
        });
        let cost = (road.0 + weighted.0, road.1 + weighted.1);
        Split { agents, others, road, cost }
    }

    /// The Hessian of the `cost` part of [`Field::value_grad_split_masked`] at `p` (the lane
    /// terms and every agent at its cost weight; the off-road indicator has none), analytic on
    /// each smooth piece of the field (the one the point lies on).
    pub fn cost_hessian(&self, p: Vec2, tau: Option<f64>, cost_weights: Option<&[f64]>) -> Mat2 {
        let weight = |i: usize| cost_weights.map_or(1.0, |w| w.get(i).copied().unwrap_or(1.0));
        let mut hess = Mat2::zeros();
        for (i, a) in self.agents.iter().enumerate() {
            if let Component::Vrf(f) = &a.component {
                let h = match tau {
                    Some(t) => f.at_time(t).hessian(p),
                    None => f.hessian(p),
                };
                hess += h * weight(i);
            }
        }
        let from = |_: usize, t: TubeRef| t.start(self, tau);
        self.for_each_foot(p, from, |_, t, foot, from| match t {
            TubeRef::Mode { agent, mode } => {
                let w = weight(agent as usize);
                if let (Component::Maf(modes), true) = (&self.agents[agent as usize].component, w != 0.0) {
                    let m = &modes[mode as usize];
                    if tau.is_none() || m.foot_station(foot) >= from {
                        hess += m.hessian_at(p, foot) * w;
                    }
                }
            }
            TubeRef::Lane(l) => {
                let r = self.road.as_ref().expect("lane entries need a road");
                hess += r.lane_hessian_at(&r.lanes[l as usize], p, foot);
            }
        });
        hess
    }

    /// Rasterises every component into `layers` (cleared first).
    pub fn rasterize(&self, layers: &mut Layers, scratch: &mut Scratch) {
        let grid = layers.grid;
        for l in [&mut layers.maf, &mut layers.vrf, &mut layers.rpf] {
            l.iter_mut().for_each(|v| *v = 0.0);
        }
        for a in &self.agents {
            let out = if a.is_vrf() { &mut layers.vrf } else { &mut layers.maf };
            a.raster_add(&grid, scratch, out);
        }
        if let Some(r) = &self.road {
            r.raster_add(&grid, scratch, &mut layers.rpf);
        }
        for (i, t) in layers.total.iter_mut().enumerate() {
            *t = layers.maf[i] + layers.vrf[i] + layers.rpf[i];
        }
    }

    /// Rasterises one agent's own field.
    pub fn rasterize_agent(&self, k: usize, grid: &Grid, scratch: &mut Scratch) -> Vec<f64> {
        let mut out = vec![0.0; grid.len()];
        self.agents[k].raster_add(grid, scratch, &mut out);
        out
    }
}
