//! Planning problems: each one's initial state and its goal, one or several goal states (any one
//! reached solves the problem), whose positions may be rectangles, circles, polygons, shape
//! groups or lanelet references, with time (in steps here), velocity and orientation windows.

use std::collections::BTreeSet;

use roxmltree::Node;

use super::xml::{Res, Xml};
use crate::geometry::{box_corners, v2, Vec2};
use crate::io::raw::RawGoal;

/// One planning problem as the file gives it.
#[derive(Debug, Clone)]
pub(super) struct Problem {
    pub id: i64,
    /// The initial time step.
    pub k0: i64,
    pub pos: [f64; 2],
    pub yaw: f64,
    pub v: f64,
    /// Goal states; their `time` windows are in time steps.
    pub goals: Vec<RawGoal>,
}

pub(super) fn problems(x: &Xml, root: Node, lanes: &BTreeSet<String>, notes: &mut Vec<String>) -> Res<Vec<Problem>> {
    let nodes: Vec<Node> = x.children(root, "planningProblem").collect();
    if nodes.is_empty() {
        return Err(x.err(root, "expected a <planningProblem> element"));
    }
    let mut out = Vec::with_capacity(nodes.len());
    let mut ids = BTreeSet::new();
    for p in nodes {
        let id: i64 = x.attr_id(p)?.parse().map_err(|_| x.err(p, "expected an integer planning problem id"))?;
        if !ids.insert(id) {
            return Err(x.err(p, format!("duplicate planning problem id {id}")));
        }
        let init = x.req(p, "initialState")?;
        let pos = x.req(init, "position")?;
        let pos = match x.child(pos, "point") {
            Some(pt) => x.point(pt)?,
            None => {
                let c = centre(&outlines(x, pos)?);
                [c.x, c.y]
            }
        };
        let goals =
            x.children(p, "goalState").map(|g| goal_state(x, g, lanes, notes)).collect::<Res<Vec<RawGoal>>>()?;
        out.push(Problem {
            id,
            k0: x.time_step(init)?,
            pos,
            yaw: x.req_value(init, "orientation")?,
            v: x.req_value(init, "velocity")?,
            goals,
        });
    }
    Ok(out)
}

/// One goal state; its time window stays in time steps.
fn goal_state(x: &Xml, g: Node, lanes: &BTreeSet<String>, notes: &mut Vec<String>) -> Res<RawGoal> {
    let mut goal = RawGoal::default();
    if let Some(pos) = x.child(g, "position") {
        for s in pos.children().filter(|c| c.is_element()) {
            if s.has_tag_name("lanelet") {
                let r = s.attribute("ref").ok_or_else(|| x.err(s, "expected a ref attribute"))?.trim();
                if lanes.contains(r) {
                    goal.lanes.push(r.to_string());
                } else {
                    notes.push(format!("goal lanelet {r} does not exist; dropped from the goal"));
                }
                continue;
            }
            if s.has_tag_name("circle") && goal.radius.is_none() {
                let c = match x.child(s, "center") {
                    Some(c) => x.point(c)?,
                    None => [0.0, 0.0],
                };
                (goal.x, goal.y, goal.radius) = (Some(c[0]), Some(c[1]), Some(x.num_child(s, "radius")?));
                continue;
            }
            // Rectangles, further circles, polygons and groups: as polygons.
            for outline in outlines_of(x, s)? {
                if outline.len() < 3 {
                    notes.push(format!(
                        "{}: a goal position without area (a point) is dropped",
                        super::xml::element_path(s)
                    ));
                    continue;
                }
                goal.polygons.push(outline.iter().map(|p| [p.x, p.y]).collect());
            }
        }
    }
    goal.time = x.interval(g, "time")?;
    goal.speed = x.interval(g, "velocity")?;
    goal.yaw = x.interval(g, "orientation")?;
    Ok(goal)
}

/// The outlines of the shapes in a position element.
fn outlines(x: &Xml, pos: Node) -> Res<Vec<Vec2>> {
    let mut pts = Vec::new();
    for s in pos.children().filter(|c| c.is_element()) {
        pts.extend(outlines_of(x, s)?.into_iter().flatten());
    }
    if pts.is_empty() {
        return Err(x.err(pos, "expected a <point> or a shape"));
    }
    Ok(pts)
}

/// Outlines of one shape element (several for a group).
fn outlines_of(x: &Xml, s: Node) -> Res<Vec<Vec<Vec2>>> {
    let placement = |s: Node| -> Res<(Vec2, f64)> {
        let (c, rot) = x.placement(s)?;
        Ok((v2(c[0], c[1]), rot))
    };
    Ok(match s.tag_name().name() {
        "rectangle" => {
            let (c, rot) = placement(s)?;
            vec![box_corners(c, rot, x.num_child(s, "length")?, x.num_child(s, "width")?).to_vec()]
        }
        "circle" => {
            let (c, _) = placement(s)?;
            let r = x.num_child(s, "radius")?;
            vec![(0..16)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 16.0;
                    c + v2(a.cos(), a.sin()) * r
                })
                .collect()]
        }
        "polygon" => vec![x.points(s)?.iter().map(|p| v2(p[0], p[1])).collect()],
        "shapeGroup" => {
            let mut all = Vec::new();
            for c in s.children().filter(|c| c.is_element()) {
                all.extend(outlines_of(x, c)?);
            }
            all
        }
        "point" => vec![vec![{
            let p = x.point(s)?;
            v2(p[0], p[1])
        }]],
        other => return Err(x.err(s, format!("unsupported goal position <{other}>"))),
    })
}

fn centre(pts: &[Vec2]) -> Vec2 {
    pts.iter().fold(Vec2::zeros(), |a, p| a + p) / pts.len().max(1) as f64
}
