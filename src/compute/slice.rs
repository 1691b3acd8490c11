//! Inputs for maps of continuous tasks: a regular grid over two coordinates of
//! `observation ⊕ goal`, the other coordinates fixed (e.g. the success critic over the
//! mug's position on tabletop, 128 × 128 positions, in one batched call).

/// A 2-D slice of a dense input space.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSlice {
    /// The fixed input (`observation ⊕ goal`); the two axes overwrite two coordinates.
    pub base: Vec<f32>,
    /// The coordinates that vary: `[x axis, y axis]`.
    pub axes: [usize; 2],
    /// `(low, high)` of each axis.
    pub ranges: [(f32, f32); 2],
    /// Samples along each axis: `[columns, rows]`.
    pub resolution: [usize; 2],
}

impl StateSlice {
    /// The value of axis `a` at sample index `i` (cell centres: `low + (i + ½)·step`).
    pub fn coordinate(&self, a: usize, i: usize) -> f32 {
        let (lo, hi) = self.ranges[a];
        lo + (i as f32 + 0.5) * (hi - lo) / self.resolution[a] as f32
    }

    /// Number of samples (`columns × rows`).
    pub fn len(&self) -> usize {
        self.resolution[0] * self.resolution[1]
    }

    /// Whether the slice has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The dense inputs, row-major: row `r` (axis 1 at its `r`-th value, row 0 = low),
    /// column `c` (axis 0), i.e. sample `r·columns + c`.
    pub fn inputs(&self) -> Vec<f32> {
        let d = self.base.len();
        let [cols, rows] = self.resolution;
        let mut out = Vec::with_capacity(cols * rows * d);
        for r in 0..rows {
            let y = self.coordinate(1, r);
            for c in 0..cols {
                let start = out.len();
                out.extend_from_slice(&self.base);
                out[start + self.axes[0]] = self.coordinate(0, c);
                out[start + self.axes[1]] = y;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_row_major_with_cell_centres() {
        let s = StateSlice {
            base: vec![9.0, 9.0, 9.0],
            axes: [2, 0],
            ranges: [(0.0, 4.0), (-1.0, 1.0)],
            resolution: [4, 2],
        };
        let x = s.inputs();
        assert_eq!(x.len(), 8 * 3);
        // Sample 0: row 0 (axis 1 = -0.5), column 0 (axis 0 = 0.5); coordinate 1 fixed.
        assert_eq!(&x[0..3], &[-0.5, 9.0, 0.5]);
        // Sample 5: row 1 (0.5), column 1 (1.5).
        assert_eq!(&x[15..18], &[0.5, 9.0, 1.5]);
    }
}
