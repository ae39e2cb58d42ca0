//! The map of a scenario document: lanes from centerlines or boundaries, Hermite connectors,
//! graph links completed in both directions, neighbours, drivable and crosswalk polygons.

use std::collections::BTreeMap;

use super::raw::{points, polyline, positive, Direction, RawMap, RawPolygon};
use crate::error::InputError;
use crate::geometry::{Polygon, Polyline, Vec2};
use crate::scene::{Lane, Map, Neighbour};
use crate::source::Source;

/// Cubic Hermite curve from pose (p0, t0) to (p1, t1), 24 segments.
fn hermite(p0: Vec2, t0: Vec2, p1: Vec2, t1: Vec2) -> Vec<Vec2> {
    let scale = (p1 - p0).norm();
    let (m0, m1) = (t0 * scale, t1 * scale);
    (0..=24)
        .map(|k| {
            let u = k as f64 / 24.0;
            let (u2, u3) = (u * u, u * u * u);
            p0 * (2.0 * u3 - 3.0 * u2 + 1.0) + m0 * (u3 - 2.0 * u2 + u) + p1 * (-2.0 * u3 + 3.0 * u2) + m1 * (u3 - u2)
        })
        .collect()
}

/// Midline of two boundaries, resampled to matching arc-length fractions.
pub fn midline(left: &Polyline, right: &Polyline) -> (Vec<Vec2>, f64) {
    let n = left.points().len().max(right.points().len()).max(2);
    let mut widths = 0.0;
    let pts = (0..n)
        .map(|k| {
            let f = k as f64 / (n - 1) as f64;
            let (a, b) = (left.point_at(f * left.length()), right.point_at(f * right.length()));
            widths += (a - b).norm();
            (a + b) / 2.0
        })
        .collect();
    (pts, widths / n as f64)
}

/// Lane polygon from a centerline and width.
pub fn lane_polygon(centerline: &Polyline, width: f64) -> Polygon {
    let mut pts = centerline.offset(width / 2.0);
    pts.extend(centerline.offset(-width / 2.0).into_iter().rev());
    Polygon::new(pts)
}

pub(crate) fn build_map(raw: &RawMap, src: &Source) -> Result<Map, InputError> {
    let mut index = BTreeMap::new();
    for (i, l) in raw.lanes.iter().enumerate() {
        if let Some(j) = index.insert(l.id.as_str(), i) {
            return Err(
                src.error(&format!("map.lanes[{i}].id"), format!("duplicate lane id `{}` (also map.lanes[{j}])", l.id))
            );
        }
    }
    let lookup = |path: String, id: &str| -> Result<usize, InputError> {
        index.get(id).copied().ok_or_else(|| src.error(&path, format!("unknown lane id `{id}`")))
    };
    // Geometry: explicit lanes first, connectors (which need their ends) after.
    let mut geo: Vec<Option<(Polyline, f64, Polygon)>> = vec![None; raw.lanes.len()];
    for pass in 0..2 {
        for (i, l) in raw.lanes.iter().enumerate() {
            let path = format!("map.lanes[{i}]");
            if (l.connect.is_some()) != (pass == 1) {
                continue;
            }
            let bounds = match (&l.left_boundary, &l.right_boundary) {
                (Some(a), Some(b)) => Some((
                    polyline(src, &format!("{path}.left_boundary"), a)?,
                    polyline(src, &format!("{path}.right_boundary"), b)?,
                )),
                (None, None) => None,
                _ => return Err(src.error(&path, "expected both left_boundary and right_boundary, or neither")),
            };
            let given = [l.centerline.is_some(), l.connect.is_some(), bounds.is_some() && l.centerline.is_none()];
            if l.centerline.is_some() && l.connect.is_some() {
                return Err(src.error(&format!("{path}.connect"), "expected either centerline or connect, not both"));
            }
            if !given.iter().any(|&g| g) {
                return Err(src.error(&path, "expected a centerline, a connect pair or left/right boundaries"));
            }
            let centerline = if let Some(c) = &l.centerline {
                polyline(src, &format!("{path}.centerline"), c)?
            } else if let Some([from, to]) = &l.connect {
                let (a, b) = (lookup(format!("{path}.connect[0]"), from)?, lookup(format!("{path}.connect[1]"), to)?);
                let (Some(ga), Some(gb)) = (&geo[a], &geo[b]) else {
                    return Err(src.error(
                        &format!("{path}.connect"),
                        "expected to connect lanes with explicit geometry, not other connectors",
                    ));
                };
                let (ca, cb) = (&ga.0, &gb.0);
                let pts = hermite(ca.last(), ca.tangent_at(ca.length()), cb.first(), cb.tangent_at(0.0));
                Polyline::new(pts)
                    .ok_or_else(|| src.error(&format!("{path}.connect"), "the connected ends coincide"))?
            } else {
                let (lb, rb) =
                    bounds.as_ref().expect("without centerline or connect, `given` required both boundaries");
                Polyline::new(midline(lb, rb).0)
                    .ok_or_else(|| src.error(&path, "left and right boundaries give a degenerate centerline"))?
            };
            let (width, polygon) = match (&bounds, l.width) {
                (Some((lb, rb)), None) => {
                    let mut pts = lb.points().to_vec();
                    pts.extend(rb.points().iter().rev());
                    (midline(lb, rb).1, Polygon::new(pts))
                }
                (None, Some(w)) => {
                    let w = positive(src, &format!("{path}.width"), w)?;
                    (w, lane_polygon(&centerline, w))
                }
                (None, None) if l.connect.is_some() => {
                    // The centerline's branch above looked both lanes up and required their geometry.
                    let [a, b] = l.connect.as_ref().expect("the match arm's guard");
                    let width = |id: &String| geo[index[id.as_str()]].as_ref().map_or(0.0, |g| g.1);
                    let w = (width(a) + width(b)) / 2.0;
                    (w, lane_polygon(&centerline, w))
                }
                (Some(_), Some(_)) => {
                    return Err(src.error(&format!("{path}.width"), "expected either width or boundaries, not both"))
                }
                (None, None) => {
                    return Err(src.error(&format!("{path}.width"), "expected a width (or left/right boundaries)"))
                }
            };
            geo[i] = Some((centerline, width, polygon));
        }
    }
    let mut lanes: Vec<Lane> = raw
        .lanes
        .iter()
        .zip(geo)
        .map(|(l, g)| {
            let (centerline, width, polygon) = g.expect("every lane got geometry");
            Lane {
                id: l.id.clone(),
                centerline,
                width,
                polygon,
                successors: vec![],
                predecessors: vec![],
                left: None,
                right: None,
                speed_limit: l.speed_limit,
            }
        })
        .collect();
    // Links, completed in both directions.
    for (i, l) in raw.lanes.iter().enumerate() {
        let path = format!("map.lanes[{i}]");
        let mut links = vec![];
        for (k, s) in l.successors.iter().enumerate() {
            links.push((i, lookup(format!("{path}.successors[{k}]"), s)?));
        }
        for (k, p) in l.predecessors.iter().enumerate() {
            links.push((lookup(format!("{path}.predecessors[{k}]"), p)?, i));
        }
        if let Some([from, to]) = &l.connect {
            links.push((index[from.as_str()], i));
            links.push((i, index[to.as_str()]));
        }
        for (a, b) in links {
            if !lanes[a].successors.contains(&b) {
                lanes[a].successors.push(b);
            }
            if !lanes[b].predecessors.contains(&a) {
                lanes[b].predecessors.push(a);
            }
        }
    }
    for (i, l) in raw.lanes.iter().enumerate() {
        for (side, nb) in [("left", &l.left), ("right", &l.right)] {
            let Some(nb) = nb else { continue };
            let path = format!("map.lanes[{i}].{side}");
            let j = lookup(format!("{path}.lane"), &nb.lane)?;
            if j == i {
                return Err(src.error(&format!("{path}.lane"), "a lane cannot be its own neighbour"));
            }
            let same = nb.direction == Direction::Same;
            let here = Neighbour { lane: j, same_direction: same };
            // Seen from j, lane i is on the opposite side if same-direction, on the same side otherwise.
            let back = Neighbour { lane: i, same_direction: same };
            let back_is_right = (side == "left") == same;
            let slot_here = if side == "left" { &mut lanes[i].left } else { &mut lanes[i].right };
            if slot_here.is_some_and(|n| n != here) {
                return Err(
                    src.error(&path, format!("contradicts the {side} neighbour implied by lane `{}`", lanes[j].id))
                );
            }
            *slot_here = Some(here);
            let slot_back = if back_is_right { &mut lanes[j].right } else { &mut lanes[j].left };
            if slot_back.is_some_and(|n| n != back) {
                return Err(src.error(&path, format!("contradicts the neighbour declared on lane `{}`", lanes[j].id)));
            }
            *slot_back = Some(back);
        }
    }
    let polygons = |list: &[RawPolygon], name: &str| -> Result<Vec<Polygon>, InputError> {
        list.iter()
            .enumerate()
            .map(|(i, p)| {
                let pts = points(&p.points);
                let poly = Polygon::new(pts);
                if p.points.len() < 3 || poly.area() < 1e-9 {
                    Err(src.error(
                        &format!("map.{name}[{i}].points"),
                        "expected a polygon of at least 3 points enclosing an area",
                    ))
                } else {
                    Ok(poly)
                }
            })
            .collect()
    };
    Ok(Map {
        lanes,
        drivable_extra: polygons(&raw.drivable, "drivable")?,
        crosswalks: polygons(&raw.crosswalks, "crosswalks")?,
        blocked: polygons(&raw.blocked, "blocked")?,
    })
}
