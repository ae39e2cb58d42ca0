//! The field components: hand-computed values, properties over random inputs, analytic
//! gradients against finite differences, and grid rasterisation against point evaluation.

use planner::config::{Config, MafParams, RpfParams, VrfParams};
use planner::field::maf::{virtual_mass, ModeField};
use planner::field::{Component, Field, Grid, Layers, RpfField, Scratch, VrfField};
use planner::geometry::{v2, Polyline, Vec2};
use planner::predict::{predict_all, Mode, ModePoint};
use planner::scene::{AgentClass, AgentState};

use crate::common::{fd_grad, point, scenario, Rng};

/// A mode along `pts` (resampled to 61 points) with speeds `v(t)`.
fn mode_along(pts: &[Vec2], v: impl Fn(f64) -> f64) -> Mode {
    let line = Polyline::new(pts.iter().copied()).unwrap();
    let n = 60;
    let points = (0..=n)
        .map(|k| {
            let t = k as f64 * 0.1;
            ModePoint { t, pos: line.point_at(line.length() * k as f64 / n as f64), v: v(t) }
        })
        .collect();
    Mode { probability: 1.0, points }
}

fn straight_mode(v: f64) -> Mode {
    let len = (v * 6.0).max(1.0);
    mode_along(&[v2(0.0, 0.0), v2(len, 0.0)], |_| v)
}

fn curved_mode(rng: &mut Rng) -> Mode {
    let (r, sweep, v0, dv) =
        (rng.uniform(8.0, 60.0), rng.uniform(-2.0, 2.0), rng.uniform(2.0, 20.0), rng.uniform(-1.5, 1.5));
    let pts: Vec<Vec2> = (0..=40)
        .map(|k| {
            let a = sweep * k as f64 / 40.0;
            v2(r * a.sin(), r * (1.0 - a.cos()) * sweep.signum())
        })
        .collect();
    mode_along(&pts, move |t| (v0 + dv * t).max(0.0))
}

#[test]
fn maf_ridge_value_by_hand() {
    // Straight mode, 12 m/s for 6 s: s_pt = 72 m, kappa = 0.
    // At s = 30, d = 1.5: sigma = 0.04*30 + 0.05*12 + 0.5 = 2.3; a = 1e-4 * 42^2.
    let p = MafParams::default();
    let f = ModeField::new(&straight_mode(12.0), 1500.0, 1.0, &p).unwrap();
    let m = virtual_mass(&p, 1500.0, 1.0, 12.0);
    let expect = m * 1e-4 * 42.0f64.powi(2) * (-(1.5f64 * 1.5) / (2.0 * 2.3 * 2.3)).exp();
    assert!((f.value(v2(30.0, 1.5)) - expect).abs() < 1e-9 * expect);
    // A truck (T = 1.5, 8000 kg) scales the same point by its virtual mass.
    let t = ModeField::new(&straight_mode(12.0), 8000.0, 1.5, &p).unwrap();
    assert!((t.value(v2(30.0, 1.5)) / f.value(v2(30.0, 1.5)) - 8000.0 * 1.5 / 1500.0).abs() < 1e-9);
}

#[test]
fn maf_sigma_is_clamped() {
    let p = MafParams { sigma_max: 1.0, ..MafParams::default() };
    let f = ModeField::new(&straight_mode(12.0), 1500.0, 1.0, &p).unwrap();
    // sigma(50) would be 3.1 m, clamped to 1: one metre aside is exp(-1/2) of the ridge.
    let ratio = f.value(v2(50.0, 1.0)) / f.value(v2(50.0, 0.0));
    assert!((ratio - (-0.5f64).exp()).abs() < 1e-12);
}

#[test]
fn maf_properties_over_random_modes() {
    let mut rng = Rng::new(7);
    let p = MafParams::default();
    for _ in 0..40 {
        let mode = curved_mode(&mut rng);
        let Some(f) = ModeField::new(&mode, 1500.0, 1.0, &p) else {
            continue;
        };
        let b = f.tube.aabb().expanded(5.0);
        for _ in 0..200 {
            let q = point(&mut rng, b.min, b.max);
            let v = f.value(q);
            assert!(v.is_finite() && v >= 0.0);
        }
        // Zero beyond the end along the last direction, and behind the start.
        let last = mode.points.last().unwrap().pos;
        let prev = mode.points[mode.points.len() - 2].pos;
        let dir = (last - prev).normalize();
        assert_eq!(f.value(last + dir * 0.3), 0.0);
        let first_dir = (mode.points[1].pos - mode.points[0].pos).normalize();
        assert_eq!(f.value(mode.points[0].pos - first_dir * 0.3), 0.0);
    }
}

#[test]
fn maf_symmetric_in_d_on_a_straight_path() {
    let f = ModeField::new(&straight_mode(10.0), 1500.0, 1.0, &MafParams::default()).unwrap();
    let mut rng = Rng::new(3);
    for _ in 0..500 {
        let (s, d) = (rng.uniform(0.0, 60.0), rng.uniform(0.0, 12.0));
        assert_eq!(f.value(v2(s, d)), f.value(v2(s, -d)));
    }
}

#[test]
fn maf_wider_with_speed_when_k_v_positive() {
    // Same path geometry, different predicted speeds: the faster mode is relatively wider.
    let p = MafParams::default();
    let path = [v2(0.0, 0.0), v2(60.0, 0.0)];
    let slow = ModeField::new(&mode_along(&path, |_| 5.0), 1500.0, 1.0, &p).unwrap();
    let fast = ModeField::new(&mode_along(&path, |_| 25.0), 1500.0, 1.0, &p).unwrap();
    for s in [5.0, 20.0, 40.0] {
        let rel = |f: &ModeField| f.value(v2(s, 2.0)) / f.value(v2(s, 0.0));
        assert!(rel(&fast) > rel(&slow), "at s = {s}");
        assert!(fast.sigma(s, 25.0) > slow.sigma(s, 5.0));
    }
    // With k_v = 0 the relative widths are equal.
    let p0 = MafParams { k_v: 0.0, ..p };
    let a = ModeField::new(&mode_along(&path, |_| 5.0), 1500.0, 1.0, &p0).unwrap();
    let b = ModeField::new(&mode_along(&path, |_| 25.0), 1500.0, 1.0, &p0).unwrap();
    let rel = |f: &ModeField| f.value(v2(20.0, 2.0)) / f.value(v2(20.0, 0.0));
    assert!((rel(&a) - rel(&b)).abs() < 1e-12);
}

#[test]
fn maf_curvature_widens() {
    let p = MafParams::default();
    let mut rng = Rng::new(11);
    let curved = ModeField::new(&curved_mode(&mut rng), 1500.0, 1.0, &p).unwrap();
    assert!(curved.kappa_bar > 0.0);
    let s = 10.0;
    let straight = ModeField::new(&straight_mode(10.0), 1500.0, 1.0, &p).unwrap();
    assert!(curved.sigma(s, 0.0) > straight.sigma(s, 0.0));
}

#[test]
fn maf_gradient_matches_finite_differences() {
    let mut rng = Rng::new(5);
    let p = MafParams::default();
    let mut checked = 0;
    for _ in 0..30 {
        let f = ModeField::new(&curved_mode(&mut rng), 1500.0, 1.0, &p).unwrap();
        let b = f.tube.aabb();
        for _ in 0..100 {
            let q = point(&mut rng, b.min, b.max);
            let (v, g) = f.value_grad(q);
            if v < 1e-3 {
                continue;
            }
            let h = 1e-5;
            // Skip points where a finite-difference stencil crosses a truncation or foot switch.
            let near = [v2(h, 0.0), v2(-h, 0.0), v2(0.0, h), v2(0.0, -h)].iter().all(|o| {
                let a = f.tube.nearest(q).map(|x| x.seg);
                f.tube.nearest(q + o).map(|x| x.seg) == a && f.value(q + o) > 0.0
            });
            if !near {
                continue;
            }
            let fd = fd_grad(|x| f.value(x), q, h);
            assert!((g - fd).norm() <= 1e-4 * (1.0 + fd.norm()), "at {q:?}: analytic {g:?} vs fd {fd:?}");
            assert!((v - f.value(q)).abs() < 1e-12);
            checked += 1;
        }
    }
    assert!(checked > 500, "only {checked} points checked");
}

fn walker(v: Vec2, yaw: f64) -> AgentState {
    AgentState { t: 0.0, pos: v2(2.0, -1.0), yaw, v: v.norm(), vel: v, acc: 0.0 }
}

#[test]
fn vrf_properties_and_gradient() {
    let mut rng = Rng::new(9);
    let p = VrfParams::default();
    for _ in 0..50 {
        let yaw = rng.uniform(-3.1, 3.1);
        let vel = v2(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
        let f = VrfField::new(&walker(vel, yaw), AgentClass::Pedestrian, &p);
        for _ in 0..50 {
            let q = point(&mut rng, v2(-20.0, -20.0), v2(20.0, 20.0));
            let (v, g) = f.value_grad(q);
            assert!(v.is_finite() && v > 0.0 && v <= p.h);
            let fd = fd_grad(|x| f.value(x), q, 1e-6);
            assert!((g - fd).norm() <= 1e-5 * (1.0 + fd.norm()), "{g:?} vs {fd:?}");
        }
    }
}

#[test]
fn vrf_peak_shifted_forward_for_a_walking_pedestrian() {
    let p = VrfParams::default();
    let f = VrfField::new(&walker(v2(1.5, 0.0), 0.0), AgentClass::Pedestrian, &p);
    // Search the peak along the heading: it sits lambda_f * |v| = 0.75 m ahead.
    let best = (0..=400)
        .map(|k| -2.0 + k as f64 * 0.01)
        .max_by(|a, b| f.value(v2(2.0 + a, -1.0)).total_cmp(&f.value(v2(2.0 + b, -1.0))))
        .unwrap();
    assert!((best - 0.75).abs() < 0.011, "peak at {best}");
    // Standing: near-isotropic (gamma_v / delta_v = 1.25) and centred on the pedestrian.
    let s = VrfField::new(&walker(Vec2::zeros(), 0.0), AgentClass::Pedestrian, &p);
    assert_eq!(s.centre, v2(2.0, -1.0));
    assert!((s.length / s.width - 1.25).abs() < 1e-12);
}

#[test]
fn rpf_hand_values_on_a_two_way_road() {
    let sc = scenario("pedestrian_crosswalk");
    let rpf = RpfField::new(&sc.map, &sc.ego.route, &sc.ego.reference, &RpfParams::default());
    // On the ego lane (y = -1.75): the opposite lane's ridge 3.5 m away, 75 exp(-3.5^2 / (2 * 0.81)).
    let expect = 75.0 * (-(3.5f64 * 3.5) / (2.0 * 0.81)).exp();
    assert!((rpf.value(v2(10.0, -1.75)) - expect).abs() < 1e-9);
    // On the opposite centerline: the full opposite-lane height.
    assert!((rpf.value(v2(10.0, 1.75)) - (75.0 + 0.0)).abs() < 1e-9);
    // 0.5 m off it.
    assert!((rpf.value(v2(10.0, 1.25)) - 75.0 * (-0.25f64 / 1.62).exp()).abs() < 1e-6);
    // Off the road: lambda_off.
    assert_eq!(rpf.value(v2(10.0, 30.0)), 150.0);
}

#[test]
fn rpf_same_and_opposite_lanes_on_a_multi_lane_road() {
    let sc = scenario("multi_lane");
    let rpf = RpfField::new(&sc.map, &sc.ego.route, &sc.ego.reference, &RpfParams::default());
    // Centre of the same-direction lane next to the ego: 30 plus tails of the others.
    let same = rpf.value(v2(20.0, -1.75));
    let opp = rpf.value(v2(20.0, 1.75));
    assert!((same - 30.0).abs() < 0.1, "{same}");
    assert!((opp - 75.0).abs() < 0.1, "{opp}");
    // The ego's own lane carries no ridge.
    assert!(rpf.value(v2(20.0, -5.25)) < 0.01);
}

#[test]
fn rpf_at_an_intersection_splits_lanes_by_direction() {
    let sc = scenario("intersection_left_turn");
    let rpf = RpfField::new(&sc.map, &sc.ego.route, &sc.ego.reference, &RpfParams::default());
    let dir_of = |id: &str| {
        let i = sc.map.lane_index(id).unwrap();
        rpf.lanes.iter().find(|t| t.lane == i).map(|t| t.direction.clone())
    };
    use planner::field::rpf::Direction::*;
    // Route lanes have no term at all.
    for id in ["S_in", "S_left", "W_out"] {
        assert!(dir_of(id).is_none(), "{id} is on the route");
    }
    // The southbound approach opposes the northbound ego; the eastbound west approach opposes the
    // ego's westbound exit; the northbound north arm is same-direction.
    assert!(dir_of("N_in").unwrap().iter().all(|d| *d == Opposite));
    assert!(dir_of("W_in").unwrap().iter().all(|d| *d == Opposite));
    assert!(dir_of("N_out").unwrap().iter().all(|d| *d == Same));
    // The north-to-west right turn ends on the ego's exit lane: that end is the ego's lane.
    assert_eq!(dir_of("N_right").unwrap().last(), Some(&Ego));
}

#[test]
fn rpf_gradient_matches_finite_differences() {
    let sc = scenario("intersection_left_turn");
    let rpf = RpfField::new(&sc.map, &sc.ego.route, &sc.ego.reference, &RpfParams::default());
    let mut rng = Rng::new(2);
    let mut checked = 0;
    for _ in 0..4000 {
        let q = point(&mut rng, v2(-30.0, -30.0), v2(30.0, 30.0));
        let h = 1e-6;
        let (v, g) = rpf.value_grad(q);
        let fd = fd_grad(|x| rpf.value(x), q, h);
        // Skip stencils across the off-road step or a lane term's start, end or truncation.
        let stencil_smooth = (rpf.value(q + v2(h, 0.0)) + rpf.value(q - v2(h, 0.0)) - 2.0 * v).abs() < 1e-3
            && (rpf.value(q + v2(0.0, h)) + rpf.value(q - v2(0.0, h)) - 2.0 * v).abs() < 1e-3;
        if !stencil_smooth {
            continue;
        }
        assert!((g - fd).norm() <= 1e-3 * (1.0 + fd.norm()), "at {q:?}: {g:?} vs {fd:?}");
        checked += 1;
    }
    assert!(checked > 3000);
}

/// The full field of a shipped scenario.
fn scene_field(name: &str, cfg: &Config) -> (planner::scene::Scenario, Field) {
    let sc = scenario(name);
    let preds = predict_all(&sc.map, &sc.agents, 0.0, &cfg.prediction, None);
    let f = Field::of_scenario(&sc, &sc.agents, &preds, cfg);
    (sc, f)
}

#[test]
fn scene_grid_equals_point_evaluation() {
    let cfg = Config::default();
    for name in ["intersection_left_turn", "pedestrian_crosswalk", "cut_in", "right_turn", "multi_lane"] {
        let (sc, f) = scene_field(name, &cfg);
        let grid = Grid::centred(sc.ego.start_centre(), 60.0, 60.0, 0.5);
        let mut layers = Layers::new(grid);
        f.rasterize(&mut layers, &mut Scratch::default());
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let c = j * grid.nx + i;
                let point = f.value(grid.center(i, j));
                assert!(
                    (layers.total[c] - point).abs() <= 1e-9 * (1.0 + point),
                    "{name} cell {i},{j}: grid {} vs point {point}",
                    layers.total[c]
                );
                assert!((layers.total[c] - layers.maf[c] - layers.vrf[c] - layers.rpf[c]).abs() < 1e-9);
            }
        }
    }
}

/// A point-query index cut to a window around the ego (a planning cycle's, whose bucket lists
/// are filled on first query from coarse cells) answers exactly as the whole scene's eager
/// index, inside the window, across its edge and far outside it; for a window within one
/// coarse cell and one spanning several.
#[test]
fn a_windowed_point_index_gives_the_same_field_everywhere() {
    let cfg = Config::default();
    for (name, half) in [
        ("intersection_left_turn", 12.0),
        ("pedestrian_crosswalk", 12.0),
        ("cut_in", 12.0),
        ("multi_lane", 12.0),
        ("intersection_left_turn", 40.0),
        ("multi_lane", 40.0),
    ] {
        let (sc, whole) = scene_field(name, &cfg);
        let (_, cut) = scene_field(name, &cfg);
        let c = sc.ego.start_centre();
        cut.prepare_point_queries_within(planner::geometry::Aabb { min: c, max: c }.expanded(half));
        let grid = Grid::centred(c, 70.0, 70.0, 0.35);
        let mut nonzero = 0;
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let p = grid.center(i, j);
                for tau in [None, Some(1.3)] {
                    let (a, b) = (whole.value_grad_split_at(p, tau), cut.value_grad_split_at(p, tau));
                    assert_eq!(a, b, "{name} at {p:?}, tau {tau:?}");
                    nonzero += usize::from(a.agents.0 + a.road.0 > 0.0);
                }
                assert_eq!(
                    whole.cost_hessian(p, Some(0.7), None),
                    cut.cost_hessian(p, Some(0.7), None),
                    "{name} at {p:?}"
                );
            }
        }
        assert!(nonzero > grid.len() / 4, "{name}: the field is mostly zero ({nonzero})");
    }
}

#[test]
fn only_agents_that_can_reach_the_ego_within_the_horizon_enter_its_perception() {
    use planner::plan::Perception;
    let cfg = Config::default();
    for name in ["multi_lane", "cut_in"] {
        let mut sc = scenario(name);
        // A copy of the first car 2 km down the road: nowhere near the ego within the horizon.
        let mut far = sc.agents.iter().find(|a| !a.class.is_vru()).unwrap().clone();
        far.id = "far".into();
        for s in &mut far.track.states {
            s.pos += v2(2000.0, 0.0);
        }
        sc.agents.push(far);
        let far = sc.agents.len() - 1;
        let road = Perception::road(&sc.map, &sc.ego, &cfg);
        let whole = Perception::observe_for(&sc.map, &road, &sc.agents, 0.0, &cfg, None, None);
        let near = Perception::reach(&sc.ego.start, &sc.ego, &cfg);
        let cut = Perception::observe_for(&sc.map, &road, &sc.agents, 0.0, &cfg, None, Some(near));
        // Everyone is predicted; the far car enters neither the field nor the keep-out circles.
        assert_eq!(cut.predictions.len(), whole.predictions.len());
        let in_field = |p: &Perception| p.field.agents.iter().any(|a| a.agent == far);
        let circles = |p: &Perception| p.obstacles.steps.iter().flatten().any(|c| c.agent == far);
        assert!(in_field(&whole) && circles(&whole), "{name}");
        assert!(!in_field(&cut) && !circles(&cut), "{name}");
        assert_eq!(cut.field.agents.len(), whole.field.agents.len() - 1, "{name}: only the far car is left out");
        // Where the ego can be, the field is the same.
        let grid = Grid::centred(sc.ego.start_centre(), 80.0, 40.0, 0.5);
        for k in 0..grid.len() {
            let p = grid.center(k % grid.nx, k / grid.nx);
            assert_eq!(
                whole.field.value_grad_split_at(p, None),
                cut.field.value_grad_split_at(p, None),
                "{name} at {p:?}"
            );
        }
    }
}

#[test]
fn scene_gradient_matches_finite_differences() {
    let (sc, f) = scene_field("pedestrian_crosswalk", &Config::default());
    let mut rng = Rng::new(4);
    let mut checked = 0;
    let c = sc.ego.start_centre();
    for _ in 0..3000 {
        let q = point(&mut rng, c + v2(-10.0, -4.0), c + v2(60.0, 4.0));
        let h = 1e-6;
        let v = f.value(q);
        let smooth = [v2(h, 0.0), v2(0.0, h)]
            .iter()
            .all(|o| (f.value(q + o) + f.value(q - o) - 2.0 * v).abs() < 1e-4 * (1.0 + v));
        if !smooth {
            continue;
        }
        let (_, g) = f.value_grad(q);
        let fd = fd_grad(|x| f.value(x), q, h);
        assert!((g - fd).norm() <= 1e-3 * (1.0 + fd.norm()), "at {q:?}: {g:?} vs {fd:?}");
        checked += 1;
    }
    assert!(checked > 2000, "{checked}");
}

#[test]
fn scene_hessian_matches_finite_differences_of_the_gradient() {
    // Every component (MAF modes, lane terms, VRF kernels), at the field's time and moved along
    // the prediction, with agents at cost weights.
    let mut checked = 0;
    for (name, seed) in [("intersection_left_turn", 7), ("pedestrian_crosswalk", 8), ("multi_lane", 9)] {
        let (sc, f) = scene_field(name, &Config::default());
        let mut rng = Rng::new(seed);
        let weights: Vec<f64> = (0..f.agents.len()).map(|i| [1.0, 0.5, 0.0][i % 3]).collect();
        let c = sc.ego.start_centre();
        for k in 0..3000 {
            let q = point(&mut rng, c + v2(-10.0, -8.0), c + v2(60.0, 8.0));
            let tau = [None, Some(0.8), Some(2.5)][k % 3];
            let w = (k % 2 == 0).then_some(weights.as_slice());
            let grad = |x: Vec2| f.value_grad_split_masked(x, tau, None, w).cost.1;
            let h = 1e-6;
            let cols = [v2(h, 0.0), v2(0.0, h)].map(|o| (grad(q + o) - grad(q - o)) / (2.0 * h));
            // Off the smooth pieces (a cutoff, a segment's end) the difference quotient is not a
            // Hessian: a second step size must agree with the first.
            let cols2 = [v2(2.0 * h, 0.0), v2(0.0, 2.0 * h)].map(|o| (grad(q + o) - grad(q - o)) / (4.0 * h));
            let scale = 1.0 + cols[0].norm() + cols[1].norm();
            if (cols[0] - cols2[0]).norm() + (cols[1] - cols2[1]).norm() > 1e-5 * scale {
                continue;
            }
            let hess = f.cost_hessian(q, tau, w);
            for (j, col) in cols.iter().enumerate() {
                assert!(
                    (hess.column(j) - col).norm() <= 1e-4 * scale,
                    "{name} at {q:?} tau {tau:?}: column {j} {:?} vs {col:?}",
                    hess.column(j)
                );
            }
            if hess.norm() > 1e-9 {
                checked += 1;
            }
        }
    }
    assert!(checked > 3000, "{checked}");
}

#[test]
fn per_agent_components_are_addressable_and_sum_to_the_scene() {
    let cfg = Config::default();
    let (sc, f) = scene_field("multi_lane", &cfg);
    assert_eq!(f.agents.len(), sc.agents.len());
    let mut rng = Rng::new(8);
    for _ in 0..200 {
        let q = point(&mut rng, v2(-20.0, -12.0), v2(80.0, 8.0));
        let parts: f64 = f.agents.iter().map(|a| a.value(q)).sum::<f64>() + f.road.as_ref().unwrap().value(q);
        assert!((parts - f.value(q)).abs() < 1e-9 * (1.0 + parts));
    }
    let truck = f.agents.iter().position(|a| a.id == "truck").unwrap();
    let grid = Grid::centred(sc.ego.start_centre(), 100.0, 100.0, 0.5);
    let own = f.rasterize_agent(truck, &grid, &mut Scratch::default());
    assert!(own.iter().cloned().fold(0.0, f64::max) > 10.0);
}

#[test]
fn ablation_switches() {
    let full = Config::default();
    let (sc, f) = scene_field("pedestrian_crosswalk", &full);
    let ped = sc.agents.iter().position(|a| a.id == "pedestrian").unwrap();
    assert!(f.agents.iter().find(|a| a.agent == ped).unwrap().is_vrf());

    let mut no_vrf = full.clone();
    no_vrf.field.ablation.no_vrf = true;
    let (_, f2) = scene_field("pedestrian_crosswalk", &no_vrf);
    assert!(!f2.agents.iter().find(|a| a.agent == ped).unwrap().is_vrf(), "VRUs get an MAF");

    let mut no_rpf = full.clone();
    no_rpf.field.ablation.no_rpf = true;
    let (_, f3) = scene_field("pedestrian_crosswalk", &no_rpf);
    assert!(f3.road.is_none());
    let agents_only: f64 = f.agents.iter().map(|a| a.value(v2(10.0, 30.0))).sum();
    assert!((f3.value(v2(10.0, 30.0)) - agents_only).abs() < 1e-12 * (1.0 + agents_only));

    let mut no_vel = full.clone();
    no_vel.field.ablation.no_velocity_width = true;
    assert_eq!(no_vel.effective_maf().k_v, 0.0);
    let (_, f4) = scene_field("cut_in", &no_vel);
    let (_, f5) = scene_field("cut_in", &full);
    // Narrower cross-sections for the moving cutter.
    let sigma = |f: &Field| match &f.agents[0].component {
        Component::Maf(modes) => modes[0].sigma(10.0, 15.0),
        Component::Vrf(_) => unreachable!(),
    };
    assert!((sigma(&f5) - sigma(&f4) - 0.05 * 15.0).abs() < 1e-12);
}

/// On real corpus scenes (a town with many lanes, a dense highway), a planning cycle's
/// perception (the field indexed lazily over the ego's reach) gives the same values as one
/// indexed over the whole scene everywhere within that reach (on a coarse grid over it and a
/// fine one at the ego), points queried together the values they get alone, and the same cold
/// plan.
#[test]
fn a_cycles_lazily_indexed_field_equals_the_whole_scenes_on_corpus_files() {
    use planner::plan::Perception;
    let cfg = Config::default();
    for name in ["ARG_Carcarana-6_5_I-1-1.cr", "USA_US101-24_1_T-1"] {
        let (sc, road, near) = corpus_start(name, &cfg);
        let cut = Perception::observe_for(&sc.map, &road, &sc.agents, 0.0, &cfg, None, Some(near));
        let whole = Perception::observe_for(&sc.map, &road, &sc.agents, 0.0, &cfg, None, None);
        let (w, h) = (near.max.x - near.min.x + 20.0, near.max.y - near.min.y + 20.0);
        let grid = Grid::centred((near.min + near.max) / 2.0, w, h, 0.77);
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let p = grid.center(i, j);
                if !near.contains(p) {
                    continue;
                }
                for tau in [None, Some(0.0), Some(2.1)] {
                    let (a, b) = (whole.field.value_grad_split_at(p, tau), cut.field.value_grad_split_at(p, tau));
                    assert_eq!(a, b, "{name} at {p:?}, tau {tau:?}");
                }
            }
        }
        let fine = Grid::centred(sc.ego.start_centre(), 12.0, 12.0, 0.05);
        for j in 0..fine.ny {
            for i in 0..fine.nx {
                let p = fine.center(i, j);
                let (a, b) =
                    (whole.field.value_grad_split_at(p, Some(0.0)), cut.field.value_grad_split_at(p, Some(0.0)));
                assert_eq!(a, b, "{name} near the ego at {p:?}");
            }
        }
        // Queried together (a footprint's samples), the points get the values they get alone.
        for j in (0..fine.ny).step_by(7) {
            let row: Vec<Vec2> = (0..fine.nx).map(|i| fine.center(i, j)).collect();
            let together: Vec<_> =
                cut.field.value_grad_split_masked_at_points(row.iter().copied(), Some(2.1), None, None).collect();
            let alone: Vec<_> =
                row.iter().map(|&p| cut.field.value_grad_split_masked(p, Some(2.1), None, None)).collect();
            assert_eq!(together, alone, "{name} row {j}");
        }
        let plan = |perception: &Perception| {
            let mut planner = planner::plan::Planner::new(&sc.ego, &sc.map, &cfg);
            let snap = planner::plan::Snapshot {
                t: 0.0,
                state: sc.ego.start,
                u_prev: planner::plan::model::Input::zeros(),
                perception,
            };
            planner.plan(&snap, None)
        };
        let (a, b) = (plan(&whole), plan(&cut));
        assert_eq!(a.inputs, b.inputs, "{name}: the cold plans differ");
    }
}

/// A corpus file's scenario, its road field and the ego's reach at the start.
fn corpus_start(name: &str, cfg: &Config) -> (planner::scene::Scenario, planner::field::Road, planner::geometry::Aabb) {
    use planner::plan::Perception;
    let f = crate::common::root().join(format!("../shared/data/commonroad/corpus/{name}.xml"));
    let sc = planner::io::scenario::load(&f).expect("corpus file");
    let road = Perception::road(&sc.map, &sc.ego, cfg);
    let near = Perception::reach(&sc.ego.start, &sc.ego, cfg);
    (sc, road, near)
}

/// At a prediction time each MAF mode counts only from where its agent has got to: the point
/// query (whose index passes over a mode's segments that all end before that station) gives,
/// on corpus scenes, exactly the sum over every mode of its own nearest foot kept or dropped
/// by that station, plus the moved VRFs.
#[test]
fn a_time_indexed_point_query_equals_every_modes_own_nearest_foot() {
    use planner::plan::Perception;
    let cfg = Config::default();
    for name in ["ARG_Carcarana-6_5_I-1-1.cr", "USA_US101-24_1_T-1"] {
        let (sc, road, near) = corpus_start(name, &cfg);
        let field = Perception::observe_for(&sc.map, &road, &sc.agents, 0.0, &cfg, None, Some(near)).field;
        let grid = Grid::centred((near.min + near.max) / 2.0, near.max.x - near.min.x, near.max.y - near.min.y, 0.61);
        let (mut behind, mut counted) = (0, 0);
        for tau in [0.0, 1.0, 2.1, 4.4] {
            for j in 0..grid.ny {
                for i in 0..grid.nx {
                    let p = grid.center(i, j);
                    let (mut value, mut grad) = (0.0, Vec2::zeros());
                    for a in &field.agents {
                        if let Component::Vrf(v) = &a.component {
                            let (fv, fg) = v.at_time(tau).value_grad(p);
                            (value, grad) = (value + fv, grad + fg);
                        }
                    }
                    for a in &field.agents {
                        let Component::Maf(modes) = &a.component else { continue };
                        for m in modes {
                            let Some(foot) = m.tube.nearest(p) else { continue };
                            if m.foot_station(&foot) < m.station_at(tau) {
                                behind += 1;
                                continue;
                            }
                            counted += 1;
                            let (fv, fg) = m.value_grad_at(p, &foot);
                            (value, grad) = (value + fv, grad + fg);
                        }
                    }
                    let s = field.value_grad_split_at(p, Some(tau));
                    assert_eq!((s.agents.0, s.agents.1), (value, grad), "{name} at {p:?}, tau {tau}");
                }
            }
        }
        // Both kinds of feet are met (agents drive past points of the grid in the time).
        assert!(behind > 1000 && counted > 1000, "{name}: {behind} feet behind, {counted} counted");
    }
}
