"""Checks planner solution files with the CommonRoad reference tools.

Usage: python check_solutions.py SCENARIO.xml SOLUTION.xml [SCENARIO.xml SOLUTION.xml ...]
       [--ignore-obstacle SCENARIO_NAME:ID ...] [--with-aligned]

For each pair, prints one JSON line with the outcome of the drivability checker's checks:
starts_at_correct_state, solution_feasible (kinematic feasibility of the declared vehicle model
and type), obstacle_collision (against the scenario's obstacles), boundary_collision (the road
boundary as the checker's own `valid_solution` builds it: the lanelet network's triangulation),
ego_collision (the egos of a multi-problem file against each other), goal_reached and
solved_all_problems; and, as information with --with-aligned (it builds a second boundary, about
as slow as the first), boundary_collision_aligned (the stricter road boundary
from `create_road_boundary_obstacle(method="aligned_triangulation")`, which also closes
sub-millimetre seams between lanelets). Where the checker's own triangulation fails on a file
(an internal error such as "list.remove(x): x not in list", not a collision), boundary_collision
takes the aligned triangulation's verdict and boundary_method says so. A failed check records its exception text. Exit code 0
when every pair passed the start, feasibility, obstacle, boundary, ego and all-problems checks
(the checks `valid_solution` makes, without the goal), 1 otherwise.
Obstacles named with --ignore-obstacle (the logged ego a scenario keeps) are removed first.
"""
import json
import sys
import traceback

from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.solution import CommonRoadSolutionReader
import commonroad_dc.feasibility.solution_checker as sc
from commonroad_dc.boundary.boundary import create_road_boundary_obstacle
from commonroad_dc.pycrcc import CollisionChecker


def boundary_collision_aligned(scenario, planning_problems, solution):
    _, road_boundary = create_road_boundary_obstacle(scenario, method="aligned_triangulation")
    checker = CollisionChecker()
    checker.add_collision_object(road_boundary)
    for pp_solution in solution.planning_problem_solutions:
        ego = sc._create_pp_solution_collision_object(planning_problems, pp_solution, scenario.dt)
        if checker.collide(ego):
            raise sc.CollisionException("the ego leaves the road boundary")
    return False


def boundary_collision(scenario, planning_problems, solution, method):
    try:
        out = sc.boundary_collision(scenario, planning_problems, solution)
        method["boundary_method"] = "triangulation"
        return out
    except sc.CollisionException:
        method["boundary_method"] = "triangulation"
        raise
    except Exception as e:  # the triangulation itself failed on this file
        method["boundary_method"] = "aligned_triangulation (triangulation failed: " + (str(e) or type(e).__name__) + ")"
        return boundary_collision_aligned(scenario, planning_problems, solution)


def check(scenario_path, solution_path, ignore, with_aligned):
    scenario, planning_problems = CommonRoadFileReader(scenario_path).open()
    for oid in ignore:
        obstacle = scenario.obstacle_by_id(oid)
        if obstacle is not None:
            scenario.remove_obstacle(obstacle)
    solution = CommonRoadSolutionReader.open(solution_path)
    method = {}
    checks = {
        "starts_at_correct_state": lambda: sc.starts_at_correct_state(solution, planning_problems),
        "solution_feasible": lambda: all(v[0] for v in sc.solution_feasible(solution, scenario.dt, planning_problems).values()),
        "obstacle_collision": lambda: sc.obstacle_collision(scenario, planning_problems, solution),
        "boundary_collision": lambda: boundary_collision(scenario, planning_problems, solution, method),
        "ego_collision": lambda: sc.ego_collision(scenario, planning_problems, solution),
        "goal_reached": lambda: sc.goal_reached(scenario, planning_problems, solution),
        "solved_all_problems": lambda: sc.solved_all_problems(planning_problems, solution),
    }
    if with_aligned:
        checks["boundary_collision_aligned"] = lambda: boundary_collision_aligned(scenario, planning_problems, solution)
    out = {"scenario": str(scenario.scenario_id), "solution": solution_path}
    for name, fn in checks.items():
        try:
            out[name] = fn()
        except Exception as e:  # a failed check raises; record why
            out[name] = "failed: " + (str(e) or type(e).__name__) + (
                " <- " + str(e.__cause__) if e.__cause__ else "")
    out.update(method)
    # Pass: every problem solved, starting right, feasible (True), without obstacle or ego
    # collision and inside the road boundary (False, not an exception).
    out["passed"] = out["starts_at_correct_state"] is True and out["solution_feasible"] is True \
        and out["obstacle_collision"] is False and out["boundary_collision"] is False \
        and out["ego_collision"] is False and out["solved_all_problems"] is True
    return out


def main(argv):
    ignore = {}
    args = []
    with_aligned = False
    it = iter(argv)
    for a in it:
        if a == "--with-aligned":
            with_aligned = True
        elif a == "--ignore-obstacle":
            name, oid = next(it).rsplit(":", 1)
            ignore.setdefault(name, []).append(int(oid))
        else:
            args.append(a)
    if len(args) % 2 or not args:
        print(__doc__, file=sys.stderr)
        return 2
    ok = True
    for scenario_path, solution_path in zip(args[::2], args[1::2]):
        try:
            name = scenario_path.rsplit("/", 1)[-1].rsplit(".", 1)[0]
            out = check(scenario_path, solution_path, ignore.get(name, []), with_aligned)
        except Exception:
            out = {"scenario": scenario_path, "solution": solution_path, "passed": False,
                   "error": traceback.format_exc()}
        ok &= out["passed"]
        print(json.dumps(out), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
