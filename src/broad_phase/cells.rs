//! A uniform cell grid over the occupied region, periodic in x.

use glam::DVec2;

/// Rows of a grid of `nx` columns over a height `extent`, and their
/// height: `floor(extent / size) + 1` rows of height `size`, unless that
/// would exceed [`crate::scenario::GRID_CELL_CAP`] cells (a state no
/// accepted scenario reaches, where grains flew apart or are not finite):
/// then the cap's rows, taller, so that the grid never asks for more
/// memory than the cap. Taller cells find the same neighbours.
pub fn rows_capped(extent: f64, size: f64, nx: usize) -> (usize, f64) {
    let cap = (crate::scenario::GRID_CELL_CAP as usize / nx.max(1)).max(2);
    let rows = (extent / size).floor();
    if rows < (cap - 1) as f64 {
        (rows as usize + 1, size)
    } else if extent.is_finite() {
        (cap, (extent / (cap - 1) as f64).max(size) * (1.0 + 1e-12))
    } else {
        (1, size)
    }
}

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
        (self.nz, self.ch) = rows_capped(zmax - self.z0, min_size, self.nx);
    }

    /// Lay a grid periodic in both directions over the box `width × height`
    /// (z from 0), with cells at least `min_size` on each side.
    pub fn layout_periodic(&mut self, width: f64, height: f64, min_size: f64) {
        self.nx = ((width / min_size).floor() as usize).max(1);
        self.cw = width / self.nx as f64;
        self.nz = ((height / min_size).floor() as usize).max(1);
        self.ch = height / self.nz as f64;
        self.z0 = 0.0;
    }

    /// The cell holding a position.
    #[inline]
    pub fn cell(&self, p: DVec2) -> (usize, usize) {
        let cx = ((p.x / self.cw) as usize).min(self.nx - 1);
        let cz = (((p.y - self.z0) / self.ch) as usize).min(self.nz - 1);
        (cx, cz)
    }

    /// A permutation that sorts slots by cell (counting sort, stable), and
    /// fills `start`.
    pub fn sort(&mut self, pos: &[DVec2]) -> Vec<u32> {
        let ncell = self.nx * self.nz;
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        for &p in pos {
            let (cx, cz) = self.cell(p);
            self.start[cz * self.nx + cx + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        // the fill pointers double as the permutation's scratch: no per-slot
        // cell array is kept between builds
        let mut fill = self.start.clone();
        let mut perm = vec![0u32; pos.len()];
        for (k, &p) in pos.iter().enumerate() {
            let (cx, cz) = self.cell(p);
            let c = cz * self.nx + cx;
            perm[fill[c] as usize] = k as u32;
            fill[c] += 1;
        }
        perm
    }

    /// The slots that can hold a grain with `zlo <= z <= zhi` while no grain
    /// has moved more than `drift` since the sort: the cell rows that cover
    /// the band widened by `drift` (cells are ordered row by row in z). The
    /// whole store when the grid is not laid out for `n` slots.
    pub fn slots_in_band(
        &self,
        zlo: f64,
        zhi: f64,
        drift: f64,
        n: usize,
    ) -> std::ops::Range<usize> {
        let ncell = self.nx * self.nz;
        if ncell == 0 || self.start.len() != ncell + 1 || self.start[ncell] as usize != n {
            return 0..n;
        }
        let row = |z: f64| -> Option<usize> {
            let r = (z - self.z0) / self.ch;
            if r.is_nan() {
                None
            } else if r <= 0.0 {
                Some(0)
            } else {
                Some((r as usize).min(self.nz - 1))
            }
        };
        match (row(zlo - drift), row(zhi + drift)) {
            (Some(a), Some(b)) if zlo <= zhi => {
                self.start[a * self.nx] as usize..self.start[(b + 1) * self.nx] as usize
            }
            _ => 0..n,
        }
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

#[cfg(test)]
mod tests {
    use super::CellGrid;
    use glam::DVec2;

    /// Every grain whose z lies in a band, after moving up to `drift` from
    /// where the grid sorted it, is inside the band's slot range; the range
    /// is a strict part of the store for a thin band.
    #[test]
    fn band_slots_hold_every_grain_in_the_band() {
        let mut pos = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..5000 {
            pos.push(DVec2::new(40.0 * rnd(), -25.0 + 50.0 * rnd()));
        }
        let mut g = CellGrid::default();
        g.layout(&pos, 40.0, 1.4);
        let perm = g.sort(&pos);
        let sorted: Vec<DVec2> = perm.iter().map(|&k| pos[k as usize]).collect();
        let drift = 0.1;
        let moved: Vec<DVec2> = sorted
            .iter()
            .map(|p| *p + DVec2::new(0.0, drift * (2.0 * rnd() - 1.0)))
            .collect();
        for (lo, hi) in [
            (-30.0, -24.0),
            (-3.0, 2.0),
            (10.0, 10.0),
            (20.0, 40.0),
            (-1e9, 1e9),
        ] {
            let r = g.slots_in_band(lo, hi, drift, pos.len());
            for (k, p) in moved.iter().enumerate() {
                if p.y >= lo && p.y <= hi {
                    assert!(r.contains(&k), "slot {k} at z = {} outside {r:?}", p.y);
                }
            }
            if hi - lo < 10.0 {
                assert!(r.len() < pos.len() / 3, "band {lo}..{hi}: {r:?}");
            }
        }
        assert_eq!(g.slots_in_band(0.0, 1.0, drift, 17), 0..17);
        assert_eq!(
            g.slots_in_band(f64::NAN, 1.0, drift, pos.len()),
            0..pos.len()
        );
    }
}
