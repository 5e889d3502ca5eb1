//! Segmentation scores: predicted per-point labels against ground-truth labels of the same points
//! (docs/segmentation.md has the method and the OSD results).
//!
//! Labels follow graspsim's convention (`graspsim plan --labels`): 0 removed / invalid, 1 table,
//! 2.. objects. Ground truth in the Object Segmentation Database's convention is converted with
//! [`osd_truth`]. Only points with a ground-truth label other than 0 are scored (0 there is an
//! invalid point: no depth); predicted labels 0 and 1 are "not an object".
//!
//! Per ground-truth object `g` (label ≥ 2), the predicted segment `s` (label ≥ 2) of largest
//! overlap `|g ∩ s|` is its match (ties: the lower label); then precision `|g ∩ s| / |s|`, recall
//! `|g ∩ s| / |g|`, F1 their harmonic mean and IoU `|g ∩ s| / |g ∪ s|` (all 0 without any overlap).
//! The OSD literature (Richtsfeld et al., "Segmentation of Unknown Objects in Indoor
//! Environments", IROS 2012; the OSD/OCID evaluations of Xie et al., "Unseen Object Instance
//! Segmentation for Robotic Environments", T-RO 2021, after Dave et al. 2019) scores overlap
//! precision and recall per object; Xie et al. match objects one to one (Hungarian) where this
//! score lets two objects share their best segment, so that a merge costs each of them precision
//! rather than one of them everything.
//!
//! Per scene: a ground-truth object is **over-segmented** when two or more segments each hold at
//! least [`ScoreSettings::significant_fraction`] of its points; a segment is **under-segmented**
//! when it holds at least that fraction of each of two or more ground-truth objects (Richtsfeld et
//! al.'s notions; the 10 % threshold is this project's choice, stated in the output). The
//! **weighted overlap** is `Σ_g max_s |g ∩ s| / Σ_g |g|`: each object's recall of its best segment
//! weighted by its size (pooled over the scenes of a summary).
//!
//! # Examples
//!
//! Score the paper planner's segmentation of a real Kinect scene of the Object Segmentation
//! Database against its ground truth, as `graspsim segscore` does:
//!
//! ```
//! use graspsim::grasp::GripperSpec;
//! use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
//! use graspsim::report::segscore::{ScoreSettings, osd_truth, score_labels};
//! use graspsim::segment::labels::expand_to_stored;
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // Organised 640 x 480, camera frame (z forward, metres), NaN where there is no depth.
//! let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/osd/learn0.pcd");
//! let (stored, osd_labels) = graspsim::io::read_labelled_cloud(&path)?;
//! let truth = osd_truth(&osd_labels)?;
//! let mut cloud = stored.clone();
//! cloud.drop_non_finite(); // the planner takes the finite points
//! let (_, segments) = PaperPlanner::default().plan_with_segments(&cloud, &GripperSpec::default_hand())?;
//! let predicted = expand_to_stored(&stored.points, &segments.expect("built in").labels(&cloud));
//!
//! let score = score_labels(&predicted, &truth, &ScoreSettings::default())?;
//! // Boxes on a table: each found whole, as its own segment.
//! assert!(!score.objects.is_empty());
//! assert!(score.objects.iter().all(|o| o.f1 > 0.9), "{:?}", score.objects);
//! assert_eq!((score.over_segmented, score.under_segmented), (0, 0));
//! # Ok(())
//! # }
//! ```

use serde::Serialize;

/// Settings of [`score_labels`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScoreSettings {
    /// The fraction of a ground-truth object's points a segment must hold to count in the over-
    /// and under-segmentation counts. Default 0.1 (a segment holding a tenth of an object is a
    /// real piece of it, not boundary noise of a few points).
    pub significant_fraction: f64,
}

impl Default for ScoreSettings {
    fn default() -> Self {
        ScoreSettings {
            significant_fraction: 0.1,
        }
    }
}

/// The score of one ground-truth object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectScore {
    /// Its ground-truth label (≥ 2).
    pub truth_label: u32,
    /// Its points.
    pub points: usize,
    /// The predicted segment of largest overlap, `None` when no segment overlaps it.
    pub segment: Option<u32>,
    /// Points of that segment (scored points only).
    pub segment_points: usize,
    /// Points in both.
    pub overlap: usize,
    /// `overlap / segment_points`.
    pub precision: f64,
    /// `overlap / points`.
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// `overlap / (points + segment_points - overlap)`.
    pub iou: f64,
}

/// The score of one scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneScore {
    /// One per ground-truth object, by label.
    pub objects: Vec<ObjectScore>,
    /// Predicted segments (labels ≥ 2 on scored points).
    pub segments: usize,
    /// Ground-truth objects split into several significant pieces.
    pub over_segmented: usize,
    /// Segments holding significant parts of several ground-truth objects.
    pub under_segmented: usize,
    /// Σ over objects of the best segment's overlap.
    pub overlap_points: usize,
    /// Σ over objects of their points.
    pub object_points: usize,
    /// `overlap_points / object_points` (1 for a scene without objects).
    pub weighted_overlap: f64,
    /// Mean of the objects' F1 (1 for a scene without objects).
    pub mean_f1: f64,
}

/// Why labels could not be scored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScoreError {
    /// The two label lists differ in length.
    #[error("predicted labels: one per ground-truth point ({truth} points), found {predicted}")]
    LengthMismatch {
        /// Predicted labels.
        predicted: usize,
        /// Ground-truth labels.
        truth: usize,
    },
    /// An OSD label outside its convention.
    #[error("point {index}: OSD label {label} (expected 0 invalid, 1-9 table, 20 and above objects)")]
    OsdLabel {
        /// The point.
        index: usize,
        /// Its label.
        label: u32,
    },
}

/// OSD ground truth (0 invalid, 1-9 table parts, 20-29 the first object, 30-39 the second, …; the
/// parts of one occluded object share a decade) in graspsim's convention: 0, 1, and `label / 10`
/// for objects (20-29 → 2, 30-39 → 3, …).
///
/// # Errors
/// [`ScoreError::OsdLabel`] for a label 10-19, which the convention does not use.
///
/// # Examples
///
/// ```
/// use graspsim::report::segscore::osd_truth;
///
/// // No depth, two table parts, two parts of the first object, the second object.
/// assert_eq!(osd_truth(&[0, 1, 3, 20, 21, 30]), Ok(vec![0, 1, 1, 2, 2, 3]));
/// assert!(osd_truth(&[12]).is_err());
/// ```
pub fn osd_truth(labels: &[u32]) -> Result<Vec<u32>, ScoreError> {
    labels
        .iter()
        .enumerate()
        .map(|(index, &label)| match label {
            0 => Ok(0),
            1..=9 => Ok(1),
            10..=19 => Err(ScoreError::OsdLabel { index, label }),
            _ => Ok(label / 10),
        })
        .collect()
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

fn f1(p: f64, r: f64) -> f64 {
    if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }
}

/// Scores `predicted` against `truth` (one label each per point; see the module docs).
///
/// # Errors
/// [`ScoreError::LengthMismatch`] when the lengths differ.
///
/// # Examples
///
/// ```
/// use graspsim::report::segscore::{ScoreSettings, score_labels};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // Ten points: 0 invalid, 1 table, 2 and 3 two objects of four points each. The segmenter
/// // finds object 2 whole but splits object 3 in halves (segments 3 and 4).
/// let truth = [0, 1, 2, 2, 2, 2, 3, 3, 3, 3];
/// let predicted = [0, 1, 2, 2, 2, 2, 3, 3, 4, 4];
/// let score = score_labels(&predicted, &truth, &ScoreSettings::default())?;
/// assert_eq!(score.segments, 3);
/// assert_eq!((score.over_segmented, score.under_segmented), (1, 0));
/// let (a, b) = (&score.objects[0], &score.objects[1]);
/// assert_eq!((a.precision, a.recall, a.iou), (1.0, 1.0, 1.0));
/// assert_eq!((b.precision, b.recall), (1.0, 0.5));
/// assert_eq!(score.weighted_overlap, 6.0 / 8.0);
/// # Ok(())
/// # }
/// ```
pub fn score_labels(
    predicted: &[u32],
    truth: &[u32],
    settings: &ScoreSettings,
) -> Result<SceneScore, ScoreError> {
    use std::collections::BTreeMap;
    if predicted.len() != truth.len() {
        return Err(ScoreError::LengthMismatch {
            predicted: predicted.len(),
            truth: truth.len(),
        });
    }
    // Counts over scored points (truth != 0).
    let mut object_size: BTreeMap<u32, usize> = BTreeMap::new();
    let mut segment_size: BTreeMap<u32, usize> = BTreeMap::new();
    let mut both: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for (&p, &t) in predicted.iter().zip(truth) {
        if t == 0 {
            continue;
        }
        if t >= 2 {
            *object_size.entry(t).or_default() += 1;
        }
        if p >= 2 {
            *segment_size.entry(p).or_default() += 1;
            if t >= 2 {
                *both.entry((t, p)).or_default() += 1;
            }
        }
    }
    let significant = |n: usize, of: usize| n as f64 >= settings.significant_fraction * of as f64 && n > 0;
    let mut objects = Vec::with_capacity(object_size.len());
    let mut over = 0;
    for (&g, &points) in &object_size {
        let pieces = both.range((g, 0)..=(g, u32::MAX));
        let mut best: Option<(u32, usize)> = None;
        let mut significant_pieces = 0;
        for (&(_, s), &n) in pieces {
            if best.is_none_or(|(_, m)| n > m) {
                best = Some((s, n));
            }
            if significant(n, points) {
                significant_pieces += 1;
            }
        }
        if significant_pieces >= 2 {
            over += 1;
        }
        let (segment, overlap) = best.map_or((None, 0), |(s, n)| (Some(s), n));
        let segment_points = segment.map_or(0, |s| segment_size[&s]);
        let precision = ratio(overlap, segment_points);
        let recall = ratio(overlap, points);
        objects.push(ObjectScore {
            truth_label: g,
            points,
            segment,
            segment_points,
            overlap,
            precision,
            recall,
            f1: f1(precision, recall),
            iou: ratio(overlap, points + segment_points - overlap),
        });
    }
    let mut under = 0;
    for &s in segment_size.keys() {
        let covered = both
            .iter()
            .filter(|&(&(g, seg), &n)| seg == s && significant(n, object_size[&g]))
            .count();
        if covered >= 2 {
            under += 1;
        }
    }
    let overlap_points: usize = objects.iter().map(|o| o.overlap).sum();
    let object_points: usize = objects.iter().map(|o| o.points).sum();
    let mean_f1 = if objects.is_empty() {
        1.0
    } else {
        objects.iter().map(|o| o.f1).sum::<f64>() / objects.len() as f64
    };
    Ok(SceneScore {
        segments: segment_size.len(),
        over_segmented: over,
        under_segmented: under,
        overlap_points,
        object_points,
        weighted_overlap: if object_points == 0 {
            1.0
        } else {
            ratio(overlap_points, object_points)
        },
        mean_f1,
        objects,
    })
}

/// Several scenes' scores pooled.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreSummary {
    /// Scenes.
    pub scenes: usize,
    /// Ground-truth objects over all scenes.
    pub objects: usize,
    /// Mean F1 over all objects of all scenes (1 without objects).
    pub mean_f1: f64,
    /// Mean precision over all objects.
    pub mean_precision: f64,
    /// Mean recall over all objects.
    pub mean_recall: f64,
    /// Mean IoU over all objects.
    pub mean_iou: f64,
    /// Σ of the scenes' over-segmented objects.
    pub over_segmented: usize,
    /// Σ of the scenes' under-segmented segments.
    pub under_segmented: usize,
    /// Σ overlap / Σ object points over all scenes.
    pub weighted_overlap: f64,
}

impl ScoreSummary {
    /// The summary of `scenes`.
    pub fn of(scenes: &[SceneScore]) -> ScoreSummary {
        let all: Vec<&ObjectScore> = scenes.iter().flat_map(|s| &s.objects).collect();
        let mean = |f: fn(&ObjectScore) -> f64| {
            if all.is_empty() {
                1.0
            } else {
                all.iter().map(|o| f(o)).sum::<f64>() / all.len() as f64
            }
        };
        let overlap: usize = scenes.iter().map(|s| s.overlap_points).sum();
        let points: usize = scenes.iter().map(|s| s.object_points).sum();
        ScoreSummary {
            scenes: scenes.len(),
            objects: all.len(),
            mean_f1: mean(|o| o.f1),
            mean_precision: mean(|o| o.precision),
            mean_recall: mean(|o| o.recall),
            mean_iou: mean(|o| o.iou),
            over_segmented: scenes.iter().map(|s| s.over_segmented).sum(),
            under_segmented: scenes.iter().map(|s| s.under_segmented).sum(),
            weighted_overlap: if points == 0 { 1.0 } else { ratio(overlap, points) },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(p: &[u32], t: &[u32]) -> SceneScore {
        score_labels(p, t, &ScoreSettings::default()).unwrap()
    }

    #[test]
    fn perfect_segmentation_scores_one() {
        // Two objects of 4 and 2 points on a table; segment labels need not equal truth labels.
        let t = [1, 1, 2, 2, 2, 2, 3, 3, 0];
        let p = [1, 0, 7, 7, 7, 7, 5, 5, 9];
        let s = score(&p, &t);
        assert_eq!(s.objects.len(), 2);
        for o in &s.objects {
            assert_eq!(
                (o.precision, o.recall, o.f1, o.iou),
                (1.0, 1.0, 1.0, 1.0),
                "{o:?}"
            );
        }
        assert_eq!((s.over_segmented, s.under_segmented), (0, 0));
        assert_eq!(s.weighted_overlap, 1.0);
        assert_eq!(s.segments, 2, "the label 9 on an invalid point is not scored");
    }

    #[test]
    fn one_split_object_is_over_segmented() {
        // Object 2 (6 points) split 4 + 2 into segments 2 and 3; object 3 exact as segment 4.
        let t = [2, 2, 2, 2, 2, 2, 3, 3, 3, 3];
        let p = [2, 2, 2, 2, 3, 3, 4, 4, 4, 4];
        let s = score(&p, &t);
        let o = &s.objects[0];
        assert_eq!((o.segment, o.overlap, o.segment_points), (Some(2), 4, 4));
        assert_eq!(o.precision, 1.0);
        assert!((o.recall - 4.0 / 6.0).abs() < 1e-12);
        assert!((o.f1 - 0.8).abs() < 1e-12);
        assert!((o.iou - 4.0 / 6.0).abs() < 1e-12);
        assert_eq!((s.over_segmented, s.under_segmented), (1, 0));
        assert!((s.weighted_overlap - 8.0 / 10.0).abs() < 1e-12);
        assert!((s.mean_f1 - 0.9).abs() < 1e-12);
    }

    #[test]
    fn one_merge_is_under_segmented() {
        // Objects 2 (4 points) and 3 (2 points) merged into segment 5 with one table point.
        let t = [2, 2, 2, 2, 3, 3, 1];
        let p = [5, 5, 5, 5, 5, 5, 5];
        let s = score(&p, &t);
        let (a, b) = (&s.objects[0], &s.objects[1]);
        assert_eq!((a.segment, b.segment), (Some(5), Some(5)));
        assert!((a.precision - 4.0 / 7.0).abs() < 1e-12 && a.recall == 1.0);
        assert!((b.precision - 2.0 / 7.0).abs() < 1e-12 && b.recall == 1.0);
        assert!((a.f1 - 8.0 / 11.0).abs() < 1e-12);
        assert!((b.iou - 2.0 / 7.0).abs() < 1e-12);
        assert_eq!((s.over_segmented, s.under_segmented), (0, 1));
        assert_eq!(s.weighted_overlap, 1.0);
    }

    #[test]
    fn missed_objects_small_pieces_and_errors() {
        // Object 2 missed entirely; object 3 (20 points) with one stray point in another segment
        // (5 % < 10 %: not over-segmentation).
        let mut t = vec![2; 5];
        t.extend([3; 20]);
        let mut p = vec![0; 5];
        p.extend([4; 19]);
        p.push(6);
        let s = score(&p, &t);
        assert_eq!(s.objects[0].segment, None);
        assert_eq!(s.objects[0].f1, 0.0);
        assert_eq!(s.over_segmented, 0);
        assert!((s.weighted_overlap - 19.0 / 25.0).abs() < 1e-12);
        let sum = ScoreSummary::of(&[s.clone(), s]);
        assert_eq!((sum.scenes, sum.objects), (2, 4));
        assert!((sum.weighted_overlap - 19.0 / 25.0).abs() < 1e-12);
        assert!(matches!(
            score_labels(&[1], &[1, 2], &ScoreSettings::default()),
            Err(ScoreError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn osd_labels_convert_by_decade() {
        assert_eq!(
            osd_truth(&[0, 1, 9, 20, 27, 30, 41]).unwrap(),
            [0, 1, 1, 2, 2, 3, 4]
        );
        assert!(matches!(
            osd_truth(&[0, 15]),
            Err(ScoreError::OsdLabel { index: 1, label: 15 })
        ));
    }
}
