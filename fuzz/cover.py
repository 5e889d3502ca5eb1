#!/usr/bin/env python3
"""Greedy set cover over afl-showmap traces: `cover.py TRACES_DIR INPUT_DIR OUT_DIR MAX` copies to
OUT_DIR at most MAX inputs, each step the one adding most edges not yet reached (ties to the
smaller file), and says what share of the edges they reach. afl-cmin -e keeps the smallest input
per edge (150-420 per target here, 3.5 MB in all); the readers' many error branches each need an
input of their own, so a small committed corpus keeps the inputs that reach the most."""
import os, shutil, sys

traces, inputs, out, cap = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
cover = {}
for name in os.listdir(traces):
    with open(os.path.join(traces, name)) as f:
        cover[name] = {line.split(":")[0] for line in f if line.strip()}
size = {n: os.path.getsize(os.path.join(inputs, n)) for n in cover}
left = set().union(*cover.values()) if cover else set()
total = len(left)
os.makedirs(out, exist_ok=True)
chosen = 0
while left and chosen < cap:
    best = max(cover, key=lambda n: (len(cover[n] & left), -size[n]))
    left -= cover.pop(best)
    shutil.copy(os.path.join(inputs, best), os.path.join(out, best))
    chosen += 1
print("%d inputs reach %d of %d edges (%.1f %%)" % (chosen, total - len(left), total, 100.0 * (total - len(left)) / max(total, 1)))
