//! Closed-loop metrics: collisions, distances, time to collision, drivable-area compliance,
//! progress, comfort against the nuPlan thresholds, risk exposure, compute time.

use serde::Serialize;

use super::Trace;
use crate::contact::{self, Box2};
use crate::geometry::{heading, Vec2};
use crate::plan::PlanStatus;
use crate::scene::{Agent, AgentState, Body, Ego, Goal, GoalGap, Pose, Scenario};

/// nuPlan comfort thresholds.
pub const LON_ACCEL: (f64, f64) = (-4.05, 2.40);
pub const LAT_ACCEL: f64 = 4.89;
pub const YAW_RATE: f64 = 0.95;
pub const LON_JERK: f64 = 4.13;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Collision {
    pub t: f64,
    pub agent: String,
    /// Who drove into whom (see [`CollisionKind::classify`]).
    pub kind: CollisionKind,
}

/// Who caused a collision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    /// The ego's footprint overlapped the agent's in the first step: nothing could be done.
    AtStart,
    /// The agent (following its recording) drove into an ego that kept its lane at a legal speed
    /// and was not moving towards it (see [`CollisionKind::classify`]).
    AgentIntoEgo,
    /// Otherwise: the ego drove into the agent.
    EgoIntoAgent,
}

impl CollisionKind {
    /// Closing speed of the ego towards the agent below which the ego is not driving into it [m/s].
    const EGO_CLOSING: f64 = 0.5;
    /// Lateral offset from the route within which the ego keeps its lane [m].
    const IN_LANE: f64 = 1.75;

    /// Classifies the first contact at step `k` between the ego (box `ego`, velocity `v_ego`,
    /// lateral offset `offset` from its route, speed `speed` against its speed limit `limit`) and
    /// an agent's box `agent`. The agent drove into the ego only where the ego keeps its lane, at
    /// a legal speed, and does not move towards the agent faster than [`Self::EGO_CLOSING`],
    /// neither along the contact's normal (out of the ego's box towards the agent's: a merge
    /// into the side of a car whose centre lies abeam is the ego's) nor along the line between
    /// the centres (a rear-end into a car ahead that overlaps the ego's width only partly, where
    /// the boxes first overlap least sideways, is the ego's too).
    pub fn classify(k: usize, ego: &Box2, v_ego: Vec2, agent: &Box2, offset: f64, speed: f64, limit: f64) -> Self {
        if k == 0 {
            return CollisionKind::AtStart;
        }
        let closing = |towards: Option<Vec2>| towards.map_or(0.0, |n| v_ego.dot(&n));
        let ego_closing =
            closing(contact::contact_normal(ego, agent, 1.0)).max(closing((agent.c - ego.c).try_normalize(1e-9)));
        let legal = speed <= limit * 1.05 + 0.5;
        if ego_closing <= Self::EGO_CLOSING && offset.abs() <= Self::IN_LANE && legal {
            CollisionKind::AgentIntoEgo
        } else {
            CollisionKind::EgoIntoAgent
        }
    }

    pub fn text(self) -> &'static str {
        match self {
            CollisionKind::AtStart => "overlapping at the start",
            CollisionKind::AgentIntoEgo => "agent into ego",
            CollisionKind::EgoIntoAgent => "ego into agent",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MinDistance {
    pub value: f64,
    pub agent: Option<String>,
    pub t: f64,
}

/// A step that braked harder than the comfort limit (`LON_ACCEL.0`), with what lay ahead.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HardBrake {
    pub t: f64,
    pub accel: f64,
    /// The status of the plan in force (`safety_filter`: the checked filter replaced it).
    pub status: Option<PlanStatus>,
    /// The agent ahead the ego would touch first at constant velocities (within 5 s).
    pub threat: Option<Threat>,
    /// Whether braking at the comfort limit could not have kept clear of it: the deceleration
    /// the threat needs exceeds `-LON_ACCEL.0`.
    pub unavoidable: bool,
}

/// A note the planner made about one replan (a QP failure, a fallback, the safety filter).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanNote {
    pub t: f64,
    pub status: PlanStatus,
    pub note: String,
}

/// An agent ahead on a collision course at constant velocities.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Threat {
    pub agent: String,
    /// Time to collision [s].
    pub ttc: f64,
    /// The deceleration that stops the closing within the gap, gap / (2 ttc^2) at a constant
    /// closing speed [m/s^2] (None: touching already).
    pub required_decel: Option<f64>,
}

/// Max |x|, RMS and the count of steps beyond the threshold of one comfort signal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Signal {
    pub max_abs: f64,
    pub rms: f64,
    pub violations: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comfort {
    pub longitudinal_accel: Signal,
    pub lateral_accel: Signal,
    pub longitudinal_jerk: Signal,
    pub yaw_rate: Signal,
    /// Steps beyond any threshold.
    pub violating_steps: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

/// Wall-clock figures of a run: kept apart from the report, which is the same for the same input.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    pub compute_ms_per_cycle: Percentiles,
    /// Every planning cycle's compute [ms], in order (a file's figures pool its egos' cycles).
    #[serde(skip)]
    pub cycles_ms: Vec<f64>,
    pub total_ms: f64,
    /// Simulated time over wall-clock time.
    pub realtime_factor: f64,
}

/// The report of one replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub scenario: String,
    pub duration: f64,
    pub steps: usize,
    pub collision: Option<Collision>,
    pub min_distance: MinDistance,
    /// Smallest constant-velocity time to collision over the run [s] (None: never within 5 s).
    pub min_ttc: Option<f64>,
    /// Time with a footprint corner outside the drivable area [s].
    pub offroad_time: f64,
    /// Progress along the route [m].
    pub progress: f64,
    /// Progress over the logged ego's, when the scenario has a logged ego.
    pub progress_ratio: Option<f64>,
    /// Whether and when the goal region was reached (None: the scenario has no goal).
    pub goal: Option<GoalResult>,
    pub comfort: Comfort,
    /// Every step below the comfort limit of braking, and whether a collision forced it.
    pub hard_braking: Vec<HardBrake>,
    /// Every note the planner made about a replan, in time order.
    pub plan_notes: Vec<PlanNote>,
    /// Integrated footprint risk of the whole field and of the agents' part [risk s].
    pub integrated_risk: f64,
    pub integrated_agent_risk: f64,
    pub replans: usize,
    pub scp_iterations_mean: f64,
    pub scp_iterations_max: usize,
    pub fallbacks: usize,
}

/// The goal outcome of a replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalResult {
    pub reached: bool,
    /// Time of arrival [s].
    pub t: Option<f64>,
    /// Why a goal was not reached (None when it was).
    pub missed: Option<GoalMiss>,
}

/// Where a run came closest to a goal it did not reach: the step with the fewest failing parts
/// (then the smallest gaps) over every goal state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalMiss {
    /// The goal state (index into the goal's states) and the time [s] of that step.
    pub state: usize,
    pub t: f64,
    /// The parts that failed there ("place", "time", "speed", "heading").
    pub failed: Vec<&'static str>,
    /// The gaps there: distance to the place [m]; time [s] and speed [m/s] outside their windows
    /// (negative: before or below); heading outside its window [rad].
    pub place: f64,
    pub time: f64,
    pub speed: f64,
    pub heading: f64,
    /// When the footprint centre was first inside the goal's place (None: never).
    pub in_place_at: Option<f64>,
}

impl GoalMiss {
    /// Where `trace` came closest to `goal` (None without steps).
    pub fn of(goal: &Goal, trace: &Trace) -> Option<GoalMiss> {
        // (failing parts, size of the gaps, goal state, time, gaps) of the closest step so far.
        let mut best: Option<(usize, f64, usize, f64, GoalGap)> = None;
        let mut in_place_at = None;
        for s in &trace.steps {
            let (c, yaw, v) = (s.state.pose.centre(&trace.body), s.state.pose.yaw, s.state.v);
            for (i, g) in goal.states.iter().enumerate() {
                let gap = g.gap(s.t, c, yaw, v);
                if gap.place == 0.0 && in_place_at.is_none() {
                    in_place_at = Some(s.t);
                }
                // Gaps on a common scale: 1 m, 1 s, 1 m/s and 0.1 rad count alike.
                let key = (gap.failed_count(), gap.place + gap.time.abs() + gap.speed.abs() + gap.heading / 0.1);
                if best.as_ref().is_none_or(|b| key < (b.0, b.1)) {
                    best = Some((key.0, key.1, i, s.t, gap));
                }
            }
        }
        best.map(|(_, _, state, t, gap)| GoalMiss {
            state,
            t,
            failed: gap.failed(),
            place: gap.place,
            time: gap.time,
            speed: gap.speed,
            heading: gap.heading,
            in_place_at,
        })
    }

    /// A short text: the failing parts at the closest step, e.g. "place 12.3 m at 8.0 s".
    pub fn text(&self) -> String {
        let parts: Vec<String> = self
            .failed
            .iter()
            .map(|&p| match p {
                "place" => format!("place {:.1} m", self.place),
                "time" if self.time < 0.0 => format!("{:.1} s early", -self.time),
                "time" => format!("{:.1} s late", self.time),
                "speed" if self.speed < 0.0 => format!("{:.1} m/s slow", -self.speed),
                "speed" => format!("{:.1} m/s fast", self.speed),
                _ => format!("heading {:.2} rad", self.heading),
            })
            .collect();
        format!("{} at {:.1} s", parts.join(", "), self.t)
    }
}

/// The ego's box at a pose.
pub fn ego_box(body: &Body, pose: &Pose) -> Box2 {
    Box2 { c: pose.centre(body), yaw: pose.yaw, length: body.length, width: body.width }
}

/// Distance from the ego's box `eb` to an agent at time `t` (its box `b` there, from
/// [`agent_boxes`], in state `state`), and whether they overlap: against the exact shapes of an
/// occupancy where the file gives them and the agent is where its track puts it (CommonRoad's
/// checker tests those shapes), else against the box.
pub fn contact_with(eb: &Box2, agent: &Agent, state: Option<AgentState>, b: &Box2, t: f64) -> (f64, bool) {
    let on_track = |st: AgentState| agent.track.state_at(t).is_some_and(|r| (r.pos - st.pos).norm() < 1e-6);
    match agent.shapes_at(t).filter(|_| state.is_some_and(on_track)) {
        Some(shapes) => shapes
            .iter()
            .map(|p| contact::polygon_contact(eb, p))
            .fold((f64::INFINITY, false), |(d, o), (pd, po)| (d.min(pd), o || po)),
        None => (contact::distance(eb, b), contact::overlaps(eb, b)),
    }
}

/// Boxes of the agents present.
pub fn agent_boxes(agents: &[Agent], states: &[Option<AgentState>]) -> Vec<(usize, Box2)> {
    states
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            s.map(|s| {
                let (length, width) = agents[i].size_at(s.t);
                (i, Box2 { c: s.pos, yaw: s.yaw, length, width })
            })
        })
        .collect()
}

fn signal(values: &[f64], limit: impl Fn(f64) -> bool) -> Signal {
    let n = values.len().max(1) as f64;
    Signal {
        max_abs: values.iter().map(|v| v.abs()).fold(0.0, f64::max),
        rms: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        violations: values.iter().filter(|&&v| !limit(v)).count(),
    }
}

/// The median, 95th percentile (nearest rank) and maximum of `v`; zeros when it is empty.
pub fn percentiles(mut v: Vec<f64>) -> Percentiles {
    if v.is_empty() {
        return Percentiles { p50: 0.0, p95: 0.0, max: 0.0 };
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Percentiles { p50: at(0.5), p95: at(0.95), max: at(1.0) }
}

/// The wall-clock figures of a run that took `total_ms`.
pub fn timing(trace: &Trace, total_ms: f64) -> Timing {
    let sim_time = (trace.steps.len().max(1) - 1) as f64 * trace.dt;
    let cycles_ms: Vec<f64> = trace.steps.iter().filter(|s| s.replanned).map(|s| s.compute_ms).collect();
    Timing {
        compute_ms_per_cycle: percentiles(cycles_ms.clone()),
        cycles_ms,
        total_ms,
        realtime_factor: sim_time / (total_ms / 1e3).max(1e-9),
    }
}

/// The report of `ego`'s run (the scenario's ego or one of its others).
pub fn report(scenario: &Scenario, ego: &Ego, trace: &Trace) -> Report {
    let dt = trace.dt;
    let body = &trace.body;
    let wheelbase = body.wheelbase;
    let mut collision = None;
    let mut min_distance = MinDistance { value: f64::INFINITY, agent: None, t: 0.0 };
    let mut min_ttc: Option<f64> = None;
    let mut offroad_steps = 0;
    let (mut lon, mut lat, mut jerk, mut yaw_rate) = (vec![], vec![], vec![], vec![]);
    let mut violating_steps = 0;
    let mut prev_accel = None;
    let mut hard_braking = Vec::new();
    let mut status = None;
    for (k, s) in trace.steps.iter().enumerate() {
        status = s.plan_status.or(status);
        // The agent ahead touched first at constant velocities: (time to collision, gap, agent).
        let mut threat: Option<(f64, f64, &Agent)> = None;
        let (pose, v, steer) = (s.state.pose, s.state.v, s.state.steer);
        let (eb, h) = (ego_box(body, &pose), heading(pose.yaw));
        let companions: Vec<Option<AgentState>> = trace.companions.iter().map(|a| a.track.state_at(s.t)).collect();
        let everyone = agent_boxes(&scenario.agents, &trace.agents[k])
            .into_iter()
            .map(|(i, b)| (&scenario.agents[i], trace.agents[k][i], b))
            .chain(
                agent_boxes(&trace.companions, &companions)
                    .into_iter()
                    .map(|(i, b)| (&trace.companions[i], companions[i], b)),
            );
        for (agent, state, b) in everyone {
            let (d, touching) = contact_with(&eb, agent, state, &b, s.t);
            if d < min_distance.value {
                min_distance = MinDistance { value: d, agent: Some(agent.id.clone()), t: s.t };
            }
            if collision.is_none() && touching {
                let at = ego.reference.project(eb.c);
                let kind = CollisionKind::classify(k, &eb, h * v, &b, at.d, v, ego.cruise_at(at.s));
                collision = Some(Collision { t: s.t, agent: agent.id.clone(), kind });
            }
            let vel = state.map_or(Vec2::zeros(), |a| a.vel);
            if let Some(ttc) = contact::time_to_collision(&eb, h * v, &b, vel, 5.0, 0.1) {
                min_ttc = Some(min_ttc.map_or(ttc, |m: f64| m.min(ttc)));
                if (b.c - eb.c).dot(&h) > 0.0 && threat.is_none_or(|t| ttc < t.0) {
                    threat = Some((ttc, d, agent));
                }
            }
        }
        if !scenario.map.is_empty() && pose.corners(body).iter().any(|c| !scenario.map.is_drivable(*c)) {
            offroad_steps += 1;
        }
        if k + 1 < trace.steps.len() {
            let yr = v * steer.tan() / wheelbase;
            let j = prev_accel.map_or(0.0, |a: f64| (s.accel - a) / dt);
            prev_accel = Some(s.accel);
            let bad = s.accel < LON_ACCEL.0
                || s.accel > LON_ACCEL.1
                || (v * yr).abs() > LAT_ACCEL
                || yr.abs() > YAW_RATE
                || j.abs() > LON_JERK;
            violating_steps += bad as usize;
            if s.accel < LON_ACCEL.0 {
                let threat = threat.map(|(ttc, gap, a)| Threat {
                    agent: a.id.clone(),
                    ttc,
                    required_decel: (ttc > 0.0).then(|| gap / (2.0 * ttc * ttc)),
                });
                let unavoidable = threat.as_ref().is_some_and(|t| t.required_decel.is_none_or(|a| a > -LON_ACCEL.0));
                hard_braking.push(HardBrake { t: s.t, accel: s.accel, status, threat, unavoidable });
            }
            lon.push(s.accel);
            lat.push(v * yr);
            jerk.push(j);
            yaw_rate.push(yr);
        }
    }
    let centres = trace.centres();
    let station = |c: Option<&Vec2>| c.map_or(0.0, |c| ego.reference.project(*c).s);
    let replans: Vec<&super::StepLog> = trace.steps.iter().filter(|s| s.replanned).collect();
    let sim_time = (trace.steps.len().max(1) - 1) as f64 * dt;
    Report {
        scenario: scenario.name.clone(),
        duration: sim_time,
        steps: trace.steps.len().max(1) - 1,
        collision,
        min_distance,
        min_ttc,
        offroad_time: offroad_steps as f64 * dt,
        progress: station(centres.last()) - station(centres.first()),
        progress_ratio: progress_ratio(scenario, ego, trace),
        goal: ego.goal.as_ref().map(|g| GoalResult {
            reached: trace.goal_reached.is_some(),
            t: trace.goal_reached,
            missed: if trace.goal_reached.is_some() { None } else { GoalMiss::of(g, trace) },
        }),
        comfort: Comfort {
            longitudinal_accel: signal(&lon, |a| (LON_ACCEL.0..=LON_ACCEL.1).contains(&a)),
            lateral_accel: signal(&lat, |a| a.abs() <= LAT_ACCEL),
            longitudinal_jerk: signal(&jerk, |a| a.abs() <= LON_JERK),
            yaw_rate: signal(&yaw_rate, |a| a.abs() <= YAW_RATE),
            violating_steps,
        },
        hard_braking,
        plan_notes: replans
            .iter()
            .filter_map(|s| s.plan_status.map(|status| (s, status)))
            .flat_map(|(s, status)| s.plan_notes.iter().map(move |n| PlanNote { t: s.t, status, note: n.clone() }))
            .collect(),
        integrated_risk: trace.steps.iter().take(trace.steps.len().max(1) - 1).map(|s| s.risk * dt).sum(),
        integrated_agent_risk: trace.steps.iter().take(trace.steps.len().max(1) - 1).map(|s| s.agent_risk * dt).sum(),
        replans: replans.len(),
        scp_iterations_mean: replans.iter().map(|s| s.scp_iterations as f64).sum::<f64>() / replans.len().max(1) as f64,
        scp_iterations_max: replans.iter().map(|s| s.scp_iterations).max().unwrap_or(0),
        fallbacks: replans.iter().filter(|s| s.plan_status == Some(PlanStatus::Fallback)).count(),
    }
}

/// The ego's progress along its reference over the logged ego's in the same time (None without a
/// logged ego, or when the logged ego hardly moved).
fn progress_ratio(scenario: &Scenario, ego: &Ego, trace: &Trace) -> Option<f64> {
    let logged = scenario.egos().into_iter().find(|e| std::ptr::eq(e.0, ego))?.2?;
    let (first, last) = (trace.steps.first()?, trace.steps.last()?);
    let reference = &ego.reference;
    let s_of = |t: f64| logged.track.state_at(t.min(logged.track.end())).map(|s| reference.project(s.pos).s);
    let expert = s_of(last.t)? - s_of(first.t)?;
    let centre = |s: &super::StepLog| s.state.pose.centre(&trace.body);
    let ours = reference.project(centre(last)).s - reference.project(centre(first)).s;
    (expert > 0.5).then_some(ours / expert)
}
