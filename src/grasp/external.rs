//! Planners in any language: a long-lived child process spoken to in JSON lines over its
//! stdin/stdout (protocol 1, documented in `docs/planner-protocol.md` with the JSON Schema
//! `docs/planner-protocol.schema.json`).
//!
//! One request per line: `{"protocol": 1, "type": "plan", "id": N, "cloud": PATH,
//! "sensor_origin": [x, y, z] | null, "table": {"normal": [..], "offset": d} | null,
//! "gripper": {...}}`, where `PATH` is a binary PCD file graspsim wrote into a temporary folder
//! (the cloud's frame: the world frame for simulated clouds, z up, metres). One reply per line:
//! `{"protocol": 1, "id": N, "objects": [{"p1": [..], "p2": [..], "approach": [..] | "roll_deg":
//! r, "score": s?, "centre": [..]?}]}` or `{"protocol": 1, "id": N, "error": "message"}`.
//!
//! Each caller thread checks a process out of the planner's pool (started lazily) and puts it
//! back after a good reply; after any failure (exit, timeout, malformed or out-of-range reply)
//! the process is killed and the next request starts a fresh one. A failure is an
//! [`ExternalError`] with the reason and the first lines the process wrote to stderr meanwhile.
//! Each process leads its own process group and is killed with everything it started
//! ([`crate::grasp::process_group`]).

use crate::cloud::PointCloud;
use crate::grasp::gripper::{GripperSpec, HandPart, HandShape};
use crate::grasp::plan::{
    BoundingBox, Grasp, GraspPlan, InfeasibleReason, ObjectPlan, PlaneRecord, StageTimings,
};
use crate::grasp::planner::{GraspPlanner, PlanError, order_objects};
use crate::grasp::pose::AxisFrame;
use crate::grasp::process_group::{GroupChild, spawn_in_group};
use crate::math::{Iso3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The protocol version graspsim speaks; every message carries it as `"protocol"`.
pub(crate) const PROTOCOL_VERSION: u64 = 1;

/// Default time a planner may take for one reply, seconds (the paper's planner needs well under
/// one second per scene; 30 s leaves room for slow interpreters and model loading).
pub const DEFAULT_TIMEOUT_S: f64 = 30.0;

/// How many stderr lines of a failed request are kept for the trial's `detail`.
pub(crate) const STDERR_LINES: usize = 5;

/// Longest reply line accepted, bytes (a reply lists a few objects; 16 MiB is far beyond any
/// honest reply and bounds what a runaway process can make graspsim hold).
const MAX_LINE_BYTES: usize = 16 << 20;

/// A reply's contact point may lie at most this far beyond the cloud's bounding box, in units of
/// the gripper's maximum opening: a contact is on the object, and an object the hand can close on
/// lies within one opening of the points seen on it.
const REACH_IN_OPENINGS: f64 = 1.0;

/// An `approach` must be at least this much (as a fraction of its length) perpendicular to the
/// closing axis p1 → p2: the hand approaches across its closing axis, and a direction within
/// about 6° of that axis names no roll.
const MIN_PERPENDICULAR: f64 = 0.1;

/// An external planner as a campaign file declares it (`[planners.NAME]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalSpec {
    /// The program and its arguments (`["python3", "examples/planners/centroid.py"]`). In a
    /// campaign file, a relative argument that contains a `/` or names a file beside the
    /// campaign file is resolved against the campaign file's folder (`["python3", "planner.py"]`
    /// runs the planner.py beside it); any other argument is passed as written, and a bare
    /// program name is looked up on `PATH`.
    pub command: Vec<String>,
    /// Seconds the planner may take for one reply (default [`DEFAULT_TIMEOUT_S`]); finite, > 0,
    /// at most [`crate::validate::MAX_DURATION_S`].
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// Extra environment variables of the process (added to graspsim's own).
    #[serde(default)]
    pub env: BTreeMap<String, String>,
}

fn default_timeout() -> f64 {
    DEFAULT_TIMEOUT_S
}

impl ExternalSpec {
    /// A spec for `command` with the default timeout and no extra environment.
    pub fn new(command: Vec<String>) -> Self {
        ExternalSpec {
            command,
            timeout_s: DEFAULT_TIMEOUT_S,
            env: BTreeMap::new(),
        }
    }

    /// What is wrong with the spec, as (field, expected), if anything.
    pub fn check(&self) -> Option<(&'static str, String)> {
        if self.command.is_empty() || self.command[0].trim().is_empty() {
            return Some((
                "command",
                "a program and its arguments, e.g. [\"python3\", \"planner.py\"]".into(),
            ));
        }
        if let Err(expected) = crate::validate::duration_s(self.timeout_s, true) {
            return Some(("timeout_s", expected));
        }
        None
    }

    /// The program the command starts: its first word made absolute when it names a path, else
    /// the first executable file of that name on `PATH` (the word itself when none is found).
    pub fn resolved_program(&self) -> std::path::PathBuf {
        let program = Path::new(&self.command[0]);
        if self.command[0].contains('/') {
            return std::path::absolute(program).unwrap_or_else(|_| program.to_path_buf());
        }
        let path = std::env::var_os("PATH").unwrap_or_default();
        std::env::split_paths(&path)
            .map(|d| d.join(program))
            .find(|p| is_executable(p))
            .unwrap_or_else(|| program.to_path_buf())
    }

    /// The spec with its relative file arguments joined to `base` (a campaign file's folder),
    /// by one rule for every argument, the program included: a relative argument that contains
    /// a `/` or that names a file existing in `base` is taken relative to `base`; any other
    /// argument is passed as written (a bare program name such as `python3` is looked up on
    /// `PATH`, an option such as `--fast` stays an option).
    #[cfg(any(test, feature = "sim"))]
    pub(crate) fn resolved_against(&self, base: &Path) -> Self {
        let command = self
            .command
            .iter()
            .map(|a| {
                let p = Path::new(a);
                let beside = !a.is_empty() && base.join(p).is_file();
                if p.is_relative() && (a.contains('/') || beside) {
                    base.join(p).to_string_lossy().into_owned()
                } else {
                    a.clone()
                }
            })
            .collect();
        ExternalSpec {
            command,
            ..self.clone()
        }
    }
}

/// Whether `path` is a regular file someone may execute.
fn is_executable(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        path.is_file()
    }
}

/// Why an external planner gave no plan: the reason and the first stderr lines of the request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExternalError {
    /// What went wrong (`timed out after 2 s`, `malformed JSON reply: ...`).
    pub reason: String,
    /// The first lines the process wrote to stderr during the request (at most `STDERR_LINES`).
    pub stderr: Vec<String>,
}

impl std::fmt::Display for ExternalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.reason)?;
        if !self.stderr.is_empty() {
            write!(f, "; stderr: {}", self.stderr.join(" | "))?;
        }
        Ok(())
    }
}

impl std::error::Error for ExternalError {}

fn fail(reason: impl Into<String>) -> ExternalError {
    ExternalError {
        reason: reason.into(),
        stderr: Vec::new(),
    }
}

/// What graspsim knows about the scene beside the cloud.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanContext {
    /// The table plane when known (cloud frame); `None`: the planner finds it.
    pub table: Option<PlaneRecord>,
}

/// The stderr lines a process wrote since the current request began (the first few kept).
#[derive(Debug, Default)]
struct StderrLog {
    lines: Vec<String>,
}

/// One running planner process.
struct Worker {
    /// The planner process, leading its own process group (killed as a group).
    child: GroupChild,
    stdin: ChildStdin,
    replies: Receiver<std::io::Result<String>>,
    stderr: Arc<Mutex<StderrLog>>,
    stderr_thread: Option<JoinHandle<()>>,
}

impl Worker {
    fn start(spec: &ExternalSpec) -> Result<Worker, ExternalError> {
        let mut cmd = Command::new(&spec.command[0]);
        cmd.args(&spec.command[1..])
            .envs(&spec.env)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = spawn_in_group(&mut cmd)
            .map_err(|e| fail(format!("could not start `{}`: {e}", spec.command.join(" "))))?;
        let (Some(stdin), Some(stdout), Some(stderr_pipe)) = (
            child.child.stdin.take(),
            child.child.stdout.take(),
            child.child.stderr.take(),
        ) else {
            child.kill();
            return Err(fail("the process's pipes could not be opened"));
        };
        let (tx, replies) = channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            loop {
                let line = read_line_capped(&mut reader, MAX_LINE_BYTES);
                let end = !matches!(line, Ok(Some(_)));
                let sent = match line {
                    Ok(Some(l)) => tx.send(Ok(l)),
                    Ok(None) => break,
                    Err(e) => tx.send(Err(e)),
                };
                if end || sent.is_err() {
                    break;
                }
            }
        });
        let stderr = Arc::new(Mutex::new(StderrLog::default()));
        let log = stderr.clone();
        let stderr_thread = std::thread::spawn(move || {
            let reader = BufReader::new(stderr_pipe);
            for line in reader.split(b'\n') {
                let Ok(line) = line else { break };
                let mut log = log.lock().unwrap_or_else(|p| p.into_inner());
                if log.lines.len() < STDERR_LINES {
                    let text = String::from_utf8_lossy(&line);
                    log.lines.push(text.trim_end().chars().take(300).collect());
                }
            }
        });
        Ok(Worker {
            child,
            stdin,
            replies,
            stderr,
            stderr_thread: Some(stderr_thread),
        })
    }

    fn clear_stderr(&self) {
        self.stderr
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .lines
            .clear();
    }

    /// Kills the process and returns what it wrote to stderr during the request (waiting a moment
    /// for the pipe to drain).
    fn kill(mut self) -> Vec<String> {
        self.child.kill();
        if let Some(t) = self.stderr_thread.take() {
            let until = Instant::now() + Duration::from_millis(500);
            while !t.is_finished() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        std::mem::take(&mut self.stderr.lock().unwrap_or_else(|p| p.into_inner()).lines)
    }

    /// Sends one request line and waits up to `timeout` for one reply line.
    fn exchange(&mut self, request: &str, timeout: Duration) -> Result<String, String> {
        self.clear_stderr();
        self.stdin
            .write_all(request.as_bytes())
            .and_then(|()| self.stdin.write_all(b"\n"))
            .and_then(|()| self.stdin.flush())
            .map_err(|e| format!("could not send the request (the process has exited?): {e}"))?;
        match self.replies.recv_timeout(timeout) {
            Ok(Ok(line)) => Ok(line),
            Ok(Err(e)) => Err(format!("could not read the reply: {e}")),
            Err(RecvTimeoutError::Timeout) => Err(format!(
                "no reply within {} s (timeout_s); the process was killed",
                timeout.as_secs_f64()
            )),
            Err(RecvTimeoutError::Disconnected) => {
                let status = self
                    .child
                    .child
                    .wait()
                    .map(|s| s.to_string())
                    .unwrap_or_else(|e| e.to_string());
                Err(format!(
                    "the process closed its stdout without a reply ({status})"
                ))
            }
        }
    }
}

/// Reads one `\n`-terminated line (without the terminator) of at most `cap` bytes; `None` at the
/// end of the stream.
fn read_line_capped(reader: &mut impl BufRead, cap: usize) -> std::io::Result<Option<String>> {
    let mut buf = Vec::new();
    let n = reader.take(cap as u64 + 1).read_until(b'\n', &mut buf)?;
    if n == 0 {
        return Ok(None);
    }
    if buf.last() == Some(&b'\n') {
        buf.pop();
    } else if buf.len() > cap {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("a reply line longer than {cap} bytes"),
        ));
    }
    String::from_utf8(buf)
        .map(Some)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "a reply line that is not UTF-8"))
}

/// A planner run as a child process (see the module docs). Safe to share between threads: each
/// concurrent call uses its own process.
pub struct ExternalPlanner {
    name: String,
    spec: ExternalSpec,
    idle: Mutex<Vec<Worker>>,
    next_id: AtomicU64,
    files: tempfile::TempDir,
}

impl std::fmt::Debug for ExternalPlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExternalPlanner")
            .field("name", &self.name)
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl ExternalPlanner {
    /// A planner named `name` (as in reports) running `spec`; no process starts until the first
    /// plan. Creates the temporary folder for the cloud files (removed when the planner drops).
    ///
    /// # Errors
    /// [`PlanError::InvalidSettings`] for a bad spec or when the temporary folder cannot be made.
    pub fn new(name: &str, spec: ExternalSpec) -> Result<Self, PlanError> {
        if let Some((field, expected)) = spec.check() {
            return Err(PlanError::InvalidSettings {
                field: format!("planners.{name}.{field}"),
                expected,
            });
        }
        let files = tempfile::Builder::new()
            .prefix("graspsim-planner-")
            .tempdir()
            .map_err(|e| PlanError::InvalidSettings {
                field: format!("planners.{name}"),
                expected: format!("a temporary folder for the cloud files: {e}"),
            })?;
        Ok(ExternalPlanner {
            name: name.to_string(),
            spec,
            idle: Mutex::new(Vec::new()),
            next_id: AtomicU64::new(1),
            files,
        })
    }

    /// The spec the planner runs.
    pub fn spec(&self) -> &ExternalSpec {
        &self.spec
    }

    /// Plans on `cloud` through one request to a process of the pool (started if none is idle);
    /// the plan's objects are ordered as the built-in planners order theirs.
    ///
    /// # Errors
    /// [`ExternalError`] for every failure of the process or its reply; the process is then
    /// killed, and the next call starts a new one.
    pub fn plan_in(
        &self,
        cloud: &PointCloud,
        gripper: &GripperSpec,
        context: &PlanContext,
    ) -> Result<GraspPlan, ExternalError> {
        let start = Instant::now();
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let path = self.files.path().join(format!("cloud-{id}.pcd"));
        write_cloud_file(&path, cloud)?;
        let request = request_json(id, &path, cloud.viewpoint, context.table, gripper).to_string();
        let worker = self.idle.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let mut worker = match worker {
            Some(w) => w,
            None => Worker::start(&self.spec)?,
        };
        let timeout = Duration::from_secs_f64(self.spec.timeout_s);
        let reply = worker
            .exchange(&request, timeout)
            .and_then(|line| parse_reply(&line, id, cloud, gripper, context));
        let _ = std::fs::remove_file(&path);
        match reply {
            Ok(objects) => {
                self.idle.lock().unwrap_or_else(|p| p.into_inner()).push(worker);
                let overall = start.elapsed().as_secs_f64() * 1e3;
                Ok(GraspPlan {
                    objects: order_objects(objects, cloud.viewpoint),
                    table: context.table,
                    timings_ms: StageTimings {
                        overall,
                        ..Default::default()
                    },
                    front_end: Default::default(),
                })
            }
            Err(reason) => Err(ExternalError {
                reason,
                stderr: worker.kill(),
            }),
        }
    }
}

impl GraspPlanner for ExternalPlanner {
    fn name(&self) -> &str {
        &self.name
    }

    fn plan(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<GraspPlan, PlanError> {
        self.plan_in(cloud, gripper, &PlanContext::default())
            .map_err(|e| PlanError::External(e.to_string()))
    }
}

/// Writes the cloud as binary PCD (`x y z` as `F 4`, plus `rgb` and normals when the cloud has
/// them; the viewpoint in VIEWPOINT).
fn write_cloud_file(path: &Path, cloud: &PointCloud) -> Result<(), ExternalError> {
    crate::io::write_cloud(path, cloud, crate::io::Encoding::Binary)
        .map_err(|e| fail(format!("could not write the cloud for the planner: {e}")))
}

fn xyz(v: &[f64]) -> serde_json::Value {
    json!(v.to_vec())
}

/// The request line's JSON (see the module docs and `docs/planner-protocol.md`).
pub fn request_json(
    id: u64,
    cloud: &Path,
    sensor_origin: Option<Point3>,
    table: Option<PlaneRecord>,
    gripper: &GripperSpec,
) -> serde_json::Value {
    json!({
        "protocol": PROTOCOL_VERSION,
        "type": "plan",
        "id": id,
        "cloud": cloud.to_string_lossy(),
        "sensor_origin": sensor_origin.map(|p| xyz(p.coords.as_slice())),
        "table": table.map(|t| json!({"normal": xyz(t.normal.as_slice()), "offset": t.offset})),
        "gripper": gripper_json(gripper),
    })
}

/// The gripper as the protocol describes it: its opening limits and the hand's collision shapes
/// in the hand frame, fully open.
pub(crate) fn gripper_json(g: &GripperSpec) -> serde_json::Value {
    let part = |p: HandPart| match p {
        HandPart::Thumb => "thumb",
        HandPart::Index => "index",
        HandPart::Palm => "palm",
        HandPart::Wrist => "wrist",
    };
    let pose = |iso: &Iso3| {
        let q = iso.rotation;
        (xyz(iso.translation.vector.as_slice()), xyz(&[q.w, q.i, q.j, q.k]))
    };
    let shapes: Vec<serde_json::Value> = g
        .shapes(g.max_opening_m)
        .iter()
        .map(|s| match s {
            HandShape::Box {
                part: p,
                pose: iso,
                half,
            } => {
                let (centre, q) = pose(iso);
                json!({"part": part(*p), "shape": "box", "centre": centre, "quaternion_wxyz": q,
                       "half_extents": xyz(half.as_slice())})
            }
            HandShape::Cylinder {
                part: p,
                pose: iso,
                radius,
                half_length,
            } => {
                let (centre, q) = pose(iso);
                json!({"part": part(*p), "shape": "cylinder", "centre": centre, "quaternion_wxyz": q,
                       "radius": radius, "half_length": half_length})
            }
            HandShape::Sphere {
                part: p,
                pose: iso,
                radius,
            } => {
                let (centre, q) = pose(iso);
                json!({"part": part(*p), "shape": "sphere", "centre": centre, "quaternion_wxyz": q,
                       "radius": radius})
            }
            HandShape::Capsule {
                part: p,
                pose: iso,
                radius,
                half_length,
            } => {
                let (centre, q) = pose(iso);
                json!({"part": part(*p), "shape": "capsule", "centre": centre, "quaternion_wxyz": q,
                       "radius": radius, "half_length": half_length})
            }
        })
        .collect();
    json!({
        "name": g.name,
        "max_opening_m": g.max_opening_m,
        "approach_clearance_m": g.approach_clearance_m,
        "finger_thickness_m": g.finger_thickness_m(),
        "shapes_open": shapes,
    })
}

/// A reply as it must look (unknown keys are errors, so that a misspelt key is not ignored).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Reply {
    protocol: serde_json::Value,
    id: serde_json::Value,
    #[serde(default)]
    objects: Option<Vec<ReplyObject>>,
    #[serde(default)]
    error: Option<String>,
}

/// One object of a reply.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplyObject {
    p1: [f64; 3],
    p2: [f64; 3],
    #[serde(default)]
    approach: Option<[f64; 3]>,
    #[serde(default)]
    roll_deg: Option<f64>,
    #[serde(default)]
    score: Option<f64>,
    #[serde(default)]
    centre: Option<[f64; 3]>,
}

/// The reply line turned into the plan's objects (unordered, ids 0), or why it is not a valid
/// reply to request `id`.
fn parse_reply(
    line: &str,
    id: u64,
    cloud: &PointCloud,
    gripper: &GripperSpec,
    context: &PlanContext,
) -> Result<Vec<ObjectPlan>, String> {
    let shown: String = line.chars().take(60).collect();
    let value: serde_json::Value = serde_json::from_str(line).map_err(|e| {
        let hint = if line.contains("NaN") || line.contains("Infinity") {
            "; NaN and Infinity are not JSON numbers"
        } else {
            ""
        };
        // The text around the column serde_json stopped at (the whole line may be long).
        let near: String = line.chars().skip(e.column().saturating_sub(8)).take(24).collect();
        format!("malformed JSON reply ({e}{hint}) near `{near}`")
    })?;
    match value.get("protocol") {
        Some(p) if p.as_u64() == Some(PROTOCOL_VERSION) => {}
        Some(p) => {
            return Err(format!(
                "reply speaks protocol {p}, graspsim speaks {PROTOCOL_VERSION}"
            ));
        }
        None => {
            return Err(format!(
                "reply has no \"protocol\" key (expected {PROTOCOL_VERSION}): {shown:?}"
            ));
        }
    }
    let reply: Reply = serde_json::from_value(value)
        .map_err(|e| format!("reply does not match protocol {PROTOCOL_VERSION}: {e}"))?;
    let _ = &reply.protocol;
    if reply.id.as_u64() != Some(id) {
        return Err(format!(
            "reply id {} answers no request (expected {id})",
            reply.id
        ));
    }
    if let Some(message) = reply.error {
        return Err(format!("the planner reported an error: {message}"));
    }
    let objects = reply
        .objects
        .ok_or_else(|| "reply has neither \"objects\" nor \"error\"".to_string())?;
    let bounds = cloud_bounds(cloud).map(|(lo, hi)| {
        let m = REACH_IN_OPENINGS * gripper.max_opening_m;
        (lo.coords.add_scalar(-m), hi.coords.add_scalar(m))
    });
    let up = context
        .table
        .and_then(|t| t.normal.try_normalize(1e-12))
        .unwrap_or_else(Vector3::z);
    objects
        .iter()
        .enumerate()
        .map(|(i, o)| object_plan(o, gripper, bounds.as_ref(), &up).map_err(|e| format!("objects[{i}].{e}")))
        .collect()
}

/// The axis-aligned bounds of the cloud's finite points, if any.
fn cloud_bounds(cloud: &PointCloud) -> Option<(Point3, Point3)> {
    let mut it = cloud
        .points
        .iter()
        .filter(|p| p.coords.iter().all(|v| v.is_finite()));
    let first = *it.next()?;
    Some(it.fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))))
}

/// One reply object as an [`ObjectPlan`]; the error names the field.
fn object_plan(
    o: &ReplyObject,
    gripper: &GripperSpec,
    bounds: Option<&(Vector3, Vector3)>,
    up: &Vector3,
) -> Result<ObjectPlan, String> {
    let point = |field: &str, v: &[f64; 3]| -> Result<Point3, String> {
        let p = Point3::new(v[0], v[1], v[2]);
        if let Some((lo, hi)) = bounds
            && (0..3).any(|k| p[k] < lo[k] || p[k] > hi[k])
        {
            return Err(format!(
                "{field}: {v:?} lies more than the gripper's opening ({} m) outside the cloud",
                gripper.max_opening_m
            ));
        }
        Ok(p)
    };
    let p1 = point("p1", &o.p1)?;
    let p2 = point("p2", &o.p2)?;
    let centre = match &o.centre {
        Some(c) => point("centre", c)?,
        None => Point3::from((p1.coords + p2.coords) / 2.0),
    };
    if let Some(s) = o.score
        && !s.is_finite()
    {
        return Err(format!("score: a finite number, found {s}"));
    }
    let frame = AxisFrame::new(&p1, &p2, up).ok_or("p2: a point other than p1 (p1 = p2 names no axis)")?;
    let roll_deg = match (o.approach, o.roll_deg) {
        (Some(_), Some(_)) => return Err("approach: give either approach or roll_deg, not both".into()),
        (None, None) => return Err("approach: an approach direction or a roll_deg".into()),
        (None, Some(r)) if !(r.is_finite() && r.abs() <= 360.0) => {
            return Err(format!("roll_deg: degrees in [-360, 360], found {r}"));
        }
        (None, Some(r)) => r,
        (Some(a), None) => {
            let a = Vector3::from(a);
            let perp = a - frame.axis * frame.axis.dot(&a);
            if a.norm() <= 1e-12 || perp.norm() < MIN_PERPENDICULAR * a.norm() {
                return Err(format!(
                    "approach: a direction across the closing axis p1 → p2, found {:?}",
                    [a.x, a.y, a.z]
                ));
            }
            perp.dot(&frame.x0).atan2(perp.dot(&frame.z0)).to_degrees()
        }
    };
    let tcp = frame.hand_pose(roll_deg.to_radians());
    let width = (p2 - p1).norm();
    let reason = (width > gripper.max_opening_m).then_some(InfeasibleReason::TooWide);
    Ok(ObjectPlan {
        id: 0,
        n_points: 0,
        centre,
        bbox: BoundingBox {
            centre,
            half_extents: Vector3::zeros(),
            rotation: nalgebra::UnitQuaternion::identity(),
        },
        top_plane: None,
        hull: Vec::new(),
        grasp: Grasp {
            p1,
            p2,
            axis: frame.axis,
            tcp,
            roll_deg,
            width_m: width,
            approach_opening_m: (width + gripper.approach_clearance_m).min(gripper.max_opening_m),
            approach: tcp.rotation * Vector3::z(),
            free_range_deg: None,
            centre_shift_m: 0.0,
            feasible: reason.is_none(),
            reason,
        },
    })
}

/// The `exec:` form of a planner name on the command line: `exec:python3 planner.py` → the
/// words after `exec:` split on whitespace; `None` when `name` does not start with `exec:`.
pub fn exec_command(name: &str) -> Option<Vec<String>> {
    name.strip_prefix("exec:")
        .map(|rest| rest.split_whitespace().map(str::to_string).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gripper() -> GripperSpec {
        GripperSpec::default_hand()
    }

    fn cloud() -> PointCloud {
        PointCloud::from_points(vec![Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.1, 0.1)])
    }

    fn reply(objects: &str) -> String {
        format!("{{\"protocol\": 1, \"id\": 7, \"objects\": [{objects}]}}")
    }

    fn parse(line: &str) -> Result<Vec<ObjectPlan>, String> {
        parse_reply(line, 7, &cloud(), &gripper(), &PlanContext::default())
    }

    #[test]
    fn roll_and_approach_give_the_same_pose() {
        let by_roll = parse(&reply(
            "{\"p1\": [0.05, 0.03, 0.05], \"p2\": [0.05, 0.07, 0.05], \"roll_deg\": 30}",
        ))
        .unwrap();
        let g = &by_roll[0].grasp;
        assert!((g.width_m - 0.04).abs() < 1e-12 && g.feasible);
        let a = g.approach;
        let by_dir = parse(&reply(&format!(
            "{{\"p1\": [0.05, 0.03, 0.05], \"p2\": [0.05, 0.07, 0.05], \"approach\": [{}, {}, {}]}}",
            a.x, a.y, a.z
        )))
        .unwrap();
        assert!((by_dir[0].grasp.roll_deg - 30.0).abs() < 1e-9);
        // Roll 0 approaches straight down for a horizontal axis.
        let down = parse(&reply(
            "{\"p1\": [0.05, 0.03, 0.05], \"p2\": [0.05, 0.07, 0.05], \"roll_deg\": 0}",
        ))
        .unwrap();
        assert!((down[0].grasp.approach - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((down[0].centre - Point3::new(0.05, 0.05, 0.05)).norm() < 1e-12);
    }

    #[test]
    fn too_wide_is_a_plan_outcome_not_an_error() {
        let g = gripper();
        let w = g.max_opening_m + 0.01;
        let plan = parse(&reply(&format!(
            "{{\"p1\": [0.0, 0.0, 0.05], \"p2\": [{w}, 0.0, 0.05], \"roll_deg\": 0}}"
        )))
        .unwrap();
        assert_eq!(plan[0].grasp.reason, Some(InfeasibleReason::TooWide));
        assert_eq!(plan[0].grasp.approach_opening_m, g.max_opening_m);
    }

    #[test]
    fn bad_replies_name_what_is_wrong() {
        let cases = [
            (
                "{\"protocol\": 1, \"id\": 7, \"objects\": [{\"p1\": [NaN, 0, 0]}]}",
                "malformed JSON",
            ),
            ("not json", "malformed JSON"),
            ("{\"protocol\": 2, \"id\": 7, \"objects\": []}", "protocol 2"),
            ("{\"id\": 7, \"objects\": []}", "no \"protocol\""),
            ("{\"protocol\": 1, \"id\": 8, \"objects\": []}", "expected 7"),
            ("{\"protocol\": 1, \"id\": 7}", "neither"),
            (
                "{\"protocol\": 1, \"id\": 7, \"error\": \"no model\"}",
                "no model",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [0, 0, 0], \"roll_deg\": 0}"),
                "objects[0].p2",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [50, 0, 0], \"roll_deg\": 0}"),
                "outside the cloud",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [0.01, 0, 0]}"),
                "objects[0].approach",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [0.01, 0, 0], \"approach\": [1, 0, 0]}"),
                "across",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [0.01, 0, 0], \"roll_deg\": 1000}"),
                "roll_deg",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [0.01, 0, 0], \"roll_deg\": 0, \"aproach\": 1}"),
                "aproach",
            ),
            (
                &reply("{\"p1\": [0, 0, 0], \"p2\": [0.01, 0, 0], \"roll_deg\": 0, \"score\": 1e999}"),
                "malformed",
            ),
        ];
        for (line, expected) in cases {
            let e = parse(line).unwrap_err();
            assert!(e.contains(expected), "{line}: {e}");
        }
    }

    #[test]
    fn request_carries_protocol_cloud_and_gripper() {
        let r = request_json(3, Path::new("/tmp/c.pcd"), None, None, &gripper());
        assert_eq!(r["protocol"], 1);
        assert_eq!(r["type"], "plan");
        assert_eq!(r["id"], 3);
        assert!(r["sensor_origin"].is_null() && r["table"].is_null());
        let shapes = r["gripper"]["shapes_open"].as_array().unwrap();
        assert_eq!(shapes.len(), 4);
        // The pads stand the maximum opening apart (inner faces), on either side of the TCP.
        let g = gripper();
        let y = shapes[1]["centre"][1].as_f64().unwrap();
        assert!((y - (g.max_opening_m / 2.0 + g.finger_thickness_m() / 2.0)).abs() < 1e-12);
    }

    #[test]
    fn specs_resolve_paths_and_check_fields() {
        let s = ExternalSpec::new(vec!["python3".into(), "planners/x.py".into(), "--fast".into()]);
        let r = s.resolved_against(Path::new("/c"));
        assert_eq!(r.command, vec!["python3", "/c/planners/x.py", "--fast"]);
        assert!(s.check().is_none());
        assert_eq!(ExternalSpec::new(vec![]).check().unwrap().0, "command");
        let mut t = s.clone();
        t.timeout_s = 0.0;
        assert_eq!(t.check().unwrap().0, "timeout_s");
        assert_eq!(
            exec_command("exec:python3  a.py"),
            Some(vec!["python3".to_string(), "a.py".to_string()])
        );
        assert_eq!(exec_command("paper"), None);
    }

    #[test]
    fn long_lines_are_refused() {
        let data = [b'x'; 100];
        let mut r = BufReader::new(&data[..]);
        assert!(read_line_capped(&mut r, 10).is_err());
        let mut ok = BufReader::new(&b"ab\ncd"[..]);
        assert_eq!(read_line_capped(&mut ok, 10).unwrap().as_deref(), Some("ab"));
        assert_eq!(read_line_capped(&mut ok, 10).unwrap().as_deref(), Some("cd"));
        assert_eq!(read_line_capped(&mut ok, 10).unwrap(), None);
    }
}
