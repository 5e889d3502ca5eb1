//! The smoothing filter of the planner's pre-processing: moving least squares (MLS) projection.
//!
//! Around each point a plane is fitted to its neighbours within `radius_m` by weighted least
//! squares, optionally followed by a quadratic height field over that plane, and the point is
//! projected onto the fitted surface. The weights are the compact kernel `(1 - d²/r²)³`, which
//! follows the Gaussian `exp(-4 d²/r²)` (h = r/2) to within 0.07 and is exactly zero at the
//! radius, so no neighbour beyond it matters and no exponential is evaluated per neighbour.
//!
//! Edges stay sharp to about a third of the Gaussian scale: on a 90° box edge sampled every
//! 2–4 mm the default radius moves no point more than 1.5 mm off the true surface (the corner
//! line itself moves by about 1.4 mm, the faces a few millimetres away not measurably). There is
//! no robust re-fit (down-weighting neighbours far from a first plane): it cannot break the
//! symmetry at the corner line, where the rounding is largest, and gains too little accuracy
//! for its time (docs/performance.md, appendix, 2026-12-13).
//!
//! Points are unchanged where fewer than `min_neighbours` points (the point included) lie within
//! the radius. Output has one entry per input point, in input order; non-finite points are passed
//! through unchanged. Neighbours come from a `PointGrid` with cells of `radius_m`, processed cell
//! by cell (the cell's 3×3×3 block gathered once into a `GatheredBlock`, scanned per point); the
//! moment sums run in eight `f32` lanes (AVX2 when the CPU has it), and the planes' normals
//! (smallest eigenvectors) are solved sixteen at a time with their Newton iterations side by side;
//! no allocation happens per point. Chunks of cells run in parallel on
//! rayon's current pool; the output does not depend on the thread count.

use crate::cloud::grid::{
    BLOCK_LANES, GatheredBlock, Lanes, OffsetsWithin, POINTS_PER_TASK, PointGrid, is_finite_point,
    with_wide_vectors,
};
use crate::math::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of [`mls_smooth`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SmoothSettings {
    /// Support radius r of the weights, metres; 0 (or any non-positive value) turns smoothing off.
    /// Default 0.008 (weights like a Gaussian of h = 4 mm).
    pub radius_m: f64,
    /// 1: project onto the weighted plane; 2: onto a weighted quadratic height field over that
    /// plane (better on strongly curved surfaces, slower; with six unknowns per fit it needs about
    /// 1.5 times the radius to smooth noise as much). Other values mean 1. Default 1.
    pub polynomial_order: u8,
    /// Fewest points within the radius (the point itself included) for a fit; fewer leaves the
    /// point unchanged. Values below 3 mean 3. Default 6.
    pub min_neighbours: usize,
}

impl Default for SmoothSettings {
    fn default() -> Self {
        SmoothSettings {
            radius_m: 0.008,
            polynomial_order: 1,
            min_neighbours: 6,
        }
    }
}

impl SmoothSettings {
    /// True when the settings smooth at all.
    pub fn enabled(&self) -> bool {
        self.radius_m.is_finite() && self.radius_m > 0.0
    }
}

/// The weight kernel `(1 - t)³` for `t = d² / r²` in [0, 1), zero beyond.
#[inline]
fn kernel(t: f32) -> f32 {
    let u = (1.0 - t).max(0.0);
    u * u * u
}

/// MLS-smoothed positions, one per input point (see the module docs).
pub fn mls_smooth(points: &[Point3], settings: &SmoothSettings) -> Vec<Point3> {
    mls_smooth_with_normals(points, settings, None).0
}

/// MLS-smoothed positions and the unit normal of the surface fitted at each point.
///
/// Normals are oriented toward `viewpoint` when given (cloud frame, metres); without one their sign
/// is arbitrary. A point without a fit (too few neighbours, degenerate neighbourhood, non-finite)
/// gets the unit direction toward the viewpoint as its normal, or +z of the cloud frame without one.
/// With smoothing off ([`SmoothSettings::enabled`] false) positions are copied and normals are
/// fitted with the default radius.
pub(crate) fn mls_smooth_with_normals(
    points: &[Point3],
    settings: &SmoothSettings,
    viewpoint: Option<Point3>,
) -> (Vec<Point3>, Vec<Vector3>) {
    let mut s = *settings;
    let project = s.enabled();
    if !project {
        s.radius_m = SmoothSettings::default().radius_m;
    }
    let radius = s.radius_m;
    let inv_r2 = (1.0 / (radius * radius)) as f32;
    let min_nb = s.min_neighbours.max(3);
    let quadratic = s.polynomial_order == 2;

    let fallback = |p: &Point3| -> Vector3 {
        viewpoint
            .filter(|v| is_finite_point(v) && is_finite_point(p))
            .and_then(|v| (v - p).try_normalize(1e-12))
            .unwrap_or_else(Vector3::z)
    };
    let Some(grid) = PointGrid::new(points, radius) else {
        return (points.to_vec(), points.iter().map(fallback).collect());
    };
    let pos = grid.slot_positions();
    // Chunks of cells in parallel, each fitting its own slots (a contiguous run, in slot order)
    // into its own part of `fits`: the result does not depend on the thread count.
    let mut fits: Vec<Option<LocalFit>> = vec![None; grid.len()];
    let parts = grid.chunk_parts(&mut fits, POINTS_PER_TASK);
    parts.into_par_iter().for_each(|(cells, first, part)| {
        let mut block = GatheredBlock::default();
        let mut nb = Neighbourhood::default();
        let mut planes = PlaneBatch::default();
        grid.for_each_block(cells, |c, ranges| {
            grid.gather(ranges, &mut block);
            for s_q in grid.cell_slots(c) {
                let q = grid.offset_of(&pos[s_q]);
                if quadratic {
                    nb.collect(&block, q, inv_r2);
                    part[s_q - first] = (nb.n >= min_nb).then(|| fit_local(&nb, true)).flatten();
                } else {
                    // Order 1: the moments straight from the block, one pass; the plane fits
                    // batched.
                    if let (n, Some(moments)) = block_moments(&block, q, inv_r2)
                        && n >= min_nb
                    {
                        planes.push(s_q - first, moments, part);
                    }
                }
            }
        });
        planes.flush(part);
    });
    // Each input point's slot (u32::MAX: none, a non-finite point), then the outputs in parallel.
    let mut slot_of = vec![u32::MAX; points.len()];
    grid.scatter_to_input(&mut slot_of, |s_q| s_q as u32);
    let (out_pts, out_nrm): (Vec<Point3>, Vec<Vector3>) = points
        .par_iter()
        .zip(&slot_of)
        .with_min_len(4096)
        .map(|(p, &s_q)| match fits.get(s_q as usize).copied().flatten() {
            Some(fit) => {
                let mut n = fit.normal;
                if let Some(v) = viewpoint
                    && (v - p).dot(&n) < 0.0
                {
                    n = -n;
                }
                (if project { p + fit.shift } else { *p }, n)
            }
            None => (*p, fallback(p)),
        })
        .unzip();
    (out_pts, out_nrm)
}

/// The neighbours of one query point: offsets from it (metres) and kernel weights, in `f32`
/// structure-of-arrays form. The first `n` entries are the neighbours, followed by zero padding
/// up to the next multiple of [`LANES`] so the moment sums run in whole SIMD-sized chunks.
#[derive(Default)]
struct Neighbourhood {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    w: Vec<f32>,
    /// Scratch buffers handed to the grid (swapped with x, y, z, w after each query).
    within: OffsetsWithin,
    n: usize,
}

/// Width of the chunks of the moment sums (as the block scans).
const LANES: usize = BLOCK_LANES;

impl Neighbourhood {
    /// Number of entries including the zero padding.
    #[inline]
    fn padded(&self) -> usize {
        self.n.div_ceil(LANES) * LANES
    }

    /// Collects the points of `block` within the radius of `q` (an offset as from
    /// [`PointGrid::offset_of`]; `inv_r2 = 1 / r²`) with their kernel weights.
    #[inline]
    fn collect(&mut self, block: &GatheredBlock, q: [f32; 3], inv_r2: f32) {
        let mut within = std::mem::take(&mut self.within);
        let n = block.offsets_within(q, 1.0 / inv_r2, &mut within);
        let len = n.div_ceil(LANES) * LANES;
        std::mem::swap(&mut self.x, &mut within.x);
        std::mem::swap(&mut self.y, &mut within.y);
        std::mem::swap(&mut self.z, &mut within.z);
        std::mem::swap(&mut self.w, &mut within.d2);
        self.within = within;
        for w in &mut self.w[..n] {
            *w = kernel(*w * inv_r2);
        }
        self.n = n;
        for v in [&mut self.x, &mut self.y, &mut self.z, &mut self.w] {
            v[n..len].fill(0.0);
        }
    }
}

/// Weighted mean and covariance (packed `[xx, xy, xz, yy, yz, zz]`) of the neighbour offsets;
/// `None` when the weights vanish. The ten sums run in
/// `f32` lanes (offsets of millimetres: the covariance keeps about 1e-12 m² of precision, far
/// below the noise) and are combined in `f64`.
#[inline]
fn weighted_moments(nb: &Neighbourhood) -> Option<MeanCov> {
    let len = nb.padded();
    let mut acc = Moments::default();
    fn lanes(v: &[f32], len: usize) -> &[Lanes] {
        v[..len].as_chunks::<LANES>().0
    }
    for (((x, y), z), w) in lanes(&nb.x, len)
        .iter()
        .zip(lanes(&nb.y, len))
        .zip(lanes(&nb.z, len))
        .zip(lanes(&nb.w, len))
    {
        acc.add(x, y, z, w);
    }
    acc.mean_and_covariance()
}

with_wide_vectors!(
    /// [`weighted_moments`] of the points of `block` around `q` (an offset as from
    /// [`PointGrid::offset_of`]) in one pass, without collecting the neighbours first: points beyond
    /// the radius get weight 0 from the kernel, so they add nothing. Also returns the number of points
    /// within the radius (`inv_r2 = 1 / r²`), as [`Neighbourhood::collect`] counts them. The plane fit
    /// of order 1 needs nothing else; the sums add the same terms in another order, so results agree
    /// with the two-pass form to single-precision rounding. AVX2 when the CPU has it
    /// ([`block_moments_kernel`] is the arithmetic).
    fn block_moments(block: &GatheredBlock, q: [f32; 3], inv_r2: f32) -> (usize, Option<MeanCov>)
        => block_moments_kernel
);

#[inline(always)]
fn block_moments_kernel(block: &GatheredBlock, q: [f32; 3], inv_r2: f32) -> (usize, Option<MeanCov>) {
    let bound = 1.0 / inv_r2;
    let mut acc = Moments::default();
    let mut n = 0;
    for [dx, dy, dz, d2] in block.lane_chunks(q) {
        let mut inside = 0;
        for d in d2 {
            inside += (d <= bound) as usize;
        }
        if inside == 0 {
            continue;
        }
        n += inside;
        let mut w = [0.0f32; LANES];
        for l in 0..LANES {
            // The kernel (1 - t)³, zero beyond the radius (a plain comparison: no NaN here).
            let u = 1.0 - d2[l] * inv_r2;
            let u = if u > 0.0 { u } else { 0.0 };
            w[l] = u * u * u;
        }
        acc.add(&dx, &dy, &dz, &w);
    }
    (n, acc.mean_and_covariance())
}

/// A weighted mean (metres, relative to the query) and covariance (m², packed
/// `[xx, xy, xz, yy, yz, zz]`).
type MeanCov = ([f64; 3], [f64; 6]);

/// The ten weighted moment sums of a neighbourhood in [`LANES`]-wide `f32` lanes.
#[derive(Default)]
struct Moments {
    s: [Lanes; 10],
}

impl Moments {
    #[inline(always)]
    fn add(&mut self, x: &Lanes, y: &Lanes, z: &Lanes, w: &Lanes) {
        let s = &mut self.s;
        for l in 0..LANES {
            let (wx, wy, wz) = (w[l] * x[l], w[l] * y[l], w[l] * z[l]);
            s[0][l] += w[l];
            s[1][l] += wx;
            s[2][l] += wy;
            s[3][l] += wz;
            s[4][l] += wx * x[l];
            s[5][l] += wx * y[l];
            s[6][l] += wx * z[l];
            s[7][l] += wy * y[l];
            s[8][l] += wy * z[l];
            s[9][l] += wz * z[l];
        }
    }

    /// Weighted mean and covariance (packed `[xx, xy, xz, yy, yz, zz]`), combined in `f64`;
    /// `None` when the weights vanish.
    fn mean_and_covariance(&self) -> Option<MeanCov> {
        let sum = |i: usize| self.s[i].iter().map(|&v| v as f64).sum::<f64>();
        let w_sum = sum(0);
        if w_sum.is_nan() || w_sum <= 1e-30 {
            return None;
        }
        let inv = 1.0 / w_sum;
        let m = [sum(1) * inv, sum(2) * inv, sum(3) * inv];
        let cov = [
            sum(4) * inv - m[0] * m[0],
            sum(5) * inv - m[0] * m[1],
            sum(6) * inv - m[0] * m[2],
            sum(7) * inv - m[1] * m[1],
            sum(8) * inv - m[1] * m[2],
            sum(9) * inv - m[2] * m[2],
        ];
        Some((m, cov))
    }
}

/// The local surface fitted around a query point.
#[derive(Clone, Copy)]
struct LocalFit {
    /// Unit normal (sign arbitrary).
    normal: Vector3,
    /// Displacement that projects the query point onto the surface, metres.
    shift: Vector3,
}

/// Plane (and optional quadratic) fit of one neighbourhood; offsets are relative to the query.
fn fit_local(nb: &Neighbourhood, quadratic: bool) -> Option<LocalFit> {
    let plane = plane_fit(weighted_moments(nb)?)?;
    if !quadratic {
        return Some(plane);
    }
    quadratic_fit(nb, &plane.normal, &plane.shift).or(Some(plane))
}

/// The weighted plane through the mean with the covariance's smallest eigenvector as normal, and
/// the projection of the query (the origin of the offsets) onto it.
#[inline]
fn plane_fit((m, cov): MeanCov) -> Option<LocalFit> {
    Some(plane_through(&m, smallest_eigenvector(&cov)?))
}

/// The plane through the weighted mean `m` (relative to the query) with unit normal `n`, and the
/// projection of the query (the origin of the offsets) onto it.
#[inline]
fn plane_through(m: &[f64; 3], n: Vector3) -> LocalFit {
    // The query (origin) projects to o = (m·n) n.
    let offset = m[0] * n.x + m[1] * n.y + m[2] * n.z;
    LocalFit {
        normal: n,
        shift: n * offset,
    }
}

/// Plane fits of order 1 waiting for their eigenvectors, solved [`EIGEN_LANES`] at a time by
/// [`smallest_eigenvectors`] (the same fits as [`plane_fit`] one by one, bit for bit).
#[derive(Default)]
struct PlaneBatch {
    /// `(slot in the output part, moments)` of each waiting fit.
    waiting: Vec<(usize, MeanCov)>,
}

impl PlaneBatch {
    /// Queues the fit of `moments` for `part[at]`, solving a full batch into `part`.
    #[inline]
    fn push(&mut self, at: usize, moments: MeanCov, part: &mut [Option<LocalFit>]) {
        self.waiting.push((at, moments));
        if self.waiting.len() == EIGEN_LANES {
            self.flush(part);
        }
    }

    /// Solves the waiting fits into `part`.
    fn flush(&mut self, part: &mut [Option<LocalFit>]) {
        if self.waiting.is_empty() {
            return;
        }
        // Missing lanes repeat the first fit (solved and dropped).
        let first = self.waiting[0].1.1;
        let covs = std::array::from_fn(|l| self.waiting.get(l).map_or(first, |w| w.1.1));
        let normals = smallest_eigenvectors(&covs);
        for (&(at, (m, _)), n) in self.waiting.iter().zip(normals) {
            part[at] = n.map(|n| plane_through(&m, n));
        }
        self.waiting.clear();
    }
}

/// Weighted least-squares height field h(a, b) = c0 + c1 a + c2 b + c3 a² + c4 ab + c5 b² over the
/// plane through `origin` (relative to the query) with normal `n`; returns the projection onto it.
fn quadratic_fit(nb: &Neighbourhood, n: &Vector3, origin: &Vector3) -> Option<LocalFit> {
    if nb.n < 6 {
        return None;
    }
    let u = crate::math::any_orthogonal(n);
    let v = n.cross(&u);
    // Scale plane coordinates to about unit size for conditioning.
    let mut scale2: f64 = 0.0;
    for j in 0..nb.n {
        let (x, y, z) = (nb.x[j] as f64, nb.y[j] as f64, nb.z[j] as f64);
        scale2 = scale2.max(x * x + y * y + z * z);
    }
    let s = if scale2 > 0.0 {
        1.0 / scale2.sqrt()
    } else {
        return None;
    };
    let mut ata = nalgebra::Matrix6::<f64>::zeros();
    let mut atb = nalgebra::Vector6::<f64>::zeros();
    for j in 0..nb.n {
        let p = Vector3::new(nb.x[j] as f64, nb.y[j] as f64, nb.z[j] as f64) - origin;
        let (a, b, hgt) = (p.dot(&u) * s, p.dot(&v) * s, p.dot(n) * s);
        let w = nb.w[j] as f64;
        let row = nalgebra::Vector6::new(1.0, a, b, a * a, a * b, b * b);
        ata += row * row.transpose() * w;
        atb += row * (w * hgt);
    }
    let coef = ata.cholesky()?.solve(&atb);
    if !coef.iter().all(|c| c.is_finite()) {
        return None;
    }
    let normal = (n - u * coef[1] - v * coef[2]).try_normalize(1e-12)?;
    Some(LocalFit {
        normal,
        shift: origin + n * (coef[0] / s),
    })
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite 3×3 matrix
/// given as `[a00, a01, a02, a11, a12, a22]`; `None` when it is not unique (the two smallest
/// eigenvalues coincide, e.g. collinear or isotropic neighbourhoods) or the input is not finite
/// or not positive semi-definite.
///
/// Written out because it runs once or twice per point in the smoothing loop, where a general
/// solver (or the trigonometric closed form) dominated the cost: the matrix is scaled to unit
/// trace, the smallest root of the characteristic polynomial is found by Newton's method from 0
/// (monotone for a cubic with real non-negative roots, quadratic once close), the two larger
/// roots follow from the quadratic that remains, and the eigenvector is the largest cross
/// product of two rows of A − λI.
pub(crate) fn smallest_eigenvector(a: &[f64; 6]) -> Option<Vector3> {
    let (b, c0, c1) = unit_trace_characteristic(a)?;
    eigenvector_of_root(&b, c1, smallest_root(c0, c1))
}

/// [`smallest_eigenvector`] of [`EIGEN_LANES`] matrices at once, each result bit-identical to the
/// one-matrix call. The Newton iterations, whose divisions form one long dependency chain per
/// matrix with an unpredictable number of steps, run side by side in lanes (each lane stops
/// updating where its own iteration stops), so the matrices' chains overlap; the cheap,
/// straight-line parts before and after run matrix by matrix.
fn smallest_eigenvectors(a: &[[f64; 6]; EIGEN_LANES]) -> [Option<Vector3>; EIGEN_LANES] {
    let chars = a.each_ref().map(unit_trace_characteristic);
    let mut c0 = [0.0; EIGEN_LANES];
    let mut c1 = [0.0; EIGEN_LANES];
    let mut valid = [false; EIGEN_LANES];
    for l in 0..EIGEN_LANES {
        if let Some((_, c0l, c1l)) = chars[l] {
            (c0[l], c1[l], valid[l]) = (c0l, c1l, true);
        }
    }
    let lambda = smallest_roots(&c0, &c1, valid);
    std::array::from_fn(|l| chars[l].and_then(|(b, _, c1l)| eigenvector_of_root(&b, c1l, lambda[l])))
}

/// Matrices per call of [`smallest_eigenvectors`]: four AVX registers of `f64` per value, enough
/// independent chains to hide the divisions' latency; fewer lanes leave the smoothing measurably
/// slower (its times with 1, 4, 8 and 16: docs/performance.md, appendix, 2026-12-13).
const EIGEN_LANES: usize = 16;

/// The matrix `a` (packed as in [`smallest_eigenvector`]) scaled to unit trace, `b`, with the
/// coefficients of `det(b - λI) = -λ³ + λ² - c1 λ + c0`: `(b, c0, c1)`. `None` when `a` is not
/// finite, its trace not positive, or it is not positive semi-definite (beyond rounding).
#[inline(always)]
fn unit_trace_characteristic(a: &[f64; 6]) -> Option<([f64; 6], f64, f64)> {
    let tr = a[0] + a[3] + a[5];
    if !(tr.is_finite() && tr > 0.0 && a.iter().all(|x| x.is_finite())) {
        return None;
    }
    let s = 1.0 / tr;
    let b = [a[0] * s, a[1] * s, a[2] * s, a[3] * s, a[4] * s, a[5] * s];
    let c1 = b[0] * b[3] - b[1] * b[1] + b[0] * b[5] - b[2] * b[2] + b[3] * b[5] - b[4] * b[4];
    let c0 = b[0] * (b[3] * b[5] - b[4] * b[4]) - b[1] * (b[1] * b[5] - b[4] * b[2])
        + b[2] * (b[1] * b[4] - b[3] * b[2]);
    if c0 < -1e-12 || c1 < -1e-12 {
        return None;
    }
    Some((b, c0, c1))
}

/// One step of the smallest-root iteration from `lambda`: `(next, go on)`, or `None` when the
/// iteration stops before stepping (the slope no longer negative). Halley's step (cubic
/// convergence) where the curvature term is small, Newton's otherwise; it goes on while the step
/// exceeds 1e-6 (Halley) or 1e-9 (Newton).
#[inline(always)]
fn root_step(lambda: f64, c0: f64, c1: f64) -> Option<(f64, bool)> {
    let p = ((-lambda + 1.0) * lambda - c1) * lambda + c0;
    let dp = (-3.0 * lambda + 2.0) * lambda - c1;
    if dp.is_nan() || dp >= 0.0 {
        return None;
    }
    let ddp = 2.0 - 6.0 * lambda;
    let l = p * ddp / (dp * dp);
    let halley = l.abs() <= 1.0;
    let step = if halley {
        p / (dp * (1.0 - 0.5 * l))
    } else {
        p / dp
    };
    let tol = if halley { 1e-6 } else { 1e-9 };
    // A NaN step goes on, as it always has (the next slope is NaN and stops it).
    Some((lambda - step, step.abs() > tol || step.is_nan()))
}

/// Most steps of the smallest-root iteration.
const ROOT_STEPS: usize = 50;

/// The smallest root of `-λ³ + λ² - c1 λ + c0` by [`root_step`] from 0 (monotone for a cubic with
/// real non-negative roots, fast once close).
#[inline(always)]
fn smallest_root(c0: f64, c1: f64) -> f64 {
    let mut lambda = 0.0f64;
    for _ in 0..ROOT_STEPS {
        match root_step(lambda, c0, c1) {
            Some((next, more)) => {
                lambda = next;
                if !more {
                    break;
                }
            }
            None => break,
        }
    }
    lambda
}

with_wide_vectors!(
    /// [`smallest_root`] of each lane where `active` (0 elsewhere), the lanes side by side: every
    /// round steps all lanes still going and keeps each lane's value once its own iteration has
    /// stopped, so each lane takes exactly the steps of the one-lane call.
    fn smallest_roots(
        c0: &[f64; EIGEN_LANES],
        c1: &[f64; EIGEN_LANES],
        active: [bool; EIGEN_LANES],
    ) -> [f64; EIGEN_LANES] => smallest_roots_kernel
);

#[inline(always)]
fn smallest_roots_kernel(
    c0: &[f64; EIGEN_LANES],
    c1: &[f64; EIGEN_LANES],
    mut active: [bool; EIGEN_LANES],
) -> [f64; EIGEN_LANES] {
    let mut lambda = [0.0f64; EIGEN_LANES];
    for _ in 0..ROOT_STEPS {
        if !active.iter().any(|&a| a) {
            break;
        }
        for l in 0..EIGEN_LANES {
            // root_step written without branches, so that the lanes vectorise.
            let x = lambda[l];
            let p = ((-x + 1.0) * x - c1[l]) * x + c0[l];
            let dp = (-3.0 * x + 2.0) * x - c1[l];
            let steps = active[l] & (dp < 0.0);
            let ddp = 2.0 - 6.0 * x;
            let ll = p * ddp / (dp * dp);
            let halley = ll.abs() <= 1.0;
            let denom = if halley { dp * (1.0 - 0.5 * ll) } else { dp };
            let step = p / denom;
            let tol = if halley { 1e-6 } else { 1e-9 };
            lambda[l] = if steps { x - step } else { x };
            active[l] = steps & (step.abs() > tol || step.is_nan());
        }
    }
    lambda
}

/// The unit eigenvector of the unit-trace matrix `b` for its smallest eigenvalue `lambda`
/// (`c1` as from [`unit_trace_characteristic`]); `None` when the two smallest eigenvalues are
/// not clearly apart.
#[inline(always)]
fn eigenvector_of_root(b: &[f64; 6], c1: f64, lambda: f64) -> Option<Vector3> {
    // The other two roots solve λ² - (1 - λ0) λ + (c0 / λ0 or c1 - λ0(1 - λ0)) = 0.
    let rest = 1.0 - lambda;
    let prod = c1 - lambda * rest;
    let disc = (rest * rest - 4.0 * prod).max(0.0);
    let middle = (rest - disc.sqrt()) / 2.0;
    let gap = middle - lambda;
    if gap.is_nan() || gap <= 1e-9 {
        return None;
    }
    let r0 = Vector3::new(b[0] - lambda, b[1], b[2]);
    let r1 = Vector3::new(b[1], b[3] - lambda, b[4]);
    let r2 = Vector3::new(b[2], b[4], b[5] - lambda);
    let c01 = r0.cross(&r1);
    let c02 = r0.cross(&r2);
    let c12 = r1.cross(&r2);
    let (n01, n02, n12) = (c01.norm_squared(), c02.norm_squared(), c12.norm_squared());
    let best = if n01 >= n02 && n01 >= n12 {
        c01 / n01.sqrt()
    } else if n02 >= n12 {
        c02 / n02.sqrt()
    } else {
        c12 / n12.sqrt()
    };
    best.iter().all(|x| x.is_finite()).then_some(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn noisy_plane(n_side: usize, spacing: f64, sigma: f64, seed: u64) -> Vec<Point3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma).unwrap();
        (0..n_side * n_side)
            .map(|k| {
                let (i, j) = (k / n_side, k % n_side);
                Point3::new(i as f64 * spacing, j as f64 * spacing, noise.sample(&mut rng))
            })
            .collect()
    }

    fn rms_z(points: &[Point3], keep: impl Fn(&Point3) -> bool) -> f64 {
        let sel: Vec<f64> = points.iter().filter(|p| keep(p)).map(|p| p.z * p.z).collect();
        (sel.iter().sum::<f64>() / sel.len() as f64).sqrt()
    }

    #[test]
    fn noise_on_a_plane_drops_more_than_twofold() {
        let pts = noisy_plane(100, 0.003, 0.001, 11);
        // The quadratic fit has six unknowns, so it needs a wider neighbourhood to smooth as much.
        for (order, radius_m) in [(1u8, 0.008), (2, 0.012)] {
            let s = SmoothSettings {
                polynomial_order: order,
                radius_m,
                ..Default::default()
            };
            let out = mls_smooth(&pts, &s);
            let interior = |p: &Point3| (0.02..0.28).contains(&p.x) && (0.02..0.28).contains(&p.y);
            let (before, after) = (rms_z(&pts, interior), rms_z(&out, interior));
            assert!(after < before / 2.0, "order {order}: rms {before} -> {after}");
            // Points move along the normal only (to first order): x, y barely change.
            let max_xy = pts
                .iter()
                .zip(&out)
                .map(|(a, b)| (a.xy() - b.xy()).norm())
                .fold(0.0, f64::max);
            assert!(max_xy < 1e-3, "order {order}: lateral shift {max_xy}");
        }
    }

    #[test]
    fn box_edge_stays_sharp() {
        // A 90° edge along y: top face z = 0 for x < 0, front face x = 0 for z < 0, 2 mm spacing.
        let mut pts = Vec::new();
        for j in 0..40 {
            let y = j as f64 * 0.002;
            for i in 1..30 {
                pts.push(Point3::new(-(i as f64) * 0.002, y, 0.0));
                pts.push(Point3::new(0.0, y, -(i as f64) * 0.002));
            }
            pts.push(Point3::new(0.0, y, 0.0));
        }
        let out = mls_smooth(&pts, &SmoothSettings::default());
        // Distance of each smoothed point to the true surface (union of the two half-planes).
        let surface_dist = |p: &Point3| {
            let top = if p.x <= 0.0 {
                p.z.abs()
            } else {
                (p.x * p.x + p.z * p.z).sqrt()
            };
            let front = if p.z <= 0.0 {
                p.x.abs()
            } else {
                (p.x * p.x + p.z * p.z).sqrt()
            };
            top.min(front)
        };
        let worst = out
            .iter()
            .filter(|p| (0.02..0.06).contains(&p.y))
            .map(surface_dist)
            .fold(0.0, f64::max);
        assert!(worst < 0.0015, "edge rounded by {worst} m");
        // The corner points stay within 2 mm of the edge line.
        for (a, b) in pts.iter().zip(&out) {
            if a.x == 0.0 && a.z == 0.0 && (0.02..0.06).contains(&a.y) {
                assert!((b.x * b.x + b.z * b.z).sqrt() < 0.002, "corner moved to {b:?}");
            }
        }
    }

    #[test]
    fn kernel_follows_the_gaussian() {
        let worst = (0..=1000)
            .map(|i| i as f32 / 1000.0)
            .map(|t| (kernel(t) - (-4.0 * t).exp()).abs())
            .fold(0.0, f32::max);
        assert!(worst < 0.07, "{worst}");
        assert_eq!(kernel(1.0), 0.0);
        assert_eq!(kernel(3.0), 0.0);
    }

    #[test]
    fn normals_face_the_viewpoint() {
        let pts = noisy_plane(30, 0.003, 0.0005, 2);
        let (_, normals) =
            mls_smooth_with_normals(&pts, &SmoothSettings::default(), Some(Point3::new(0.0, 0.0, 1.0)));
        assert!(
            normals
                .iter()
                .all(|n| n.z > 0.95 && (n.norm() - 1.0).abs() < 1e-9)
        );
    }

    #[test]
    fn degenerate_inputs_pass_through() {
        let s = SmoothSettings::default();
        assert!(mls_smooth(&[], &s).is_empty());
        let pts = vec![
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::origin(),
            Point3::new(0.001, 0.0, 0.0),
        ];
        let out = mls_smooth(&pts, &s);
        assert!(out[0].x.is_nan());
        assert_eq!(&out[1..], &pts[1..]);
        // A line of points: no unique plane, unchanged.
        let line: Vec<Point3> = (0..50).map(|i| Point3::new(i as f64 * 0.001, 0.0, 0.0)).collect();
        assert_eq!(mls_smooth(&line, &s), line);
        let off = SmoothSettings { radius_m: 0.0, ..s };
        let plane = noisy_plane(10, 0.003, 0.001, 3);
        assert_eq!(mls_smooth(&plane, &off), plane);
    }

    #[test]
    fn wide_vector_moments_equal_the_baseline_ones() {
        let pts = noisy_plane(60, 0.003, 0.001, 12);
        let grid = PointGrid::new(&pts, 0.008).unwrap();
        let (mut ranges, mut block) = (Vec::new(), GatheredBlock::default());
        let inv_r2 = 1.0 / (0.008f32 * 0.008);
        for c in (0..grid.num_cells()).step_by(3) {
            grid.cell_block(c, 1, &mut ranges);
            grid.gather(&ranges, &mut block);
            for s in grid.cell_slots(c) {
                let q = grid.offset_of(&grid.slot_positions()[s]);
                assert_eq!(
                    block_moments(&block, q, inv_r2),
                    block_moments_kernel(&block, q, inv_r2)
                );
            }
        }
    }

    #[test]
    fn batched_eigenvectors_equal_single_ones_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut mats: Vec<[f64; 6]> = Vec::new();
        for i in 0..40 * EIGEN_LANES {
            // Sums of weighted outer products: planes (one small weight), lines, blobs.
            let mut m = [0.0; 6];
            for _ in 0..rng.random_range(1..5) {
                let v: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                let w = 10f64.powf(rng.random_range(-6.0..0.0));
                let outer = [
                    v[0] * v[0],
                    v[0] * v[1],
                    v[0] * v[2],
                    v[1] * v[1],
                    v[1] * v[2],
                    v[2] * v[2],
                ];
                for (e, o) in m.iter_mut().zip(outer) {
                    *e += w * o;
                }
            }
            mats.push(match i % 23 {
                // Degenerate and invalid inputs among the ordinary ones.
                0 => [0.0; 6],
                1 => [1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
                2 => [f64::NAN, 0.0, 0.0, 1.0, 0.0, 1.0],
                3 => [-1.0, 0.0, 0.0, -1.0, 0.0, -1.0],
                4 => [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
                5 => [f64::INFINITY, 0.0, 0.0, 1.0, 0.0, 1.0],
                _ => m,
            });
        }
        let bits = |v: Option<Vector3>| v.map(|v| v.map(f64::to_bits));
        for batch in mats.as_chunks::<EIGEN_LANES>().0 {
            let together = smallest_eigenvectors(batch);
            for (a, got) in batch.iter().zip(together) {
                assert_eq!(bits(got), bits(smallest_eigenvector(a)), "{a:?}");
            }
        }
        assert!(mats.iter().filter(|m| smallest_eigenvector(m).is_some()).count() > mats.len() / 2);
    }

    proptest! {
        #[test]
        fn eigenvector_matches_nalgebra(vals in prop::array::uniform3(0.0f64..1.0), ax in prop::array::uniform3(-1.0f64..1.0)) {
            let mut ev = vals;
            ev.sort_by(f64::total_cmp);
            prop_assume!(ev[1] - ev[0] > 1e-3);
            let axis = Vector3::from(ax);
            prop_assume!(axis.norm() > 0.1);
            let rot = nalgebra::Rotation3::new(axis);
            let m = rot.matrix() * nalgebra::Matrix3::from_diagonal(&Vector3::from(ev)) * rot.matrix().transpose();
            let packed = [m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(1, 1)], m[(1, 2)], m[(2, 2)]];
            let v = smallest_eigenvector(&packed).unwrap();
            let expected = rot.matrix().column(0).into_owned();
            prop_assert!((v.dot(&expected).abs() - 1.0).abs() < 1e-6, "{v:?} vs {expected:?}");
        }
    }
}
