//! CommonRoad solution files: the driven ego trajectories as kinematic single-track (KS)
//! trajectories, one per planning problem, readable by `commonroad-io`'s
//! `CommonRoadSolutionReader` and checked by the drivability checker's solution checker.
//!
//! States are the footprint centre (`x`, `y`), `steeringAngle`, `velocity`, `orientation` and the
//! integer `time` step; the benchmark id is `KS<vehicle type>:<cost function>:<scenario>:<version>`
//! (with bracketed lists, one entry per problem, for several problems).
//! No date or computation time is written, so the same run gives the same file.

use crate::config::CommonRoadParams;
use crate::error::InputError;
use crate::scene::{Body, Scenario, VehicleState};

/// One planning problem's driven trajectory: `(t, state)` at the scenario's steps.
pub struct ProblemSolution<'a> {
    pub planning_problem_id: i64,
    pub body: &'a Body,
    pub states: Vec<(f64, VehicleState)>,
}

/// The solution XML of the scenario's driven trajectories.
pub fn write(
    scenario: &Scenario,
    problems: &[ProblemSolution],
    params: &CommonRoadParams,
) -> Result<String, InputError> {
    let Some(info) = &scenario.commonroad else {
        return Err(InputError::new(
            scenario.name.as_str(),
            "commonroad",
            "a solution file needs a CommonRoad scenario (a .xml file, or TOML imported from one)",
        ));
    };
    // One vehicle model and cost function per problem: `[KS2,KS2]:[JB1,JB1]` for two problems.
    let list = |one: String| {
        if problems.len() == 1 {
            one
        } else {
            format!("[{}]", vec![one; problems.len()].join(","))
        }
    };
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
    s.push_str(&format!(
        "<CommonRoadSolution benchmark_id=\"{}:{}:{}:{}\">\n",
        list(format!("KS{}", params.vehicle_type)),
        list(escape(&params.cost_function)),
        escape(&info.benchmark_id),
        escape(&info.version)
    ));
    for p in problems {
        s.push_str(&format!("  <ksTrajectory planningProblem=\"{}\">\n", p.planning_problem_id));
        for (t, st) in &p.states {
            let k = info.initial_time_step + (t / scenario.dt).round() as i64;
            let c = st.pose.centre(p.body);
            s.push_str(&format!(
                "    <ksState>\n      <x>{}</x>\n      <y>{}</y>\n      <steeringAngle>{}</steeringAngle>\n      \
                 <velocity>{}</velocity>\n      <orientation>{}</orientation>\n      <time>{k}</time>\n    </ksState>\n",
                c.x, c.y, st.steer, st.v, st.pose.yaw
            ));
        }
        s.push_str("  </ksTrajectory>\n");
    }
    s.push_str("</CommonRoadSolution>\n");
    Ok(s)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
