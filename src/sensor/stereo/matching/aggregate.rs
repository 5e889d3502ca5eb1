//! SGM's aggregation: the path recursion `L_r` along 8 (or 4) directions, fused into a forward
//! sweep that stores the sum of four paths and a backward sweep that finishes each row's sums.

use super::SgmPaths;

/// Pad value around each per-pixel cost vector (large, but `SENTINEL + p1` still fits in i16).
const SENTINEL: i16 = i16::MAX / 2;

/// How [`path_step`] stores its result in the accumulator.
const ACC_INIT: u8 = 0;
/// `acc += L`.
const ACC_ADD: u8 = 1;
/// `acc = base + L`.
const ACC_BASE: u8 = 2;

/// One step of the SGM recursion for one path at one pixel: `prev` holds `L_r(p - r, ·)` padded
/// with one [`SENTINEL`] on each side (length `n + 2`), `cur` receives `L_r(p, ·)` in the same
/// padded layout, and `acc` (length `n`) receives it according to `MODE` ([`ACC_INIT`]: `acc = L`,
/// [`ACC_ADD`]: `acc += L`, [`ACC_BASE`]: `acc = base + L`). Returns `min_k L_r(p, k)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn path_step<const MODE: u8>(
    cost: &[u8],
    prev: &[i16],
    prev_min: i16,
    p1: i16,
    p2: i16,
    cur: &mut [i16],
    acc: &mut [i16],
    base: &[i16],
) -> i16 {
    let n = cost.len();
    let prev = &prev[..n + 2];
    let cur = &mut cur[1..n + 1];
    let acc = &mut acc[..n];
    let base = if MODE == ACC_BASE { &base[..n] } else { base };
    let jump = prev_min + p2;
    let mut mn = i16::MAX;
    for i in 0..n {
        let m = prev[i + 1].min(prev[i].min(prev[i + 2]) + p1).min(jump);
        let v = cost[i] as i16 + (m - prev_min);
        cur[i] = v;
        acc[i] = match MODE {
            ACC_INIT => v,
            ACC_ADD => acc[i] + v,
            _ => base[i] + v,
        };
        mn = mn.min(v);
    }
    mn
}

/// One row of a non-horizontal path (vertical or diagonal): `L_r` of every pixel of the row from
/// the previous row of the same path (`prev_costs`/`prev_mins`, padded per pixel with stride
/// `nd + 2`), whose predecessor of pixel `x` is `x + dx`; `None` for the first row of a sweep.
/// Adds the row's costs into `acc` (`[x][k]`). Not inlined, so that the inner disparity loop is
/// vectorised without aliasing doubts (every buffer is a separate argument).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn path_row(
    cost_row: &[u8],
    prev: Option<(&[i16], &[i16])>,
    dx: isize,
    p1: i16,
    p2: i16,
    zero: &[i16],
    cur_costs: &mut [i16],
    cur_mins: &mut [i16],
    acc: &mut [i16],
) {
    let stride = zero.len();
    let nd = stride - 2;
    let width = cur_mins.len();
    for x in 0..width {
        let xp = x as isize + dx;
        let (pp, pm) = match prev {
            Some((costs, mins)) if xp >= 0 && (xp as usize) < width => {
                let xp = xp as usize;
                (&costs[xp * stride..(xp + 1) * stride], mins[xp])
            }
            _ => (zero, 0),
        };
        let c = &cost_row[x * nd..(x + 1) * nd];
        let out = &mut cur_costs[x * stride..(x + 1) * stride];
        cur_mins[x] = path_step::<ACC_ADD>(c, pp, pm, p1, p2, out, &mut acc[x * nd..(x + 1) * nd], &[]);
    }
}

/// One row of the horizontal path, left to right (`reverse == false`) or right to left, written
/// into `acc` as `L` (`base == None`) or `base + L`. `a` and `b` are two padded per-pixel
/// buffers (length `nd + 2`, sentinel ends) that alternate as previous and current pixel.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn horizontal_row(
    cost_row: &[u8],
    reverse: bool,
    p1: i16,
    p2: i16,
    zero: &[i16],
    a: &mut [i16],
    b: &mut [i16],
    acc: &mut [i16],
    base: Option<&[i16]>,
) {
    let nd = zero.len() - 2;
    let width = cost_row.len() / nd;
    let mut step = |i: usize, prev: &[i16], prev_min: i16, cur: &mut [i16]| -> i16 {
        let x = if reverse { width - 1 - i } else { i };
        let c = &cost_row[x * nd..(x + 1) * nd];
        let out = &mut acc[x * nd..(x + 1) * nd];
        match base {
            Some(base) => {
                path_step::<ACC_BASE>(c, prev, prev_min, p1, p2, cur, out, &base[x * nd..(x + 1) * nd])
            }
            None => path_step::<ACC_INIT>(c, prev, prev_min, p1, p2, cur, out, &[]),
        }
    };
    if width == 0 {
        return;
    }
    // Pixels alternate between the two buffers with fixed roles, so the compiler sees that the
    // previous and current costs never overlap.
    let mut m = step(0, zero, 0, a);
    let mut i = 1;
    while i + 1 < width {
        m = step(i, a, m, b);
        m = step(i + 1, b, m, a);
        i += 2;
    }
    if i < width {
        step(i, a, m, b);
    }
}

/// A row of per-pixel padded path costs plus their minima.
#[derive(Debug, Clone, Default)]
struct PathRow {
    costs: Vec<i16>,
    mins: Vec<i16>,
}

impl PathRow {
    fn reset(&mut self, width: usize, stride: usize) {
        self.costs.clear();
        self.costs.resize(width * stride, SENTINEL);
        self.mins.clear();
        self.mins.resize(width, 0);
    }
}

/// Reusable buffers of the aggregation (so that repeated frames allocate nothing).
#[derive(Debug, Clone, Default)]
pub(super) struct Aggregation {
    /// Forward-sweep sums, `[y][x][k]`.
    forward: Vec<i16>,
    /// Completed sums of the current row in the backward sweep, `[x][k]`.
    row_sum: Vec<i16>,
    /// Previous / current rows of the three non-horizontal paths.
    prev: [PathRow; 3],
    cur: [PathRow; 3],
    /// Horizontal path: two alternating per-pixel buffers.
    h_a: Vec<i16>,
    h_b: Vec<i16>,
    /// Padded zero costs: the predecessor of a path's first pixel.
    zero: Vec<i16>,
}

/// Runs both sweeps; `on_row(y, sums)` receives each row's completed aggregated costs
/// (`[x][k]`, `width * nd` values) in the order y = height-1 down to 0.
///
/// Forward sweep (rows top to bottom): horizontal path from the left, vertical from the top,
/// diagonals from the top-left and top-right. Backward sweep (rows bottom to top): horizontal from
/// the right, vertical from the bottom, diagonals from the bottom-left and bottom-right.
#[allow(clippy::too_many_arguments)]
pub(super) fn aggregate(
    cost: &[u8],
    width: usize,
    height: usize,
    nd: usize,
    p1: i16,
    p2: i16,
    paths: SgmPaths,
    agg: &mut Aggregation,
    mut on_row: impl FnMut(usize, &[i16]),
) {
    let stride = nd + 2;
    let npaths = if paths == SgmPaths::Eight { 3 } else { 1 };
    // Every entry of these is written before it is read: no clearing.
    agg.forward.resize(width * height * nd, 0);
    agg.row_sum.resize(width * nd, 0);
    agg.zero.clear();
    agg.zero.resize(stride, 0);
    agg.zero[0] = SENTINEL;
    agg.zero[stride - 1] = SENTINEL;
    agg.h_a.clone_from(&agg.zero);
    agg.h_b.clone_from(&agg.zero);
    let Aggregation {
        forward,
        row_sum,
        prev,
        cur,
        h_a,
        h_b,
        zero,
    } = agg;
    let row_len = width * nd;

    for sweep_forward in [true, false] {
        for r in prev.iter_mut().chain(cur.iter_mut()) {
            r.reset(width, stride);
        }
        for i in 0..height {
            let y = if sweep_forward { i } else { height - 1 - i };
            let cost_row = &cost[y * row_len..(y + 1) * row_len];
            let (acc, base): (&mut [i16], Option<&[i16]>) = if sweep_forward {
                (&mut forward[y * row_len..(y + 1) * row_len], None)
            } else {
                (&mut row_sum[..], Some(&forward[y * row_len..(y + 1) * row_len]))
            };
            horizontal_row(cost_row, !sweep_forward, p1, p2, zero, h_a, h_b, acc, base);
            // Path 0 comes from the same column of the previous row, 1 from the column to the
            // left, 2 from the column to the right.
            for (k, dx) in [0isize, -1, 1].into_iter().enumerate().take(npaths) {
                let before = (i > 0).then(|| (&prev[k].costs[..], &prev[k].mins[..]));
                let PathRow { costs, mins } = &mut cur[k];
                path_row(cost_row, before, dx, p1, p2, zero, costs, mins, acc);
            }
            std::mem::swap(prev, cur);
            if !sweep_forward {
                on_row(y, row_sum);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Straightforward SGM sums: each path run on its own in i32 along its direction.
    fn naive_sums(cost: &[u8], w: usize, h: usize, nd: usize, p1: i32, p2: i32, paths: SgmPaths) -> Vec<i32> {
        let mut dirs = vec![(1isize, 0isize), (-1, 0), (0, 1), (0, -1)];
        if paths == SgmPaths::Eight {
            dirs.extend([(1, 1), (-1, 1), (1, -1), (-1, -1)]);
        }
        let mut total = vec![0i32; w * h * nd];
        for (dx, dy) in dirs {
            let mut l = vec![0i32; w * h * nd];
            // Visit pixels so that p - r is always done before p.
            let ys: Vec<usize> = if dy > 0 {
                (0..h).collect()
            } else if dy < 0 {
                (0..h).rev().collect()
            } else {
                (0..h).collect()
            };
            let xs: Vec<usize> = if dx > 0 {
                (0..w).collect()
            } else if dx < 0 {
                (0..w).rev().collect()
            } else {
                (0..w).collect()
            };
            for &y in &ys {
                for &x in &xs {
                    let p = y * w + x;
                    let (px, py) = (x as isize - dx, y as isize - dy);
                    let inside = px >= 0 && py >= 0 && (px as usize) < w && (py as usize) < h;
                    for k in 0..nd {
                        let c = cost[p * nd + k] as i32;
                        l[p * nd + k] = if inside {
                            let q = (py as usize * w + px as usize) * nd;
                            let prev = &l[q..q + nd];
                            let mn = *prev.iter().min().unwrap();
                            let mut m = prev[k].min(mn + p2);
                            if k > 0 {
                                m = m.min(prev[k - 1] + p1);
                            }
                            if k + 1 < nd {
                                m = m.min(prev[k + 1] + p1);
                            }
                            c + m - mn
                        } else {
                            c
                        };
                    }
                }
            }
            for (t, v) in total.iter_mut().zip(&l) {
                *t += v;
            }
        }
        total
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn fused_sweeps_equal_naive_paths(
            w in 1usize..9, h in 1usize..7, nd in 1usize..7, seed in 0u64..1000,
            p1 in 0i16..12, extra in 0i16..60, eight in any::<bool>(),
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let cost: Vec<u8> = (0..w * h * nd).map(|_| rng.random_range(0..=62)).collect();
            let paths = if eight { SgmPaths::Eight } else { SgmPaths::Four };
            let p2 = p1 + extra;
            let mut got = vec![0i32; w * h * nd];
            let mut agg = Aggregation::default();
            let mut rows_seen = Vec::new();
            aggregate(&cost, w, h, nd, p1, p2, paths, &mut agg, |y, sums| {
                rows_seen.push(y);
                for (g, &s) in got[y * w * nd..(y + 1) * w * nd].iter_mut().zip(sums) {
                    *g = s as i32;
                }
            });
            prop_assert_eq!(rows_seen, (0..h).rev().collect::<Vec<_>>());
            prop_assert_eq!(got, naive_sums(&cost, w, h, nd, p1 as i32, p2 as i32, paths));
        }
    }
}
