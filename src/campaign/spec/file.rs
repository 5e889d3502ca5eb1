//! The campaign file: its sections' types ([`CampaignSpec`] and its parts), how it is read, and
//! the checks of its values that serde cannot make ([`CampaignSpec::validate`]).

use crate::error::{Error, Result, parse_toml, read_text};
use crate::grasp::external::ExternalSpec;
use crate::grasp::planner::PLANNER_NAMES;
use crate::overrides::{Overrides, Target};
use crate::sensor::Modality;
use crate::validate::Check;
use crate::world::objects::{ObjectLibrary, check_object_name};
use crate::world::scene::PlacementDistribution;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One section (`[points]` or `[robot]`): which modalities and planners, how many repetitions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SectionSpec {
    /// Sensor modalities to run (default: `["both"]`).
    pub modalities: Vec<Modality>,
    /// Planner names (default: `["paper"]`): built-in ones ([`PLANNER_NAMES`]) or those the
    /// campaign's `[planners.NAME]` tables define.
    pub planners: Vec<String>,
    /// Repetitions of each (scene, object, modality, planner), each with its own sensing seed
    /// (default 1).
    pub repetitions: u32,
    /// `[robot]` only: the hands every robot trial runs with, by name (the default hand's name,
    /// `ottobock_calliper`, or a file `grippers/NAME.toml` of the models folder: see
    /// [`crate::campaign::grippers::resolve_gripper`]). Each robot trial is run once per gripper
    /// on the same cloud with the same seeds, its plan made for that hand. Default: none, every
    /// robot trial with the default hand (and no `gripper` column in `trials.csv`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub grippers: Vec<String>,
}

impl Default for SectionSpec {
    fn default() -> Self {
        SectionSpec {
            modalities: vec![Modality::Both],
            planners: vec!["paper".into()],
            repetitions: 1,
            grippers: Vec::new(),
        }
    }
}

/// The `[random]` section: seeded random placements of each object beside random neighbours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomSpec {
    /// The object library names to place, each in turn as the target (default: none).
    pub objects: Vec<String>,
    /// Random placements per target object (default 25).
    pub placements_per_object: u32,
    /// How many other objects (drawn from `objects`, distinct, never the target) stand beside
    /// the target, at most the number of other objects (default 1, or 0 when `objects` lists
    /// one object: [`RandomSpec::neighbour_count`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub neighbours: Option<usize>,
    /// The yaw range every object's yaw is drawn from, degrees, in the scene frame where yaw 90
    /// faces the sensors (default [`PAPER_YAW_DEG`], the paper's objects facing the sensors;
    /// `[-90, 90]` every direction). See [`PlacementDistribution`].
    pub yaw_deg: [f64; 2],
    /// The x range of the footprint centres drawn from, metres (default: models/world.toml's
    /// `[placement] x_m`; an override must lie inside it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_m: Option<[f64; 2]>,
    /// The y range likewise (default: `[placement] y_m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y_m: Option<[f64; 2]>,
}

/// The default yaw range of `[random]`, degrees: the paper's setting, objects facing the sensors
/// (scenes/paper/ turns them by up to 35 degrees either way from 90).
pub const PAPER_YAW_DEG: [f64; 2] = [55.0, 125.0];

impl RandomSpec {
    /// How many neighbours stand beside each target: `neighbours` where given, else 1, or 0
    /// when `objects` lists a single object (it has no other object to stand beside).
    pub fn neighbour_count(&self) -> usize {
        self.neighbours
            .unwrap_or(if self.objects.len() == 1 { 0 } else { 1 })
    }
}

impl Default for RandomSpec {
    fn default() -> Self {
        RandomSpec {
            objects: Vec::new(),
            placements_per_object: 25,
            neighbours: None,
            yaw_deg: PAPER_YAW_DEG,
            x_m: None,
            y_m: None,
        }
    }
}

impl RandomSpec {
    /// The distribution the placements are drawn from.
    pub fn distribution(&self) -> PlacementDistribution {
        PlacementDistribution {
            yaw_deg: self.yaw_deg,
            x_m: self.x_m,
            y_m: self.y_m,
        }
    }
}

/// The `[judge]` section: how the grasp points of a trial are judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JudgeSpec {
    /// A multiplier of every object's judge range (the distance a grasp may lie from the
    /// optimal grasp and still count); default 1. Finite and > 0.
    pub range_scale: f64,
}

impl Default for JudgeSpec {
    fn default() -> Self {
        JudgeSpec { range_scale: 1.0 }
    }
}

/// One or more `--set` overrides written in a campaign file: a string or an array of strings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OverrideTexts {
    /// One override (`"gripper.finger_friction*=0.7"`).
    One(String),
    /// Several, applied in order.
    Many(Vec<String>),
}

impl OverrideTexts {
    /// The texts, in order.
    pub fn texts(&self) -> Vec<String> {
        match self {
            OverrideTexts::One(s) => vec![s.clone()],
            OverrideTexts::Many(v) => v.clone(),
        }
    }
}

/// One parameter of a sensitivity study: the campaign runs once with `low` and once with `high`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivityParameter {
    /// What is varied, for tables and the chart (`"hand depth ±10 mm"`).
    pub label: String,
    /// The override(s) of the low run (`--set` syntax, see [`crate::overrides`]).
    pub low: OverrideTexts,
    /// The override(s) of the high run.
    pub high: OverrideTexts,
}

impl SensitivityParameter {
    /// The label as a file-name slug: lower-case ASCII letters and digits, runs of anything else
    /// one `-` (`"hand depth ±10 mm"` → `hand-depth-10-mm`).
    pub fn slug(&self) -> String {
        let mut out = String::new();
        for c in self.label.chars() {
            if c.is_ascii_alphanumeric() {
                out.push(c.to_ascii_lowercase());
            } else if !out.ends_with('-') {
                out.push('-');
            }
        }
        out.trim_matches('-').to_string()
    }
}

/// The `[sensitivity]` section: parameters, each run at a low and a high value beside the base
/// campaign (see `graspsim campaign`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivitySpec {
    /// The parameters, in the order they run.
    pub parameters: Vec<SensitivityParameter>,
}

/// A built-in planner with some of its settings changed (`[planners.NAME] builtin = "paper"`,
/// `settings = { "points.require_supported_edges" = false }`): a variant, run beside the
/// built-ins on identical trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerVariant {
    /// The built-in planner it varies (one of [`PLANNER_NAMES`]).
    pub builtin: String,
    /// Dotted keys into the planner's settings ([`crate::grasp::planner::PlannerSettings`] as
    /// TOML) with their values, set on top of the campaign's settings for the trial's modality
    /// (see [`crate::campaign::trial_runner::planner_settings_for`]); nested tables are read as
    /// dotted keys (see [`crate::grasp::planner::dotted_settings`]). Default: none (the built-in).
    #[serde(default)]
    pub settings: toml::Table,
}

impl PlannerVariant {
    /// The settings as (dotted key, value), in order.
    pub fn keys(&self) -> Vec<(String, toml::Value)> {
        crate::grasp::planner::dotted_settings(&self.settings)
    }
}

/// A `[planners.NAME]` table: a variant of a built-in planner (the table has `builtin`) or an
/// external planner (otherwise).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PlannerDef {
    /// `builtin = "paper"` with `settings`.
    Variant(PlannerVariant),
    /// `command = [...]`: an external planner (docs/planner-protocol.md).
    External(ExternalSpec),
}

impl<'de> Deserialize<'de> for PlannerDef {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let table = toml::Table::deserialize(d)?;
        let variant = table.contains_key("builtin");
        let value = toml::Value::Table(table);
        if variant {
            value
                .try_into()
                .map(PlannerDef::Variant)
                .map_err(|e: toml::de::Error| D::Error::custom(e.message()))
        } else {
            value
                .try_into()
                .map(PlannerDef::External)
                .map_err(|e: toml::de::Error| D::Error::custom(e.message()))
        }
    }
}

/// A campaign file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Campaign name (the default output folder is `results/<name>/`).
    pub name: String,
    /// Campaign seed; every trial seed is derived from it (see [`crate::campaign::seed`]).
    pub seed: u64,
    /// What the campaign is for (free text).
    #[serde(default)]
    pub description: String,
    /// Explicit scene files, relative to the campaign file; every object in them is a target.
    #[serde(default)]
    pub scenes: Vec<PathBuf>,
    /// Grasp-point trials (Table 2), if any.
    #[serde(default)]
    pub points: Option<SectionSpec>,
    /// Robot trials (Table 3), if any.
    #[serde(default)]
    pub robot: Option<SectionSpec>,
    /// Random placements, if any.
    #[serde(default)]
    pub random: Option<RandomSpec>,
    /// Per-object notes for the report's "where the simulation disagrees" section, by object
    /// name (every key an object of the library, or `NOTES_OVERALL` for the overall rows).
    #[serde(default)]
    pub notes: BTreeMap<String, String>,
    /// How grasp points are judged (default: every object's own range).
    #[serde(default)]
    pub judge: JudgeSpec,
    /// Parameters to rerun the campaign with at a low and a high value, if any.
    #[serde(default)]
    pub sensitivity: Option<SensitivitySpec>,
    /// External planners and variants of the built-in ones by name (`[planners.NAME]`), usable
    /// in the sections' `planners`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub planners: BTreeMap<String, PlannerDef>,
}

impl CampaignSpec {
    /// Reads and validates a campaign file.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read, [`Error::Invalid`] naming the file and the field
    /// when it does not parse or fails [`CampaignSpec::validate`].
    pub fn load(path: &Path) -> Result<CampaignSpec> {
        let text = read_text(path)?;
        CampaignSpec::from_toml_str(path, &text)
    }

    /// Parses and validates a campaign file's text; `path` only names the file in errors.
    /// [`CampaignSpec::load`] is this on the file's contents.
    ///
    /// # Errors
    /// As [`CampaignSpec::load`], less the I/O errors.
    pub fn from_toml_str(path: &Path, text: &str) -> Result<CampaignSpec> {
        let spec: CampaignSpec = parse_toml(path, text)?;
        spec.validate(path)?;
        Ok(spec)
    }

    /// As [`CampaignSpec::load`], with the `campaign.` overrides of `overrides` applied to the
    /// document before it is deserialised and validated (other keys are ignored here).
    ///
    /// # Errors
    /// As [`CampaignSpec::load`]; an override that does not fit is an [`Error::Invalid`] naming
    /// the file and the key.
    pub fn load_with(path: &Path, overrides: &Overrides) -> Result<CampaignSpec> {
        overrides.load(path, |t| *t == Target::Campaign, CampaignSpec::validate)
    }

    /// The external planners with their commands resolved against the folder of `spec_path`
    /// (the campaign file).
    pub fn external_planners(&self, spec_path: &Path) -> BTreeMap<String, ExternalSpec> {
        let base = spec_path.parent().unwrap_or_else(|| Path::new(""));
        self.planners
            .iter()
            .filter_map(|(name, def)| match def {
                PlannerDef::External(spec) => Some((name.clone(), spec.resolved_against(base))),
                PlannerDef::Variant(_) => None,
            })
            .collect()
    }

    /// The variants of built-in planners by name.
    pub fn planner_variants(&self) -> BTreeMap<String, PlannerVariant> {
        self.planners
            .iter()
            .filter_map(|(name, def)| match def {
                PlannerDef::Variant(v) => Some((name.clone(), v.clone())),
                PlannerDef::External(_) => None,
            })
            .collect()
    }

    /// Checks what serde cannot: a name that is a plain file name (see
    /// `Check::plain_name`), at least one section with modalities, planners and repetitions, at
    /// least one scene source, no duplicate entries, every planner built in or defined under
    /// `[planners]` (and none defined twice, each with a command), object names in `[random]` and
    /// `[notes]` that can be object names, a random section whose neighbours can be drawn, and
    /// counts whose product stays within [`MAX_TRIALS`]. Whether the objects exist is
    /// `CampaignSpec::check_objects`'s question (it needs the models).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` and the offending field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let c = Check::new(path);
        // The default output folder is `results/<name>`: the name must not lead elsewhere.
        c.plain_name("name", &self.name)?;
        if self.points.is_none() && self.robot.is_none() {
            return Err(Error::invalid(
                path,
                "points",
                "a [points] or a [robot] section (found neither)",
            ));
        }
        for (field, section) in [("points", &self.points), ("robot", &self.robot)] {
            let Some(section) = section else { continue };
            if section.modalities.is_empty() {
                return Err(Error::invalid(
                    path,
                    format!("{field}.modalities"),
                    "at least one modality",
                ));
            }
            if let Some(m) = first_duplicate(section.modalities.iter().map(|m| m.as_str())) {
                return Err(Error::invalid(
                    path,
                    format!("{field}.modalities"),
                    format!("`{m}` listed twice"),
                ));
            }
            if section.planners.is_empty() {
                return Err(Error::invalid(
                    path,
                    format!("{field}.planners"),
                    "at least one planner",
                ));
            }
            if let Some(p) = section.planners.iter().find(|p| p.trim().is_empty()) {
                return Err(Error::invalid(
                    path,
                    format!("{field}.planners"),
                    format!("a planner name, found {p:?}"),
                ));
            }
            if let Some(p) = first_duplicate(section.planners.iter().map(String::as_str)) {
                return Err(Error::invalid(
                    path,
                    format!("{field}.planners"),
                    format!("`{p}` listed twice"),
                ));
            }
            if let Some(p) = section
                .planners
                .iter()
                .find(|p| !PLANNER_NAMES.contains(&p.as_str()) && !self.planners.contains_key(*p))
            {
                return Err(Error::invalid(
                    path,
                    format!("{field}.planners"),
                    format!(
                        "a built-in planner ({}) or one defined as [planners.{p}], found `{p}`",
                        PLANNER_NAMES.join(", ")
                    ),
                ));
            }
            c.count(
                &format!("{field}.repetitions"),
                u64::from(section.repetitions),
                1,
                MAX_TRIALS,
            )?;
            if field == "points" && !section.grippers.is_empty() {
                return Err(Error::invalid(
                    path,
                    "points.grippers",
                    "grippers under [robot] only (grasp-point trials plan with the default hand)",
                ));
            }
            for (i, g) in section.grippers.iter().enumerate() {
                c.plain_name(&format!("{field}.grippers[{i}]"), g)?;
            }
            if let Some(g) = first_duplicate(section.grippers.iter().map(String::as_str)) {
                return Err(Error::invalid(
                    path,
                    format!("{field}.grippers"),
                    format!("`{g}` listed twice"),
                ));
            }
        }
        for (name, external) in &self.planners {
            if PLANNER_NAMES.contains(&name.as_str()) {
                return Err(Error::invalid(
                    path,
                    format!("planners.{name}"),
                    "a name other than a built-in planner's",
                ));
            }
            if name.trim().is_empty() || name.contains([',', '"', '\n']) {
                return Err(Error::invalid(
                    path,
                    format!("planners.{name}"),
                    "a planner name without commas, quotes or line breaks",
                ));
            }
            match external {
                PlannerDef::External(external) => {
                    if let Some((field, expected)) = external.check() {
                        return Err(Error::invalid(path, format!("planners.{name}.{field}"), expected));
                    }
                }
                PlannerDef::Variant(v) => {
                    if !PLANNER_NAMES.contains(&v.builtin.as_str()) {
                        return Err(Error::invalid(
                            path,
                            format!("planners.{name}.builtin"),
                            format!(
                                "a built-in planner ({}), found `{}`",
                                PLANNER_NAMES.join(", "),
                                v.builtin
                            ),
                        ));
                    }
                    // Against the settings of every modality (they differ only in the table model).
                    for modality in Modality::ALL {
                        crate::campaign::trial_runner::planner_settings_for(modality)
                            .with_dotted(&v.keys())
                            .map_err(|(key, expected)| {
                                Error::invalid(path, format!("planners.{name}.settings.{key}"), expected)
                            })?;
                    }
                }
            }
        }
        c.at("judge").positive("range_scale", self.judge.range_scale)?;
        if let Some(sensitivity) = &self.sensitivity {
            validate_sensitivity(sensitivity, path)?;
        }
        if let Some(s) = first_duplicate(self.scenes.iter().map(|s| s.to_str().unwrap_or(""))) {
            return Err(Error::invalid(path, "scenes", format!("`{s}` listed twice")));
        }
        match &self.random {
            None if self.scenes.is_empty() => {
                return Err(Error::invalid(
                    path,
                    "scenes",
                    "at least one scene file or a [random] section",
                ));
            }
            None => {}
            Some(random) => {
                random.distribution().check(&c.at("random"), None)?;
                if random.objects.is_empty() && self.scenes.is_empty() {
                    return Err(Error::invalid(path, "random.objects", "at least one object"));
                }
                if let Some(o) = first_duplicate(random.objects.iter().map(String::as_str)) {
                    return Err(Error::invalid(
                        path,
                        "random.objects",
                        format!("`{o}` listed twice"),
                    ));
                }
                for (i, o) in random.objects.iter().enumerate() {
                    check_object_name(&c, &format!("random.objects[{i}]"), o)?;
                }
                if !random.objects.is_empty() {
                    c.count(
                        "random.placements_per_object",
                        u64::from(random.placements_per_object),
                        1,
                        MAX_TRIALS,
                    )?;
                }
                if !random.objects.is_empty() && random.neighbour_count() >= random.objects.len() {
                    return Err(Error::invalid(
                        path,
                        "random.neighbours",
                        format!(
                            "fewer neighbours than objects ({} objects, so at most {}; leave it out \
                             for the default, 1, or 0 with a single object), found {}",
                            random.objects.len(),
                            random.objects.len() - 1,
                            random.neighbour_count()
                        ),
                    ));
                }
            }
        }
        for name in self.notes.keys() {
            check_object_name(&c, &format!("notes.{name}"), name)?;
        }
        let least = self.least_trials();
        if least > u128::from(MAX_TRIALS) {
            let field = if self.random.as_ref().is_some_and(|r| !r.objects.is_empty()) {
                "random.placements_per_object"
            } else {
                "scenes"
            };
            return Err(c.fail(
                field,
                format!(
                    "a campaign of at most {MAX_TRIALS} trials (the whole trial list is made before the \
                     first trial runs), found at least {least}: scene targets x modalities x planners x \
                     repetitions per section"
                ),
            ));
        }
        Ok(())
    }

    /// The fewest trials the campaign can expand to, from the file alone: every scene file has at
    /// least one target (the exact count is known once the scenes are read, see [`expand`]).
    /// Computed without overflow for any counts a file can hold.
    ///
    /// [`expand`]: crate::campaign::spec::expand
    pub fn least_trials(&self) -> u128 {
        let random = self.random.as_ref().map_or(0, |r| {
            r.objects.len() as u128 * u128::from(r.placements_per_object)
        });
        self.trials_for_targets(self.scenes.len() as u128 + random)
    }

    /// The trials of `targets` (scene, target object) pairs crossed with each section's
    /// modalities, planners and repetitions.
    pub(super) fn trials_for_targets(&self, targets: u128) -> u128 {
        [&self.points, &self.robot]
            .into_iter()
            .flatten()
            .map(|s| {
                targets
                    * s.modalities.len() as u128
                    * s.planners.len() as u128
                    * u128::from(s.repetitions)
                    * s.grippers.len().max(1) as u128
            })
            .sum()
    }

    /// Checks the campaign against the object library: every object of `[random] objects` and
    /// every object named in `[notes]` (but [`NOTES_OVERALL`]) is one of the library's (scene files are checked when
    /// they are read, by [`Scene::load`]).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path`, the field and the library's objects.
    ///
    /// [`Scene::load`]: crate::world::Scene::load
    pub(crate) fn check_objects(&self, path: &Path, library: &ObjectLibrary) -> Result<()> {
        let unknown = |field: String, name: &str| {
            Error::invalid(
                path,
                field,
                format!(
                    "one of the library's objects ({}; {}), found `{name}`",
                    library.names_by_number().join(", "),
                    library.dir.display()
                ),
            )
        };
        if let Some(random) = &self.random {
            for (i, o) in random.objects.iter().enumerate() {
                if library.get(o).is_none() {
                    return Err(unknown(format!("random.objects[{i}]"), o));
                }
            }
        }
        for name in self.notes.keys() {
            if name != NOTES_OVERALL && library.get(name).is_none() {
                return Err(unknown(format!("notes.{name}"), name));
            }
        }
        Ok(())
    }
}

/// The `[notes]` key of the note on the overall rows of the report (not an object).
pub(crate) const NOTES_OVERALL: &str = "Overall";

/// The most trials a campaign may expand to: one million. The whole trial list is made before
/// the first trial runs (so every scene is read and checked up front and the rows come out in a
/// stable order); at a few hundred bytes a trial this bounds the list to a few hundred MB, and at
/// a second or more a trial a million trials is already weeks of computing on one machine.
pub const MAX_TRIALS: u64 = 1_000_000;

/// At least one parameter; labels non-empty with distinct slugs; every override parses.
fn validate_sensitivity(sensitivity: &SensitivitySpec, path: &Path) -> Result<()> {
    if sensitivity.parameters.is_empty() {
        return Err(Error::invalid(
            path,
            "sensitivity.parameters",
            "at least one parameter",
        ));
    }
    let mut slugs = BTreeSet::new();
    for (i, p) in sensitivity.parameters.iter().enumerate() {
        let field = format!("sensitivity.parameters[{i}]");
        let slug = p.slug();
        if slug.is_empty() {
            return Err(Error::invalid(
                path,
                format!("{field}.label"),
                format!("a label with a letter or digit, found {:?}", p.label),
            ));
        }
        if !slugs.insert(slug.clone()) {
            return Err(Error::invalid(
                path,
                format!("{field}.label"),
                format!(
                    "distinct labels; {:?} gives the folder name `{slug}` of an earlier one",
                    p.label
                ),
            ));
        }
        for (side, texts) in [("low", &p.low), ("high", &p.high)] {
            let texts = texts.texts();
            if texts.is_empty() {
                return Err(Error::invalid(
                    path,
                    format!("{field}.{side}"),
                    "at least one override",
                ));
            }
            Overrides::parse(&texts).map_err(|e| {
                Error::invalid(
                    path,
                    format!("{field}.{side}"),
                    format!("a KEY=VALUE override: {e}"),
                )
            })?;
        }
    }
    Ok(())
}

/// The first value that occurs twice, if any.
pub(super) fn first_duplicate<'a>(items: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let mut seen = BTreeSet::new();
    items.into_iter().find(|item| !seen.insert(*item))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<CampaignSpec> {
        let path = Path::new("/tmp/c.toml");
        let spec: CampaignSpec = parse_toml(path, text)?;
        spec.validate(path)?;
        Ok(spec)
    }

    #[test]
    fn partial_sections_take_defaults() {
        let spec =
            parse("name = \"x\"\nseed = 1\nscenes = [\"a.toml\"]\n[robot]\nplanners = [\"centroid_axis\"]\n")
                .unwrap();
        let robot = spec.robot.unwrap();
        assert_eq!(robot.modalities, vec![Modality::Both]);
        assert_eq!(robot.repetitions, 1);
        assert!(spec.points.is_none());
    }

    #[test]
    fn unknown_fields_name_the_file() {
        let err = parse("name = \"x\"\nseed = 1\nscenes = [\"a.toml\"]\n[points]\nplaners = [\"p\"]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("/tmp/c.toml") && err.contains("planers"), "{err}");
    }

    #[test]
    fn bad_values_name_the_field() {
        let cases = [
            ("name = \"\"\nseed = 1\nscenes = [\"a\"]\n[points]\n", "name"),
            ("name = \"x\"\nseed = 1\nscenes = [\"a\"]\n", "points"),
            ("name = \"x\"\nseed = 1\n[points]\n", "scenes"),
            (
                "name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[points]\nrepetitions = 0\n",
                "points.repetitions",
            ),
            (
                "name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[robot]\nmodalities = []\n",
                "robot.modalities",
            ),
            (
                "name = \"x\"\nseed = 1\nscenes = [\"a\", \"a\"]\n[robot]\n",
                "scenes",
            ),
            (
                "name = \"x\"\nseed = 1\n[robot]\n[random]\nobjects = [\"A\"]\nneighbours = 1\n",
                "random.neighbours",
            ),
        ];
        for (text, field) in cases {
            let err = parse(text).unwrap_err().to_string();
            assert!(err.contains(&format!("`{field}`")), "{text:?}: {err}");
        }
        let err = parse("name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[points]\nmodalities = [\"sonar\"]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("sonar"), "{err}");
    }

    #[test]
    fn judge_and_sensitivity_sections_are_validated() {
        let head = "name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[points]\n";
        let spec = parse(head).unwrap();
        assert_eq!(spec.judge.range_scale, 1.0);
        assert!(spec.sensitivity.is_none());
        let spec = parse(&format!(
            "{head}[judge]\nrange_scale = 2.0\n[sensitivity]\nparameters = [{{ label = \"Friction ±30 %\", \
             low = \"gripper.finger_friction*=0.7\", high = [\"gripper.finger_friction*=1.3\", \"campaign.seed=2\"] }}]\n"
        ))
        .unwrap();
        assert_eq!(spec.judge.range_scale, 2.0);
        let p = &spec.sensitivity.unwrap().parameters[0];
        assert_eq!(p.slug(), "friction-30");
        assert_eq!(p.high.texts().len(), 2);
        let one = |label: &str, low: &str| {
            format!("{{ label = \"{label}\", low = \"{low}\", high = \"gripper.finger_friction*=2\" }}")
        };
        let cases = [
            (format!("{head}[judge]\nrange_scale = 0.0\n"), "judge.range_scale"),
            (format!("{head}[judge]\nrange_scale = nan\n"), "judge.range_scale"),
            (
                format!("{head}[sensitivity]\nparameters = []\n"),
                "sensitivity.parameters",
            ),
            (
                format!(
                    "{head}[sensitivity]\nparameters = [{}]\n",
                    one("a", "gripper.x-=1")
                ),
                "sensitivity.parameters[0].low",
            ),
            (
                format!(
                    "{head}[sensitivity]\nparameters = [{}, {}]\n",
                    one("A b", "gripper.x=1"),
                    one("a-B", "gripper.x=1")
                ),
                "sensitivity.parameters[1].label",
            ),
            (
                format!(
                    "{head}[sensitivity]\nparameters = [{}]\n",
                    one("±", "gripper.x=1")
                ),
                "sensitivity.parameters[0].label",
            ),
        ];
        for (text, field) in cases {
            let err = parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("`{field}`")), "{text:?}: {err}");
        }
    }

    #[test]
    fn external_planners_are_declared_checked_and_resolved() {
        let head = "name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[points]\nplanners = [\"paper\", \"py\"]\n";
        let spec = parse(&format!(
            "{head}[planners.py]\ncommand = [\"python3\", \"planners/p.py\"]\nenv = {{ MODE = \"fast\" }}\n"
        ))
        .unwrap();
        let resolved = spec.external_planners(Path::new("/camp/c.toml"));
        let py = &resolved["py"];
        assert_eq!(py.timeout_s, crate::grasp::external::DEFAULT_TIMEOUT_S);
        assert_eq!(py.env["MODE"], "fast");
        assert_eq!(resolved["py"].command, vec!["python3", "/camp/planners/p.py"]);
        let cases = [
            (head.to_string(), "points.planners"),
            (
                format!("{head}[planners.py]\ncommand = []\n"),
                "planners.py.command",
            ),
            (
                format!("{head}[planners.py]\ncommand = [\"x\"]\ntimeout_s = -1\n"),
                "planners.py.timeout_s",
            ),
            (
                format!("{head}[planners.py]\ncommand = [\"x\"]\n[planners.paper]\ncommand = [\"x\"]\n"),
                "planners.paper",
            ),
        ];
        for (text, field) in cases {
            let err = parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("`{field}`")), "{text:?}: {err}");
        }
        let err = parse(&format!("{head}[planners.py]\ncomand = [\"x\"]\n"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("comand"), "{err}");
    }

    #[test]
    fn planner_variants_are_declared_and_their_keys_checked() {
        let head = "name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[points]\nplanners = [\"paper\", \"v\"]\n";
        let spec = parse(&format!(
            "{head}[planners.v]\nbuiltin = \"paper\"\nsettings = {{ \"points.require_supported_edges\" = false }}\n"
        ))
        .unwrap();
        let v = &spec.planner_variants()["v"];
        assert_eq!(v.builtin, "paper");
        assert_eq!(v.keys()[0].0, "points.require_supported_edges");
        assert!(spec.external_planners(Path::new("c.toml")).is_empty());
        // Nested tables are dotted keys too.
        let nested = parse(&format!(
            "{head}[planners.v]\nbuiltin = \"paper\"\n[planners.v.settings.points]\nrequire_supported_edges = false\n"
        ))
        .unwrap();
        assert_eq!(nested.planner_variants()["v"].keys(), v.keys());
        for (more, field) in [
            ("builtin = \"nope\"\n", "planners.v.builtin"),
            (
                "builtin = \"paper\"\nsettings = { \"points.no_such_key\" = 1 }\n",
                "planners.v.settings.points.no_such_key",
            ),
            (
                "builtin = \"paper\"\nsettings = { \"points.require_supported_edges\" = \"yes\" }\n",
                "planners.v.settings.points.require_supported_edges",
            ),
        ] {
            let err = parse(&format!("{head}[planners.v]\n{more}"))
                .unwrap_err()
                .to_string();
            assert!(err.contains(&format!("`{field}`")), "{more:?}: {err}");
        }
        let err = parse(&format!(
            "{head}[planners.v]\nbuiltin = \"paper\"\nsetings = {{}}\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(err.contains("setings"), "{err}");
    }

    #[test]
    fn counts_are_bounded_without_overflow() {
        let head = "name = \"x\"\nseed = 1\nscenes = [\"a\", \"b\"]\n";
        let spec = parse(&format!(
            "{head}[points]\nmodalities = [\"laser\", \"both\"]\nrepetitions = 3\n[robot]\n"
        ))
        .unwrap();
        // 2 scenes x (2 modalities x 1 planner x 3 repetitions + 1 x 1 x 1).
        assert_eq!(spec.least_trials(), 14);
        let max = u32::MAX;
        for (text, field) in [
            (
                format!("{head}[points]\nrepetitions = {max}\n"),
                "points.repetitions",
            ),
            (format!("{head}[points]\nrepetitions = {MAX_TRIALS}\n"), "scenes"),
            (
                format!(
                    "{head}[robot]\nrepetitions = 1000\n[random]\nobjects = [\"A\", \"B\"]\nplacements_per_object = 1000\n"
                ),
                "random.placements_per_object",
            ),
        ] {
            let err = parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("`{field}`")), "{text:?}: {err}");
        }
        let mut spec = spec;
        if let Some(p) = spec.points.as_mut() {
            p.repetitions = max;
        }
        spec.random = Some(RandomSpec {
            objects: vec!["A".into(), "B".into()],
            placements_per_object: max,
            ..RandomSpec::default()
        });
        assert!(spec.least_trials() > u128::from(u64::MAX / 4));
    }

    #[test]
    fn names_are_plain_file_names() {
        for name in ["../../x", "/abs", "a/b", "..", " "] {
            let err = parse(&format!(
                "name = {name:?}\nseed = 1\nscenes = [\"a\"]\n[points]\n"
            ))
            .unwrap_err()
            .to_string();
            assert!(
                err.contains("`name`") && err.contains("plain file name"),
                "{name}: {err}"
            );
        }
        let err = parse("name = \"x\"\nseed = 1\nscenes = [\"a\"]\n[points]\n[notes]\n\"a/b\" = \"x\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("`notes.a/b`"), "{err}");
    }
}
