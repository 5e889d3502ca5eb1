//! Stage 2 of the planner: range image segmentation (paper, Section 4).
//!
//! [`segment`] removes the supporting table, triangulates the remaining points in the sensor's
//! view (`delaunay`), drops triangles with long 3D edges (depth jumps between objects) and
//! returns each connected set of triangles (`components`) as one object. Steps beyond the paper,
//! for the clouds real sensors give:
//! - Small components (fewer than ten times `min_object_points`) that come within `max_edge_m` of
//!   another component in 3D are joined to it: a face seen at a grazing angle is compressed in the
//!   image, so its image-space triangles can be too long in 3D although its points are close to
//!   the rest of its object.
//! - Points just above the table belong to an object only where the object rises above them
//!   (`footprint::supported_by_higher`): stereo noise and mismatches leave patches a centimetre
//!   or two above the table, and matching and smoothing smear table points up an object's base,
//!   which would widen its bounding box and move its centre.
//! - Touching objects leave no depth jump where they touch, but their seen surface folds there
//!   concavely, which a single convex object's surface never does: an object whose mesh falls
//!   apart into large pieces without the triangles across concave folds is split into them
//!   (`crease`; needs the viewpoint). This runs last, after the merges below.
//! - With a table, components one above the other in the top view are one object whose middle the
//!   sensor missed (`footprint::merge_stacked`), and components wholly beyond the table's seen
//!   region are not on it.
//! - Without a table (`no_table`): with no viewpoint either, every component joins what comes
//!   within `max_edge_m` of it in 3D; and where up is a vertical (an up hint, or +z assumed
//!   with no viewpoint) the cloud's lowest point stands for the table it stood on, and the support
//!   rule and the stacked merge hold on that base (a removed table's fringe goes, parts of an
//!   object split by missing returns join).
//!
//! The table: the paper's laser could not see the blue table, and its system knew the table plane
//! from calibration; the simulation likewise knows its table (z = 0 in the world frame) and passes
//! it as [`TableModel::Known`]. Clouds that see the table (stereo, real scans) use
//! [`TableModel::Detect`], which finds the plane that supports the objects — one rule for every
//! cloud, in any frame (world z-up, a robot frame, a camera's optical frame with z forward and
//! y down), with or without a viewpoint, with or without `up_hint`:
//! 1. **Candidates.** RANSAC ([`plane`]) finds up to `table_attempts` planes, each one's inliers
//!    set aside before the next. A plane is a candidate when it holds `table_min_fraction` of
//!    the finite points and its inliers spread at least `table_min_extent_m` in every direction
//!    (no object face does; a table, a floor and a wall do). With an up hint only planes within
//!    `table_max_tilt_rad` of it are sought.
//! 2. **Footprint.** A candidate's footprint is the convex hull, in its own plane, of the inliers
//!    of its largest 8-connected set of occupied `table_cell_m` cells, so coplanar points far
//!    away (another surface at the table's height, noise) do not widen it.
//! 3. **Up.** A candidate's normal points to the viewpoint when known, else along the up hint,
//!    else to the side holding more of the points inside its footprint (the points of no
//!    candidate first, so that a floor seen under the table does not turn it over).
//! 4. **Rejection.** A candidate is rejected when the points inside its footprint (within
//!    `table_region_margin_m`) and less than
//!    `table_min_extent_m` below it outnumber those above and exceed `table_below_fraction` of
//!    its inliers: the top of a large box, with its front face below it. Points outside the
//!    footprint (the floor beyond the table's edge, a wall behind it) and points deeper below
//!    (the floor seen under the table) are no evidence against a candidate.
//! 5. **Support.** Every point of no candidate that lies above an accepted candidate, inside its
//!    footprint (within `table_region_margin_m`) and beyond `table_side_margin_m`, is evidence for
//!    the nearest such candidate beneath it: objects stand on the table, not on the floor
//!    0.75 m further down, nor on a wall they are in front of. **The table is the accepted
//!    candidate with the most evidence** (ties: the one found first, the larger).
//!
//! With the table found, the objects are what stands on it inside its footprint: points more
//! than `table_margin_m` below it (the floor) are removed, as are its own plane's points, the
//! inliers of the other accepted candidates that are steeper than `table_max_tilt_rad` to it and
//! lie mostly at its footprint's edge or beyond (walls; a large face of an object standing on the
//! table lies inside), low points the support rule rejects, and components wholly beyond the footprint
//! (far-range clutter, what stands beyond the table); [`Segmentation::removed`] counts each
//! ([`RemovedCounts`]), and [`Segmentation::warnings`] says when no table was found or nothing
//! stands on it.

pub mod baseline;
pub(crate) mod components;
pub(crate) mod crease;
pub(crate) mod delaunay;
pub(crate) mod footprint;
pub mod labels;
pub(crate) mod no_table;
pub(crate) mod outside_footprint;
mod pipeline;
pub mod plane;
mod settings;
mod table;
#[cfg(test)]
mod test_clouds;

pub(crate) use components::connected_components;
pub use delaunay::{ViewProjection, filter_long_edges, short_triangles, triangulate, view_projection};

pub(crate) use footprint::{TopView, convex_hull_of_rows, in_convex, merge_stacked, supported_by_higher};
pub use pipeline::{RemovedCounts, Segmentation, segment};
pub(crate) use plane::fit_plane_ransac_subset;
pub use plane::{Plane, RansacSettings};
pub use settings::{SegmentError, SegmentSettings, TableModel};
pub(crate) use table::table_neighbourhood;
