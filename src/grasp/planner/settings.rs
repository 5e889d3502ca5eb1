//! The planner's settings: [`PlannerSettings`] (every stage's), [`WorkerSettings`] (whether idle
//! workers are kept awake), [`DensitySettings`] and [`density_scaled`] (how the front end's
//! lengths follow the cloud's point spacing).

use crate::cloud::filter::FilterSettings;
use crate::cloud::smooth::SmoothSettings;
use crate::grasp::planner::PlanError;
use crate::grasp::points::PointsSettings;
use crate::grasp::pose::PoseSettings;
use crate::segment::SegmentSettings;
use serde::{Deserialize, Serialize};

/// Settings of the whole planner; every part has documented defaults and a partial file loads.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct PlannerSettings {
    /// Stage 1: the geometric filter.
    pub filter: FilterSettings,
    /// Stage 1: smoothing.
    pub smooth: SmoothSettings,
    /// Stage 2: table and objects.
    pub segment: SegmentSettings,
    /// Stage 3: grasp points.
    pub points: PointsSettings,
    /// Stage 4: rotation sweep (its `collision` part is used by stage 3's check too).
    pub pose: PoseSettings,
    /// Stages 1-2: how the neighbourhood lengths follow the cloud's point spacing.
    pub density: DensitySettings,
    /// Scheduling only: whether the pool's idle workers are kept spinning during a plan (off by
    /// default; the plan is the same either way).
    pub workers: WorkerSettings,
}

/// How a plan treats the workers of rayon's current pool that have no work at a given moment.
/// Scheduling only: the plan is bit-identical with any of these settings.
///
/// By default (`keep_awake` false) nothing spins: between the plan's parallel loops rayon parks
/// the idle workers on its own condition variable and wakes them for the next loop, so a core
/// that does no work for the plan uses no CPU (tests/no_spin.rs checks it with the threads' CPU
/// clocks). With `keep_awake` the plan runs one keeper job per other worker of the pool (at most
/// 63) that spins looking for the plan's work instead (`pool::with_workers_awake`), which saves
/// the wake-ups between the loops. The cost is every other core of the pool busy while the plan
/// runs, and the application's own rayon jobs on those workers held up by up to `max_ms`; the
/// gain is the wake-up latency of idle cores, which is large only on a host whose idle virtual
/// CPUs are slow to come back (both measured in docs/performance.md, "Keeping workers awake").
/// Worth it only for a pool that belongs to the planner alone, on cores
/// that have nothing else to do.
///
/// A keeper never spins long: one that has found no job for `idle_us` returns to rayon, whose own
/// sleep parks the worker (no spinning) until rayon has work for it, and none runs longer than
/// `max_ms`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct WorkerSettings {
    /// Keep the pool's other workers spinning for the plan's work. Default false.
    pub keep_awake: bool,
    /// A keeper that has found no job for this long returns and its worker parks, microseconds,
    /// 1 to 25 000. Default 1000 (`pool::KEEPER_IDLE`).
    pub idle_us: u64,
    /// The longest a keeper runs, milliseconds, 1 to 1000. Default 25 (`pool::KEEPER_MAX`).
    pub max_ms: u64,
}

impl Default for WorkerSettings {
    fn default() -> Self {
        WorkerSettings {
            keep_awake: false,
            idle_us: crate::pool::KEEPER_IDLE.as_micros() as u64,
            max_ms: crate::pool::KEEPER_MAX.as_millis() as u64,
        }
    }
}

impl WorkerSettings {
    /// Checks the bounds; names the bad field.
    fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(1..=25_000).contains(&self.idle_us) {
            return Err((
                "idle_us",
                format!("microseconds from 1 to 25000, found {}", self.idle_us),
            ));
        }
        if !(1..=1000).contains(&self.max_ms) {
            return Err((
                "max_ms",
                format!("milliseconds from 1 to 1000, found {}", self.max_ms),
            ));
        }
        Ok(())
    }

    /// The keepers' bounds when `keep_awake` is on, `None` when off.
    pub(super) fn keep(&self) -> Option<crate::pool::KeepAwake> {
        self.keep_awake.then(|| crate::pool::KeepAwake {
            idle: std::time::Duration::from_micros(self.idle_us),
            max: std::time::Duration::from_millis(self.max_ms),
        })
    }
}

/// How the front end follows the cloud's point spacing.
///
/// The defaults of [`SmoothSettings`] and [`SegmentSettings`] suit clouds voxelised at 4 mm (the
/// filter's default voxel), whose points lie 4-7 mm apart. After the filter the front end measures
/// the median nearest-neighbour distance `s` (`median_spacing`, on a deterministic sample); when
/// `s` exceeds `reference_spacing_m` (a cloud coarser than the voxel, which the voxel filter
/// cannot thin to the reference), the lengths tied to the sample spacing grow by
/// `k = min(s, max_spacing_m) / reference_spacing_m`: the smoothing radius, the Delaunay edge cut
/// (`segment.max_edge_m`), the support rule's top-view radius (`segment.support_radius_m`) and
/// the table's occupied-region cell (`segment.table_cell_m`); the smallest object
/// (`segment.min_object_points`, a count over an area) shrinks by `k²` (at least 8 points).
/// Clouds at most as coarse as the reference (every cloud the voxel filter thins, the paper's
/// simulated clouds among them) keep the settings exactly as given. Noise-tied lengths (table
/// margins, RANSAC threshold, support height) do not change. Spacings outside
/// `[min_spacing_m, max_spacing_m]` (1 mm to 1 cm) are outside what the planner is meant for and
/// give a warning in the plan (`too_dense`, `too_sparse`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DensitySettings {
    /// Scale the lengths with the measured spacing. Default true.
    pub adapt: bool,
    /// The spacing the other settings' defaults are meant for, metres. Default 0.004 (the voxel).
    pub reference_spacing_m: f64,
    /// Below this spacing the plan warns `too_dense`, metres. Default 0.001.
    pub min_spacing_m: f64,
    /// Above this spacing the plan warns `too_sparse` and lengths are scaled as for this spacing,
    /// metres. Default 0.01.
    pub max_spacing_m: f64,
    /// Points sampled for the spacing (0: all). Default 2000.
    pub samples: usize,
}

impl Default for DensitySettings {
    fn default() -> Self {
        DensitySettings {
            adapt: true,
            reference_spacing_m: 0.004,
            min_spacing_m: 0.001,
            max_spacing_m: 0.01,
            samples: 2000,
        }
    }
}

impl DensitySettings {
    /// Checks the lengths; names the bad field.
    fn validate(&self) -> Result<(), (&'static str, String)> {
        for (field, v) in [
            ("reference_spacing_m", self.reference_spacing_m),
            ("min_spacing_m", self.min_spacing_m),
            ("max_spacing_m", self.max_spacing_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((field, format!("a positive length in metres, found {v}")));
            }
        }
        if self.min_spacing_m > self.max_spacing_m {
            return Err((
                "max_spacing_m",
                format!(
                    "at least min_spacing_m ({}), found {}",
                    self.min_spacing_m, self.max_spacing_m
                ),
            ));
        }
        Ok(())
    }
}

/// The settings `settings` gives for a cloud of measured `spacing` (see [`DensitySettings`]):
/// the smoothing and segmentation settings to use, the scale and the warnings.
pub(crate) fn density_scaled(
    settings: &PlannerSettings,
    spacing: Option<f64>,
) -> (SmoothSettings, SegmentSettings, f64, Vec<String>) {
    let d = &settings.density;
    let (mut smooth, mut seg) = (settings.smooth, settings.segment);
    let mut warnings = Vec::new();
    let mm = |v: f64| v * 1e3;
    match spacing {
        None => warnings.push(
            "no_spacing: the point spacing could not be measured (fewer than two points with a \
             neighbour within 10 cm); the settings are used as given"
                .to_string(),
        ),
        Some(s) if s > d.max_spacing_m => warnings.push(format!(
            "too_sparse: the median point spacing is {:.1} mm, beyond the {:.0} mm the planner is \
             meant for; lengths were scaled as for {:.0} mm and objects may break up or be missed",
            mm(s),
            mm(d.max_spacing_m),
            mm(d.max_spacing_m)
        )),
        Some(s) if s < d.min_spacing_m => warnings.push(format!(
            "too_dense: the median point spacing after the filter is {:.2} mm, below the {:.0} mm \
             the planner is meant for (is the voxel filter off?); the settings are used as given",
            mm(s),
            mm(d.min_spacing_m)
        )),
        _ => {}
    }
    let k = match spacing {
        Some(s) if d.adapt => (s.min(d.max_spacing_m) / d.reference_spacing_m).max(1.0),
        _ => 1.0,
    };
    if k > 1.0 {
        if smooth.enabled() {
            smooth.radius_m *= k;
        }
        seg.max_edge_m *= k;
        seg.support_radius_m *= k;
        seg.table_cell_m *= k;
        seg.min_object_points = ((seg.min_object_points as f64 / (k * k)).ceil() as usize)
            .max(8)
            .min(seg.min_object_points);
    }
    (smooth, seg, k, warnings)
}

/// The dotted keys of `table`'s values with the values, in the table's order: a key written
/// dotted (`"points.require_supported_edges" = false`) is kept as written, a nested table
/// (`points = { require_supported_edges = false }`) is walked into (`points.require_supported_edges`).
pub fn dotted_settings(table: &toml::Table) -> Vec<(String, toml::Value)> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
        for (k, v) in table {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(&key, t, out),
                other => out.push((key, other.clone())),
            }
        }
    }
    let mut out = Vec::new();
    walk("", table, &mut out);
    out
}

impl PlannerSettings {
    /// These settings with `keys` set, in order: each a dotted key into the settings as serde
    /// writes them (`points.require_supported_edges`, `pose.step_deg`, ...) and a TOML value.
    /// The settings are written as a TOML table, each value set at its key, and read back.
    ///
    /// # Errors
    /// `(key, expected)`: a key that is not one of the settings' (unknown keys are refused), a
    /// value of the wrong type, or settings that fail [`PlannerSettings::validate`].
    pub fn with_dotted(&self, keys: &[(String, toml::Value)]) -> Result<PlannerSettings, (String, String)> {
        let mut settings = self.clone();
        for (key, value) in keys {
            let fail = |m: String| (key.clone(), m);
            let path: Vec<&str> = key.split('.').collect();
            if path.iter().any(|s| s.is_empty()) {
                return Err(fail("a dotted key of the planner's settings".into()));
            }
            let mut doc = toml::Table::try_from(&settings).map_err(|e| fail(e.to_string()))?;
            let (last, sections) = path.split_last().expect("split gives one segment at least");
            let mut table = &mut doc;
            for s in sections {
                let entry = table
                    .entry(s.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                table = match entry {
                    toml::Value::Table(t) => t,
                    _ => {
                        return Err(fail(format!(
                            "a key of the planner's settings (`{s}` is a value, not a section)"
                        )));
                    }
                };
            }
            table.insert(last.to_string(), value.clone());
            let read: PlannerSettings =
                toml::Value::Table(doc).try_into().map_err(|e: toml::de::Error| {
                    fail(format!("a value the planner's settings take: {}", e.message()))
                })?;
            // A key serde ignored (there is no such setting) is not in the settings written back.
            let back = toml::Table::try_from(&read).map_err(|e| fail(e.to_string()))?;
            let mut at: Option<&toml::Value> = None;
            let mut t = Some(&back);
            for s in &path {
                at = t.and_then(|t| t.get(*s));
                t = at.and_then(toml::Value::as_table);
            }
            if at.is_none() {
                return Err(fail(
                    "a key of the planner's settings (grasp::planner::PlannerSettings as TOML, e.g. \
                     `points.require_supported_edges`); there is no such setting"
                        .into(),
                ));
            }
            read.validate().map_err(|e| fail(e.to_string()))?;
            settings = read;
        }
        Ok(settings)
    }

    /// Checks the planner's own parts (stages 3-4); names the bad field.
    ///
    /// # Errors
    /// [`PlanError::InvalidSettings`].
    pub fn validate(&self) -> Result<(), PlanError> {
        let wrap = |prefix: &str, (field, expected): (&str, String)| PlanError::InvalidSettings {
            field: format!("{prefix}.{field}"),
            expected,
        };
        self.points.validate().map_err(|e| wrap("points", e))?;
        self.density.validate().map_err(|e| wrap("density", e))?;
        self.workers.validate().map_err(|e| wrap("workers", e))?;
        self.pose.validate().map_err(|e| {
            let prefix = if self.pose.collision.validate().is_err() {
                "pose.collision"
            } else {
                "pose"
            };
            wrap(prefix, e)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use crate::grasp::gripper::GripperSpec;
    use crate::grasp::planner::{GraspPlanner, PaperPlanner};

    #[test]
    fn worker_settings_default_off_load_partially_and_are_checked() {
        let w = WorkerSettings::default();
        assert!(!w.keep_awake && w.keep().is_none());
        let s: PlannerSettings = toml::from_str("[workers]\nkeep_awake = true\n").unwrap();
        assert!(s.workers.keep_awake);
        assert_eq!((s.workers.idle_us, s.workers.max_ms), (w.idle_us, w.max_ms));
        assert_eq!(s.workers.keep(), Some(crate::pool::KeepAwake::default()));
        for (idle_us, max_ms, field) in [
            (0, 25, "workers.idle_us"),
            (1000, 0, "workers.max_ms"),
            (1000, 5000, "workers.max_ms"),
        ] {
            let bad = PlannerSettings {
                workers: WorkerSettings {
                    keep_awake: true,
                    idle_us,
                    max_ms,
                },
                ..Default::default()
            };
            let e = PaperPlanner::new(bad)
                .plan(&PointCloud::default(), &GripperSpec::default_hand())
                .unwrap_err();
            assert!(e.to_string().contains(field), "{e}");
        }
    }

    #[test]
    fn density_scaling_is_a_no_op_up_to_the_reference_and_warns_outside_the_range() {
        let s = PlannerSettings::default();
        for spacing in [0.0015, 0.003, 0.004] {
            let (smooth, seg, k, w) = density_scaled(&s, Some(spacing));
            assert_eq!((smooth, seg, k), (s.smooth, s.segment, 1.0));
            assert!(w.is_empty(), "{w:?}");
        }
        let (smooth, seg, k, w) = density_scaled(&s, Some(0.008));
        assert!((k - 2.0).abs() < 1e-12 && w.is_empty());
        assert!((seg.max_edge_m - 0.02).abs() < 1e-12);
        assert!((smooth.radius_m - 0.016).abs() < 1e-12);
        assert!((seg.support_radius_m - 0.01).abs() < 1e-12);
        assert_eq!(seg.min_object_points, 10);
        let (_, seg, k, w) = density_scaled(&s, Some(0.03));
        assert!((k - 2.5).abs() < 1e-12 && (seg.max_edge_m - 0.025).abs() < 1e-12);
        assert!(w[0].starts_with("too_sparse:"), "{w:?}");
        assert!(density_scaled(&s, Some(0.0005)).3[0].starts_with("too_dense:"));
        assert!(density_scaled(&s, None).3[0].starts_with("no_spacing:"));
        let off = PlannerSettings {
            density: DensitySettings {
                adapt: false,
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(density_scaled(&off, Some(0.008)).2, 1.0);
        let mut bad = PlannerSettings::default();
        bad.density.max_spacing_m = 0.0005;
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("density.max_spacing_m")
        );
    }
}
