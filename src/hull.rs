//! Convex hulls and the smallest boxes covering point sets (occupancy sets, visibility).

use crate::geometry::{cross, heading, left_normal, wrap_angle, Vec2};

/// The convex hull, counter-clockwise without collinear points (Andrew's monotone chain).
pub fn convex_hull(mut p: Vec<Vec2>) -> Vec<Vec2> {
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<Vec2> = Vec::with_capacity(p.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let points: Box<dyn Iterator<Item = &Vec2>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in points {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 1] - hull[hull.len() - 2], q - hull[hull.len() - 2]) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The mean of a (non-empty) point set and the direction of its principal axis [rad] (the
/// larger second moment; as a line, without sign).
fn principal_axis(pts: &[Vec2]) -> (Vec2, f64) {
    let m = pts.iter().fold(Vec2::zeros(), |a, p| a + p) / pts.len() as f64;
    let (sxx, syy, sxy) = pts.iter().fold((0.0, 0.0, 0.0), |(a, b, c), p| {
        let d = p - m;
        (a + d.x * d.x, b + d.y * d.y, c + d.x * d.y)
    });
    (m, 0.5 * (2.0 * sxy).atan2(sxx - syy))
}

/// Centre, heading and extents (along, across) of the smallest box covering a point set (the
/// minimum-area rectangle, which has a side on the convex hull), its heading the box axis
/// nearest the points' principal axis (the direction of travel of an occupancy, whose length
/// then lies along it).
pub fn covering_box(pts: &[Vec2]) -> (Vec2, f64, [f64; 2]) {
    if pts.is_empty() {
        return (Vec2::zeros(), 0.0, [0.0, 0.0]);
    }
    let (m, principal) = principal_axis(pts);
    let extents = |yaw: f64| {
        let (u, w) = (heading(yaw), left_normal(heading(yaw)));
        let (mut lo, mut hi, mut lo2, mut hi2) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in pts {
            let (a, b) = ((p - m).dot(&u), (p - m).dot(&w));
            (lo, hi, lo2, hi2) = (lo.min(a), hi.max(a), lo2.min(b), hi2.max(b));
        }
        (m + u * ((lo + hi) / 2.0) + w * ((lo2 + hi2) / 2.0), [hi - lo, hi2 - lo2])
    };
    let hull = convex_hull(pts.to_vec());
    let edges = (0..hull.len()).map(|i| hull[(i + 1) % hull.len()] - hull[i]).filter(|e| e.norm() > 1e-9);
    let mut best = (principal, extents(principal));
    for e in edges {
        let yaw = e.y.atan2(e.x);
        let ext = extents(yaw);
        if ext.1[0] * ext.1[1] < best.1 .1[0] * best.1 .1[1] - 1e-12 {
            best = (yaw, ext);
        }
    }
    // Of the box's two axes, the one nearer the principal axis (as lines: within 45 degrees)
    // is its heading.
    let (yaw, (c, [l, w])) = best;
    if wrap_angle(2.0 * (yaw - principal)).abs() / 2.0 <= std::f64::consts::FRAC_PI_4 {
        (c, yaw, [l, w])
    } else {
        (c, wrap_angle(yaw + std::f64::consts::FRAC_PI_2), [w, l])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{box_corners, v2};

    #[test]
    fn the_covering_box_is_the_smallest_whatever_the_points_inside() {
        // A 5 x 2 m box turned 0.4 rad with its corners cut by 0.3 m, and many points along one
        // diagonal inside it: they tilt the principal axis (the box along it is larger), and
        // the minimum-area box is still the turned box.
        let c = box_corners(v2(3.0, -1.0), 0.4, 5.0, 2.0);
        let mut pts = vec![];
        for i in 0..4 {
            let (p, prev, next) = (c[i], c[(i + 3) % 4], c[(i + 1) % 4]);
            pts.push(p + (prev - p).normalize() * 0.3);
            pts.push(p + (next - p).normalize() * 0.3);
        }
        pts.extend((4..=36).map(|k| c[0] + (c[2] - c[0]) * (k as f64 / 40.0)));
        let (_, principal) = principal_axis(&pts);
        assert!(wrap_angle(2.0 * (principal - 0.4)).abs() > 0.1, "the principal axis is tilted: {principal}");
        let (centre, yaw, [l, w]) = covering_box(&pts);
        assert!((centre - v2(3.0, -1.0)).norm() < 1e-9, "{centre}");
        assert!((wrap_angle(2.0 * (yaw - 0.4))).abs() < 1e-9, "{yaw}");
        assert!((l - 5.0).abs() < 1e-9 && (w - 2.0).abs() < 1e-9, "{l} x {w}");
        assert_eq!(convex_hull(pts).len(), 8);
        // No points: a point box at the origin.
        assert_eq!(covering_box(&[]), (Vec2::zeros(), 0.0, [0.0, 0.0]));
    }
}
