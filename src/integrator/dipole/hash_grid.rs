//! Uniform hash grids over the pre-pass's points: `PointGrid` (cells 2 d)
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

/// `p`'s distances to the low and high faces of its cell `k`, less ~8 ulps
/// of the coordinates for the rounding of the face and of `p`: a neighbour
/// is skipped only when clearly beyond.
fn offsets(cell: f32, k: [i32; 3], p: Vec3A) -> (Vec3A, Vec3A) {
    let lo = Vec3A::new(k[0] as f32, k[1] as f32, k[2] as f32) * cell;
    let slack = 1e-6 * (p.abs().max_element() + cell);
    (
        (p - lo - slack).max(Vec3A::ZERO),
        (lo + cell - p - slack).max(Vec3A::ZERO),
    )
}

/// Squared distance from `p` (its `offsets`) to the neighbour cell at
/// offset (dx, dy, dz) ∈ {−1, 0, 1}³.
#[inline]
fn gap(dx: i32, dy: i32, dz: i32, below: Vec3A, above: Vec3A) -> f32 {
    let g = |o: i32, b: f32, a: f32| match o {
        -1 => b,
        1 => a,
        _ => 0.0,
    };
    Vec3A::new(
        g(dx, below.x, above.x),
        g(dy, below.y, above.y),
        g(dz, below.z, above.z),
    )
    .length_squared()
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

    /// Any point within `d` (at most the cell size) of `p`? Its own cell
    /// first, then only those of the 26 around that come within `d`.
    pub fn any_within(&self, p: Vec3A, d: f32) -> bool {
        let k = cell_of(self.cell, p);
        let d2 = d * d;
        let (below, above) = offsets(self.cell, k, p);
        let hit = |c: [i32; 3]| {
            self.cells
                .get(&pack(c))
                .is_some_and(|v| v.iter().any(|(q, _)| q.distance_squared(p) < d2))
        };
        if hit(k) {
            return true;
        }
        for dz in -1..=1i32 {
            for dy in -1..=1i32 {
                for dx in -1..=1i32 {
                    if (dx, dy, dz) == (0, 0, 0) || gap(dx, dy, dz, below, above) >= d2 {
                        continue;
                    }
                    if hit([k[0] + dx, k[1] + dy, k[2] + dz]) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// The same points, sorted by cell for `NearestGrid::nearest`, in cells
    /// `NEAREST_CELLS` times as wide (4 d): the nearest point is rarely
    /// farther than d, so a query visits its own cell and the few
    /// neighbours within reach instead of probing most of 27 small cells,
    /// each a cache miss into a hash table of every cell.
    pub fn freeze(&self) -> NearestGrid {
        let cell = self.cell * NEAREST_CELLS;
        let mut all: Vec<(CellKey, u32, Vec3A)> = self
            .cells
            .values()
            .flatten()
            .map(|&(q, i)| (pack(cell_of(cell, q)), i, q))
            .collect();
        // By cell, then index: the layout depends on the points alone.
        all.sort_unstable_by_key(|&(k, i, _)| (k, i));
        let mut ranges = CellMap::default();
        let (mut pos, mut idx) = (Vec::with_capacity(all.len()), Vec::with_capacity(all.len()));
        for (j, &(k, i, q)) in all.iter().enumerate() {
            ranges
                .entry(k)
                .and_modify(|r: &mut (u32, u32)| r.1 += 1)
                .or_insert((j as u32, 1));
            pos.push(q);
            idx.push(i);
        }
        NearestGrid {
            cell,
            ranges,
            pos,
            idx,
        }
    }
}

/// `NearestGrid`'s cell size in dart-throwing cells (2 d): measured on the
/// bench's 4 m² wax sphere at 246 000 points (benches/README.md).
const NEAREST_CELLS: f32 = 2.0;

/// Points sorted by cell: each cell's `(start, len)` in `pos`/`idx`.
pub(super) struct NearestGrid {
    cell: f32,
    ranges: CellMap<(u32, u32)>,
    pos: Vec<Vec3A>,
    idx: Vec<u32>,
}

impl NearestGrid {
    /// Index of the nearest point (ties to the lower index): search shells
    /// of cells r = 0, 1, … until the best distance found is ≤ r·cell,
    /// which no unvisited cell can beat; in the first shell a cell farther from `p` than the best so far is skipped.
    /// Dart throwing leaves no gap much wider than d, so one shell nearly
    /// always suffices; past `MAX_RING` (a part of the surface no dart hit)
    /// a linear scan bounds the cost instead of ever-growing shells.
    pub fn nearest(&self, p: Vec3A) -> u32 {
        const MAX_RING: i32 = 4;
        let k = cell_of(self.cell, p);
        let (below, above) = offsets(self.cell, k, p);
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
                    // Strictly beyond: a cell at exactly the best may hold a tie.
                    if gap(dx, dy, dz, below, above) > best.0 {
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

    #[test]
    fn any_within_matches_linear_scan() {
        let mut s = Sampler::for_domain(9, 0, 0);
        let d = 0.05;
        let mut grid = PointGrid::new(2.0 * d);
        let mut pts = Vec::new();
        for i in 0..300 {
            let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d());
            grid.insert(p, i);
            pts.push(p);
        }
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..4000 {
            let q = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 1.2 - 0.1;
            let brute = pts.iter().any(|p| p.distance_squared(q) < d * d);
            assert_eq!(grid.any_within(q, d), brute, "{q}");
            if brute {
                hits += 1
            } else {
                misses += 1
            }
        }
        assert!(hits > 100 && misses > 100, "{hits} {misses}");
    }
}
