//! The real trial: scene → MuJoCo → sensors → planner → judge (Table 2) → robot (Table 3).
//!
//! A [`TrialRunner`] is shared by all workers. Work that several trials need is done once and
//! cached: each scene is compiled once, each (scene, modality, repetition) is sensed once (both
//! objects, both planners, every gripper and both kinds of trial see the same cloud, which makes
//! the planner and gripper comparisons fair), and each (cloud, planner, hand) is planned once.
//! A robot trial of a campaign with `[robot] grippers` is planned with its gripper's hand model
//! and run in its scene compiled once more with that hand (per scene and gripper); the cloud is
//! the one sensed in the scene with the default hand (the arm stands at home, out of the
//! sensors' view, whatever hand it carries). Every cached value is a pure
//! function of its key and the campaign seed, so the results do not depend on which thread fills
//! the cache first.
//!
//! A scene's cache (its compiled model, clouds and plans) is kept only while trials of that scene
//! remain to start: [`TrialRunner::run`] counts the scene's trials down as they start, and the
//! trial that starts last takes the cache out of the runner (it and the trials still running hold
//! it until they end). Run scene by scene (as the campaign runner orders them), the memory held
//! depends on the worker threads and the largest scene, not on the number of scenes. A trial of a
//! scene whose count is already down (run again, or drawn for the figures) builds a fresh cache
//! of its own: the same values, computed again. The count is of the trials given to
//! [`TrialRunner::new`]; in a resumed campaign the trials already done never start, so the scenes
//! that were in progress when it stopped (about one per worker) stay cached to the end.

use crate::campaign::CampaignError;
use crate::campaign::judge::{JudgeRange, JudgeTolerances, OptimalAxis, OptimalGrasp, judge_best};
use crate::campaign::record::{TrialRecord, grasp_points_outcome, grasp_points_verdict};
use crate::campaign::spec::{JudgeSpec, PlannerVariant, SceneRef, TrialKind, TrialSpec};
use crate::campaign::trial_figures::render_with_grasps;
use crate::cloud::PointCloud;
use crate::exec::Outcome;
use crate::exec::robot_trial::{TrialSettings, execute_grasp_indexed};
use crate::grasp::external::{ExternalPlanner, ExternalSpec, PlanContext};
use crate::grasp::plan::{GraspPlan, ObjectPlan, PlaneRecord};
use crate::grasp::planner::{GraspPlanner, PLANNER_NAMES, PlannerSettings, planner_by_name};
use crate::math::{Iso3, Point3, Vector3};
use crate::segment::TableModel;
use crate::segment::plane::Plane;
use crate::sensor::Modality;
use crate::sensor::acquire::{Acquisition, SensorSettings, acquire, lab_stereo};
use crate::sensor::stereo::StereoPipeline;
use crate::world::{CompiledScene, Models, Scene};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, OnceLock};

pub use crate::campaign::trial_figures::TrialFigures;

/// A planner by name, with settings suited to the modality: the laser does not see the blue
/// table, so its planner is given the table plane the lab is calibrated to (z = 0, as the paper's
/// system knew its table); stereo and fused clouds see the table and find it by RANSAC.
pub fn planner_for(name: &str, modality: Modality) -> Option<Box<dyn GraspPlanner>> {
    planner_by_name(name, planner_settings_for(modality))
}

/// The planner settings [`planner_for`] uses for `modality` (see there).
pub fn planner_settings_for(modality: Modality) -> PlannerSettings {
    let mut settings = PlannerSettings::default();
    settings.segment.up_hint = Some(Vector3::z());
    // The arm stands beside the table at +y: of two equally good side grasps, take the one the arm
    // comes to from its own side, from above.
    settings.pose.preferred_approach = Some(Vector3::new(0.0, -1.0, -1.0));
    settings.segment.table = match modality {
        Modality::Laser => TableModel::Known(Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }),
        Modality::Stereo | Modality::Both => TableModel::Detect,
    };
    settings
}

/// What one acquisition left for the planners.
#[derive(Debug)]
pub(crate) struct Sensed {
    /// The cloud, world frame.
    pub cloud: PointCloud,
    /// Wall time of sensing, ms.
    pub sense_ms: f64,
    /// Everything the sensors reported.
    pub acquisition: Acquisition,
}

/// A cache slot: computed once by whichever worker needs it first, then shared (or its error).
type Cached<T> = OnceLock<Result<Arc<T>, CampaignError>>;

/// Why a trial has no plan: the harness failed (a bug, `crashed`), or an external planner did
/// (`planner_error`).
#[derive(Debug, Clone)]
enum PlanFailure {
    Harness(CampaignError),
    Planner(String),
}
/// Makes the planner of a trial from its planner name and modality (what [`planner_for`] does by
/// default); `None` for an unknown name. See [`TrialRunner::with_planner_factory`].
pub type PlannerFactory = dyn Fn(&str, Modality) -> Option<Box<dyn GraspPlanner>> + Send + Sync;

/// The error for a trial the runner's caches were not made for.
fn unknown(spec: &TrialSpec) -> CampaignError {
    CampaignError::UnknownTrial {
        trial: spec.trial,
        scene: spec.scene_name.clone(),
    }
}

thread_local! {
    /// One stereo pipeline per worker thread (its buffers are reused between frames).
    static STEREO: RefCell<Option<StereoPipeline>> = const { RefCell::new(None) };
}

/// What a scene's trials share: its compiled model (default hand), the same scene compiled with
/// each other gripper of its trials (by name), its clouds and their plans (by modality,
/// repetition, planner and hand: `None` the default hand, else a gripper's name).
pub(crate) struct SceneCache {
    compiled: Cached<CompiledScene>,
    hands: BTreeMap<String, Cached<CompiledScene>>,
    sensed: BTreeMap<(Modality, u32), Cached<Sensed>>,
    plans: BTreeMap<PlanKey, PlanCell>,
}

/// A plan's key in a scene: modality, repetition, planner, hand (`None`: the default hand).
type PlanKey = (Modality, u32, String, Option<String>);

/// A plan's cache slot (a failure cached like a plan).
type PlanCell = OnceLock<Result<Arc<GraspPlan>, PlanFailure>>;

/// A scene's slot in the runner: the keys its cache is made for, the cache while trials of the
/// scene remain to start, and how many do.
struct SceneSlot {
    sensed_keys: Vec<(Modality, u32)>,
    hand_keys: Vec<String>,
    plan_keys: Vec<PlanKey>,
    state: Mutex<SlotState>,
}

struct SlotState {
    cache: Option<Arc<SceneCache>>,
    remaining: usize,
}

impl SceneSlot {
    /// An empty cache with a cell for every key of the scene.
    fn fresh(&self) -> Arc<SceneCache> {
        Arc::new(SceneCache {
            compiled: OnceLock::new(),
            hands: self
                .hand_keys
                .iter()
                .map(|k| (k.clone(), OnceLock::new()))
                .collect(),
            sensed: self.sensed_keys.iter().map(|k| (*k, OnceLock::new())).collect(),
            plans: self
                .plan_keys
                .iter()
                .map(|k| (k.clone(), OnceLock::new()))
                .collect(),
        })
    }

    /// The scene's cache, made if needed. With `start`, one trial of the scene starts: the count
    /// goes down, and the last one takes the cache out of the slot. Without, the cache stays in
    /// the slot while trials remain (else the caller's copy is its own).
    fn cache(&self, start: bool) -> Arc<SceneCache> {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let cache = match &state.cache {
            Some(c) => c.clone(),
            None => {
                let c = self.fresh();
                if state.remaining > 0 {
                    state.cache = Some(c.clone());
                }
                c
            }
        };
        if start {
            state.remaining = state.remaining.saturating_sub(1);
            if state.remaining == 0 {
                state.cache = None;
            }
        }
        cache
    }
}

/// Runs trials of one campaign; `run` is the closure given to [`crate::campaign::run_campaign`].
pub struct TrialRunner<'a> {
    models: &'a Models,
    sensor: SensorSettings,
    exec: TrialSettings,
    scenes: BTreeMap<String, SceneSlot>,
    judge: JudgeSpec,
    external: BTreeMap<String, ExternalPlanner>,
    variants: BTreeMap<String, PlannerVariant>,
    factory: Option<Arc<PlannerFactory>>,
    /// Dotted planner settings set on top of every built-in planner's (after a variant's own).
    extra_settings: Vec<(String, toml::Value)>,
    /// The models with each other gripper of the trials as their hand, by gripper name (read
    /// once, when a trial first needs it).
    grippers: BTreeMap<String, Cached<Models>>,
}

/// The hand of a trial other than the default: `spec`'s gripper unless it is the default hand's
/// name (whose trials share the default hand's model and plans).
fn other_hand<'s>(spec: &'s TrialSpec, default: &crate::grasp::GripperSpec) -> Option<&'s str> {
    spec.gripper.as_deref().filter(|g| *g != default.name)
}

impl<'a> TrialRunner<'a> {
    /// Prepares the caches for `trials` (as [`crate::campaign::expand`] made them, or a shard of
    /// them): each scene's cache lives until the last of its trials here has started in
    /// [`TrialRunner::run`] (see the module docs).
    pub fn new(models: &'a Models, trials: &[TrialSpec]) -> TrialRunner<'a> {
        let mut scenes: BTreeMap<String, SceneSlot> = BTreeMap::new();
        let mut grippers: BTreeMap<String, Cached<Models>> = BTreeMap::new();
        for t in trials {
            let hand = other_hand(t, &models.gripper).map(str::to_string);
            let slot = scenes.entry(t.scene_name.clone()).or_insert_with(|| SceneSlot {
                sensed_keys: Vec::new(),
                hand_keys: Vec::new(),
                plan_keys: Vec::new(),
                state: Mutex::new(SlotState {
                    cache: None,
                    remaining: 0,
                }),
            });
            if !slot.sensed_keys.contains(&(t.modality, t.repetition)) {
                slot.sensed_keys.push((t.modality, t.repetition));
            }
            if let Some(h) = &hand
                && !slot.hand_keys.contains(h)
            {
                slot.hand_keys.push(h.clone());
                grippers.entry(h.clone()).or_default();
            }
            let plan_key = (t.modality, t.repetition, t.planner.clone(), hand);
            if !slot.plan_keys.contains(&plan_key) {
                slot.plan_keys.push(plan_key);
            }
            slot.state.get_mut().unwrap_or_else(|p| p.into_inner()).remaining += 1;
        }
        TrialRunner {
            models,
            sensor: SensorSettings::default(),
            exec: TrialSettings::default(),
            scenes,
            judge: JudgeSpec::default(),
            external: BTreeMap::new(),
            variants: BTreeMap::new(),
            factory: None,
            extra_settings: Vec::new(),
            grippers,
        }
    }

    /// The models of `spec`'s hand: `None` for the default hand (the runner's own models), else
    /// the models with the trial's gripper ([`crate::campaign::grippers::resolve_gripper`]).
    fn hand_models(&self, spec: &TrialSpec) -> Result<Option<Arc<Models>>, CampaignError> {
        let Some(name) = other_hand(spec, &self.models.gripper) else {
            return Ok(None);
        };
        let cell = self.grippers.get(name).ok_or_else(|| unknown(spec))?;
        cell.get_or_init(|| {
            crate::campaign::grippers::resolve_gripper(&self.models.dir, &self.models.gripper, name)
                .map(|g| Arc::new(crate::campaign::grippers::models_with_gripper(self.models, g)))
                .map_err(|e| CampaignError::Gripper {
                    gripper: name.to_string(),
                    source: Arc::new(e),
                })
        })
        .clone()
        .map(Some)
    }

    /// The hand `spec` plans and runs with (the default hand, or its gripper's).
    pub(crate) fn gripper_of(&self, spec: &TrialSpec) -> Result<crate::grasp::GripperSpec, CampaignError> {
        Ok(match self.hand_models(spec)? {
            Some(m) => m.gripper.clone(),
            None => self.models.gripper.clone(),
        })
    }

    /// The scene of `spec` compiled with its hand: `compiled` itself for the default hand, else
    /// the same scene compiled once per scene and gripper.
    fn hand_scene(
        &self,
        cache: &SceneCache,
        spec: &TrialSpec,
        compiled: &Arc<CompiledScene>,
    ) -> Result<Arc<CompiledScene>, CampaignError> {
        let Some(models) = self.hand_models(spec)? else {
            return Ok(compiled.clone());
        };
        let name = other_hand(spec, &self.models.gripper)
            .unwrap_or_default()
            .to_string();
        let cell = cache.hands.get(&name).ok_or_else(|| unknown(spec))?;
        cell.get_or_init(|| {
            models
                .compile(&compiled.scene)
                .map(Arc::new)
                .map_err(|e| CampaignError::Gripper {
                    gripper: name.clone(),
                    source: Arc::new(e),
                })
        })
        .clone()
    }

    /// The same runner with the campaign's external planners (by name, commands resolved, see
    /// [`crate::campaign::CampaignSpec::external_planners`]); each keeps a pool of processes, one
    /// per thread that plans at the same time, stopped when the runner drops.
    ///
    /// # Errors
    /// A spec that fails its check, or no temporary folder for the cloud files.
    pub fn with_external_planners(
        mut self,
        planners: BTreeMap<String, ExternalSpec>,
    ) -> Result<Self, crate::grasp::planner::PlanError> {
        for (name, spec) in planners {
            let planner = ExternalPlanner::new(&name, spec)?;
            self.external.insert(name, planner);
        }
        Ok(self)
    }

    /// The same runner with the campaign's variants of built-in planners (by name, see
    /// [`crate::campaign::CampaignSpec::planner_variants`]): a variant's trial plans with its
    /// built-in planner and [`planner_settings_for`] the trial's modality with the variant's
    /// settings set on top.
    pub fn with_planner_variants(mut self, variants: BTreeMap<String, PlannerVariant>) -> Self {
        self.variants = variants;
        self
    }

    /// The same runner with `keys` (dotted keys into
    /// [`crate::grasp::planner::PlannerSettings`] and their values) set on top of every built-in
    /// planner's settings, a variant's included (`graspsim explain --planner-setting`: what a trial
    /// would have given with another setting). An unknown key fails the trial's plan (`crashed`).
    pub fn with_extra_settings(mut self, keys: Vec<(String, toml::Value)>) -> Self {
        self.extra_settings = keys;
        self
    }

    /// The built-in planner of `spec` (its name: a built-in's own, or a variant's `builtin`) and
    /// the settings it plans with: [`planner_settings_for`] the modality, then a variant's keys,
    /// then the runner's extra settings. `None` for an external planner or an unknown name.
    ///
    /// # Errors
    /// A key that names no setting, or a value of the wrong type.
    pub(crate) fn builtin_settings(
        &self,
        spec: &TrialSpec,
    ) -> Option<Result<(String, PlannerSettings), CampaignError>> {
        let (builtin, keys) = match self.variants.get(&spec.planner) {
            Some(v) => (v.builtin.clone(), v.keys()),
            None if PLANNER_NAMES.contains(&spec.planner.as_str()) => (spec.planner.clone(), Vec::new()),
            None => return None,
        };
        let error = |(key, expected)| CampaignError::PlannerVariant {
            planner: spec.planner.clone(),
            key,
            expected,
        };
        let settings = planner_settings_for(spec.modality)
            .with_dotted(&keys)
            .and_then(|s| s.with_dotted(&self.extra_settings))
            .map_err(error);
        Some(settings.map(|s| (builtin, s)))
    }

    /// The same runner making each trial's planner with `factory` instead of [`planner_for`]
    /// (e.g. a test wrapping the paper planner in a deliberately degraded one).
    pub fn with_planner_factory(mut self, factory: Arc<PlannerFactory>) -> Self {
        self.factory = Some(factory);
        self
    }

    /// The same runner judging with the campaign's `[judge]` section: every object's judge range
    /// (height band and face range, not the tolerances) scaled by `range_scale` (default 1).
    pub fn with_judge(mut self, judge: JudgeSpec) -> Self {
        self.judge = judge;
        self
    }

    /// The judge range of every object of the library as this runner judges it (range scale
    /// applied), for `run.json` and the report.
    pub fn judge_ranges(&self) -> BTreeMap<String, JudgeRange> {
        self.models
            .library
            .names_by_number()
            .into_iter()
            .filter_map(|name| {
                let spec = self.models.library.get(&name)?;
                let g = &spec.optimal_grasp;
                let ([lo, hi], face) = spec.judge_range();
                let k = self.judge.range_scale;
                let range = JudgeRange {
                    height_mm: g.height_m * 1e3,
                    height_range_mm: [
                        (g.height_m + k * (lo - g.height_m)) * 1e3,
                        (g.height_m + k * (hi - g.height_m)) * 1e3,
                    ],
                    face_half_range_mm: k * face * 1e3,
                    centre_tol_mm: g.centre_tol_mm,
                    axis_tol_deg: g.axis_tol_deg,
                };
                Some((name, range))
            })
            .collect()
    }

    /// The optimal grasp of `name` (placed as `target` in the compiled scene), as a cloud whose
    /// frame error is `frame` (true world → cloud frame) places it, with the object file's
    /// tolerances and its judge range scaled by the campaign's range scale.
    /// The target's optimal grasps in the judged frame: one per optimal axis (two for a square
    /// box), or the one of a body of revolution.
    pub(crate) fn optimal_grasps(
        &self,
        compiled: &CompiledScene,
        target: &crate::world::PlacedObject,
        name: &str,
        frame: &Iso3,
    ) -> Result<Vec<OptimalGrasp>, CampaignError> {
        let (centre, axes, _width) =
            compiled
                .optimal_grasp_world(name)
                .ok_or_else(|| CampaignError::NoOptimalGrasp {
                    scene: compiled.scene.name.clone(),
                    object: name.to_string(),
                })?;
        let g = &target.spec.optimal_grasp;
        let ([lo, hi], face_half_m) = target.spec.judge_range();
        let tolerances = JudgeTolerances {
            centre_tol_m: g.centre_tol_mm / 1000.0,
            axis_tol_deg: g.axis_tol_deg,
            band_m: [lo - g.height_m, hi - g.height_m],
            face_half_m,
        }
        .with_range_scale(self.judge.range_scale);
        let up = frame.rotation * (target.pose.rotation * Vector3::z());
        let kinds: Vec<OptimalAxis> = if axes.is_empty() {
            vec![OptimalAxis::AnyHorizontalThroughAxis { axis_dir: up }]
        } else {
            axes.iter()
                .map(|a| OptimalAxis::Fixed(frame.rotation * a))
                .collect()
        };
        Ok(kinds
            .into_iter()
            .map(|kind| tolerances.optimal(frame * centre, kind, up))
            .collect())
    }

    /// The cache of `spec`'s scene (see [`SceneSlot::cache`]).
    pub(crate) fn cache(&self, spec: &TrialSpec, start: bool) -> Result<Arc<SceneCache>, CampaignError> {
        let slot = self.scenes.get(&spec.scene_name).ok_or_else(|| unknown(spec))?;
        Ok(slot.cache(start))
    }

    pub(crate) fn scene(
        &self,
        cache: &SceneCache,
        spec: &TrialSpec,
    ) -> Result<Arc<CompiledScene>, CampaignError> {
        cache
            .compiled
            .get_or_init(|| {
                let loaded = match &spec.scene {
                    // Expansion already resolved the path against the campaign file's directory.
                    SceneRef::File(path) => Scene::load(path, &self.models.library, &self.models.world),
                    SceneRef::Random {
                        target,
                        neighbours,
                        placement_seed,
                        distribution,
                    } => {
                        let mut names = vec![target.clone()];
                        names.extend(neighbours.iter().cloned());
                        Scene::random(
                            &spec.scene_name,
                            &names,
                            *placement_seed,
                            distribution,
                            &self.models.library,
                            &self.models.world,
                        )
                    }
                };
                loaded
                    .and_then(|scene| self.models.compile(&scene))
                    .map(Arc::new)
                    .map_err(|e| CampaignError::Scene {
                        scene: spec.scene_name.clone(),
                        source: Arc::new(e),
                    })
            })
            .clone()
    }

    pub(crate) fn sensed(
        &self,
        cache: &SceneCache,
        spec: &TrialSpec,
        compiled: &CompiledScene,
    ) -> Result<Arc<Sensed>, CampaignError> {
        let cell = cache
            .sensed
            .get(&(spec.modality, spec.repetition))
            .ok_or_else(|| unknown(spec))?;
        cell.get_or_init(|| {
            let mut data = crate::exec::settle::settled_data(compiled, &self.exec.home_q, 0.3)
                .map_err(|source| CampaignError::Settle { source })?;
            let sensing = |source| CampaignError::Sensing {
                scene: spec.scene_name.clone(),
                modality: spec.modality,
                repetition: spec.repetition,
                source: Arc::new(source),
            };
            let acquisition = STEREO.with_borrow_mut(|slot| {
                if slot.is_none() {
                    *slot = Some(lab_stereo(self.models, &self.sensor).map_err(sensing)?);
                }
                let stereo = slot.as_mut().expect("set above");
                acquire(
                    self.models,
                    compiled,
                    &mut data,
                    spec.modality,
                    spec.seed,
                    &self.models.world.draw_calibration_error(spec.calibration_seed),
                    &self.sensor,
                    stereo,
                    false,
                )
                .map_err(sensing)
            })?;
            Ok(Arc::new(Sensed {
                cloud: acquisition.cloud.clone(),
                sense_ms: acquisition.sense_ms,
                acquisition,
            }))
        })
        .clone()
    }

    fn plan(
        &self,
        cache: &SceneCache,
        spec: &TrialSpec,
        sensed: &Sensed,
    ) -> Result<Arc<GraspPlan>, PlanFailure> {
        let key = (
            spec.modality,
            spec.repetition,
            spec.planner.clone(),
            other_hand(spec, &self.models.gripper).map(str::to_string),
        );
        let cell = cache
            .plans
            .get(&key)
            .ok_or_else(|| PlanFailure::Harness(unknown(spec)))?;
        cell.get_or_init(|| {
            let gripper = self.gripper_of(spec).map_err(PlanFailure::Harness)?;
            if let Some(external) = self.external.get(&spec.planner) {
                // What the built-in planners are told: the laser's table is known (z = 0).
                let context = PlanContext {
                    table: (spec.modality == Modality::Laser).then_some(PlaneRecord {
                        normal: Vector3::z(),
                        offset: 0.0,
                    }),
                };
                return external
                    .plan_in(&sensed.cloud, &gripper, &context)
                    .map(Arc::new)
                    .map_err(|e| PlanFailure::Planner(e.to_string()));
            }
            let made = match (&self.factory, self.builtin_settings(spec)) {
                (Some(f), _) => f(&spec.planner, spec.modality),
                (None, Some(settings)) => {
                    let (builtin, settings) = settings.map_err(PlanFailure::Harness)?;
                    planner_by_name(&builtin, settings)
                }
                (None, None) => None,
            };
            let planner = made.ok_or_else(|| {
                PlanFailure::Harness(CampaignError::UnknownPlanner {
                    planner: spec.planner.clone(),
                    known: PLANNER_NAMES.join(", "),
                })
            })?;
            planner.plan(&sensed.cloud, &gripper).map(Arc::new).map_err(|e| {
                PlanFailure::Harness(CampaignError::Planner {
                    planner: spec.planner.clone(),
                    source: Arc::new(e),
                })
            })
        })
        .clone()
    }

    /// The plan of a trial, any failure as an error (for the figures).
    pub(crate) fn plan_or_error(
        &self,
        cache: &SceneCache,
        spec: &TrialSpec,
        sensed: &Sensed,
    ) -> Result<Arc<GraspPlan>, CampaignError> {
        self.plan(cache, spec, sensed).map_err(|e| match e {
            PlanFailure::Harness(e) => e,
            PlanFailure::Planner(detail) => CampaignError::PlannerFailed {
                planner: spec.planner.clone(),
                detail,
            },
        })
    }

    /// Senses and plans everything `trials` need, in parallel over distinct scenes, modalities and
    /// planners, so that trials later find their cloud and plan ready instead of waiting for one
    /// another. Optional (each trial would otherwise fill the caches itself); the results are the
    /// same either way. What it computes stays cached until the trials of its scene have started,
    /// so memory grows with the scenes of `trials`: for small campaigns and tests (`graspsim
    /// campaign` does not call it). A panic here is swallowed: the trial that needs the value
    /// meets it again inside the campaign runner, which records it as `crashed`.
    pub fn prepare(&self, trials: &[TrialSpec], threads: usize) {
        use rayon::prelude::*;
        type First = (String, Modality, u32, String, Option<String>);
        let mut firsts: BTreeMap<First, &TrialSpec> = BTreeMap::new();
        for t in trials {
            let hand = other_hand(t, &self.models.gripper).map(str::to_string);
            firsts
                .entry((
                    t.scene_name.clone(),
                    t.modality,
                    t.repetition,
                    t.planner.clone(),
                    hand,
                ))
                .or_insert(t);
        }
        let work: Vec<&TrialSpec> = firsts.into_values().collect();
        let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
            return;
        };
        let quiet = |f: &mut dyn FnMut()| {
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
        };
        pool.install(|| {
            // Sensing first (one per scene, modality and repetition), then the plans.
            let mut sensing: Vec<&TrialSpec> = Vec::new();
            for t in &work {
                if !sensing.iter().any(|s| {
                    (s.scene_name == t.scene_name) && s.modality == t.modality && s.repetition == t.repetition
                }) {
                    sensing.push(t);
                }
            }
            sensing.par_iter().for_each(|t| {
                quiet(&mut || {
                    if let Ok(cache) = self.cache(t, false)
                        && let Ok(c) = self.scene(&cache, t)
                    {
                        let _ = self.sensed(&cache, t, &c);
                    }
                })
            });
            work.par_iter().for_each(|t| {
                quiet(&mut || {
                    if let Ok(cache) = self.cache(t, false)
                        && let Ok(c) = self.scene(&cache, t)
                        && let Ok(s) = self.sensed(&cache, t, &c)
                    {
                        let _ = self.plan(&cache, t, &s);
                    }
                })
            });
        });
    }

    /// Pictures of one trial for people, into `dir`: the plan drawn on the cloud as in the paper's
    /// Fig. 6-8 (`<stem>_plan.png`), the left camera image with the planned grasp points and axis
    /// drawn on it (`<stem>_camera.png`), and for a robot trial the gripper at the object before
    /// lifting (`<stem>_pre_lift.png`: the trial run again, deterministic as in the campaign, and
    /// its state when the fingers stopped closing seen through the figure camera, with the planned
    /// grasp points drawn). Uses the cached cloud and plan (computed if needed). Returns the files
    /// written and, when a picture could not be drawn for a reason of the trial (its object not
    /// found, or the trial ended before the close), that reason.
    ///
    /// # Errors
    /// [`CampaignError`]: the trial's harness failed (scene, sensing, planner), or a figure could
    /// not be drawn or written.
    pub fn draw_trial_figures(
        &self,
        spec: &TrialSpec,
        dir: &std::path::Path,
        stem: &str,
    ) -> Result<TrialFigures, CampaignError> {
        let cache = self.cache(spec, false)?;
        let compiled = self.scene(&cache, spec)?;
        let sensed = self.sensed(&cache, spec, &compiled)?;
        let plan = self.plan_or_error(&cache, spec, &sensed)?;
        let gripper = self.gripper_of(spec)?;
        let figure = |path: &std::path::Path, e: crate::Error| CampaignError::Figure {
            path: path.to_path_buf(),
            source: Arc::new(e),
        };
        std::fs::create_dir_all(dir).map_err(|e| figure(dir, crate::Error::io(dir, e)))?;
        let mut figures = TrialFigures::default();
        let plan_path = dir.join(format!("{stem}_plan.png"));
        let labels = trial_figure_labels(
            &plan,
            &compiled,
            spec,
            &judged_frame(spec.modality, &sensed.acquisition),
        );
        crate::plan_figure::draw_plan_figure_with(&sensed.cloud, &plan, &gripper, &labels, &plan_path)
            .map_err(|e| figure(&plan_path, e))?;
        figures.written.push(plan_path);
        // The robot trial's pictures show its own hand.
        let compiled = if spec.kind == TrialKind::Robot {
            self.hand_scene(&cache, spec, &compiled)?
        } else {
            compiled
        };
        let mut data = crate::exec::settle::settled_data(&compiled, &self.exec.home_q, 0.3)
            .map_err(|source| CampaignError::Settle { source })?;
        let (w, h) = (self.models.world.stereo.width, self.models.world.stereo.height);
        let camera_path = dir.join(format!("{stem}_camera.png"));
        let grasps: Vec<&ObjectPlan> = plan.objects.iter().collect();
        render_with_grasps(&mut data, "stereo_left", w, h, &grasps, &camera_path)?;
        figures.written.push(camera_path);
        if spec.kind != TrialKind::Robot {
            return Ok(figures);
        }
        let Some(object) = match_object(&plan.objects, &compiled.scene, &spec.object) else {
            figures.skipped = Some(format!(
                "no pre-lift picture: {} was not found in the cloud",
                spec.object
            ));
            return Ok(figures);
        };
        let result = self.execute(&compiled, object, spec, &gripper);
        let Some(q) = &result.pre_lift_qpos else {
            // The arm at the moment the trial ended (at home when it ended in planning), seen
            // through the same figure camera, named `<stem>_failure.png`.
            if result.final_qpos.len() == data.qpos().len() {
                data.qpos_mut().copy_from_slice(&result.final_qpos);
                data.qvel_mut().fill(0.0);
                data.forward();
                let failure_path = dir.join(format!("{stem}_failure.png"));
                render_with_grasps(
                    &mut data,
                    crate::world::FIGURE_CAMERA,
                    w,
                    h,
                    &[object],
                    &failure_path,
                )?;
                figures.written.push(failure_path);
            }
            figures.skipped = Some(format!(
                "no pre-lift picture: the trial ended in `{}` before the fingers closed ({}); the arm \
                 when it ended is in {stem}_failure.png",
                result.outcome, result.detail
            ));
            return Ok(figures);
        };
        if q.len() != data.qpos().len() {
            return Err(CampaignError::StateSize {
                found: q.len(),
                expected: data.qpos().len(),
            });
        }
        data.qpos_mut().copy_from_slice(q);
        data.qvel_mut().fill(0.0);
        data.forward();
        let pre_lift_path = dir.join(format!("{stem}_pre_lift.png"));
        render_with_grasps(
            &mut data,
            crate::world::FIGURE_CAMERA,
            w,
            h,
            &[object],
            &pre_lift_path,
        )?;
        figures.written.push(pre_lift_path);
        Ok(figures)
    }

    /// The robot part of a trial: `object`'s planned grasp executed by `gripper` on the scene's
    /// model compiled with that hand.
    fn execute(
        &self,
        compiled: &CompiledScene,
        object: &ObjectPlan,
        spec: &TrialSpec,
        gripper: &crate::grasp::GripperSpec,
    ) -> crate::exec::robot_trial::TrialResult {
        execute_grasp_indexed(
            &compiled.model,
            &compiled.robot,
            &object.grasp,
            &format!("obj_{}", spec.object),
            gripper,
            &self.exec,
        )
    }

    /// Runs one trial. Never panics on its own account; a harness failure becomes `crashed`.
    /// Counts the trial as started for its scene's cache (see the module docs).
    pub fn run(&self, spec: &TrialSpec) -> TrialRecord {
        match self.try_run(spec) {
            Ok(record) => record,
            Err(e) => TrialRecord::crashed(spec, &e.to_string()),
        }
    }

    fn try_run(&self, spec: &TrialSpec) -> Result<TrialRecord, CampaignError> {
        let cache = self.cache(spec, true)?;
        let compiled = self.scene(&cache, spec)?;
        let sensed = self.sensed(&cache, spec, &compiled)?;
        let plan = match self.plan(&cache, spec, &sensed) {
            Ok(plan) => plan,
            Err(PlanFailure::Harness(e)) => return Err(e),
            Err(PlanFailure::Planner(message)) => {
                let mut record =
                    TrialRecord::new(spec, Outcome::PlannerError).with_sensing(&sensed.acquisition);
                record.sense_ms = Some(sensed.sense_ms);
                return Ok(record.with_detail(&message));
            }
        };
        let target = compiled
            .scene
            .object(&spec.object)
            .ok_or_else(|| CampaignError::NoObject {
                scene: spec.scene_name.clone(),
                object: spec.object.clone(),
            })?;
        let found = match_object(&plan.objects, &compiled.scene, &spec.object);
        let mut record = TrialRecord::new(spec, grasp_points_outcome(found.map(|o| &o.grasp)))
            .with_plan_timings(&plan.timings_ms);
        record.sense_ms = Some(sensed.sense_ms);
        record = record.with_sensing(&sensed.acquisition);
        let Some(object) = found else {
            return Ok(record.with_detail(&format!(
                "{} segments, none at {}",
                plan.objects.len(),
                spec.object
            )));
        };
        record = record.with_grasp(&object.grasp);
        // Table 2 judges what the point detection found: the object as this modality's cloud places
        // it (the stereo cloud carries the lab's calibration error, a property of the lab, not of
        // the grasp-point detection). The robot (Table 3) acts in the true world, uncorrected.
        // The fused cloud lies in the laser's frame (the stereo part registered onto it), so `both`
        // is judged there; the stereo cloud in its own calibrated frame.
        let frame = judged_frame(spec.modality, &sensed.acquisition);
        let optimal = self.optimal_grasps(&compiled, target, &spec.object, &frame)?;
        let judgement = judge_best(&object.grasp.p1, &object.grasp.p2, &optimal).ok_or_else(|| {
            CampaignError::NoOptimalGrasp {
                scene: compiled.scene.name.clone(),
                object: spec.object.clone(),
            }
        })?;
        record = record.with_judgement(&judgement);
        if spec.kind == TrialKind::GraspPoints {
            record.outcome = grasp_points_verdict(record.outcome, record.points_ok);
            return Ok(record);
        }
        let hand = self.hand_scene(&cache, spec, &compiled)?;
        let gripper = self.gripper_of(spec)?;
        let result = self.execute(&hand, object, spec, &gripper);
        record.outcome = result.outcome;
        record.lift_height_m = Some(result.lift_height_m);
        record.sim_time_s = Some(result.sim_time_s);
        record.mj_step_ms = Some(result.mj_step_ms);
        record.exec_ms = Some(result.wall_ms);
        if result.outcome != Outcome::Success {
            record.detail = result.detail;
        }
        Ok(record)
    }
}

/// The frame a modality's cloud places the world in (see `try_run`): the stereo cloud's own
/// calibrated frame, the laser's (the world) for laser and fused clouds.
fn judged_frame(modality: Modality, acquisition: &Acquisition) -> Iso3 {
    match modality {
        Modality::Stereo => acquisition.cloud_frame_error,
        Modality::Laser | Modality::Both => Iso3::identity(),
    }
}

/// The plan figure's labels of a trial: each plan object named by the scene instance it is
/// (by [`match_object`]; `object k+1` where none matches), and the target's optimal grasps in
/// the judged frame.
fn trial_figure_labels(
    plan: &GraspPlan,
    compiled: &CompiledScene,
    spec: &TrialSpec,
    frame: &Iso3,
) -> crate::plan_figure::FigureLabels {
    let mut labels = crate::plan_figure::FigureLabels {
        names: vec![String::new(); plan.objects.len()],
        optimal: Vec::new(),
    };
    for placed in &compiled.scene.objects {
        if let Some(found) = match_object(&plan.objects, &compiled.scene, &placed.instance)
            && let Some(k) = plan.objects.iter().position(|o| std::ptr::eq(o, found))
        {
            labels.names[k].clone_from(&placed.instance);
        }
    }
    let target = match_object(&plan.objects, &compiled.scene, &spec.object)
        .and_then(|found| plan.objects.iter().position(|o| std::ptr::eq(o, found)));
    if let (Some(k), Some((centre, axes, width_m))) = (target, compiled.optimal_grasp_world(&spec.object)) {
        labels.optimal.push((
            k,
            crate::plan_figure::OptimalMark {
                centre: frame * centre,
                axes: axes.iter().map(|a| frame.rotation * a).collect(),
                width_m,
            },
        ));
    }
    labels
}

/// The segment that is the named object: the plan object whose bounding-box centre is nearest
/// (in the table plane) to the object's true footprint centre, provided it is nearer to it than
/// to any other object of the scene and within the object's own size plus 3 cm.
pub(crate) fn match_object<'p>(
    objects: &'p [ObjectPlan],
    scene: &Scene,
    name: &str,
) -> Option<&'p ObjectPlan> {
    let target = scene.object(name)?;
    let flat = |p: &Point3| Vector3::new(p.x, p.y, 0.0);
    let truth = |o: &crate::world::PlacedObject| flat(&Point3::from(o.pose.translation.vector));
    let reach = target.spec.shape.half_extents().xy().norm() + 0.03;
    let best = objects
        .iter()
        .map(|o| (o, (flat(&o.centre) - truth(target)).norm()))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if best.1 > reach {
        return None;
    }
    let nearest_other = scene
        .objects
        .iter()
        .filter(|o| o.instance != name)
        .map(|o| (flat(&best.0.centre) - truth(o)).norm())
        .fold(f64::INFINITY, f64::min);
    (best.1 <= nearest_other).then_some(best.0)
}
