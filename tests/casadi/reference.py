#!/usr/bin/env python3
"""IPOPT (through CasADi) against the planner on the planner's own planning problems.

Usage: reference.py --planner BIN --config CONFIG.toml --work DIR [--reps K] [--json OUT.json]
                    [--md OUT.md] SCENARIO [SCENARIO ...]

For each scenario:
1. the planner plans once, cold, at t = 0 (`planner plan --dump-problem`), which also dumps the
   problem: start state, route and its profile, weights, limits, the field on a grid, and the
   inputs its SCP starts from;
2. the same problem is built as an NLP in CasADi (SX graph, multiple shooting, exact Hessian,
   IPOPT with its default tolerances): the kinematic bicycle at the rear axle with one RK4 step
   per plan step, inputs boxed, speed / steering / corridor as soft limits with the planner's
   linear and quadratic slack penalties, the footprint risk from the dumped field (a cubic
   B-spline through the grid values, sampled at the footprint points, log-mean-exp as the
   planner aggregates), effort, input change, route tracking and the terminal factor. The route
   terms use the planner's exact projection, tabulated at the grid nodes and interpolated like
   the field; the corridor and the speed reference are tabulated along the route;
3. IPOPT starts from the planner's initial guess (the same inputs, their rollout, slacks at the
   violations);
4. IPOPT's inputs are scored with the planner's own objective (`planner plan --score-inputs`),
   so both costs are the same function: the analytic field and the exact route projection;
5. with --reps K, both are timed K times, alternating (the planner's `solve_ms` from
   timing.json; IPOPT's solver call), and the medians reported.

The config must describe a problem the dump holds entirely: the field of the planning instant
for every step (`time_indexed_field = false`), the risk budget and the keep-out constraints out of
reach. Writes one JSON object with a row per scenario, and a markdown table.
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

STATION = 1.0  # route profile spacing [m] (src/plan/profile.rs)
TABLE_STEP = 0.05  # spacing of the route-station tables [m]
MARGIN = 20.0  # grid crop around everything the plans reach [m]


class Route:
    """A polyline with the planner's nearest-point projection (first of equal distances)."""

    def __init__(self, points):
        pts = [np.asarray(points[0], float)]
        for p in points[1:]:
            p = np.asarray(p, float)
            if np.linalg.norm(p - pts[-1]) > 1e-9:
                pts.append(p)
        self.p = np.array(pts)
        self.s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.p, axis=0), axis=1))])
        self.length = float(self.s[-1])

    def project(self, q):
        """Station, foot and the tangent (of the segment `tangent_at(s)` picks) for points q (n x 2)."""
        q = np.atleast_2d(q)
        a, ab = self.p[:-1], np.diff(self.p, axis=0)
        seg2 = (ab * ab).sum(1)
        out_s = np.empty(len(q))
        out_foot = np.empty((len(q), 2))
        for lo in range(0, len(q), 4096):
            qq = q[lo:lo + 4096]
            rel = qq[:, None, :] - a[None]
            t = np.clip((rel * ab[None]).sum(-1) / seg2[None], 0.0, 1.0)
            foot = a[None] + ab[None] * t[..., None]
            d2 = ((foot - qq[:, None, :]) ** 2).sum(-1)
            i = np.argmin(d2, axis=1)
            r = np.arange(len(qq))
            out_s[lo:lo + 4096] = self.s[i] + t[r, i] * np.sqrt(seg2[i])
            out_foot[lo:lo + 4096] = foot[r, i]
        # tangent_at(s): the segment whose start station is the last one <= s.
        k = np.clip(np.searchsorted(self.s, out_s, side="right"), 1, len(self.p) - 1) - 1
        tan = self.p[k + 1] - self.p[k]
        tan /= np.linalg.norm(tan, axis=1, keepdims=True)
        return out_s, out_foot, tan


def profile_at(values, s):
    """RouteProfile::at: linear between stations, the last value beyond the end."""
    s = np.asarray(s, float)
    k = np.maximum(np.floor(s / STATION), 0).astype(int)
    last = k + 1 >= len(values)
    kk = np.minimum(k, len(values) - 2)
    w = np.clip(s / STATION - kk, 0.0, None)
    a, b = values[kk], values[kk + 1]
    with np.errstate(invalid="ignore"):
        out = np.where(np.isinf(a) | np.isinf(b), a, a * (1 - w) + b * w)
    return np.where(last, values[-1], out)


class Problem:
    def __init__(self, path):
        d = json.load(open(path))
        self.x0 = np.array(d["initial_state"], float)
        self.u_prev = np.array(d["previous_input"], float)
        self.goal_emphasis = [float(g) for g in d["goal_emphasis"]]
        # Per state: the speed reference before the curve caps, and the speed limit.
        self.desired_k = [float(v) for v in d["desired_per_state"]]
        self.ceiling_k = [float(v) for v in d["speed_ceiling"]]
        # Per state: how far a start above the route's speed limits has come down (comfortably).
        self.floor_k = [float(v) for v in d["limit_floor_per_state"]]
        self.L = float(d["wheelbase"])
        self.length, self.width, self.offset = map(float, d["footprint"])
        self.samples = np.array(d["footprint_samples"], float)
        self.desired = float(d["desired_speed"])
        self.route = Route(d["route"])
        prof = d["route_profile"]
        fix = lambda xs, inf: np.array([inf if v is None else v for v in xs], float)  # noqa: E731
        self.left, self.right = fix(prof["left"], np.inf), fix(prof["right"], -np.inf)
        self.cap = fix(prof["speed_cap"], np.inf)
        if d["road_closed"]:
            # The stop where the road ends binds (no goal ahead of the ego).
            self.cap = np.minimum(self.cap, fix(prof["end_cap"], np.inf))
        self.limit_cap = fix(prof["limit_cap"], np.inf)
        self.w, self.b = d["weights"], d["bounds"]
        g = d["field_grid"]
        self.gx = g["x0"] + (np.arange(g["nx"]) + 0.5) * g["resolution"]
        self.gy = g["y0"] + (np.arange(g["ny"]) + 0.5) * g["resolution"]
        self.field = np.array(d["field"], float).reshape(g["ny"], g["nx"])
        self.guess = np.array(d["initial_guess"], float)
        self.planned = np.array(d["planned_inputs"], float)
        self.N, self.dt = int(self.w["steps"]), float(self.w["dt"])

    def corridor(self, s):
        left, right = profile_at(self.left, s), profile_at(self.right, s)
        half = self.width / 2 + self.w["road_margin"]
        lo, hi = right + half, left - half
        mid = (lo + hi) / 2
        return np.where(lo > hi, mid, lo), np.where(lo > hi, mid, hi)

    def v_cap(self, s):
        return np.min([profile_at(self.cap, s + d) for d in range(11)], axis=0)

    def l_cap(self, s):
        return profile_at(self.limit_cap, s)

    def rollout(self, us):
        xs = [self.x0]
        for u in us:
            xs.append(rk4(xs[-1], u, self.L, self.dt, np))
        return np.array(xs)


def rk4(x, u, L, h, m):
    """One RK4 step of the kinematic bicycle at the rear axle (numpy or casadi)."""
    cat = (lambda *a: np.array(a)) if m is np else ca.vertcat

    def f(x):
        return cat(x[3] * m.cos(x[2]), x[3] * m.sin(x[2]), x[3] * m.tan(x[4]) / L, u[0], u[1])

    k1 = f(x)
    k2 = f(x + k1 * (h / 2))
    k3 = f(x + k2 * (h / 2))
    k4 = f(x + k3 * h)
    return x + (k1 + 2 * k2 + 2 * k3 + k4) * (h / 6)


class Nlp:
    """The planner's problem as an NLP over X (5 x N+1), U (2 x N), S (3 x N+1)."""

    def __init__(self, P):
        self.P = P
        reach = np.vstack([P.rollout(P.guess)[:, :2], P.rollout(P.planned)[:, :2]])
        lo, hi = reach.min(0) - MARGIN, reach.max(0) + MARGIN
        i0 = max(int(np.searchsorted(P.gx, lo[0])) - 1, 0)
        i1 = min(int(np.searchsorted(P.gx, hi[0])) + 1, len(P.gx))
        j0 = max(int(np.searchsorted(P.gy, lo[1])) - 1, 0)
        j1 = min(int(np.searchsorted(P.gy, hi[1])) + 1, len(P.gy))
        xs, ys = P.gx[i0:i1], P.gy[j0:j1]
        self.box = (xs[0], xs[-1], ys[0], ys[-1])
        # CasADi's grid values run with the first coordinate fastest: row-major (y, x) order.
        self.field = ca.interpolant("field", "bspline", [xs, ys], P.field[j0:j1, i0:i1].ravel(order="C"))
        X, Y = np.meshgrid(xs, ys)  # (ny, nx)
        s, foot, tan = P.route.project(np.stack([X.ravel(), Y.ravel()], 1))
        nrm = np.stack([-tan[:, 1], tan[:, 0]], 1)
        e = (nrm * (np.stack([X.ravel(), Y.ravel()], 1) - foot)).sum(1)
        table = lambda name, v: ca.interpolant(name, "bspline", [xs, ys], v)  # noqa: E731
        self.e, self.s = table("e", e), table("s", s)
        self.cos, self.sin = table("cos", tan[:, 0]), table("sin", tan[:, 1])
        st = np.append(np.arange(0.0, P.route.length, TABLE_STEP), P.route.length)
        lo_c, hi_c = P.corridor(st)
        self.s_max = float(st[-1])
        self.lo = ca.interpolant("lo", "bspline", [st], np.clip(lo_c, -1e3, 1e3))
        self.hi = ca.interpolant("hi", "bspline", [st], np.clip(hi_c, -1e3, 1e3))
        self.vcap = ca.interpolant("vcap", "bspline", [st], np.clip(P.v_cap(st), -1e3, 1e3))
        self.lcap = ca.interpolant("lcap", "linear", [st], np.clip(P.l_cap(st), -1e3, 1e3))
        self._build()

    def clamp(self, x, y):
        x0, x1, y0, y1 = self.box
        return ca.fmin(ca.fmax(x, x0), x1), ca.fmin(ca.fmax(y, y0), y1)

    def step(self, x, desired, floor):
        """Footprint risk, lateral offset, heading error, speed reference, corridor of a state
        whose speed reference before the caps is `desired`, above the speed limits' and the
        curves' caps down to `floor`."""
        P, w = self.P, self.P.w
        c, s_ = ca.cos(x[2]), ca.sin(x[2])
        vals = []
        for bx, by in P.samples:
            vals.append(self.field(ca.vertcat(*self.clamp(x[0] + c * bx - s_ * by, x[1] + s_ * bx + c * by))))
        vals = ca.vertcat(*vals)
        if w["footprint_aggregation"] == "average":
            risk = ca.sum1(vals) / len(P.samples)
        else:
            beta = w["smooth_max_sharpness"]
            risk = (ca.logsumexp(beta * vals) - math.log(len(P.samples))) / beta
        centre = ca.vertcat(*self.clamp(x[0] + P.offset * c, x[1] + P.offset * s_))
        e = self.e(centre)
        ch, sh = self.cos(centre), self.sin(centre)
        herr = ca.atan2(s_ * ch - c * sh, c * ch + s_ * sh)
        st = ca.fmin(ca.fmax(self.s(centre), 0.0), self.s_max)
        v_ref = ca.fmin(ca.fmin(ca.fmax(self.vcap(st), floor), ca.fmax(self.lcap(st), floor)), desired)
        return risk, e, herr, v_ref, self.lo(st), self.hi(st)

    def limits(self, x, terms, ceiling):
        """Rows g <= slack of the speed (limit `ceiling`), steering and corridor limits."""
        P, b = self.P, self.P.b
        _, e, _, _, lo, hi = terms
        lat = ca.atan(b["max_lat_accel"] * P.L / ca.fmax(x[3] * x[3], 1e-6))
        return ([x[3] - ceiling, b["min_speed"] - x[3]],
                [x[4] - b["max_steer"], -x[4] - b["max_steer"], x[4] - lat, -x[4] - lat],
                [e - hi, lo - e])

    def objective(self, X, U, S):
        P, w = self.P, self.P.w
        N = P.N
        J = 0
        terms = [self.step(X[:, k], P.desired_k[k], P.floor_k[k]) for k in range(N + 1)]
        for k in range(1, N + 1):
            risk, e, herr, vref, _, _ = terms[k]
            g = P.goal_emphasis[k]
            track = g * (w["w_lateral"] * e ** 2 + w["w_heading"] * herr ** 2) + w["w_speed"] * (X[3, k] - vref) ** 2
            J += w["w_risk"] * risk + (w["terminal_factor"] if k == N else 1.0) * track + w["w_steer"] * X[4, k] ** 2
        pen = [(w["slack_linear"], w["slack_quadratic"])] * 2 + [(w["road_slack_linear"], w["road_slack_quadratic"])]
        for k in range(N + 1):
            for j, (lin, quad) in enumerate(pen):
                J += lin * S[j, k] + quad * S[j, k] ** 2
        prev = ca.DM(P.u_prev)
        for k in range(N):
            u = U[:, k]
            J += w["w_accel"] * u[0] ** 2 + w["w_steer_rate"] * u[1] ** 2
            J += w["w_jerk"] * (u[0] - prev[0]) ** 2 + w["w_steer_rate_change"] * (u[1] - prev[1]) ** 2
            prev = u
        return J, terms

    def _build(self):
        P, b = self.P, self.P.b
        N = P.N
        X, U, S = ca.SX.sym("X", 5, N + 1), ca.SX.sym("U", 2, N), ca.SX.sym("S", 3, N + 1)
        J, terms = self.objective(X, U, S)
        g, ub = [], []
        for k in range(N):
            g.append(X[:, k + 1] - rk4(X[:, k], U[:, k], P.L, P.dt, ca))
            ub += [0.0] * 5
        lb = list(ub)
        for k in range(N + 1):
            for j, rows in enumerate(self.limits(X[:, k], terms[k], P.ceiling_k[k])):
                for r in rows:
                    g.append(r - S[j, k])
                    lb.append(-np.inf)
                    ub.append(0.0)
        z = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(S))
        self.nx, self.nu = 5 * (N + 1), 2 * N
        lbx = np.full(z.numel(), -np.inf)
        ubx = np.full(z.numel(), np.inf)
        lbx[:5] = ubx[:5] = P.x0
        ua = self.nx + 2 * np.arange(N)
        # The optimiser brakes no harder than max_planned_decel where that is set (> 0).
        cap = self.P.w.get("max_planned_decel", 0.0)
        lbx[ua], ubx[ua] = (max(b["min_accel"], -cap) if cap > 0 else b["min_accel"]), b["max_accel"]
        lbx[ua + 1], ubx[ua + 1] = -b["max_steer_rate"], b["max_steer_rate"]
        lbx[self.nx + self.nu:] = 0.0
        self.bounds = dict(lbx=lbx, ubx=ubx, lbg=np.array(lb), ubg=np.array(ub))
        opts = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "max_wall_time": 300.0}}
        self.solver = ca.nlpsol("ipopt", "ipopt", {"x": z, "f": J, "g": ca.vertcat(*g)}, opts)
        # The slacks of given states: the violations (for the initial point).
        xk, dk, ck, fk = ca.SX.sym("x", 5), ca.SX.sym("d"), ca.SX.sym("c"), ca.SX.sym("f")
        viol = [ca.fmax(0, ca.mmax(ca.vertcat(*rows))) for rows in self.limits(xk, self.step(xk, dk, fk), ck)]
        self.violations = ca.Function("violations", [xk, dk, ck, fk], [ca.vertcat(*viol)])

    def start(self, us):
        xs = self.P.rollout(us)
        P = self.P
        slacks = np.hstack(
            [np.array(self.violations(x, P.desired_k[k], P.ceiling_k[k], P.floor_k[k])) for k, x in enumerate(xs)]
        )
        return np.concatenate([xs.T.ravel(order="F"), np.asarray(us).T.ravel(order="F"), slacks.ravel(order="F")])

    def solve(self, z0):
        t0 = time.perf_counter()
        sol = self.solver(x0=z0, **self.bounds)
        ms = (time.perf_counter() - t0) * 1e3
        st = self.solver.stats()
        z = np.array(sol["x"]).ravel()
        us = z[self.nx:self.nx + self.nu].reshape((self.P.N, 2))
        return dict(ms=ms, iterations=int(st["iter_count"]), status=st["return_status"], success=bool(st["success"]),
                    objective=float(sol["f"]), inputs=us.tolist())


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr[-2000:]}")


def one(a, scenario):
    name = os.path.basename(scenario).split(".")[0]
    d = os.path.join(a.work, name)
    os.makedirs(d, exist_ok=True)
    dump = os.path.join(d, "problem.json")
    plan_cmd = [a.planner, "plan", "--scenario", scenario, "--config", a.config, "--out", os.path.join(d, "plan")]
    run(plan_cmd + ["--dump-problem", dump])
    planned = json.load(open(os.path.join(d, "plan", "plan.json")))
    t0 = time.perf_counter()
    nlp = Nlp(Problem(dump))
    build_s = time.perf_counter() - t0
    z0 = nlp.start(nlp.P.guess)
    rust_ms, ipopt = [], []
    for _ in range(a.reps):  # alternate, so machine load hits both alike
        run(plan_cmd)
        rust_ms.append(json.load(open(os.path.join(d, "plan", "timing.json")))["solve_ms"])
        ipopt.append(nlp.solve(z0))
    sol = ipopt[-1]
    with open(os.path.join(d, "ipopt_inputs.json"), "w") as f:
        json.dump({"inputs": sol["inputs"]}, f)
    run([a.planner, "plan", "--scenario", scenario, "--config", a.config, "--out", os.path.join(d, "score"),
         "--score-inputs", os.path.join(d, "ipopt_inputs.json")])
    score = json.load(open(os.path.join(d, "score", "score.json")))
    guess = json.load(open(dump))["initial_guess"]
    row = dict(
        scenario=name,
        planner_cost=planned["cost"]["total"],
        planner_status=planned["status"],
        planner_iterations=planned["iterations"],
        planner_ms=statistics.median(rust_ms),
        planner_at_initial_guess=bool(np.max(np.abs(np.array(planned["inputs"]) - np.array(guess))) < 1e-9),
        ipopt_cost=score["cost"]["total"],
        ipopt_nlp_objective=sol["objective"],
        ipopt_status=sol["status"],
        ipopt_success=sol["success"],
        ipopt_iterations=sol["iterations"],
        ipopt_ms=statistics.median(s["ms"] for s in ipopt),
        nlp_build_s=build_s,
        guess_cost=None,
    )
    row["cost_ratio"] = row["planner_cost"] / row["ipopt_cost"]
    row["time_ratio"] = row["ipopt_ms"] / row["planner_ms"]
    return row


def table(rows):
    out = ["| scenario | planner cost | IPOPT cost (scored by the planner) | ratio | planner ms (status, iterations) "
           "| IPOPT ms (iterations, status) | IPOPT / planner time |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['scenario']} | {r['planner_cost']:.3f} | {r['ipopt_cost']:.3f} | {r['cost_ratio']:.4f} | "
                   f"{r['planner_ms']:.1f} ({r['planner_status']}, {r['planner_iterations']}) | "
                   f"{r['ipopt_ms']:.0f} ({r['ipopt_iterations']}, {r['ipopt_status']}) | {r['time_ratio']:.1f}x |")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--planner", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--reps", type=int, default=1)
    ap.add_argument("--json")
    ap.add_argument("--md")
    ap.add_argument("scenarios", nargs="+")
    a = ap.parse_args()
    rows = []
    for s in a.scenarios:
        rows.append(one(a, s))
        r = rows[-1]
        print(f"{r['scenario']}: planner {r['planner_cost']:.3f} ({r['planner_ms']:.1f} ms), IPOPT {r['ipopt_cost']:.3f} "
              f"({r['ipopt_ms']:.0f} ms, {r['ipopt_status']}), ratio {r['cost_ratio']:.4f}", file=sys.stderr, flush=True)
    doc = dict(casadi=ca.__version__, numpy=np.__version__, rows=rows)
    if a.json:
        json.dump(doc, open(a.json, "w"), indent=1)
    if a.md:
        open(a.md, "w").write(table(rows))
    print(json.dumps(doc))


if __name__ == "__main__":
    main()
