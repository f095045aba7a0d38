//! A uniform cell grid over the occupied region, periodic in x.

use glam::DVec2;

/// Grains binned into square-ish cells; `start[c]..start[c+1]` are the
/// slots of cell `c` once the store is sorted by cell.
#[derive(Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
pub struct CellGrid {
    /// Cells along x (periodic).
    pub nx: usize,
    /// Cells along z.
    pub nz: usize,
    /// Cell width along x.
    pub cw: f64,
    /// Cell height along z.
    pub ch: f64,
    /// Lowest z covered.
    pub z0: f64,
    /// Offsets of each cell's slots (length nx·nz + 1).
    pub start: Vec<u32>,
    /// Cell of each slot.
    pub cell_of: Vec<u32>,
}

impl CellGrid {
    /// Lay the grid over `pos` with cells at least `min_size` wide.
    pub fn layout(&mut self, pos: &[DVec2], width: f64, min_size: f64) {
        let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in pos {
            zmin = zmin.min(p.y);
            zmax = zmax.max(p.y);
        }
        if pos.is_empty() {
            zmin = 0.0;
            zmax = 0.0;
        }
        self.nx = ((width / min_size).floor() as usize).max(1);
        self.cw = width / self.nx as f64;
        self.ch = min_size;
        self.z0 = zmin - 1e-9;
        self.nz = (((zmax - self.z0) / self.ch).floor() as usize) + 1;
    }

    /// The cell holding a position.
    #[inline]
    pub fn cell(&self, p: DVec2) -> (usize, usize) {
        let cx = ((p.x / self.cw) as usize).min(self.nx - 1);
        let cz = (((p.y - self.z0) / self.ch) as usize).min(self.nz - 1);
        (cx, cz)
    }

    /// A permutation that sorts slots by cell (counting sort, stable), and
    /// fills `start`. `cell_of` is in the new order afterwards.
    pub fn sort(&mut self, pos: &[DVec2]) -> Vec<u32> {
        let ncell = self.nx * self.nz;
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        self.cell_of.clear();
        for &p in pos {
            let (cx, cz) = self.cell(p);
            let c = (cz * self.nx + cx) as u32;
            self.cell_of.push(c);
            self.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        let mut fill = self.start.clone();
        let mut perm = vec![0u32; pos.len()];
        for (k, &c) in self.cell_of.iter().enumerate() {
            perm[fill[c as usize] as usize] = k as u32;
            fill[c as usize] += 1;
        }
        let mut sorted = vec![0u32; pos.len()];
        for (new, &old) in perm.iter().enumerate() {
            sorted[new] = self.cell_of[old as usize];
        }
        self.cell_of = sorted;
        perm
    }

    /// The distinct x indices of the cells next to `cx` (itself included).
    #[inline]
    pub fn x_neighbours(&self, cx: usize) -> ([usize; 3], usize) {
        let l = (cx + self.nx - 1) % self.nx;
        let r = (cx + 1) % self.nx;
        let mut out = [cx, l, r];
        let n = if self.nx >= 3 {
            3
        } else if self.nx == 2 {
            out[1] = (cx + 1) % 2;
            2
        } else {
            1
        };
        (out, n)
    }
}
