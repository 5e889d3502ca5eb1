#!/usr/bin/env python3
"""The mesh-swap benchmark (issue 24): every paper object swapped for a mesh of its primitive, the
paper campaign run on them, its trials paired with results/baseline (the same campaign, seed and
trials on the primitives) and the two-sided exact McNemar p per Table 2 column and Table 3, with
every trial that flips. Results: docs/results.md ("Meshes of the primitives").

Usage: python3 benches/mesh_swap.py target/release/graspsim . OUT_DIR

The meshes (written into OUT_DIR/models/objects/meshes/swap/, the object files beside them with
`[shape] kind = "mesh"` and every other field as shipped):
* a box: its 8 corners and 12 triangles, exact;
* a superellipsoid: the mesh the primitive is simulated with (src/world/mesh.rs, 48 x 24);
* a cylinder and a revolved profile: rings at the profile's heights, SEGMENTS (256) around. The
  tessellation is set by the finest sensor: the laser's range noise sigma, 0.5 mm
  (src/sensor/laser/scanner.rs `range_noise_sigma_m`). An n-gon of radius r lies at most
  r (1 - cos(pi / n)) inside its circle; the script refuses a tessellation whose deviation is above
  1 % of sigma, so the mesh is the primitive within the sensor's noise (256 segments: 2.5 um on
  Cappy's 33 mm radius, 0.5 % of sigma).
"""
import csv, math, os, subprocess, sys, tomllib
from math import comb
bin_, repo, out = (os.path.abspath(a) for a in sys.argv[1:4])
models = os.path.join(out, "models")
if not os.path.isdir(models):
    subprocess.run([bin_, "models", "export", models], check=True)
meshes = os.path.join(models, "objects", "meshes", "swap")
os.makedirs(meshes, exist_ok=True)

def obj_text(v, f):
    return "".join("v %.9f %.9f %.9f\n" % p for p in v) + "".join("f %d %d %d\n" % (a + 1, b + 1, c + 1) for a, b, c in f)

def box(s):
    v = [((-1) ** (1 + (i & 1)) * s[0] / 2, (-1) ** (1 + ((i >> 1) & 1)) * s[1] / 2, s[2] if i & 4 else 0.0) for i in range(8)]
    f = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4), (2, 6, 3), (3, 6, 7), (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]
    return v, f

def revolved(profile, n):
    """Rings at each profile height, n segments, closed by a centre vertex at each end."""
    v = [(0.0, 0.0, profile[0][0])]
    for h, r in profile:
        v += [(r * math.cos(2 * math.pi * i / n), r * math.sin(2 * math.pi * i / n), h) for i in range(n)]
    v.append((0.0, 0.0, profile[-1][0]))
    ring = lambda j, i: 1 + j * n + i % n
    f = [(0, ring(0, i + 1), ring(0, i)) for i in range(n)]
    for j in range(len(profile) - 1):
        for i in range(n):
            f += [(ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)), (ring(j, i), ring(j + 1, i + 1), ring(j + 1, i))]
    top = len(v) - 1
    f += [(top, ring(len(profile) - 1, i), ring(len(profile) - 1, i + 1)) for i in range(n)]
    return v, f

def superellipsoid(s, e, nu=48, nv=24):
    a, b, c = s[0] / 2, s[1] / 2, s[2] / 2
    p = 2 / e
    sp = lambda x, k: math.copysign(abs(x) ** k, x)
    v = [(0.0, 0.0, 0.0)]
    for j in range(1, nv):
        t = -math.pi / 2 + math.pi * j / nv
        for i in range(nu):
            u = 2 * math.pi * i / nu
            v.append((a * sp(math.cos(t), p) * sp(math.cos(u), p), b * sp(math.cos(t), p) * sp(math.sin(u), p), c * sp(math.sin(t), p) + c))
    v.append((0.0, 0.0, 2 * c))
    top = len(v) - 1
    ring = lambda j, i: 1 + (j - 1) * nu + i % nu
    f = []
    for i in range(nu):
        f += [(0, ring(1, i + 1), ring(1, i)), (top, ring(nv - 1, i), ring(nv - 1, i + 1))]
    for j in range(1, nv - 1):
        for i in range(nu):
            f += [(ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)), (ring(j, i), ring(j + 1, i + 1), ring(j + 1, i))]
    return v, f

N = int(os.environ.get("SEGMENTS", "256"))
LASER_RANGE_SIGMA_M = 0.0005  # src/sensor/laser/scanner.rs, range_noise_sigma_m


def check_tessellation(name, radius):
    """The n-gon's largest deviation from the circle, refused above 1 % of the laser's noise."""
    sagitta = radius * (1 - math.cos(math.pi / N))
    assert sagitta <= 0.01 * LASER_RANGE_SIGMA_M, "%s: %d segments leave %.1f um" % (name, N, sagitta * 1e6)
    print("  %s: %d segments, at most %.2f um inside the circle (%.2f %% of the laser's sigma)"
          % (name, N, sagitta * 1e6, 100 * sagitta / LASER_RANGE_SIGMA_M))
for name in sorted(os.listdir(os.path.join(models, "objects"))):
    path = os.path.join(models, "objects", name)
    if not name.endswith(".toml") or name.startswith("ycb_"):
        continue
    text = open(path).read()
    shape = tomllib.loads(text)["shape"]
    k = shape["kind"]
    if k == "mesh":
        continue
    if k == "box":
        v, f = box(shape["size_m"])
    elif k == "cylinder":
        check_tessellation(name, shape["diameter_m"] / 2)
        v, f = revolved([[0.0, shape["diameter_m"] / 2], [shape["height_m"], shape["diameter_m"] / 2]], N)
    elif k == "revolved":
        check_tessellation(name, max(r for _, r in shape["profile"]))
        v, f = revolved(shape["profile"], N)
    elif k == "superellipsoid":
        v, f = superellipsoid(shape["size_m"], shape["exponent"])
    stem = name[:-5]
    open(os.path.join(meshes, stem + ".obj"), "w").write(obj_text(v, f))
    start = text.index("[shape]")
    end = start + text[start:].index("\n[contact]")
    text = text[:start] + '[shape]\nkind = "mesh"\nfile = "meshes/swap/%s.obj"\n' % stem + text[end:]
    open(path, "w").write(text)
    print("swapped", stem, k, len(v), "vertices", len(f), "triangles")
res = os.path.join(out, "paper")
if not os.path.exists(os.path.join(res, "summary.json")):
    env = dict(os.environ, GRASPSIM_CACHE_DIR=os.path.join(out, "cache"))
    subprocess.run([bin_, "--models", models, "campaign", "--campaign", os.path.join(repo, "scenes/paper.toml"), "--out", res, "--force"], check=True, env=env)
key = lambda r: (r["kind"], r["scene"], r["object"], r["modality"], r["planner"], r["repetition"])
base = {key(r): r for r in csv.DictReader(open(os.path.join(repo, "results/baseline/trials.csv")))}
swap = {key(r): r for r in csv.DictReader(open(os.path.join(res, "trials.csv")))}
assert base.keys() == swap.keys(), "the same trials"
assert all(base[k]["seed"] == swap[k]["seed"] for k in base), "the same seeds"
def ok(r):
    return r["outcome"] in ("on_optimal_grasp", "success")
def p2(b, c):
    n = b + c
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(comb(n, i) for i in range(min(b, c) + 1)) / 2 ** n)
cols = {}
for k_, r in base.items():
    s = swap[k_]
    col = ("table2", r["modality"], r["planner"]) if r["kind"] == "grasp_points" else ("table3", r["modality"], r["planner"])
    c = cols.setdefault(col, [0, 0, 0, 0, []])
    a, b = ok(r), ok(s)
    c[0] += a; c[1] += b
    if a and not b:
        c[2] += 1; c[4].append(("lost",) + k_ + (r["outcome"], s["outcome"]))
    if b and not a:
        c[3] += 1; c[4].append(("gained",) + k_ + (r["outcome"], s["outcome"]))
for col, (nb, ns, lost, gained, flips) in sorted(cols.items()):
    print("%-40s primitive %3d, mesh %3d, lost %2d gained %2d, McNemar p = %.4f" % (" ".join(col), nb, ns, lost, gained, p2(lost, gained)))
    for fl in flips:
        print("     ", " ".join(map(str, fl)))
