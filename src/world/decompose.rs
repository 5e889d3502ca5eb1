//! Convex decomposition of mesh objects for MuJoCo, which collides a mesh as its convex hull:
//! parry's VHACD (`parry3d_f64::transformation::vhacd`, serial and free of random draws, so the
//! same parts on every machine and thread count), its hulls clipped to the mesh's own triangles
//! (`compute_exact_convex_hulls`). Computed once per mesh and settings, kept in memory for the
//! process and on disk in the user's cache (`$GRASPSIM_CACHE_DIR`, else
//! `$XDG_CACHE_HOME/graspsim`, else `~/.cache/graspsim`; `convex-parts/<key>.json`, key = SHA-256
//! of the placed mesh and the settings). Nothing is ever written beside the mesh; the cache may
//! be deleted at any time.

use crate::math::Point3;
use crate::world::mesh_file::MeshGeometry;
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::transformation::vhacd::{VHACD, VHACDParameters};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The environment variable naming the cache folder (replaces the XDG default).
pub const CACHE_DIR_ENV: &str = "GRASPSIM_CACHE_DIR";

/// The decomposition's settings (written into the cache key).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecompositionSettings {
    /// Voxel grid resolution along the longest side. 64: parry's (and VHACD's) default.
    pub resolution: u32,
    /// Largest concavity of a part, relative to the mesh size. 0.01: parry's default.
    pub concavity: f64,
    /// Most parts. 32 (parry's default is 1024): each part is a convex geom MuJoCo collides pair
    /// by pair, and VHACD's own examples cap typical objects at 32.
    pub max_parts: u32,
}

impl Default for DecompositionSettings {
    fn default() -> Self {
        DecompositionSettings {
            resolution: 64,
            concavity: 0.01,
            max_parts: 32,
        }
    }
}

/// Version of the cache file's layout (in the key, so a new layout never reads an old file).
const CACHE_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct CacheFile {
    version: u32,
    settings: DecompositionSettings,
    source: String,
    /// The parts' points as the bits of their f64 coordinates (exact, unlike decimal floats).
    parts: Vec<Vec<[u64; 3]>>,
}

/// The cache folder from the environment: `$GRASPSIM_CACHE_DIR`, else `$XDG_CACHE_HOME/graspsim`,
/// else `$HOME/.cache/graspsim`; `None` when none is set (then nothing is cached on disk).
pub fn default_cache_dir() -> Option<PathBuf> {
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    var(CACHE_DIR_ENV)
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("graspsim")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("graspsim")))
}

/// The cache file of `mesh` under `settings` in `dir`.
pub fn cache_file(dir: &Path, mesh: &MeshGeometry, settings: &DecompositionSettings) -> PathBuf {
    let mut h = Sha256::new();
    h.update(CACHE_VERSION.to_le_bytes());
    h.update(mesh.hash);
    h.update(serde_json::to_vec(settings).unwrap_or_default());
    let key: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    dir.join("convex-parts").join(format!("{key}.json"))
}

/// The convex parts of `mesh` (each a point set whose hull is the part, object frame, metres),
/// from memory, else from the cache in `cache_dir`, else computed (and stored there). A cache
/// that cannot be read or written is reported on stderr and bypassed: the parts are the same.
pub fn convex_parts(mesh: &MeshGeometry, cache_dir: Option<&Path>) -> Arc<Vec<Vec<Point3>>> {
    mesh.parts
        .get_or_init(|| {
            let settings = DecompositionSettings::default();
            let file = cache_dir.map(|d| cache_file(d, mesh, &settings));
            if let Some(parts) = file.as_deref().and_then(|f| read_cache(f, &settings)) {
                return Arc::new(parts);
            }
            let parts = decompose(mesh, &settings);
            if let Some(f) = &file {
                write_cache(f, mesh, &settings, &parts);
            }
            Arc::new(parts)
        })
        .clone()
}

fn read_cache(file: &Path, settings: &DecompositionSettings) -> Option<Vec<Vec<Point3>>> {
    let bytes = std::fs::read(file).ok()?;
    match serde_json::from_slice::<CacheFile>(&bytes) {
        Ok(c) if c.version == CACHE_VERSION && c.settings == *settings && !c.parts.is_empty() => Some(
            c.parts
                .into_iter()
                .map(|p| {
                    p.into_iter()
                        .map(|b| Point3::from(b.map(f64::from_bits)))
                        .collect()
                })
                .collect(),
        ),
        _ => {
            eprintln!(
                "warning: {}: not a convex-parts cache file of this version; recomputing it",
                file.display()
            );
            None
        }
    }
}

fn write_cache(file: &Path, mesh: &MeshGeometry, settings: &DecompositionSettings, parts: &[Vec<Point3>]) {
    let doc = CacheFile {
        version: CACHE_VERSION,
        settings: *settings,
        source: mesh.source.display().to_string(),
        parts: parts
            .iter()
            .map(|p| {
                p.iter()
                    .map(|q| [q.x.to_bits(), q.y.to_bits(), q.z.to_bits()])
                    .collect()
            })
            .collect(),
    };
    let result = file
        .parent()
        .map_or(Ok(()), std::fs::create_dir_all)
        .map_err(|e| e.to_string())
        .and_then(|()| serde_json::to_vec(&doc).map_err(|e| e.to_string()))
        .and_then(|bytes| crate::io::write_atomic(file, &bytes).map_err(|e| e.to_string()));
    if let Err(e) = result {
        eprintln!(
            "warning: cannot write the convex-parts cache {} ({e}); set ${CACHE_DIR_ENV} to a writable folder",
            file.display()
        );
    }
}

/// VHACD on the mesh's welded solid: the parts with at least four points spanning a volume;
/// when VHACD returns none, the whole mesh's hull as one part.
pub fn decompose(mesh: &MeshGeometry, settings: &DecompositionSettings) -> Vec<Vec<Point3>> {
    let points: Vec<PVec> = mesh.solid.0.iter().map(|p| PVec::new(p.x, p.y, p.z)).collect();
    let params = VHACDParameters {
        resolution: settings.resolution,
        concavity: settings.concavity,
        max_convex_hulls: settings.max_parts,
        ..VHACDParameters::default()
    };
    let v = VHACD::decompose(&params, &points, &mesh.solid.1, true);
    let mut parts: Vec<Vec<Point3>> = v
        .compute_exact_convex_hulls(&points, &mesh.solid.1)
        .into_iter()
        .map(|(vs, _)| {
            vs.into_iter()
                .map(|p| Point3::new(p.x, p.y, p.z))
                .collect::<Vec<_>>()
        })
        .filter(|p| hull_volume(p) > 1e-12)
        .collect();
    if parts.is_empty() {
        parts.push(mesh.solid.0.clone());
    }
    parts
}

/// Volume of the convex hull of `points`, m³ (0 for fewer than four or coplanar points).
pub fn hull_volume(points: &[Point3]) -> f64 {
    if points.len() < 4 {
        return 0.0;
    }
    let pts: Vec<PVec> = points.iter().map(|p| PVec::new(p.x, p.y, p.z)).collect();
    let Ok((vs, faces)) = parry3d_f64::transformation::try_convex_hull(&pts) else {
        return 0.0;
    };
    let v: Vec<Point3> = vs.iter().map(|p| Point3::new(p.x, p.y, p.z)).collect();
    crate::world::mesh_file::check::signed_volume(&v, &faces).abs()
}
