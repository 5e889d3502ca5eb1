//! The `graspsim` command line: campaign, merge, scene, scan, plan, segscore, reach, explain, report,
//! check, baseline, object.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Like `println!` on standard output, but a failed write is an error (`?` in the caller):
/// exit 2 for a full device, the SIGPIPE convention for a closed pipe (see `cli::stdout`).
macro_rules! outln {
    () => {
        $crate::cli::stdout("\n")?
    };
    ($($t:tt)*) => {
        $crate::cli::stdout(&format!("{}\n", format_args!($($t)*)))?
    };
}

/// Like `eprintln!`, but a failed write to standard error is ignored (there is nowhere left to
/// report it): never a panic.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

mod cli;

/// Plan grasps on unknown objects from single-view 2.5D point clouds (Richtsfeld & Vincze) and
/// test them in a headless MuJoCo world.
#[derive(Debug, Parser)]
#[command(name = "graspsim", version, about, long_about = None)]
struct Args {
    /// Directory of the models (objects, world, gripper, arm); default: `$GRASPSIM_MODELS`, else
    /// the shipped models embedded in the binary (`graspsim models export DIR` writes a copy).
    #[arg(long, global = true)]
    models: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a campaign of trials (the main job) and write trials.csv, summary.json, report.md and
    /// figures/ into the output directory. Without arguments: the paper's campaign
    /// (scenes/paper.toml, or the embedded copy when there is none) into results/paper/.
    Campaign {
        /// Campaign file (TOML); default: scenes/paper.toml when it exists here, else the paper
        /// campaign embedded in the binary.
        #[arg(long)]
        campaign: Option<PathBuf>,
        /// Output directory (default: results/<campaign name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Override the campaign's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Complete an interrupted campaign in --out without repeating or losing a trial.
        #[arg(long)]
        resume: bool,
        /// Replace the results of an earlier campaign in --out (without it, and without --resume,
        /// an existing trials.csv there is an error).
        #[arg(long, conflicts_with = "resume")]
        force: bool,
        /// Wall-clock seconds after which a still-running trial is recorded as `time_limit` and
        /// left behind (0: no limit).
        #[arg(long, default_value_t = 300.0)]
        trial_timeout_s: f64,
        /// Override a model or campaign value (repeatable, applied in order): KEY=VALUE sets,
        /// KEY*=FACTOR scales a number (or every number of an array), KEY+=DELTA adds. KEY is
        /// `gripper.<field>`, `world.<section>.<field>`, `objects.<Name or *>.<section>.<field>`
        /// or `campaign.<field>`, e.g. `--set gripper.finger_friction*=0.7`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Exit 1 when a planner's trials end in planner_error, crashed or time_limit for more
        /// than 1 in 10 of them (the warning is printed, and heads report.md, either way).
        #[arg(long)]
        strict: bool,
        /// Run only part K of N of the campaign (1 <= K <= N; whole scenes, dealt by a balanced
        /// order computed from the campaign): N such runs cover every trial once, and `graspsim
        /// merge` puts their folders together.
        #[arg(long, value_name = "K/N")]
        shard: Option<graspsim::campaign::Shard>,
        /// Refuse a campaign that names external planners (`[planners.NAME] command`): a
        /// campaign file from someone else then starts no program.
        #[arg(long)]
        no_external: bool,
    },
    /// Merge the results folders of a campaign's shards (`campaign --shard K/N`) into one, as a
    /// single run writes it.
    Merge {
        /// Output results folder.
        out: PathBuf,
        /// The shards' results folders (every K of 1..=N once).
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Replace the results already in OUT.
        #[arg(long)]
        force: bool,
    },
    /// Write a scene (arm, gripper, table, objects, lights, cameras, textures) as MuJoCo XML with
    /// its assets beside it.
    Scene {
        /// Scene file (TOML).
        file: PathBuf,
        /// Output MJCF file; texture PNGs are written into the same directory.
        #[arg(long)]
        mjcf: PathBuf,
    },
    /// Simulate a sensor on a scene and write the point cloud (PLY or PCD by extension) and
    /// CLOUD.json with quality figures beside it.
    Scan {
        /// Scene file (TOML).
        file: PathBuf,
        /// laser, stereo or both (stereo registered onto laser by ICP).
        #[arg(long, value_parser = ["laser", "stereo", "both"])]
        sensor: String,
        /// Output cloud (.ply or .pcd).
        #[arg(long)]
        out: PathBuf,
        /// Also write the rendered images, disparity and depth-error maps (PNG) into this directory.
        #[arg(long)]
        images: Option<PathBuf>,
        /// Seed of the sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also write the cloud with the simulator's ground-truth label of each point (binary PCD,
        /// FIELDS x y z label; 0 nothing/invalid/robot, 1 table, 2.. the scene's objects in scene
        /// order).
        #[arg(long)]
        labels: Option<PathBuf>,
    },
    /// Plan grasps on a point cloud file and write PLAN.json (and a figure).
    Plan {
        /// Input cloud (.ply or .pcd), any frame.
        cloud: PathBuf,
        /// Gripper file: a NAME.toml of models/grippers/ (with the URDF it names) or your own
        /// (default: the gripper world.toml names).
        #[arg(long)]
        gripper: Option<PathBuf>,
        /// Output plan (JSON); default: print to stdout.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also draw the plan (PNG) like the paper's Fig. 6-8.
        #[arg(long)]
        figure: Option<PathBuf>,
        /// Planner: paper (the paper's method), centroid_axis (simple baseline), or
        /// `exec:PROGRAM ARGS...` to run an external planner once through the JSON-lines protocol
        /// (docs/planner-protocol.md), e.g. `--planner exec:python3 examples/planners/centroid.py`
        /// (quote it when an argument starts with `-`).
        #[arg(long, default_value = "paper", num_args = 1..)]
        planner: Vec<String>,
        /// Seconds an `exec:` planner may take to reply.
        #[arg(long, default_value_t = graspsim::grasp::external::DEFAULT_TIMEOUT_S)]
        planner_timeout_s: f64,
        /// Also write the cloud with a per-point `label` field (binary PCD, x y z label, uint32;
        /// one point per point of CLOUD as stored): 0 removed or invalid, 1 table, 2.. the plan's
        /// objects in PLAN.json order. Built-in planners only.
        #[arg(long)]
        labels: Option<PathBuf>,
        /// Set one of the built-in planner's settings, KEY=VALUE: a dotted key into its settings
        /// (e.g. `points.require_supported_edges=true`; VALUE a TOML value). Repeatable; an
        /// unknown key is an error.
        #[arg(long = "planner-setting", value_name = "KEY=VALUE")]
        planner_setting: Vec<String>,
        /// The sensor origin X Y Z in the cloud's frame, metres, for a file whose VIEWPOINT is
        /// unset (a PLY, or PCL's default): the paper's segmentation triangulates in the
        /// sensor's view, so an unorganised cloud segments better with it.
        #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
        viewpoint: Option<Vec<f64>>,
    },
    /// Score per-point segmentation labels against ground truth: per object precision, recall,
    /// F1 and IoU, per scene over-/under-segmentation, weighted overlap (docs/segmentation.md).
    /// Without --pred, runs each --segmenter on each TRUTH cloud and scores it.
    Segscore {
        /// Clouds with a ground-truth `label` field (PCD).
        #[arg(required = true)]
        truth: Vec<PathBuf>,
        /// Predicted labels (PCD with a `label` field, e.g. from `plan --labels`) of the one TRUTH
        /// cloud's points, in the same order.
        #[arg(long)]
        pred: Option<PathBuf>,
        /// Segmenters to run: paper (the planner's segmentation), centroid_axis (the same front
        /// end), baseline (RANSAC plane + Euclidean clustering, PCL's tutorial). Repeatable.
        #[arg(long, default_values = ["paper", "baseline"])]
        segmenter: Vec<String>,
        /// Ground-truth label convention: graspsim (0 invalid, 1 table, 2.. objects) or osd
        /// (0 invalid, 1-9 table, 20-29 first object, 30-39 second, ...).
        #[arg(long, default_value = "graspsim", value_parser = ["graspsim", "osd"])]
        truth_labels: String,
        /// Gripper file given to the planner: a NAME.toml with the URDF it names (default: the
        /// gripper world.toml names).
        #[arg(long)]
        gripper: Option<PathBuf>,
        /// Write all scores (per object, per scene, summary) as JSON.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write each run's predicted labels as DIR/<scene>.<segmenter>.pcd.
        #[arg(long)]
        labels_dir: Option<PathBuf>,
        /// The sensor origin X Y Z in the clouds' frame, metres, for files whose VIEWPOINT is
        /// unset (PCL's default means unknown): the paper's segmentation triangulates in the
        /// sensor's view. The OSD clouds are in the camera's optical frame: `--viewpoint 0 0 0`.
        #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
        viewpoint: Option<Vec<f64>>,
        /// Also score labels made elsewhere: NAME=DIR reads DIR/<scene>.NAME.pcd (the naming of
        /// --labels-dir) for every TRUTH cloud and scores it as segmenter NAME. Repeatable.
        #[arg(long, value_name = "NAME=DIR")]
        pred_from: Vec<String>,
        /// A category of scenes for the per-category summary: NAME=SCENE,SCENE,... (file stems
        /// of TRUTH clouds, e.g. boxes=learn0,learn1). Repeatable; a scene may be in several.
        #[arg(long, value_name = "NAME=SCENES")]
        category: Vec<String>,
    },
    /// Map where the arm reaches: figures/reach.png and reach.json (per cell of the placement
    /// region, the fraction of approach directions the trial's planner plans collision-free), and
    /// whether the arm at home stays out of the sensors' view.
    Reach {
        /// Output directory.
        #[arg(long, default_value = "results/reach")]
        out: PathBuf,
        /// Cells along x and y (default 8 9).
        #[arg(long, num_args = 2, value_names = ["NX", "NY"])]
        cells: Option<Vec<usize>>,
        /// Home configuration of the arm, seven angles in radians (default: the trial's home).
        #[arg(long, num_args = 7, allow_negative_numbers = true)]
        home: Option<Vec<f64>>,
        /// The gripper on the flange: a name of models/grippers/ or a gripper file (default: the
        /// one world.toml names).
        #[arg(long)]
        gripper: Option<String>,
    },
    /// Explain one trial of a results directory: re-create it from run.json (same seeds: same
    /// cloud and plan), check it against its row of trials.csv (exit 1 when it differs), and print
    /// the optimal grasp and judge range, the object's points by sensor, the cutting slab, hull,
    /// centre and shifted centre, the edges with their distances, p1/p2, the gripper check's rolls
    /// and the judge's verdict; draw them as one PNG (top and side view).
    Explain {
        /// Results directory (holding trials.csv and run.json).
        dir: PathBuf,
        /// Trial index (the `trial` column of trials.csv).
        trial: usize,
        /// The picture (PNG); default: DIR/explain/trial_<TRIAL>.png.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Campaign file (default: the one run.json's command names, else scenes/paper.toml).
        #[arg(long)]
        campaign: Option<PathBuf>,
        /// Re-create the trial with one of the built-in planner's settings changed, KEY=VALUE (as
        /// `plan --planner-setting`); repeatable. The record then may differ from trials.csv.
        #[arg(long = "planner-setting", value_name = "KEY=VALUE")]
        planner_setting: Vec<String>,
    },
    /// Rebuild report.md, summary.json and figures/ of a results directory from its trials.csv.
    Report {
        /// Results directory.
        dir: PathBuf,
        /// Report a folder that lacks planned trials (an interrupted campaign): every table and
        /// figure of report.md is marked `partial: k of n trials`. Without it such a folder is
        /// refused.
        #[arg(long)]
        partial: bool,
    },
    /// Compare a results directory with a baseline: trial by trial (exact McNemar) when both ran
    /// the same campaign, seed and trials, else by counts (Fisher's exact); exit 1 when a rate
    /// regressed, 2 when a summary is malformed.
    Check {
        /// Results directory.
        dir: PathBuf,
        /// Baseline results directory (or its summary.json).
        #[arg(long)]
        baseline: PathBuf,
        /// Fail on any success lost (paired) or any lower rate (unpaired).
        #[arg(long)]
        exact: bool,
        /// Compare runs of different experiments anyway (another campaign, models, overrides,
        /// planners or seed: run.json's fingerprints), by counts; without it they are refused.
        #[arg(long)]
        across: bool,
    },
    /// The shipped models, embedded in the binary: `models export DIR` writes an editable copy
    /// (then use it with `--models DIR` or `GRASPSIM_MODELS=DIR`).
    Models {
        #[command(subcommand)]
        what: Export,
    },
    /// The shipped paper campaign (scenes/paper.toml and scenes/paper/), embedded in the binary:
    /// `scenes export DIR` writes DIR/paper.toml and DIR/paper/.
    Scenes {
        #[command(subcommand)]
        what: Export,
    },
    /// Mesh objects: write an object file from a mesh (`object import`), or print an object's
    /// values with a picture (`object show`).
    Object {
        #[command(subcommand)]
        action: ObjectCommand,
    },
    /// Grippers: models/grippers/NAME.urdf + NAME.toml (docs/formats.md).
    Gripper {
        #[command(subcommand)]
        action: GripperCommand,
    },
    /// Accept a run as the baseline on purpose: copy its trials.csv, summary.json, report.md,
    /// figures/ and run.json (with the reason) into --out.
    Baseline {
        /// Results directory of the run to accept.
        dir: PathBuf,
        /// Why (recorded as `baseline_reason` in run.json).
        #[arg(long)]
        reason: String,
        /// Baseline directory.
        #[arg(long, default_value = "results/baseline")]
        out: PathBuf,
        /// Replace a baseline of another experiment (another campaign or configuration).
        #[arg(long)]
        force: bool,
    },
}

/// Ends every external planner's process group, then dies of `signal` as it would have.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
extern "C" fn end_planners_and_die(signal: libc::c_int) {
    graspsim::grasp::process_group::kill_all();
    // SAFETY: restoring the default action and raising the signal again (async-signal-safe).
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
        libc::raise(signal);
    }
}

/// SIGINT, SIGTERM and SIGHUP end the external planners' process groups first (they are not in
/// graspsim's group, so a terminal's Ctrl-C does not reach them).
fn end_planners_on_signals() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: the handler only uses atomics, kill(2), signal(2) and raise(3).
        unsafe {
            libc::signal(signal, end_planners_and_die as *const () as libc::sighandler_t);
        }
    }
}

/// What to do with an embedded set of files.
#[derive(Debug, Subcommand)]
enum Export {
    /// Write an editable copy into DIR (created; refused when DIR already holds one of its files).
    Export {
        /// Target directory.
        dir: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum GripperCommand {
    /// Print a gripper's numbers and draw its hand (front and side view, open and closed, TCP and
    /// approach axis marked, collision shapes outlined), to check a gripper file before a campaign.
    Show {
        /// A gripper of the models (its name in models/grippers/) or a gripper file (NAME.toml
        /// with the URDF it names).
        gripper: String,
        /// The picture (PNG); default: NAME.png in the current folder.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
enum ObjectCommand {
    /// Write an object file for a mesh (OBJ with MTL and texture, STL or PLY), with everything
    /// derived from it (size, volume, convex parts, optimal grasp, judge range, optics defaults)
    /// and comments marking what to confirm. The same mesh gives the same file, byte for byte.
    Import {
        /// The mesh file (.obj, .stl or .ply), metres, z up.
        mesh: PathBuf,
        /// The object's name (letters, digits, `_`, `-`); the file is NAME in lower case + .toml.
        #[arg(long)]
        name: String,
        /// The object's mass, kg (default: the mesh volume times 400 kg/m³, to confirm).
        #[arg(long = "mass-kg")]
        mass_kg: Option<f64>,
        /// Folder of the object file (default: the models' objects/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing object file.
        #[arg(long)]
        force: bool,
    },
    /// Print an object of the library (size, mass, mesh, convex parts, optimal grasp, judge
    /// range, optics) and, with --figure, draw its top and side view.
    Show {
        /// The object's name.
        name: String,
        /// PNG to draw: the mesh's vertices, each convex part's outline, the optimal grasp.
        #[arg(long)]
        figure: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let code = run_main();
    // Planner processes left by workers still running (an abandoned trial) end with graspsim.
    graspsim::grasp::process_group::kill_all();
    code
}

fn run_main() -> ExitCode {
    end_planners_on_signals();
    graspsim::heap::keep_freed_memory();
    // MuJoCo's warnings to stderr (never MUJOCO_LOG.TXT), before any thread uses MuJoCo.
    graspsim::world::mjlog::install();
    let args = Args::parse();
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            say!("graspsim: error: {}", describe(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes on one line, `: ` between them, leaving out a cause whose message
/// the line already holds (graspsim's errors quote their source, as `{e:#}` would again).
fn describe(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// `--viewpoint X Y Z` as a point (three finite numbers).
fn parse_viewpoint(viewpoint: Option<&[f64]>) -> Result<Option<graspsim::math::Point3>> {
    match viewpoint {
        None => Ok(None),
        Some([x, y, z]) if [x, y, z].iter().all(|c| c.is_finite()) => {
            Ok(Some(graspsim::math::Point3::new(*x, *y, *z)))
        }
        Some(v) => anyhow::bail!("--viewpoint: expected three finite numbers X Y Z, found {v:?}"),
    }
}

fn run(args: Args) -> Result<ExitCode> {
    use graspsim::world::shipped;
    let flag = args.models;
    let models = || -> Result<shipped::ModelsSource> { Ok(shipped::find_models(flag.as_deref())?) };
    match args.command {
        Command::Models {
            what: Export::Export { dir },
        } => {
            let n = shipped::export(shipped::Shipped::Models, &dir)?;
            say!("wrote the {n} files of the shipped models into {}", dir.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Scenes {
            what: Export::Export { dir },
        } => {
            let n = shipped::export(shipped::Shipped::PaperScenes, &dir)?;
            say!(
                "wrote the paper campaign ({n} files) into {}: run it with `graspsim campaign --campaign {}`",
                dir.display(),
                dir.join("paper.toml").display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Scene { file, mjcf } => {
            let models = graspsim::world::Models::load(&models()?.dir).context("loading the models")?;
            cli::scene(&models, &file, &mjcf)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Scan {
            file,
            sensor,
            out,
            images,
            seed,
            labels,
        } => {
            let models = graspsim::world::Models::load(&models()?.dir).context("loading the models")?;
            cli::scan(
                &models,
                &file,
                &sensor,
                &out,
                images.as_deref(),
                seed,
                labels.as_deref(),
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan {
            cloud,
            gripper,
            out,
            figure,
            planner,
            planner_timeout_s,
            labels,
            planner_setting,
            viewpoint,
        } => {
            let gripper_path = match gripper {
                Some(g) => g,
                None => {
                    let dir = models()?.dir;
                    let world = graspsim::world::WorldConfig::load(&dir.join("world.toml"))?;
                    graspsim::grasp::GripperSpec::named_path(&dir, &world.arm.gripper)?
                }
            };
            let viewpoint = parse_viewpoint(viewpoint.as_deref())?;
            cli::plan(
                &cloud,
                &gripper_path,
                out.as_deref(),
                figure.as_deref(),
                &planner.join(" "),
                planner_timeout_s,
                labels.as_deref(),
                &planner_setting,
                viewpoint,
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Segscore {
            truth,
            pred,
            segmenter,
            truth_labels,
            gripper,
            out,
            labels_dir,
            viewpoint,
            pred_from,
            category,
        } => {
            let gripper_path = match gripper {
                Some(g) => g,
                None => {
                    let dir = models()?.dir;
                    let world = graspsim::world::WorldConfig::load(&dir.join("world.toml"))?;
                    graspsim::grasp::GripperSpec::named_path(&dir, &world.arm.gripper)?
                }
            };
            let viewpoint = parse_viewpoint(viewpoint.as_deref())?;
            cli::segscore(&cli::SegscoreArgs {
                truth: &truth,
                pred: pred.as_deref(),
                segmenters: &segmenter,
                convention: &truth_labels,
                gripper: &gripper_path,
                out: out.as_deref(),
                labels_dir: labels_dir.as_deref(),
                viewpoint,
                pred_from: &pred_from,
                categories: &category,
            })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Campaign {
            campaign,
            out,
            threads,
            seed,
            resume,
            force,
            trial_timeout_s,
            set,
            strict,
            shard,
            no_external,
        } => {
            // The options first: a bad value is refused before anything is read or written.
            let trial_timeout = cli::trial_timeout(trial_timeout_s)?;
            let overrides = graspsim::overrides::Overrides::parse(&set)?;
            let source = models()?;
            let campaign = match campaign {
                Some(c) => c,
                None => {
                    let here = PathBuf::from("scenes/paper.toml");
                    if here.is_file() {
                        here
                    } else {
                        let dir = shipped::materialise(shipped::Shipped::PaperScenes)?;
                        say!(
                            "no scenes/paper.toml here: running the paper campaign embedded in graspsim ({})",
                            dir.display()
                        );
                        dir.join("paper.toml")
                    }
                }
            };
            let args = cli::CampaignArgs {
                models_dir: source.dir,
                models_source: source.how,
                out,
                threads,
                seed,
                resume,
                force,
                trial_timeout,
                overrides,
                strict,
                shard,
                no_external,
            };
            // The models are leaked once per run inside: the workers may outlive the campaign
            // call (a hung trial is left behind), so the models live as long as the process.
            cli::campaign(&campaign, &args)
        }
        Command::Reach {
            out,
            cells,
            home,
            gripper,
        } => {
            let mut models = graspsim::world::Models::load(&models()?.dir).context("loading the models")?;
            if let Some(name) = gripper {
                models.gripper = cli::load_gripper(&models.dir, &name)?;
            }
            cli::reach(&models, &out, cells.as_deref(), home.as_deref())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Explain {
            dir,
            trial,
            out,
            json,
            campaign,
            planner_setting,
        } => cli::explain(&cli::ExplainArgs {
            dir: &dir,
            trial,
            out: out.as_deref(),
            json,
            campaign: campaign.as_deref(),
            planner_settings: &planner_setting,
            models_dir: &models()?.dir,
        }),
        Command::Merge { out, shards, force } => {
            cli::merge(&out, &shards, force)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Report { dir, partial } => {
            cli::report(&dir, partial)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Check {
            dir,
            baseline,
            exact,
            across,
        } => cli::check(&dir, &baseline, exact, across),
        Command::Baseline {
            dir,
            reason,
            out,
            force,
        } => {
            cli::baseline(&dir, &reason, &out, force)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Gripper { action } => match action {
            GripperCommand::Show { gripper, out } => {
                cli::gripper_show(&models()?.dir, &gripper, out.as_deref())?;
                Ok(ExitCode::SUCCESS)
            }
        },
        Command::Object { action } => {
            match action {
                ObjectCommand::Import {
                    mesh,
                    name,
                    mass_kg,
                    out,
                    force,
                } => {
                    let out = match out {
                        Some(o) => o,
                        None => models()?.dir.join("objects"),
                    };
                    cli::object_import(&mesh, &name, mass_kg, &out, force)?;
                }
                ObjectCommand::Show { name, figure } => {
                    let models =
                        graspsim::world::Models::load(&models()?.dir).context("loading the models")?;
                    cli::object_show(&models, &name, figure.as_deref())?;
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
