//! Connected components of a triangle mesh (the paper's "we look at connected triangles and
//! separate objects"): union-find over the vertices of each triangle.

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

#[cfg(test)]
mod tests {
    use super::*;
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
}
