//! Uniform hash grids of cell size d over the pre-pass's points: `PointGrid`
//! grows as dart throwing accepts points (Poisson-sphere tests), and
//! `NearestGrid`, frozen from it, answers the Voronoi areas' nearest-point
//! queries from one flat array sorted by cell, so a cell costs one hash
//! probe and a contiguous read instead of a pointer chase per cell.

use std::collections::HashMap;

use glam::Vec3A;

/// A cell's key: its integer coordinates, 21 bits each, packed into one
/// u64. Cells 2²¹ apart share a key; that only adds candidates to a
/// lookup, whose distance tests stay exact.
type CellKey = u64;

/// Splitmix of the packed key: one multiply-xorshift chain per probe (the
/// std SipHash dominated the dart loop, 27 lookups per candidate).
#[derive(Default)]
pub(super) struct CellHasher(u64);

impl std::hash::Hasher for CellHasher {
    fn finish(&self) -> u64 {
        crate::sampler::mix64(self.0)
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ *b as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 ^= v;
    }
}

type CellMap<V> = HashMap<CellKey, V, std::hash::BuildHasherDefault<CellHasher>>;

fn cell_of(cell: f32, p: Vec3A) -> [i32; 3] {
    let c = (p / cell).floor();
    [c.x as i32, c.y as i32, c.z as i32]
}

fn pack(c: [i32; 3]) -> CellKey {
    const M: u64 = (1 << 21) - 1;
    ((c[0] as u64 & M) << 42) | ((c[1] as u64 & M) << 21) | (c[2] as u64 & M)
}

/// Accepted points (position and index) by cell, as dart throwing adds them.
pub(super) struct PointGrid {
    cell: f32,
    cells: CellMap<Vec<(Vec3A, u32)>>,
}

impl PointGrid {
    pub fn new(cell: f32) -> PointGrid {
        PointGrid {
            cell,
            cells: CellMap::default(),
        }
    }

    pub fn insert(&mut self, p: Vec3A, i: u32) {
        self.cells
            .entry(pack(cell_of(self.cell, p)))
            .or_default()
            .push((p, i));
    }

    /// Any point within `d` (= cell size) of `p`? Only the 27 cells around.
    pub fn any_within(&self, p: Vec3A, d: f32) -> bool {
        let k = cell_of(self.cell, p);
        let d2 = d * d;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(v) = self.cells.get(&pack([k[0] + dx, k[1] + dy, k[2] + dz])) {
                        if v.iter().any(|(q, _)| q.distance_squared(p) < d2) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// The same points, sorted by cell for `NearestGrid::nearest`.
    pub fn freeze(&self) -> NearestGrid {
        let mut keys: Vec<&CellKey> = self.cells.keys().collect();
        keys.sort_unstable();
        let mut ranges = CellMap::default();
        let (mut pos, mut idx) = (Vec::new(), Vec::new());
        for k in keys {
            let v = &self.cells[k];
            ranges.insert(*k, (idx.len() as u32, v.len() as u32));
            for &(q, i) in v {
                pos.push(q);
                idx.push(i);
            }
        }
        NearestGrid {
            cell: self.cell,
            ranges,
            pos,
            idx,
        }
    }
}

/// Points sorted by cell: each cell's `(start, len)` in `pos`/`idx`.
pub(super) struct NearestGrid {
    cell: f32,
    ranges: CellMap<(u32, u32)>,
    pos: Vec<Vec3A>,
    idx: Vec<u32>,
}

impl NearestGrid {
    /// Index of the nearest point (ties to the lower index): search shells of cells r = 0, 1, … until the best
    /// distance found is ≤ r·cell, which no unvisited cell can beat; in the
    /// first shell a cell farther from `p` than the best so far is skipped.
    /// Dart throwing leaves no gap much wider than d, so one shell nearly
    /// always suffices; past `MAX_RING` (a part of the surface no dart hit)
    /// a linear scan bounds the cost instead of ever-growing shells.
    pub fn nearest(&self, p: Vec3A) -> u32 {
        const MAX_RING: i32 = 4;
        let k = cell_of(self.cell, p);
        // p's offset inside its cell, for the distance to a neighbour cell.
        let lo = Vec3A::new(k[0] as f32, k[1] as f32, k[2] as f32) * self.cell;
        // Less ~8 ulps of the coordinates, for the rounding of `lo` and `p`:
        // a neighbour is skipped only when clearly beyond the best.
        let slack = 1e-6 * (p.abs().max_element() + self.cell);
        let below = (p - lo - slack).max(Vec3A::ZERO);
        let above = (lo + self.cell - p - slack).max(Vec3A::ZERO);
        let mut best = (f32::INFINITY, u32::MAX);
        // Ties go to the lower index, so the visiting order never matters.
        let scan = |s: usize, e: usize, best: &mut (f32, u32)| {
            for (q, &i) in self.pos[s..e].iter().zip(&self.idx[s..e]) {
                let d2 = q.distance_squared(p);
                if d2 < best.0 || (d2 == best.0 && i < best.1) {
                    *best = (d2, i);
                }
            }
        };
        let visit = |c: [i32; 3], best: &mut (f32, u32)| {
            if let Some(&(s, n)) = self.ranges.get(&pack(c)) {
                scan(s as usize, (s + n) as usize, best);
            }
        };
        visit(k, &mut best);
        for dz in -1..=1i32 {
            for dy in -1..=1i32 {
                for dx in -1..=1i32 {
                    if dx == 0 && dy == 0 && dz == 0 {
                        continue;
                    }
                    let gap = |o: i32, b: f32, a: f32| match o {
                        -1 => b,
                        1 => a,
                        _ => 0.0,
                    };
                    let g = Vec3A::new(
                        gap(dx, below.x, above.x),
                        gap(dy, below.y, above.y),
                        gap(dz, below.z, above.z),
                    );
                    // Strictly beyond: a cell at exactly the best may hold a tie.
                    if g.length_squared() > best.0 {
                        continue;
                    }
                    visit([k[0] + dx, k[1] + dy, k[2] + dz], &mut best);
                }
            }
        }
        for r in 1..=MAX_RING {
            if r > 1 {
                for dz in -r..=r {
                    for dy in -r..=r {
                        for dx in -r..=r {
                            if dx.abs().max(dy.abs()).max(dz.abs()) == r {
                                visit([k[0] + dx, k[1] + dy, k[2] + dz], &mut best);
                            }
                        }
                    }
                }
            }
            let reach = r as f32 * self.cell;
            if best.1 != u32::MAX && best.0 <= reach * reach {
                return best.1;
            }
        }
        scan(0, self.pos.len(), &mut best);
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    #[test]
    fn nearest_matches_linear_scan() {
        let mut s = Sampler::for_domain(8, 0, 0);
        let mut grid = PointGrid::new(0.1);
        let mut pts = Vec::new();
        for i in 0..200 {
            let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d());
            grid.insert(p, i);
            pts.push(p);
        }
        // Two points at one position: the tie goes to the lower index.
        grid.insert(pts[7], 200);
        pts.push(pts[7]);
        let frozen = grid.freeze();
        // Queries up to 20 cells away exercise the shells and the fallback.
        for _ in 0..4000 {
            let q = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 3.0 - 1.0;
            let brute = (0..pts.len())
                .min_by(|&a, &b| {
                    pts[a]
                        .distance_squared(q)
                        .total_cmp(&pts[b].distance_squared(q))
                })
                .unwrap();
            assert_eq!(frozen.nearest(q) as usize, brute, "{q}");
        }
        assert_eq!(frozen.nearest(pts[7]), 7);
    }
}
