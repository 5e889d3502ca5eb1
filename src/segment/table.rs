//! The support-plane search: [`detect_table`] finds the table by the support rule of the module
//! docs of [`crate::segment`] (RANSAC candidates, their occupied regions and footprints, their
//! orientation, rejection and support), and [`table_neighbourhood`] keeps the points near it.

use crate::cloud::grid::is_finite_point;
use crate::math::{Point3, Vector3};
use crate::segment::components;
use crate::segment::footprint::ConvexRegion;
use crate::segment::settings::unit_up_hint;
use crate::segment::{
    Plane, SegmentSettings, TableModel, TopView, convex_hull_of_rows, fit_plane_ransac_subset, in_convex,
};
use rayon::prelude::*;

/// The points near the supporting table (indices into `points`, ascending) when at least
/// `settings.neighbourhood_crop_fraction` of the finite points lie away from it; `None` when they
/// do not, when no table is found, or for a table model other than [`TableModel::Detect`].
///
/// The table is searched by [`segment`]'s support rule on a sample of the cloud (every k-th finite
/// point, at most [`NEIGHBOURHOOD_SAMPLE`]; after the voxel filter the points are spread evenly
/// over the seen surfaces, and so is the sample), with the occupied-region cell at least twice
/// the sample's spacing (`spacing_m × sqrt(k)` for a cloud of point spacing `spacing_m`, the voxel
/// edge after the voxel filter; the sample's measured median spacing when `spacing_m` is not
/// positive). The table's neighbourhood is every finite point within
/// `neighbourhood_margin_m` of its footprint in the top view and at most `table_min_extent_m`
/// below it (the depth of the support test's band: the faces of a box below its top and a table's
/// apron stay, the floor of a room goes). Whether enough lies away is decided on the sample, so a
/// table scene costs the search on the sample only. `viewpoint`: the sensor position, if known
/// (orients the table as in [`segment`]).
///
/// The planner calls it before the outlier filter, whose statistics and neighbour searches would
/// otherwise run over the floor and walls of a room; the segmentation then runs on the cropped
/// cloud as on any other.
///
/// [`segment`]: crate::segment::segment
pub(crate) fn table_neighbourhood(
    points: &[Point3],
    viewpoint: Option<Point3>,
    spacing_m: f64,
    settings: &SegmentSettings,
) -> Option<Vec<usize>> {
    let fraction = settings.neighbourhood_crop_fraction;
    let margin = settings.neighbourhood_margin_m;
    if settings.table != TableModel::Detect
        || !(fraction > 0.0 && fraction <= 1.0)
        || !(margin.is_finite() && margin >= 0.0)
    {
        return None;
    }
    let finite: Vec<usize> = (0..points.len())
        .into_par_iter()
        .with_min_len(8192)
        .filter(|&i| is_finite_point(&points[i]))
        .collect();
    let stride = finite.len().div_ceil(NEIGHBOURHOOD_SAMPLE).max(1);
    let sample: Vec<Point3> = finite.iter().step_by(stride).map(|&i| points[i]).collect();
    let spacing = if spacing_m.is_finite() && spacing_m > 0.0 {
        spacing_m * (stride as f64).sqrt()
    } else {
        crate::cloud::spacing::median_spacing(&sample, 0)?
    };
    let mut sample_settings = *settings;
    sample_settings.table_cell_m = settings.table_cell_m.max(2.0 * spacing);
    let all: Vec<usize> = (0..sample.len()).collect();
    let viewpoint = viewpoint.filter(is_finite_point);
    let search = detect_table(&sample, &all, &sample_settings, viewpoint, unit_up_hint(settings));
    let (table, hull) = search.table?;
    let view = TopView::new(table);
    let region = ConvexRegion::new(hull);
    let depth = settings.table_min_extent_m.max(0.0);
    let near = |p: &Point3| view.height(p) >= -depth && region.contains(view.xy(p), margin);
    let away = sample.iter().filter(|p| !near(p)).count();
    if (away as f64) < fraction * sample.len() as f64 {
        return None;
    }
    Some(
        finite
            .into_par_iter()
            .with_min_len(8192)
            .filter(|&i| near(&points[i]))
            .collect(),
    )
}

/// Points of the sample on which [`table_neighbourhood`] looks for the table: a 1 m² table filling
/// the view keeps a sample about every 2 cm (one in 5 cm²), which finds its footprint to a few
/// centimetres against a margin of 30 cm, and the search on so few points costs a fraction of a
/// millisecond.
pub(crate) const NEIGHBOURHOOD_SAMPLE: usize = 2048;

/// Points the support passes of [`detect_table`] test at most (a deterministic sample).
const SUPPORT_SAMPLE: usize = 16_384;

/// What [`detect_table`] found.
pub(super) struct TableSearch {
    /// The table (oriented up) and its footprint hull in `TopView::new(table)`.
    pub(super) table: Option<(Plane, Vec<[f64; 2]>)>,
    /// Inliers of the other accepted candidates steeper than `table_max_tilt_rad` to the table
    /// (walls), ascending.
    pub(super) structure: Vec<usize>,
    /// Planes that passed the size tests.
    pub(super) candidates: usize,
}

/// A plane that passed the size tests of [`detect_table`].
struct Candidate {
    /// As RANSAC gave it (normal sign arbitrary).
    plane: Plane,
    view: TopView,
    inliers: Vec<usize>,
    /// The inliers of the largest connected occupied region.
    region: Vec<usize>,
    /// Convex hull of `region` in `view`.
    hull: ConvexRegion,
    /// Bounding box of `hull` grown by the margin: `[x0, x1, y0, y1]`.
    bounds: [f64; 4],
}

impl Candidate {
    /// The height of `p` above the (unoriented) plane when `p` lies inside the footprint
    /// (within `margin`), else `None`.
    #[inline]
    fn height_inside(&self, p: &Point3, margin: f64) -> Option<f64> {
        let [x, y] = self.view.xy(p);
        let b = &self.bounds;
        (x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3] && self.hull.contains([x, y], margin))
            .then(|| self.view.height(p))
    }
}

/// The supporting table, found by the support rule of the module docs: RANSAC planes (up to
/// `table_attempts`) that hold `table_min_fraction` of the points and spread `table_min_extent_m`
/// in every direction are candidates; each is oriented (toward the viewpoint, else the up hint,
/// else toward the side with more points inside its footprint) and rejected when what lies just
/// below it inside its footprint outnumbers what lies above and is large against it
/// (`table_below_fraction`); every other point inside an
/// accepted candidate's footprint and above it is evidence for the nearest such candidate beneath
/// it; the table is the accepted candidate with the most evidence (ties: the one found first, the
/// larger).
pub(super) fn detect_table(
    points: &[Point3],
    finite: &[usize],
    settings: &SegmentSettings,
    viewpoint: Option<Point3>,
    up_hint: Option<Vector3>,
) -> TableSearch {
    let mut ransac = settings.ransac;
    if ransac.normal_constraint.is_none()
        && let Some(u) = up_hint
    {
        ransac.normal_constraint = Some((u, settings.table_max_tilt_rad));
    }
    let min_size = ((settings.table_min_fraction.clamp(0.0, 1.0) * finite.len() as f64).ceil() as usize)
        .max(ransac.min_inliers)
        .max(3);
    let margin = if settings.table_side_margin_m.is_finite() {
        settings.table_side_margin_m.max(0.0)
    } else {
        settings.table_margin_m
    };
    let region_margin = settings.table_region_margin_m.unwrap_or(0.0);
    let mut pool = finite.to_vec();
    let mut cands: Vec<Candidate> = Vec::new();
    for attempt in 0..settings.table_attempts {
        if pool.len() < min_size || cands.len() == 32 {
            break;
        }
        ransac.seed = settings.ransac.seed.wrapping_add(attempt as u64);
        let Some(fit) = fit_plane_ransac_subset(points, &pool, &ransac) else {
            break;
        };
        if fit.inliers.len() < min_size {
            break;
        }
        let inliers = fit.inliers;
        pool = without_sorted(&pool, &inliers);
        if in_plane_extent(points, &inliers, &fit.plane) < settings.table_min_extent_m {
            continue;
        }
        let view = TopView::new(fit.plane);
        let region = occupied_region(points, &view, &inliers, settings.table_cell_m);
        let hull = ConvexRegion::new(region_hull(points, &view, &region));
        let bounds = hull.hull().iter().fold(
            [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY],
            |b, p| {
                [
                    b[0].min(p[0] - region_margin),
                    b[1].max(p[0] + region_margin),
                    b[2].min(p[1] - region_margin),
                    b[3].max(p[1] + region_margin),
                ]
            },
        );
        cands.push(Candidate {
            plane: fit.plane,
            view,
            inliers,
            region,
            hull,
            bounds,
        });
    }
    let n = cands.len();
    if n == 0 {
        return TableSearch {
            table: None,
            structure: Vec::new(),
            candidates: 0,
        };
    }
    // Which candidates each point is an inlier of (bit k: candidate k; at most 32 candidates).
    let mut inlier_of = vec![0u32; points.len()];
    for (k, c) in cands.iter().enumerate() {
        for &i in &c.inliers {
            inlier_of[i] |= 1 << k;
        }
    }
    // Pass 1: per candidate, the points inside its footprint (within the margin: a box's front
    // face lies on its top's edge in the top view) on either side beyond the side margin and less
    // than the band deep (the floor seen beyond or under a table lies deeper), its own inliers
    // left out; the same
    // for the points of no candidate (the orientation's first choice, unaffected by the floor
    // or a wall). Counts are exact in any order, so in parallel.
    let band = settings.table_min_extent_m.max(margin);
    // The passes test a deterministic sample of the points (every `stride`-th, at most
    // `SUPPORT_SAMPLE` of them): the counts are compared with each other and with the inliers
    // scaled by the stride, which a sample of this size decides as the whole cloud does.
    let stride = finite.len().div_ceil(SUPPORT_SAMPLE).max(1);
    let sample: Vec<usize> = finite.iter().copied().step_by(stride).collect();
    let sides: Vec<[usize; 4]> = sample
        .par_iter()
        .with_min_len(4096)
        .fold(
            || vec![[0usize; 4]; n],
            |mut acc, &i| {
                for (k, c) in cands.iter().enumerate() {
                    if inlier_of[i] & (1 << k) != 0 {
                        continue;
                    }
                    if let Some(h) = c.height_inside(&points[i], region_margin)
                        && h.abs() > margin
                        && h.abs() < band
                    {
                        let side = (h < 0.0) as usize;
                        acc[k][side] += 1;
                        if inlier_of[i] == 0 {
                            acc[k][2 + side] += 1;
                        }
                    }
                }
                acc
            },
        )
        .reduce(
            || vec![[0usize; 4]; n],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    for (u, v) in x.iter_mut().zip(y) {
                        *u += v;
                    }
                }
                a
            },
        );
    // The points that are evidence: those of no candidate.
    let others: Vec<usize> = sample.iter().copied().filter(|&i| inlier_of[i] == 0).collect();
    // Orientation (+1: the normal as fitted is up) and acceptance.
    let sign: Vec<f64> = cands
        .iter()
        .zip(&sides)
        .map(|(c, s)| {
            let up = match (viewpoint, up_hint) {
                (Some(v), _) => c.plane.signed_distance(&v) >= 0.0,
                (None, Some(u)) => c.plane.normal.dot(&u) >= 0.0,
                // The majority of the points of no candidate, else of all points.
                (None, None) if s[2] != s[3] => s[2] > s[3],
                (None, None) => s[0] >= s[1],
            };
            if up { 1.0 } else { -1.0 }
        })
        .collect();
    let accepted: Vec<bool> = (0..n)
        .map(|k| {
            let (above, below) = if sign[k] > 0.0 {
                (sides[k][0], sides[k][1])
            } else {
                (sides[k][1], sides[k][0])
            };
            below <= above
                || (below * stride) as f64 <= settings.table_below_fraction * cands[k].inliers.len() as f64
        })
        .collect();
    // Pass 2: each point above an accepted candidate inside its footprint is evidence for the
    // nearest such candidate beneath it.
    // With one accepted candidate the evidence decides nothing: not counted.
    let n_accepted = accepted.iter().filter(|&&a| a).count();
    let evidence: Vec<usize> = if n_accepted < 2 {
        vec![0; n]
    } else {
        others
            .par_iter()
            .with_min_len(4096)
            .fold(
                || vec![0usize; n],
                |mut acc, &i| {
                    let mut best: Option<(usize, f64)> = None;
                    for (k, c) in cands.iter().enumerate().filter(|(k, _)| accepted[*k]) {
                        if let Some(h) = c.height_inside(&points[i], region_margin).map(|h| h * sign[k])
                            && h > margin
                            && best.is_none_or(|(_, b)| h < b)
                        {
                            best = Some((k, h));
                        }
                    }
                    if let Some((k, _)) = best {
                        acc[k] += 1;
                    }
                    acc
                },
            )
            .reduce(
                || vec![0usize; n],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            )
    };

    // The most evidence; ties to the candidate found first.
    let Some(best) = (0..n)
        .filter(|&k| accepted[k])
        .fold(None, |b: Option<usize>, k| match b {
            Some(j) if evidence[j] >= evidence[k] => Some(j),
            _ => Some(k),
        })
    else {
        return TableSearch {
            table: None,
            structure: Vec::new(),
            candidates: n,
        };
    };
    let table = if sign[best] > 0.0 {
        cands[best].plane
    } else {
        cands[best].plane.flipped()
    };
    let view = TopView::new(table);
    // The candidate's hull is in its own view: the table's when the normal was kept.
    let hull = if sign[best] > 0.0 {
        std::mem::replace(&mut cands[best].hull, ConvexRegion::new(Vec::new())).into_hull()
    } else {
        region_hull(points, &view, &cands[best].region)
    };
    // Walls: the other accepted candidates steeper than the tilt limit to the table whose inliers
    // mostly lie at its edge or beyond (not `region_margin` inside its footprint); a large face
    // of an object standing on the table lies inside.
    let cos_tilt = settings
        .table_max_tilt_rad
        .clamp(0.0, std::f64::consts::FRAC_PI_2)
        .cos();
    let mut structure: Vec<usize> = (0..n)
        .filter(|&k| k != best && accepted[k] && cands[k].plane.normal.dot(&table.normal).abs() < cos_tilt)
        .filter(|&k| {
            let inside = cands[k]
                .inliers
                .iter()
                .filter(|&&i| in_convex(&hull, view.xy(&points[i]), -region_margin))
                .count();
            2 * inside < cands[k].inliers.len()
        })
        .flat_map(|k| cands[k].inliers.iter().copied())
        .collect();
    structure.sort_unstable();
    structure.dedup();
    TableSearch {
        table: Some((table, hull)),
        structure,
        candidates: n,
    }
}

/// `sorted` without the entries of `remove` (both ascending), in one merge pass.
fn without_sorted(sorted: &[usize], remove: &[usize]) -> Vec<usize> {
    let mut out = Vec::with_capacity(sorted.len().saturating_sub(remove.len()));
    let mut r = remove.iter().peekable();
    for &i in sorted {
        while r.next_if(|&&j| j < i).is_some() {}
        if r.peek() != Some(&&i) {
            out.push(i);
        }
    }
    out
}

/// The inliers (ascending) of the largest 8-connected set of occupied cells of side `cell_m` in
/// the plane of `view` (ties: the set holding the smallest index). A non-positive or non-finite
/// cell keeps all inliers.
///
/// The cells are labelled on a dense raster of the inliers' bounding box when it holds at most a
/// few cells per inlier (a table or a floor seen by one sensor: its samples fill their box), else
/// on the sorted list of occupied cells ([`occupied_region_sparse`], the reference the tests
/// compare against); both give the same set.
fn occupied_region(points: &[Point3], view: &TopView, inliers: &[usize], cell_m: f64) -> Vec<usize> {
    if !(cell_m.is_finite() && cell_m > 0.0) || inliers.is_empty() {
        return inliers.to_vec();
    }
    let keys = cell_keys(points, view, inliers, cell_m);
    let (mut x0, mut x1, mut y0, mut y1) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
    for &(x, y) in &keys {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    // In i128: cells of extreme coordinates saturate at i64::MIN / i64::MAX (`cell_keys`), whose
    // span does not fit an i64 (the raster is then far too large and the sparse path labels it).
    let width = (i128::from(x1) - i128::from(x0) + 1) as u128;
    let cells = width.saturating_mul((i128::from(y1) - i128::from(y0) + 1) as u128);
    if cells > (DENSE_CELLS_PER_INLIER * inliers.len()) as u128 + 4096 {
        return occupied_region_sparse(inliers, &keys);
    }
    let (w, n) = (width as usize, cells as usize);
    let at = |&(x, y): &(i64, i64)| (y - y0) as usize * w + (x - x0) as usize;
    // 0: empty; u32::MAX: occupied, not yet labelled; else the set's label (1, 2, ...).
    const OCCUPIED: u32 = u32::MAX;
    let mut label = vec![0u32; n];
    for k in &keys {
        label[at(k)] = OCCUPIED;
    }
    let h = n / w;
    let mut next = 0u32;
    let mut stack = Vec::new();
    for start in 0..n {
        if label[start] != OCCUPIED {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        while let Some(c) = stack.pop() {
            let (cx, cy) = (c % w, c / w);
            for ny in cy.saturating_sub(1)..=(cy + 1).min(h - 1) {
                for nx in cx.saturating_sub(1)..=(cx + 1).min(w - 1) {
                    let m = ny * w + nx;
                    if label[m] == OCCUPIED {
                        label[m] = next;
                        stack.push(m);
                    }
                }
            }
        }
    }
    let cell_set: Vec<u32> = keys.iter().map(|k| label[at(k)]).collect();
    let best = largest_set(&cell_set, next as usize + 1);
    inliers
        .iter()
        .zip(&cell_set)
        .filter(|&(_, &c)| c == best)
        .map(|(&i, _)| i)
        .collect()
}

/// A dense raster of [`occupied_region`] may hold this many cells per inlier (plus a constant);
/// beyond it the sparse labelling is cheaper.
const DENSE_CELLS_PER_INLIER: usize = 8;

/// The cell of each inlier in the plane of `view`. A coordinate beyond ±2⁶³ cells (a finite but
/// extreme cloud, e.g. 1e38 m) saturates to the edge cell `i64::MIN` / `i64::MAX` (Rust's float to
/// integer cast), so every such point shares that cell.
fn cell_keys(points: &[Point3], view: &TopView, inliers: &[usize], cell_m: f64) -> Vec<(i64, i64)> {
    inliers
        .par_iter()
        .with_min_len(8192)
        .map(|&i| {
            let [x, y] = view.xy(&points[i]);
            ((x / cell_m).floor() as i64, (y / cell_m).floor() as i64)
        })
        .collect()
}

/// The set (of `sets` labels, `set_of[k]` for the k-th inlier) holding the most inliers; ties: the
/// set whose first inlier comes first.
fn largest_set(set_of: &[u32], sets: usize) -> u32 {
    let mut count = vec![0usize; sets];
    for &c in set_of {
        count[c as usize] += 1;
    }
    let mut best: Option<u32> = None;
    for &c in set_of {
        if best.is_none_or(|b| count[c as usize] > count[b as usize]) {
            best = Some(c);
        }
    }
    best.unwrap_or(0)
}

/// [`occupied_region`] on the sorted list of occupied cells (`keys`: the cell of each inlier).
fn occupied_region_sparse(inliers: &[usize], keys: &[(i64, i64)]) -> Vec<usize> {
    let mut cells = keys.to_vec();
    cells.sort_unstable();
    cells.dedup();
    let mut groups = components::UnionFind::new(cells.len());
    for (a, &(cx, cy)) in cells.iter().enumerate() {
        // The four neighbours after this cell in sorted order (the others union from their side).
        for (dx, dy) in [(0, 1), (1, -1), (1, 0), (1, 1)] {
            // No neighbour beyond the saturated edge cells.
            let (Some(nx), Some(ny)) = (cx.checked_add(dx), cy.checked_add(dy)) else {
                continue;
            };
            if let Ok(b) = cells.binary_search(&(nx, ny)) {
                groups.union(a as u32, b as u32);
            }
        }
    }
    let root: Vec<u32> = (0..cells.len() as u32).map(|c| groups.find(c)).collect();
    let set_of: Vec<u32> = keys
        .iter()
        .map(|k| root[cells.binary_search(k).unwrap_or(0)])
        .collect();
    let best = largest_set(&set_of, cells.len());
    inliers
        .iter()
        .zip(&set_of)
        .filter(|&(_, &c)| c == best)
        .map(|(&i, _)| i)
        .collect()
}

/// The footprint of a table region in `view`: the convex hull of its points, approximated with
/// rows of 5 mm (at most 5 mm smaller than the exact hull, for a pass over the points instead of
/// a sort).
fn region_hull(points: &[Point3], view: &TopView, region: &[usize]) -> Vec<[f64; 2]> {
    let xy: Vec<[f64; 2]> = region.iter().map(|&i| view.xy(&points[i])).collect();
    convex_hull_of_rows(&xy, 0.005)
}

/// The smallest spread of `points[i]`, `i` in `indices`, within `plane`: `sqrt(12 λ_min)` of their
/// in-plane covariance (the side of the square with that second moment), metres; 0 for fewer than
/// two points.
fn in_plane_extent(points: &[Point3], indices: &[usize], plane: &Plane) -> f64 {
    let view = TopView::new(*plane);
    let Some(&first) = indices.first() else {
        return 0.0;
    };
    let o = view.xy(&points[first]);
    let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &i in indices {
        let [x, y] = view.xy(&points[i]);
        let (x, y) = (x - o[0], y - o[1]);
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    let n = indices.len() as f64;
    let (mx, my) = (sx / n, sy / n);
    let (a, b, c) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
    let lambda_min = (a + c) / 2.0 - (((a - c) / 2.0).powi(2) + b * b).sqrt();
    (12.0 * lambda_min.max(0.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use crate::segment::segment;
    use crate::segment::test_clouds::{box_faces, cylinder_front, flat_grid};

    /// A 60 x 60 cm table of 4 mm samples with stereo-like noise: Gaussian (2 mm) plus 1 % of
    /// mismatches up to 1.2 cm off on either side, tilted by about 0.5 degrees and raised by 5 mm.
    fn noisy_table(seed: u64) -> (Vec<Point3>, Plane) {
        use rand::{Rng, SeedableRng};
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let truth = Plane::new(Vector3::new(0.008, -0.006, 1.0), 0.005).unwrap();
        let pts = (0..150 * 150)
            .map(|k| {
                let (x, y) = (-0.3 + (k / 150) as f64 * 0.004, -0.3 + (k % 150) as f64 * 0.004);
                let e = if rng.random_bool(0.01) {
                    rng.random_range(-0.012..0.012)
                } else {
                    noise.sample(&mut rng)
                };
                let on = Point3::new(x, y, 0.0);
                let z = (truth.offset - truth.normal.x * x - truth.normal.y * y) / truth.normal.z;
                Point3::new(on.x, on.y, z) + truth.normal * e
            })
            .collect();
        (pts, truth)
    }

    #[test]
    fn a_noisy_tilted_stereo_table_is_found_with_and_without_up_hint() {
        // Two small boxes on the table: few object points against the table's noise tails, which
        // made the side test with a 6 mm margin reject the table.
        let (mut pts, truth) = noisy_table(4);
        let n_table = pts.len();
        for (cx, cy) in [(-0.02, -0.06), (0.04, 0.11)] {
            let lift = truth.offset + 0.002;
            pts.extend(
                box_faces(cx, cy, 0.012, 0.03, 0.09, 0.004)
                    .into_iter()
                    .map(|p| p + Vector3::z() * lift),
            );
        }
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(-0.55, 0.02, 0.45)),
            ..PointCloud::from_points(pts)
        };
        for up_hint in [None, Some(Vector3::z())] {
            let s = SegmentSettings {
                up_hint,
                ..Default::default()
            };
            let seg = segment(&cloud, &s).unwrap();
            let table = seg.table.expect("the table is found");
            assert!(
                table.normal.dot(&truth.normal) > (0.2f64).to_radians().cos(),
                "{table:?}"
            );
            assert!((table.offset - truth.offset).abs() < 0.001, "{table:?}");
            assert_eq!(
                seg.objects.len(),
                2,
                "{:?}",
                seg.objects.iter().map(Vec::len).collect::<Vec<_>>()
            );
            // No table point is part of an object.
            assert!(seg.objects.iter().flatten().all(|&i| i >= n_table));
        }
    }

    #[test]
    fn an_object_is_not_taken_for_the_table() {
        // Laser scans that cannot see the table: a box, whose largest plane is its front face, and
        // a glossy bottle that returns only the middle of its front (±35°), whose largest "plane"
        // is a strip across it with nothing off it beyond the side margin.
        let vp = Some(Point3::new(-0.55, 0.02, 0.5));
        let box_cloud = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(box_faces(0.0, 0.0, 0.02, 0.06, 0.12, 0.003))
        };
        let bottle = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(cylinder_front(0.032, 0.15, 35f64.to_radians(), 16, 0.0..0.0))
        };
        for cloud in [&box_cloud, &bottle] {
            let seg = segment(cloud, &SegmentSettings::default()).unwrap();
            assert!(seg.table.is_none(), "{:?}", seg.table);
            assert_eq!(seg.objects.len(), 1);
            // All but a few samples at the silhouette, seen edge-on.
            assert!(
                seg.objects[0].len() * 100 >= cloud.len() * 98,
                "{}",
                seg.objects[0].len()
            );
        }
        // The side test alone does not reject the bottle's strip; its extent does.
        let no_extent = SegmentSettings {
            table_min_extent_m: 0.0,
            ..Default::default()
        };
        assert!(segment(&bottle, &no_extent).unwrap().table.is_some());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        #[test]
        fn the_dense_occupied_region_equals_the_sparse_one(
            pts in proptest::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 1..400),
            cell in proptest::sample::select(vec![0.01, 0.02, 0.05, 0.2]),
        ) {
            let points: Vec<Point3> = pts.iter().map(|&(x, y)| Point3::new(x, y, 0.0)).collect();
            let view = TopView::new(Plane::new(Vector3::z(), 0.0).unwrap());
            let inliers: Vec<usize> = (0..points.len()).collect();
            let keys = cell_keys(&points, &view, &inliers, cell);
            proptest::prop_assert_eq!(
                occupied_region(&points, &view, &inliers, cell),
                occupied_region_sparse(&inliers, &keys)
            );
        }
    }

    #[test]
    fn removing_sorted_indices() {
        assert_eq!(without_sorted(&[1, 3, 4, 7, 9], &[0, 3, 7, 8, 10]), vec![1, 4, 9]);
        assert_eq!(without_sorted(&[], &[1]), Vec::<usize>::new());
        assert_eq!(without_sorted(&[2, 5], &[]), vec![2, 5]);
    }

    #[test]
    fn the_occupied_region_leaves_out_far_coplanar_patches() {
        // A 40 x 40 cm table and a 10 x 10 cm patch on its plane 1 m away: the footprint is the
        // table's alone; a gap of less than a cell does not split it.
        let mut pts = flat_grid(100, 100, 0.004, 0.0);
        let n_table = pts.len();
        pts.extend(
            flat_grid(25, 25, 0.004, 0.0)
                .into_iter()
                .map(|p| p + Vector3::new(1.4, 0.0, 0.0)),
        );
        let view = TopView::new(Plane {
            normal: Vector3::z(),
            offset: 0.0,
        });
        let all: Vec<usize> = (0..pts.len()).collect();
        assert_eq!(
            occupied_region(&pts, &view, &all, 0.02),
            (0..n_table).collect::<Vec<_>>()
        );
        let with_gap: Vec<usize> = (0..n_table).filter(|&i| (pts[i].x - 0.2).abs() > 0.006).collect();
        assert_eq!(occupied_region(&pts, &view, &with_gap, 0.02), with_gap);
        assert_eq!(occupied_region(&pts, &view, &all, 0.0), all);
    }

    #[test]
    fn extreme_but_finite_coordinates_keep_the_table_and_share_the_edge_cells() {
        // Issue 28: points at ±1e38 m (and 1e-40) beside a table gave cells saturated at
        // i64::MIN / i64::MAX whose span overflowed into a zero-sized raster (index out of
        // bounds). Now the span is taken in i128 and the sparse labelling keeps the table.
        let mut pts = flat_grid(50, 50, 0.004, 0.0);
        let n_table = pts.len();
        for (x, y) in [
            (1e38, 1e38),
            (-1e38, -1e38),
            (1e38, -1e38),
            (1e-40, 1e38),
            (-1e38, 1e-40),
        ] {
            pts.push(Point3::new(x, y, 0.0));
        }
        let view = TopView::new(Plane {
            normal: Vector3::z(),
            offset: 0.0,
        });
        let all: Vec<usize> = (0..pts.len()).collect();
        assert_eq!(
            occupied_region(&pts, &view, &all, 0.02),
            (0..n_table).collect::<Vec<_>>()
        );
        let far: Vec<usize> = (n_table..pts.len()).collect();
        let region = occupied_region(&pts, &view, &far, 0.02);
        assert!(!region.is_empty() && region.iter().all(|i| far.contains(i)));
    }

    #[test]
    fn a_box_top_with_its_front_below_it_is_no_table_but_a_bare_table_is() {
        // A 20 x 20 cm box top (wide enough for the extent test) 10 cm high, with its front face
        // below it, seen from above: rejected. The same top alone (a bare table) is accepted.
        let top = flat_grid(51, 51, 0.004, 0.1);
        let mut pts = top.clone();
        for j in 0..51 {
            for k in 0..20 {
                pts.push(Point3::new(-0.001, j as f64 * 0.004, 0.02 + k as f64 * 0.004));
            }
        }
        let vp = Some(Point3::new(-0.5, 0.1, 0.8));
        let s = SegmentSettings::default();
        let boxed = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(pts)
        };
        let seg = segment(&boxed, &s).unwrap();
        assert!(seg.table.is_none(), "{:?}", seg.table);
        assert!(seg.warnings.iter().any(|w| w.starts_with("no_support_plane:")));
        let bare = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(top)
        };
        let seg = segment(&bare, &s).unwrap();
        assert!(seg.table.is_some());
        assert!(seg.warnings.iter().any(|w| w.starts_with("nothing_on_table:")));
    }

    #[test]
    fn extent_of_a_square_and_a_strip() {
        let plane = Plane {
            normal: Vector3::z(),
            offset: 0.0,
        };
        let square = flat_grid(51, 51, 0.004, 0.0);
        let all: Vec<usize> = (0..square.len()).collect();
        let e = in_plane_extent(&square, &all, &plane);
        assert!((e - 0.204).abs() < 0.005, "{e}");
        let strip = flat_grid(51, 5, 0.004, 0.0);
        let all: Vec<usize> = (0..strip.len()).collect();
        assert!(in_plane_extent(&strip, &all, &plane) < 0.02);
        assert_eq!(in_plane_extent(&strip, &[], &plane), 0.0);
    }
}
