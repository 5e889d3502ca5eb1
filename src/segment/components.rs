//! Connected components of a triangle mesh (the paper's "we look at connected triangles and
//! separate objects"): union-find over the vertices of each triangle; and the merge of small
//! components into the components that come close to them in 3D.

use crate::math::Point3;
use rayon::prelude::*;

/// Disjoint-set forest with path halving and union by size (over mesh vertices here, and over
/// components where the segmentation merges parts of one object).
#[derive(Debug, Clone)]
pub(crate) struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singleton sets.
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// The root of `x`.
    pub(crate) fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    /// Joins the sets of `a` and `b`.
    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
    }

    /// Concatenates the index lists of each set (`components` has one list per element): every
    /// list sorted ascending, the lists ordered by their smallest index, empty ones dropped — so the
    /// result does not depend on which element became a root.
    pub(crate) fn merge(mut self, components: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
        let mut merged: Vec<Vec<usize>> = vec![Vec::new(); self.parent.len()];
        for (c, comp) in components.into_iter().enumerate() {
            let r = self.find(c as u32) as usize;
            merged[r].extend(comp);
        }
        let mut out: Vec<Vec<usize>> = merged.into_iter().filter(|c| !c.is_empty()).collect();
        for c in &mut out {
            c.sort_unstable();
        }
        out.sort_by_key(|c| c[0]);
        out
    }
}

/// The connected components of the mesh on points `0..n_points` made of `triangles` (two points
/// are connected when they share a triangle, and transitively). Points in no triangle belong to no
/// component. Each component lists its points ascending; components are ordered by their smallest
/// point index. Triangles with an index `>= n_points` are ignored. Runs in near-linear time.
pub(crate) fn connected_components(n_points: usize, triangles: &[[usize; 3]]) -> Vec<Vec<usize>> {
    let n = n_points.min(u32::MAX as usize);
    let mut uf = UnionFind::new(n);
    let mut used = vec![false; n];
    for t in triangles {
        if t.iter().any(|&i| i >= n) {
            continue;
        }
        for &i in t {
            used[i] = true;
        }
        uf.union(t[0] as u32, t[1] as u32);
        uf.union(t[0] as u32, t[2] as u32);
    }
    // Points are visited ascending, so components appear in order of their smallest index.
    let mut slot_of_root = vec![u32::MAX; n];
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (i, _) in used.iter().enumerate().filter(|(_, u)| **u) {
        let r = uf.find(i as u32) as usize;
        if slot_of_root[r] == u32::MAX {
            slot_of_root[r] = out.len() as u32;
            out.push(Vec::new());
        }
        out[slot_of_root[r] as usize].push(i);
    }
    out
}

/// Merges every component with fewer than `small_limit` points into each other component that
/// comes within `max_edge_m` of it in 3D (transitively). Components stay sorted by their smallest
/// index, each sorted ascending.
///
/// A face seen at a grazing angle is compressed in the sensor's image, so its image-space
/// Delaunay triangles are long in 3D and the long-edge filter can cut it off its object although
/// its points lie within the edge threshold of the object's other faces. This restores the 3D
/// proximity that the mesh misses; a gap wider than `max_edge_m` still separates objects. Only
/// small components are checked, so the cost stays a small fraction of the mesh.
pub(super) fn merge_close_components(
    points: &[Point3],
    components: Vec<Vec<usize>>,
    small_limit: usize,
    max_edge_m: f64,
) -> Vec<Vec<usize>> {
    let n_comp = components.len();
    if n_comp < 2 || components.iter().all(|c| c.len() >= small_limit) {
        return components;
    }
    let mut label = vec![usize::MAX; points.len()];
    for (c, comp) in components.iter().enumerate() {
        for &i in comp {
            label[i] = c;
        }
    }
    let members: Vec<usize> = components.iter().flatten().copied().collect();
    let member_points: Vec<Point3> = crate::cloud::point_cloud::gather(points, &members);
    let Some(grid) = crate::cloud::grid::PointGrid::new(&member_points, max_edge_m) else {
        return components;
    };
    // Cells of the edge's size: every point within the edge of a point lies in the 3×3×3 block of
    // its cell. Chunks of cells in parallel, each listing the (small component, other component)
    // pairs that come within the edge; the unions after (the merged groups do not depend on
    // their order).
    let pos = grid.slot_positions();
    let comp_of_slot: Vec<u32> = grid
        .slot_indices()
        .par_iter()
        .with_min_len(8192)
        .map(|&m| label[members[m as usize]] as u32)
        .collect();
    let is_small: Vec<bool> = components.iter().map(|c| c.len() < small_limit).collect();
    let r2 = max_edge_m * max_edge_m;
    let pairs: Vec<Vec<(u32, u32)>> = grid
        .cell_chunks(crate::cloud::grid::POINTS_PER_TASK)
        .into_par_iter()
        .map(|cells| {
            let mut pairs = Vec::new();
            grid.for_each_block(cells, |c, ranges| {
                for s_q in grid.cell_slots(c) {
                    let own = comp_of_slot[s_q];
                    if !is_small[own as usize] {
                        continue;
                    }
                    let q = Point3::from(pos[s_q]);
                    for s in ranges.iter().flat_map(|r| r.clone()) {
                        let other = comp_of_slot[s];
                        // Neighbouring points repeat the same pair: only a change is listed.
                        if other != own
                            && pairs.last() != Some(&(own, other))
                            && crate::cloud::grid::dist2(&pos[s], &q) <= r2
                        {
                            pairs.push((own, other));
                        }
                    }
                }
            });
            pairs.sort_unstable();
            pairs.dedup();
            pairs
        })
        .collect();
    let mut groups = UnionFind::new(n_comp);
    for (own, other) in pairs.into_iter().flatten() {
        groups.union(own, other);
    }
    groups.merge(components)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::test_clouds::flat_grid;
    use proptest::prelude::*;

    #[test]
    fn two_strips_and_isolated_points() {
        let tris = [[5, 6, 7], [6, 7, 8], [0, 2, 3], [3, 2, 9]];
        let comps = connected_components(11, &tris);
        assert_eq!(comps, vec![vec![0, 2, 3, 9], vec![5, 6, 7, 8]]);
        assert!(connected_components(0, &tris).is_empty());
        assert!(connected_components(4, &[]).is_empty());
        assert_eq!(
            connected_components(3, &[[0, 1, 2], [1, 2, 7]]),
            vec![vec![0, 1, 2]]
        );
    }

    proptest! {
        #[test]
        fn components_partition_used_points_and_respect_triangles(
            tris in prop::collection::vec(prop::array::uniform3(0usize..60), 0..40)
        ) {
            let comps = connected_components(60, &tris);
            let mut label = vec![usize::MAX; 60];
            for (c, comp) in comps.iter().enumerate() {
                prop_assert!(comp.windows(2).all(|w| w[0] < w[1]));
                for &i in comp {
                    prop_assert_eq!(label[i], usize::MAX);
                    label[i] = c;
                }
            }
            for w in comps.windows(2) {
                prop_assert!(w[0][0] < w[1][0]);
            }
            for t in &tris {
                prop_assert!(label[t[0]] != usize::MAX);
                prop_assert!(label[t[0]] == label[t[1]] && label[t[1]] == label[t[2]]);
            }
            let used: std::collections::BTreeSet<usize> = tris.iter().flatten().copied().collect();
            prop_assert_eq!(used.len(), comps.iter().map(|c| c.len()).sum::<usize>());
            // Not over-merged: naive label propagation (minimum label over triangles to a fixpoint)
            // finds the same number of components.
            let mut naive: Vec<usize> = (0..60).collect();
            loop {
                let mut changed = false;
                for t in &tris {
                    let m = naive[t[0]].min(naive[t[1]]).min(naive[t[2]]);
                    for &i in t {
                        if naive[i] != m {
                            naive[i] = m;
                            changed = true;
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            let roots: std::collections::BTreeSet<usize> = used.iter().map(|&i| naive[i]).collect();
            prop_assert_eq!(roots.len(), comps.len());
        }
    }

    #[test]
    fn small_components_near_an_object_are_merged_into_it() {
        // Component 0: a 10 x 10 patch; 1: a sliver 5 mm beside it; 2: a sliver 3 cm away.
        let mut pts = flat_grid(10, 10, 0.004, 0.0);
        let patch: Vec<usize> = (0..pts.len()).collect();
        let near: Vec<usize> = (pts.len()..pts.len() + 3).collect();
        pts.extend((0..3).map(|i| Point3::new(0.041, i as f64 * 0.004, 0.0)));
        let far: Vec<usize> = (pts.len()..pts.len() + 3).collect();
        pts.extend((0..3).map(|i| Point3::new(0.066, i as f64 * 0.004, 0.0)));
        let merged = merge_close_components(&pts, vec![patch.clone(), near.clone(), far.clone()], 10, 0.01);
        let mut joined = patch.clone();
        joined.extend(&near);
        assert_eq!(merged, vec![joined, far.clone()]);
        // Components at least `small_limit` large are not checked.
        assert_eq!(
            merge_close_components(&pts, vec![patch.clone(), near.clone()], 3, 0.01).len(),
            2
        );
        assert!(merge_close_components(&pts, vec![], 10, 0.01).is_empty());
    }

    #[test]
    fn close_component_merge_matches_all_pairs() {
        // Random clumps, split into components of random sizes; the reference unites every small
        // component with every component that has a point within the edge of one of its points.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for trial in 0..4 {
            let pts: Vec<Point3> = (0..900)
                .map(|_| {
                    Point3::new(
                        rng.random_range(0.0..0.3),
                        rng.random_range(0.0..0.2),
                        rng.random_range(0.0..0.05),
                    )
                })
                .collect();
            let mut order: Vec<usize> = (0..pts.len()).collect();
            order.sort_by(|&a, &b| pts[a].x.total_cmp(&pts[b].x));
            let mut components = Vec::new();
            let mut rest = order.as_slice();
            while !rest.is_empty() {
                let n = rng.random_range(1..60).min(rest.len());
                let mut c = rest[..n].to_vec();
                c.sort_unstable();
                components.push(c);
                rest = &rest[n..];
            }
            components.sort_by_key(|c| c[0]);
            let (small, edge) = (20, 0.012);
            let mut reference = UnionFind::new(components.len());
            for (a, ca) in components.iter().enumerate().filter(|(_, c)| c.len() < small) {
                for (b, cb) in components.iter().enumerate() {
                    let near = ca
                        .iter()
                        .any(|&i| cb.iter().any(|&j| (pts[i] - pts[j]).norm() <= edge));
                    if a != b && near {
                        reference.union(a as u32, b as u32);
                    }
                }
            }
            let expected = reference.merge(components.clone());
            assert_eq!(
                merge_close_components(&pts, components, small, edge),
                expected,
                "trial {trial}"
            );
        }
    }
}
