//! Lanelets as lanes: left and right bounds (the point order is the driving direction),
//! successors, predecessors and neighbours, and each lanelet's speed limit. Quirks of real files
//! are repaired with a note: a duplicate id is renamed, a reference to a lanelet that does not
//! exist is dropped, and adjacency declared inconsistently on the two sides keeps the first
//! declaration.

use std::collections::{BTreeMap, BTreeSet};

use roxmltree::Node;

use super::xml::{Res, Xml};
use crate::io::raw::{Direction, RawLane, RawNeighbour};

/// Traffic sign ids of speed limits: German 274, US R2-1, and the generic name.
const MAX_SPEED_SIGNS: [&str; 3] = ["274", "R2-1", "MAX_SPEED"];

/// The lanes of the document, each with its lowest speed limit [m/s].
pub(super) fn lanelets(x: &Xml, root: Node, notes: &mut Vec<String>) -> Res<Vec<RawLane>> {
    let nodes: Vec<Node> = x.children(root, "lanelet").collect();
    if nodes.is_empty() {
        return Err(x.err(root, "expected at least one <lanelet>"));
    }
    // Ids, made unique: a repeated id gets a suffix (its references keep meaning the first).
    let mut ids = Vec::with_capacity(nodes.len());
    let mut seen = BTreeSet::new();
    for l in &nodes {
        let id = x.attr_id(*l)?;
        let mut unique = id.clone();
        let mut k = 2;
        while !seen.insert(unique.clone()) {
            unique = format!("{id}#{k}");
            k += 1;
        }
        if unique != id {
            notes.push(format!("lanelet id `{id}` is used twice: the second is lane `{unique}`"));
        }
        ids.push(unique);
    }
    let known: BTreeSet<&str> = ids.iter().map(String::as_str).collect();
    let mut lanes = Vec::with_capacity(nodes.len());
    for (l, id) in nodes.iter().zip(&ids) {
        let bound = |tag: &str| -> Res<Vec<[f64; 2]>> {
            let b = x.req(*l, tag)?;
            let pts = x.points(b)?;
            if pts.len() < 2 {
                return Err(x.err(b, "expected at least 2 points"));
            }
            Ok(pts)
        };
        let refs = |tag: &str, notes: &mut Vec<String>| -> Res<Vec<String>> {
            let mut out = Vec::new();
            for c in x.children(*l, tag) {
                let r = c.attribute("ref").ok_or_else(|| x.err(c, "expected a ref attribute"))?.trim();
                if known.contains(r) {
                    out.push(r.to_string());
                } else {
                    notes.push(format!("lanelet {id}: <{tag} ref=\"{r}\"> names no lanelet; dropped"));
                }
            }
            Ok(out)
        };
        let neighbour = |tag: &str, notes: &mut Vec<String>| -> Res<Option<RawNeighbour>> {
            let Some(n) = x.child(*l, tag) else { return Ok(None) };
            let r = n.attribute("ref").ok_or_else(|| x.err(n, "expected a ref attribute"))?.trim();
            if !known.contains(r) {
                notes.push(format!("lanelet {id}: <{tag} ref=\"{r}\"> names no lanelet; dropped"));
                return Ok(None);
            }
            if r == id {
                notes.push(format!("lanelet {id}: <{tag}> names the lanelet itself; dropped"));
                return Ok(None);
            }
            let direction = match n.attribute("drivingDir").map(str::trim) {
                Some("same") => Direction::Same,
                Some("opposite") => Direction::Opposite,
                other => return Err(x.err(n, format!("expected drivingDir same or opposite, found {other:?}"))),
            };
            Ok(Some(RawNeighbour { lane: r.to_string(), direction }))
        };
        lanes.push(RawLane {
            id: id.clone(),
            left_boundary: Some(bound("leftBound")?),
            right_boundary: Some(bound("rightBound")?),
            successors: refs("successor", notes)?,
            predecessors: refs("predecessor", notes)?,
            left: neighbour("adjacentLeft", notes)?,
            right: neighbour("adjacentRight", notes)?,
            speed_limit: usable_limit(speed_limit(x, root, *l), id, notes),
            ..Default::default()
        });
    }
    repair_adjacency(&mut lanes, notes);
    Ok(lanes)
}

/// Keeps the neighbour declarations that agree with each other: a declaration that contradicts
/// what an earlier one implies for either lane is dropped with a note.
fn repair_adjacency(lanes: &mut [RawLane], notes: &mut Vec<String>) {
    let index: BTreeMap<String, usize> = lanes.iter().enumerate().map(|(i, l)| (l.id.clone(), i)).collect();
    // slots[i] = (left, right) as (lane, same direction), filled as declarations are accepted.
    let mut slots: Vec<[Option<(usize, bool)>; 2]> = vec![[None, None]; lanes.len()];
    for i in 0..lanes.len() {
        for side in 0..2 {
            let nb = if side == 0 { lanes[i].left.clone() } else { lanes[i].right.clone() };
            let Some(nb) = nb else { continue };
            let j = index[&nb.lane];
            let same = nb.direction == Direction::Same;
            // Seen from j, lane i is on the opposite side if same-direction, on the same side otherwise.
            let back_side = if same { 1 - side } else { side };
            let ok_here = slots[i][side].is_none_or(|s| s == (j, same));
            let ok_back = slots[j][back_side].is_none_or(|s| s == (i, same));
            if ok_here && ok_back {
                slots[i][side] = Some((j, same));
                slots[j][back_side] = Some((i, same));
            } else {
                let name = if side == 0 { "adjacentLeft" } else { "adjacentRight" };
                notes.push(format!(
                    "lanelet {}: {name} {} contradicts the adjacency declared on the other side; dropped",
                    lanes[i].id, lanes[j].id
                ));
                if side == 0 {
                    lanes[i].left = None;
                } else {
                    lanes[i].right = None;
                }
            }
        }
    }
}

/// A lanelet's speed limit if it is a usable one (in [0.1, `bounds::MAX_SPEED`] m/s); another
/// value is dropped with a note, so the lanelet has no limit of its own.
fn usable_limit(v: Option<f64>, id: &str, notes: &mut Vec<String>) -> Option<f64> {
    let v = v?;
    if (0.1..=crate::bounds::MAX_SPEED).contains(&v) {
        Some(v)
    } else {
        notes.push(format!("lanelet {id}: speed limit {v} m/s is not in [0.1, {}]; ignored", crate::bounds::MAX_SPEED));
        None
    }
}

/// The lowest speed limit on a lanelet: 2018b `<speedLimit>`, 2020a speed-limit signs.
fn speed_limit(x: &Xml, root: Node, l: Node) -> Option<f64> {
    let mut best: Option<f64> = x.child(l, "speedLimit").and_then(|n| x.number(n).ok());
    let signs: BTreeSet<&str> =
        x.children(l, "trafficSignRef").filter_map(|c| c.attribute("ref").map(str::trim)).collect();
    if signs.is_empty() {
        return best;
    }
    for s in x.children(root, "trafficSign") {
        if !s.attribute("id").is_some_and(|i| signs.contains(i.trim())) {
            continue;
        }
        for e in x.children(s, "trafficSignElement") {
            let sid = x.child(e, "trafficSignID").and_then(|n| n.text()).unwrap_or("").trim();
            if let (true, Some(v)) = (MAX_SPEED_SIGNS.contains(&sid), x.child(e, "additionalValue")) {
                if let Ok(v) = x.number(v) {
                    best = Some(best.map_or(v, |b: f64| b.min(v)));
                }
            }
        }
    }
    best
}
