#!/usr/bin/env python3
"""Writes the fuzzers' seed corpora into fuzz/seeds/<target>/ from the real files.

PCD: every real cloud under ../shared/data/real (or $GRASPSIM_REAL_DATA) cut to its header plus a
few points (afl wants small inputs), written in the file's own fields as ascii, binary and
binary_compressed (LZF with back-references, as PCL writes it), plus an organised variant.
PLY: the same points as ascii / binary_little_endian / binary_big_endian, with colour, normals,
float colour, and elements before/after the vertices (what tests/ and src/io/ply.rs write).
scene: scenes/paper/*.toml and one [random] scene; campaign: scenes/*.toml. models: models/*.toml and
models/objects/*.toml. urdf: models/*.urdf. ply_mesh: a closed box (quads and triangles, with and
without colour) in the three PLY encodings, with `vertex_indices` or `vertex_index`.
"""
import os, struct, sys, glob, shutil, math

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REAL = os.environ.get("GRASPSIM_REAL_DATA", os.path.join(ROOT, "..", "shared", "data", "real"))
OUT = os.path.join(ROOT, "fuzz", "seeds")


def lzf_decompress(src, out_len):
    out = bytearray()
    i = 0
    while i < len(src):
        ctrl = src[i]; i += 1
        if ctrl < 32:
            out += src[i:i + ctrl + 1]; i += ctrl + 1
        else:
            length = ctrl >> 5
            ref = len(out) - ((ctrl & 0x1f) << 8) - 1
            if length == 7:
                length += src[i]; i += 1
            ref -= src[i]; i += 1
            for _ in range(length + 2):
                out.append(out[ref]); ref += 1
    assert len(out) == out_len, (len(out), out_len)
    return bytes(out)


def lzf_compress(data):
    """A plain LZF compressor (greedy, hash of 3 bytes): literals and back-references."""
    out = bytearray()
    lit = bytearray()
    table = {}
    i, n = 0, len(data)

    def flush():
        nonlocal lit
        while lit:
            chunk = lit[:32]; lit = lit[32:]
            out.append(len(chunk) - 1); out.extend(chunk)

    while i < n:
        key = data[i:i + 3]
        ref = table.get(key) if len(key) == 3 else None
        table[key] = i
        if ref is not None and i - ref - 1 < 8192:
            off = i - ref - 1
            length = 0
            maxlen = min(264, n - i)
            while length < maxlen and data[ref + length] == data[i + length]:
                length += 1
            if length >= 3:
                flush()
                l = length - 2
                if l < 7:
                    out.append((l << 5) | (off >> 8))
                else:
                    out.append((7 << 5) | (off >> 8)); out.append(l - 7)
                out.append(off & 0xff)
                i += length
                continue
        lit.append(data[i]); i += 1
    flush()
    return bytes(out)


def parse_pcd(raw):
    head, pos = {}, 0
    lines = []
    while True:
        end = raw.index(b"\n", pos)
        line = raw[pos:end].decode().strip(); pos = end + 1
        lines.append(line)
        if line.startswith("#") or not line:
            continue
        k, *v = line.split()
        head[k] = v
        if k == "DATA":
            break
    fields = head["FIELDS"]; sizes = list(map(int, head["SIZE"])); types = head.get("TYPE", ["F"] * len(fields))
    counts = list(map(int, head.get("COUNT", ["1"] * len(fields))))
    npts = int(head["POINTS"][0])
    codes = {("F", 4): "f", ("F", 8): "d", ("U", 4): "I", ("I", 4): "i", ("U", 1): "B", ("U", 2): "H"}
    fmt = "".join(codes[(t, s)] * c for t, s, c in zip(types, sizes, counts))
    rec = struct.calcsize("<" + fmt)
    data = raw[pos:]
    kind = head["DATA"][0]
    if kind == "ascii":
        pts = []
        for l in data.decode().splitlines():
            if l.strip():
                pts.append([float(x) if c in "fd" else int(x) for x, c in zip(l.split(), fmt)])
    elif kind == "binary":
        pts = [list(struct.unpack_from("<" + fmt, data, i * rec)) for i in range(npts)]
    else:
        csize, usize = struct.unpack_from("<II", data, 0)
        plain = lzf_decompress(data[8:8 + csize], usize)
        cols, off = [], 0
        for c in fmt:
            s = struct.calcsize(c)
            cols.append(struct.unpack_from("<%d%s" % (npts, c), plain, off)); off += s * npts
        pts = [list(p) for p in zip(*cols)]
    return head, fields, sizes, types, counts, fmt, pts


def few(fmt, fields, pts, k):
    """k points with finite x, spread over the cloud, plus one non-finite one if the file has any."""
    xi = fields.index("x")
    good = [p for p in pts if isinstance(p[xi], float) and math.isfinite(p[xi])]
    bad = [p for p in pts if isinstance(p[xi], float) and not math.isfinite(p[xi])]
    step = max(1, len(good) // k)
    pick = good[::step][:k]
    if bad:
        pick[-1] = bad[0]
    return pick


def num(v, c):
    if c in "fd":
        return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    return str(v)


def write_pcd(head, fields, sizes, types, counts, fmt, pts, kind, width, height, comment):
    h = ["# .PCD v0.7 - Point Cloud Data file format (%s)" % comment, "VERSION 0.7",
         "FIELDS " + " ".join(fields), "SIZE " + " ".join(map(str, sizes)),
         "TYPE " + " ".join(types), "COUNT " + " ".join(map(str, counts)),
         "WIDTH %d" % width, "HEIGHT %d" % height, "VIEWPOINT " + " ".join(head.get("VIEWPOINT", "0 0 0 1 0 0 0".split())),
         "POINTS %d" % len(pts), "DATA " + kind]
    out = ("\n".join(h) + "\n").encode()
    if kind == "ascii":
        out += "".join(" ".join(num(v, c) for v, c in zip(p, fmt)) + "\n" for p in pts).encode()
    elif kind == "binary":
        out += b"".join(struct.pack("<" + fmt, *p) for p in pts)
    else:
        plain = b"".join(struct.pack("<%d%s" % (len(pts), c), *[p[i] for p in pts]) for i, c in enumerate(fmt))
        comp = lzf_compress(plain)
        assert lzf_decompress(comp, len(plain)) == plain
        out += struct.pack("<II", len(comp), len(plain)) + comp
    return out


def ply_mesh_bytes(fmt_name, quads, colour, index_name):
    """A closed 1 x 2 x 3 box as a PLY mesh: 8 corners, 6 quads (or 12 triangles), outward."""
    pts = [(x, y, z) for z in (0.0, 3.0) for y in (0.0, 2.0) for x in (0.0, 1.0)]
    quad_faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = quad_faces if quads else [t for q in quad_faces for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    h = ["ply", "format %s 1.0" % fmt_name, "comment graspsim fuzz seed", "element vertex 8",
         "property float x", "property float y", "property float z"]
    if colour:
        h += ["property uchar red", "property uchar green", "property uchar blue"]
    h += ["element face %d" % len(faces), "property list uchar int %s" % index_name, "end_header"]
    out = ("\n".join(h) + "\n").encode()
    if fmt_name == "ascii":
        body = "".join("%r %r %r%s\n" % (x, y, z, " 200 100 50" if colour else "") for x, y, z in pts)
        body += "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in faces)
        return out + body.encode()
    e = "<" if fmt_name == "binary_little_endian" else ">"
    body = b"".join(struct.pack(e + "fff", *p) + (bytes([200, 100, 50]) if colour else b"") for p in pts)
    body += b"".join(struct.pack(e + "B" + "i" * len(f), len(f), *f) for f in faces)
    return out + body


def ply_mesh_seeds(d):
    """Writes the ply_mesh seeds into folder `d`."""
    for fmt_name in ["ascii", "binary_little_endian", "binary_big_endian"]:
        for quads, colour, index_name in [(True, False, "vertex_indices"), (False, True, "vertex_index")]:
            name = "box_%s_%s%s.ply" % (fmt_name, "quads" if quads else "triangles", "_colour" if colour else "")
            open(os.path.join(d, name), "wb").write(ply_mesh_bytes(fmt_name, quads, colour, index_name))


def ply_bytes(pts, fmt_name, colour, normals, extra):
    props = [("float", "x"), ("float", "y"), ("float", "z")]
    if normals:
        props += [("float", "nx"), ("float", "ny"), ("float", "nz")]
    if colour == "uchar":
        props += [("uchar", "red"), ("uchar", "green"), ("uchar", "blue"), ("uchar", "alpha")]
    elif colour == "float":
        props += [("float", "red"), ("float", "green"), ("float", "blue")]
    h = ["ply", "format %s 1.0" % fmt_name, "comment graspsim fuzz seed"]
    if extra:
        h += ["element camera 1", "property float view_px", "property list uchar int idx"]
    h += ["element vertex %d" % len(pts)] + ["property %s %s" % p for p in props]
    if extra:
        h += ["element face 1", "property list uchar int vertex_indices"]
    h.append("end_header")
    out = ("\n".join(h) + "\n").encode()
    rows = []
    for i, (x, y, z) in enumerate(pts):
        r = [x, y, z]
        if normals:
            r += [0.0, 0.0, 1.0]
        if colour == "uchar":
            r += [i * 40 % 256, 128, 255 - i, 255]
        elif colour == "float":
            r += [0.5, 0.25, 1.0]
        rows.append(r)
    types = [t for t, _ in props]
    if fmt_name == "ascii":
        body = ""
        if extra:
            body += "1.5 2 0 1\n"
        body += "".join(" ".join(repr(v) if t == "float" else str(int(v)) for v, t in zip(r, types)) + "\n" for r in rows)
        if extra:
            body += "3 0 1 2\n"
        return out + body.encode()
    e = "<" if fmt_name == "binary_little_endian" else ">"
    code = {"float": "f", "uchar": "B"}
    body = b""
    if extra:
        body += struct.pack(e + "fBii", 1.5, 2, 0, 1)
    body += b"".join(struct.pack(e + "".join(code[t] for t in types), *r) for r in rows)
    if extra:
        body += struct.pack(e + "Biii", 3, 0, 1, 2)
    return out + body


def main():
    if os.path.isdir(OUT):
        shutil.rmtree(OUT)
    dirs = {t: os.path.join(OUT, t) for t in ["pcd", "ply", "scene", "campaign", "models", "urdf", "ply_mesh"]}
    for d in dirs.values():
        os.makedirs(d)
    xyz = []
    seen_headers = set()
    for path in sorted(glob.glob(os.path.join(REAL, "**", "*.pcd"), recursive=True)):
        raw = open(path, "rb").read()
        head, fields, sizes, types, counts, fmt, pts = parse_pcd(raw)
        key = (tuple(fields), head["DATA"][0], int(head.get("HEIGHT", ["1"])[0]) > 1)
        if key in seen_headers:
            continue  # the osd files share one header: one of them is enough
        seen_headers.add(key)
        stem = os.path.splitext(os.path.basename(path))[0]
        pick = few(fmt, fields, pts, 6)
        xi = fields.index("x")
        xyz += [tuple(p[xi:xi + 3]) for p in pick if math.isfinite(p[xi])][:3]
        for kind in ["ascii", "binary", "binary_compressed"]:
            data = write_pcd(head, fields, sizes, types, counts, fmt, pick, kind, len(pick), 1, stem)
            open(os.path.join(dirs["pcd"], "%s_%s.pcd" % (stem, kind)), "wb").write(data)
        data = write_pcd(head, fields, sizes, types, counts, fmt, pick, "binary_compressed", 3, 2, stem + " organised")
        open(os.path.join(dirs["pcd"], "%s_organised.pcd" % stem), "wb").write(data)
        # The real header with its own counts and no data: the reader's size checks.
        open(os.path.join(dirs["pcd"], "%s_header.pcd" % stem), "wb").write(raw[:raw.index(b"DATA")] + b"DATA ascii\n")
    xyz = xyz[:5]
    for fmt_name in ["ascii", "binary_little_endian", "binary_big_endian"]:
        for colour, normals, extra in [(None, False, False), ("uchar", True, False), ("float", False, True)]:
            name = "%s_%s%s%s.ply" % (fmt_name, colour or "plain", "_normals" if normals else "", "_elements" if extra else "")
            open(os.path.join(dirs["ply"], name), "wb").write(ply_bytes(xyz, fmt_name, colour, normals, extra))
    ply_mesh_seeds(dirs["ply_mesh"])
    # A scene placed at random (no shipped scene file uses [random]).
    open(os.path.join(dirs["scene"], "random_two.toml"), "w").write(
        'name = "r"\n[random]\nobjects = ["Dextro", "Yippi"]\nseed = 7\n')
    for pattern, target in [("scenes/paper/*.toml", "scene"),
                            ("scenes/*.toml", "campaign"), ("models/*.toml", "models"),
                            ("models/objects/*.toml", "models"), ("models/*.urdf", "urdf")]:
        for path in sorted(glob.glob(os.path.join(ROOT, pattern))):
            rel = os.path.relpath(path, ROOT).replace("/", "_")
            shutil.copy(path, os.path.join(dirs[target], rel))
    for t, d in sorted(dirs.items()):
        files = os.listdir(d)
        print("%-9s %3d seeds, %7d bytes" % (t, len(files), sum(os.path.getsize(os.path.join(d, f)) for f in files)))


if __name__ == "__main__":
    main()
