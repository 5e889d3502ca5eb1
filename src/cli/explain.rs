//! `graspsim explain DIR TRIAL [--out FILE] [--json] [--campaign FILE] [--planner-setting KEY=VALUE ...]`.

use anyhow::Result;
use std::path::Path;

/// What `graspsim explain` was asked for.
#[derive(Debug, Clone)]
pub struct ExplainArgs<'a> {
    /// The results directory.
    pub dir: &'a Path,
    /// The trial index (the `trial` column).
    pub trial: usize,
    /// `--out`: the picture (default `DIR/explain/trial_<TRIAL>.png`).
    pub out: Option<&'a Path>,
    /// `--json`: print JSON instead of text.
    pub json: bool,
    /// `--campaign`: the campaign file instead of the one run.json's command names.
    pub campaign: Option<&'a Path>,
    /// `--planner-setting KEY=VALUE` texts.
    pub planner_settings: &'a [String],
    /// The models directory.
    pub models_dir: &'a Path,
}

/// Explains one trial; exit 1 when the re-created record differs from its row of trials.csv.
pub fn explain(args: &ExplainArgs<'_>) -> Result<std::process::ExitCode> {
    use graspsim::report::explain::{ExplainOptions, default_figure_path, explain_trial};
    let mut keys = Vec::new();
    for text in args.planner_settings {
        let Some((key, value)) = text.split_once('=') else {
            anyhow::bail!("--planner-setting: expected KEY=VALUE, found `{text}`");
        };
        keys.push((
            key.trim().to_string(),
            graspsim::overrides::parse_value(value.trim()),
        ));
    }
    // A bad key fails here, before the trial is re-created.
    graspsim::grasp::planner::PlannerSettings::default()
        .with_dotted(&keys)
        .map_err(|(key, expected)| anyhow::anyhow!("--planner-setting {key}: expected {expected}"))?;
    let figure = args
        .out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| default_figure_path(args.dir, args.trial));
    let opts = ExplainOptions {
        models_dir: args.models_dir.to_path_buf(),
        campaign: args.campaign.map(Path::to_path_buf),
        planner_settings: keys,
    };
    let ex = explain_trial(args.dir, args.trial, &opts, &figure)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&ex.json)?);
    } else {
        print!("{}", ex.text);
    }
    if !ex.matches {
        eprintln!(
            "graspsim explain: the re-created trial {} DIFFERS from its row of {}/trials.csv: {}",
            args.trial,
            args.dir.display(),
            ex.differences.join("; ")
        );
        return Ok(std::process::ExitCode::from(1));
    }
    Ok(std::process::ExitCode::SUCCESS)
}
