//! The bird's-eye-view grid the field is rasterised on (pictures and dumps).

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;

/// The bird's-eye-view grid, centred on the ego.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridParams {
    /// Extent along x [m]. Default 100.
    pub size_x: f64,
    /// Extent along y [m]. Default 100.
    pub size_y: f64,
    /// Cell size [m]. Default 0.5.
    pub resolution: f64,
}

impl Default for GridParams {
    fn default() -> Self {
        Self { size_x: 100.0, size_y: 100.0, resolution: 0.5 }
    }
}

/// Most cells a grid may have (4000 x 4000).
pub const MAX_CELLS: f64 = 16e6;

impl GridParams {
    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("size_x", self.size_x, 1.0, 5000.0, "a grid extent [m]")?;
        c.within("size_y", self.size_y, 1.0, 5000.0, "a grid extent [m]")?;
        c.within("resolution", self.resolution, 0.02, 50.0, "a cell size [m]")?;
        c.require(
            self.resolution <= self.size_x.min(self.size_y),
            "resolution",
            "expected a cell smaller than the grid",
        )?;
        let cells = (self.size_x / self.resolution) * (self.size_y / self.resolution);
        c.require(
            cells <= MAX_CELLS,
            "resolution",
            &format!("expected at most {MAX_CELLS:.0} cells, found {cells:.0} (coarser cells or a smaller grid)"),
        )
    }
}
