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

/// Centre, heading and extents (along, across) of the smallest box covering a point set (the
/// minimum-area rectangle, which has a side on the convex hull), its heading the box axis
/// nearest the points' principal axis (the direction of travel of an occupancy, whose length
/// then lies along it).
pub fn covering_box(pts: &[Vec2]) -> (Vec2, f64, [f64; 2]) {
    let n = pts.len().max(1) as f64;
    let m = pts.iter().fold(Vec2::zeros(), |a, p| a + p) / n;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = p - m;
        sxx += d.x * d.x;
        syy += d.y * d.y;
        sxy += d.x * d.y;
    }
    let principal = 0.5 * (2.0 * sxy).atan2(sxx - syy);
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
    fn the_covering_box_of_a_turned_box_with_cut_corners_is_that_box() {
        // A 5 x 2 m box turned 0.4 rad, its corners cut by 0.3 m: the principal-axis box of the
        // octagon is the box itself only by luck of symmetry; the minimum-area box always is.
        let c = box_corners(v2(3.0, -1.0), 0.4, 5.0, 2.0);
        let mut pts = vec![];
        for i in 0..4 {
            let (p, prev, next) = (c[i], c[(i + 3) % 4], c[(i + 1) % 4]);
            pts.push(p + (prev - p).normalize() * 0.3);
            pts.push(p + (next - p).normalize() * 0.3);
        }
        // A point inside changes nothing.
        pts.push(v2(3.0, -1.0));
        let (centre, yaw, [l, w]) = covering_box(&pts);
        assert!((centre - v2(3.0, -1.0)).norm() < 1e-9, "{centre}");
        assert!((wrap_angle(2.0 * (yaw - 0.4))).abs() < 1e-9, "{yaw}");
        assert!((l - 5.0).abs() < 1e-9 && (w - 2.0).abs() < 1e-9, "{l} x {w}");
        assert_eq!(convex_hull(pts).len(), 8);
    }
}
