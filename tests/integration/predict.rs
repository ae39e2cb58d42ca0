//! Predictors behind one trait: lane graph, physics, external file, oracle.

use planner::config::{PredictionParams, PredictorKind};
use planner::geometry::v2;
use planner::predict::{builtin, predict_all, Context, FilePredictions};

use crate::common::{root, scenario};

fn params(kind: PredictorKind) -> PredictionParams {
    PredictionParams { motorized: kind, ..PredictionParams::default() }
}

fn check_modes(modes: &[planner::predict::Mode], steps: usize) {
    let total: f64 = modes.iter().map(|m| m.probability).sum();
    assert!((total - 1.0).abs() < 1e-9, "probabilities sum to {total}");
    for m in modes {
        assert_eq!(m.points.len(), steps + 1);
        assert!(m.points.windows(2).all(|w| w[1].t > w[0].t));
        assert!(m.points.iter().all(|p| p.pos.x.is_finite() && p.pos.y.is_finite() && p.v >= 0.0));
    }
}

#[test]
fn lane_graph_follows_lanes_and_offers_a_lane_change() {
    let sc = scenario("cut_in");
    let p = PredictionParams::default();
    let preds = predict_all(&sc.map, &sc.agents, 0.0, &p, None);
    let cutter = preds.iter().find(|x| sc.agents[x.agent].id == "cutter").unwrap();
    assert_eq!(cutter.source, "lane_graph");
    assert_eq!(cutter.modes.len(), 6);
    check_modes(&cutter.modes, 60);
    // The most likely modes keep the left lane; some mode changes into the ego's lane.
    let end_y = |m: &planner::predict::Mode| m.points.last().unwrap().pos.y;
    assert!((end_y(&cutter.modes[0]) - 3.5).abs() < 0.1);
    assert!(cutter.modes.iter().any(|m| end_y(m).abs() < 0.1), "a lane-change mode into the right lane");
    // Braking and accelerating profiles give different lengths.
    let lens: Vec<f64> = cutter.modes.iter().map(|m| (m.points.last().unwrap().pos - m.points[0].pos).norm()).collect();
    assert!(lens.iter().cloned().fold(0.0, f64::max) - lens.iter().cloned().fold(f64::INFINITY, f64::min) > 10.0);
}

#[test]
fn lane_change_becomes_likelier_with_lateral_speed() {
    let sc = scenario("cut_in");
    let p = PredictionParams::default();
    let prob_change = |t: f64| {
        let preds = predict_all(&sc.map, &sc.agents, t, &p, None);
        let c = preds.iter().find(|x| sc.agents[x.agent].id == "cutter").unwrap();
        c.modes.iter().filter(|m| m.points.last().unwrap().pos.y.abs() < 0.5).map(|m| m.probability).sum::<f64>()
    };
    // At 1.6 s the cutter is moving toward the ego lane.
    assert!(prob_change(1.6) > prob_change(0.0) + 0.2, "{} vs {}", prob_change(1.6), prob_change(0.0));
}

#[test]
fn a_car_moving_sideways_is_predicted_to_go_on_moving_sideways() {
    // At 1.4 s the cutter is halfway into the ego's lane (y = 2.26, the right lane's centre at
    // 0), moving sideways at 3.2 m/s: it is there (y = 0.39) by 2.0 s. The likeliest mode starts
    // at that lateral velocity instead of easing off the offset from rest (which put the cutter
    // at y = 1.7 by 2.0 s, where the ego's keep-out and safety check looked for it).
    let sc = scenario("cut_in");
    let p = PredictionParams::default();
    let preds = predict_all(&sc.map, &sc.agents, 1.4, &p, None);
    let c = preds.iter().find(|x| sc.agents[x.agent].id == "cutter").unwrap();
    check_modes(&c.modes, 60);
    let best = c.modes.iter().max_by(|a, b| a.probability.total_cmp(&b.probability)).unwrap();
    let (y0, y1) = (best.points[0].pos.y, best.points[1].pos.y);
    let v_lat = (y1 - y0) / (best.points[1].t - best.points[0].t);
    assert!((v_lat - c.state.vel.y).abs() < 0.3, "starts at {v_lat} m/s sideways, the cutter at {}", c.state.vel.y);
    let at = |t: f64| best.points.iter().find(|q| (q.t - t).abs() < 1e-9).unwrap().pos.y;
    let recorded = sc.agents[c.agent].track.states.iter().find(|s| (s.t - 2.0).abs() < 1e-9).unwrap().pos.y;
    assert!((at(0.6) - recorded).abs() < 0.5, "at 2.0 s: predicted {}, recorded {recorded}", at(0.6));
    // It settles on the lane's centre without overshooting it.
    assert!(best.points.iter().all(|q| q.pos.y > -0.05), "no overshoot");
    assert!(best.points.last().unwrap().pos.y.abs() < 0.05);
}

#[test]
fn lane_graph_branches_at_an_intersection() {
    let sc = scenario("intersection_left_turn");
    let preds = predict_all(&sc.map, &sc.agents, 0.0, &PredictionParams::default(), None);
    let on = preds.iter().find(|x| sc.agents[x.agent].id == "oncoming").unwrap();
    check_modes(&on.modes, 60);
    let ends: Vec<_> = on.modes.iter().map(|m| m.points.last().unwrap().pos).collect();
    // Some mode goes straight south, some turns (x far from the approach lane).
    assert!(ends.iter().any(|e| e.y < -10.0 && e.x.abs() < 3.0));
    assert!(ends.iter().any(|e| e.x.abs() > 10.0));
}

#[test]
fn a_standing_car_off_its_lanes_centre_stays_put_unless_it_moves_off() {
    // The cutter standing 1.2 m right of the left lane's centre (y = 3.5), facing along it.
    let mut sc = scenario("cut_in");
    let cutter = sc.agents.iter().position(|a| a.id == "cutter").unwrap();
    let first = sc.agents[cutter].track.states[0];
    let standing = planner::scene::AgentState {
        pos: v2(first.pos.x, 2.3),
        yaw: 0.0,
        v: 0.0,
        vel: v2(0.0, 0.0),
        acc: 0.0,
        ..first
    };
    sc.agents[cutter].track.states = vec![standing, planner::scene::AgentState { t: 10.0, ..standing }];
    let p = PredictionParams::default();
    let preds = predict_all(&sc.map, &sc.agents, 0.0, &p, None);
    let pr = preds.iter().find(|x| x.agent == cutter).unwrap();
    assert_eq!(pr.source, "lane_graph");
    check_modes(&pr.modes, 60);
    // Keeping its speed (standing) it does not slide sideways onto the lane's centre...
    let keeps: Vec<_> = pr.modes.iter().filter(|m| m.points.last().unwrap().pos.x - standing.pos.x < 0.1).collect();
    assert!(!keeps.is_empty());
    for m in keeps {
        assert!(m.points.iter().all(|q| (q.pos - standing.pos).norm() < 1e-6), "a standing mode moved");
    }
    // ... moving off along the left lane it closes the offset as it goes.
    let along =
        pr.modes.iter().find(|m| m.points.last().unwrap().pos.x - standing.pos.x > 10.0).expect("a mode moving off");
    let end = along.points.last().unwrap().pos;
    assert!((end.y - 3.5).abs() < 0.05 || end.y.abs() < 0.05, "ends on a lane's centre: {end:?}");
}

#[test]
fn lane_graph_falls_back_to_physics_off_the_map() {
    let mut sc = scenario("cut_in");
    // Move the follower far off the road.
    for s in &mut sc.agents[1].track.states {
        s.pos.y += 40.0;
    }
    let ctx_params = PredictionParams::default();
    let ctx = Context { map: &sc.map, t0: 0.0, params: &ctx_params };
    let modes = builtin(PredictorKind::LaneGraph).predict(&ctx, &sc.agents[1]);
    assert_eq!(modes.len(), 3, "CV, CTRV, CA");
    check_modes(&modes, 60);
}

#[test]
fn physics_predictors() {
    let sc = scenario("multi_lane");
    for kind in [PredictorKind::Cv, PredictorKind::Ctrv, PredictorKind::Ca, PredictorKind::Physics] {
        let preds = predict_all(&sc.map, &sc.agents, 0.0, &params(kind), None);
        for p in preds.iter().filter(|p| sc.agents[p.agent].class.is_motorized()) {
            check_modes(&p.modes, 60);
            // The truck at 10 m/s straight: 60 m in 6 s.
            if sc.agents[p.agent].id == "truck" {
                let d = p.modes[0].points[60].pos - p.modes[0].points[0].pos;
                assert!((d.norm() - 60.0).abs() < 1e-6, "{kind:?}: {}", d.norm());
            }
        }
    }
}

#[test]
fn oracle_returns_the_logged_future_and_says_so() {
    let sc = scenario("cut_in");
    let preds = predict_all(&sc.map, &sc.agents, 1.0, &params(PredictorKind::Oracle), None);
    let c = preds.iter().find(|x| sc.agents[x.agent].id == "cutter").unwrap();
    assert_eq!(c.source, "oracle");
    assert_eq!(c.modes.len(), 1);
    let logged = sc.agents[c.agent].track.state_at(3.0).unwrap().pos;
    assert!((c.modes[0].points[20].pos - logged).norm() < 1e-9);
    // The log ends at 8 s: the oracle stops there.
    assert_eq!(c.modes[0].points.len(), 61);
    let late = predict_all(&sc.map, &sc.agents, 5.0, &params(PredictorKind::Oracle), None);
    assert_eq!(late[0].modes[0].points.len(), 31);
}

#[test]
fn file_predictor_reads_the_documented_format() {
    let f = FilePredictions::load(&root().join("tests/data/predictions_sample.json")).unwrap();
    let sc = scenario("cut_in");
    let preds = predict_all(&sc.map, &sc.agents, 0.0, &PredictionParams::default(), Some(&f));
    let c = preds.iter().find(|x| sc.agents[x.agent].id == "cutter").unwrap();
    assert_eq!(c.source, "file");
    assert_eq!(c.modes.len(), 2);
    assert!((c.modes[0].probability - 0.75).abs() < 1e-12);
    // Current position first, then the six file steps.
    assert_eq!(c.modes[0].points.len(), 7);
    assert_eq!(c.modes[0].points[6].pos, v2(15.0, 2.5));
    assert!((c.modes[1].points[2].v - 15.0).abs() < 1e-9);
    // Agents the file does not list use the built-in predictor.
    let other = preds.iter().find(|x| sc.agents[x.agent].id == "follower").unwrap();
    assert_eq!(other.source, "lane_graph");
    // At another time the file does not apply.
    let later = predict_all(&sc.map, &sc.agents, 1.0, &PredictionParams::default(), Some(&f));
    assert!(later.iter().all(|p| p.source != "file"));
}

#[test]
fn file_predictor_rejects_bad_files() {
    let cases = [
        (
            r#"{"t0": 0, "dt": 0.1, "agents": {"a": {"trajectories": [[[0,0]]], "probabilities": [1, 2]}}}"#,
            "agents.a.probabilities",
        ),
        (r#"{"t0": 0, "dt": -1, "agents": {}}"#, "dt"),
        (
            r#"{"t0": 0, "dt": 0.1, "agents": {"a": {"trajectories": [[[0,0]], [[0,0],[1,1]]], "probabilities": [1, 1]}}}"#,
            "agents.a.trajectories[1]",
        ),
        (
            r#"{"t0": 0, "dt": 0.1, "agents": {"a": {"trajectories": [[[0,0]]], "probabilities": [-1]}}}"#,
            "agents.a.probabilities",
        ),
    ];
    for (text, field) in cases {
        let e = FilePredictions::parse("p.json", text).unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert!(e.to_string().starts_with("p.json"));
    }
    let e = FilePredictions::parse("p.json", "{\"t0\": 0,\n \"dt\": }").unwrap_err();
    assert_eq!(e.position.map(|p| p.0), Some(2), "{e}");
}

/// The lane graph samples its paths with a search that walks on from the last segment: from any
/// starting segment, at stations in any order (before the start, on vertices, beyond the end),
/// it gives exactly `point_at` and `tangent_at`.
#[test]
fn a_walking_path_search_answers_as_the_full_one() {
    use planner::geometry::Polyline;
    let line = Polyline::new([v2(0.0, 0.0), v2(3.0, 0.5), v2(4.0, 4.0), v2(9.0, 4.5), v2(9.5, 9.0)]).unwrap();
    let mut stations: Vec<f64> = (-10..=100).map(|k| 0.17 * k as f64).collect();
    stations.extend(line.stations());
    stations.extend([0.0, line.length(), 3.0, 1.0, 15.0, -2.0, 6.0]);
    let mut rng = crate::common::Rng::new(7);
    for hint in [0usize, 1, 2, 3, 7] {
        let mut from = hint;
        for &s in &stations {
            if rng.chance(1, 5) {
                from = rng.below(6);
            }
            assert_eq!(line.point_and_tangent_at(s, &mut from), (line.point_at(s), line.tangent_at(s)), "s {s}");
        }
    }
}
