//! CommonRoad solution files: the driven ego trajectory as a kinematic single-track (KS)
//! trajectory, readable by `commonroad-io`'s `CommonRoadSolutionReader` and checked by the
//! drivability checker's solution checker.
//!
//! States are the footprint centre (`x`, `y`), `steeringAngle`, `velocity`, `orientation` and the
//! integer `time` step; the benchmark id is `KS<vehicle type>:<cost function>:<scenario>:<version>`.
//! No date or computation time is written, so the same run gives the same file.

use crate::config::CommonRoadParams;
use crate::error::InputError;
use crate::scene::{Scenario, VehicleState};

/// The solution XML of a driven trajectory: `(t, state)` at the scenario's steps from time 0.
pub fn write(
    scenario: &Scenario,
    states: &[(f64, VehicleState)],
    params: &CommonRoadParams,
) -> Result<String, InputError> {
    let Some(info) = &scenario.commonroad else {
        return Err(InputError::new(
            scenario.name.as_str(),
            "commonroad",
            "a solution file needs a CommonRoad scenario (a .xml file, or TOML imported from one)",
        ));
    };
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
    s.push_str(&format!(
        "<CommonRoadSolution benchmark_id=\"KS{}:{}:{}:{}\">\n",
        params.vehicle_type,
        escape(&params.cost_function),
        escape(&info.benchmark_id),
        escape(&info.version)
    ));
    s.push_str(&format!("  <ksTrajectory planningProblem=\"{}\">\n", info.planning_problem_id));
    let body = &scenario.ego.body;
    for (t, st) in states {
        let k = info.initial_time_step + (t / scenario.dt).round() as i64;
        let c = st.pose.centre(body);
        s.push_str(&format!(
            "    <ksState>\n      <x>{}</x>\n      <y>{}</y>\n      <steeringAngle>{}</steeringAngle>\n      \
             <velocity>{}</velocity>\n      <orientation>{}</orientation>\n      <time>{k}</time>\n    </ksState>\n",
            c.x, c.y, st.steer, st.v, st.pose.yaw
        ));
    }
    s.push_str("  </ksTrajectory>\n</CommonRoadSolution>\n");
    Ok(s)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
