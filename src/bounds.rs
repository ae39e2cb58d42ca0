//! Physical bounds on input data, in one place: every reader (scenario TOML and CommonRoad XML
//! through [`crate::io::limits`], RiskBench state files, prediction files) checks its values
//! against these, so that nothing downstream sees a size, speed, time, coordinate or count that
//! would overflow an allocation, a loop or an integer. Config files bound their own parameters
//! in their sections (`within` checks in `src/config/`).
//!
//! The bounds are generous for real data (the largest shared CommonRoad map spans 13 km, the
//! fastest recorded vehicle drives 40 m/s) and tight enough that the work they allow is bounded.

/// Largest TOML or JSON input read as a whole [bytes] (the shipped files are below 100 kB; a
/// parsed tree takes tens of times its text).
pub const MAX_TEXT_BYTES: usize = 16 << 20;

/// A text of at most [`MAX_TEXT_BYTES`].
pub fn text_size(text: &str) -> Result<(), String> {
    if text.len() <= MAX_TEXT_BYTES {
        Ok(())
    } else {
        Err(format!("file of {} bytes: expected at most {MAX_TEXT_BYTES}", text.len()))
    }
}

/// A scene lies within this distance of its origin on both axes [m]: at most 200 km across.
pub const MAX_COORDINATE: f64 = 100_000.0;
/// Longest ego route (its reference path) [m]: the planner profiles it every metre.
pub const MAX_ROUTE_LENGTH: f64 = 100_000.0;
/// Smallest length or width of an obstacle [m], and the largest of a vehicle (the ego) [m].
pub const MIN_SIZE: f64 = 0.05;
pub const MAX_SIZE: f64 = 50.0;
/// Largest length or width of any obstacle [m]: a static one may be a building, a train or a
/// stretch of road boundary (the corpus has 51 to 70 m boxes).
pub const MAX_OBSTACLE_SIZE: f64 = 2_000.0;
/// Smallest ego width and length [m]: the footprint's sample grid needs an area.
pub const MIN_EGO_SIZE: f64 = 0.3;
/// Widest lane [m].
pub const MAX_LANE_WIDTH: f64 = 50.0;
/// Largest goal radius [m].
pub const MAX_RADIUS: f64 = 10_000.0;
/// Fastest speed of anything [m/s] (540 km/h).
pub const MAX_SPEED: f64 = 150.0;
/// Largest acceleration magnitude [m/s^2].
pub const MAX_ACCEL: f64 = 1000.0;
/// Largest magnitude of a heading [rad]: angles need not be wrapped, but are not astronomic.
pub const MAX_ANGLE: f64 = 100.0;
/// Largest steering angle magnitude [rad] and steering rate [rad/s].
pub const MAX_STEER: f64 = std::f64::consts::FRAC_PI_2;
pub const MAX_STEER_RATE: f64 = 10.0;
/// Acceleration times speed of an ego [m^2/s^3] (a sports car's 1000 kW per tonne).
pub const MAX_ACCEL_POWER: f64 = 1000.0;
/// Latest time stamp of anything, and the longest scenario [s] (one day, one hour).
pub const MAX_TIME: f64 = 86_400.0;
pub const MAX_DURATION: f64 = 3_600.0;
/// Shortest and longest scenario time step [s].
pub const MIN_DT: f64 = 1e-3;
pub const MAX_DT: f64 = 10.0;
/// Most simulation steps of a scenario (duration / dt).
pub const MAX_STEPS: f64 = 100_000.0;
/// Most agents (obstacles) of a scene, lanes of a map, polygons of a list.
pub const MAX_ITEMS: usize = 10_000;
/// Most points of one polyline, polygon or track.
pub const MAX_POINTS: usize = 100_000;
/// Most points of a whole document (every polyline, polygon and track together).
pub const MAX_TOTAL_POINTS: usize = 2_000_000;
/// Largest RiskBench frame number (about 58 days at 20 Hz) and most frames of a state file.
pub const MAX_FRAME: i64 = 100_000_000;
pub const MAX_FRAMES: usize = 100_000;
/// Most modes of one agent and steps of one mode in a prediction file.
pub const MAX_MODES: usize = 64;
pub const MAX_MODE_STEPS: usize = 10_000;
/// Shortest and longest prediction step of a prediction file [s].
pub const MIN_PREDICTION_DT: f64 = 1e-2;
pub const MAX_PREDICTION_DT: f64 = 10.0;

/// A number for a message: scientific notation when very large or very small.
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `Ok(v)` when `lo <= v <= hi`, else the message an error should carry (`what` names the kind
/// of value, e.g. "a speed [m/s]").
pub fn within(v: f64, lo: f64, hi: f64, what: &str) -> Result<f64, String> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(format!("expected {what} in [{}, {}], found {}", show(lo), show(hi), show(v)))
    }
}

/// A bound's message as an input error at `field` of `file` (for files without text positions).
pub fn at<T>(file: &str, field: impl Into<String>, r: Result<T, String>) -> Result<T, crate::error::InputError> {
    r.map_err(|m| crate::error::InputError::new(file, field, m))
}

/// A coordinate of the scene.
pub fn coordinate(v: f64) -> Result<f64, String> {
    within(v, -MAX_COORDINATE, MAX_COORDINATE, "a coordinate [m] (a scene lies within 100 km of its origin)")
}

/// A count `n` of at most `max` things.
pub fn count(n: usize, max: usize, what: &str) -> Result<usize, String> {
    if n <= max {
        Ok(n)
    } else {
        Err(format!("expected at most {max} {what}, found {n}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_state_the_bound() {
        assert_eq!(within(2.0, 0.0, 1.0, "a ratio"), Err("expected a ratio in [0, 1], found 2".into()));
        assert!(coordinate(1e16).unwrap_err().contains("100 km"));
        assert!(coordinate(1e16).unwrap_err().ends_with("found 1e16"), "{:?}", coordinate(1e16));
        assert!(coordinate(f64::NAN).is_err());
        assert_eq!(count(3, 2, "lanes"), Err("expected at most 2 lanes, found 3".into()));
    }
}
