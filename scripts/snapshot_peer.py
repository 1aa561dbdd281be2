"""Peer of `powerjam plot snapshot` for scripts/bench_snapshot.sh: the same disks drawn to scale
by matplotlib (EllipseCollection in data units, log-D viridis colours, rattlers red), saved as a
PNG of the same width. Reads the LAMMPS data file powerjam wrote (atom_style sphere:
id type diameter density x y z) with numpy. Prints the time to read, to draw and save, and the
total. Periodic images are not drawn (a lower bound on matplotlib's cost for the same picture).

Usage: python snapshot_peer.py DATA OUT.png WIDTH_PX [RATTLER_FLAGS.txt]
"""
import sys
import time

import numpy as np

t0 = time.perf_counter()
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.collections import EllipseCollection
from matplotlib.colors import LogNorm

data, out, width = sys.argv[1], sys.argv[2], int(sys.argv[3])

with open(data) as f:
    lines = f.readlines()
start = next(i for i, l in enumerate(lines) if l.split() and l.split()[0] == "Atoms") + 2
stop = start
while stop < len(lines) and lines[stop].strip():
    stop += 1
atoms = np.loadtxt(lines[start:stop], usecols=(2, 4, 5))
d, x, y = atoms[:, 0], atoms[:, 1], atoms[:, 2]
t_read = time.perf_counter() - t0

t1 = time.perf_counter()
dpi = 100
fig, ax = plt.subplots(figsize=(width / dpi, width / dpi), dpi=dpi)
norm = LogNorm(d.min(), d.max())
colors = plt.cm.viridis(norm(d))
if len(sys.argv) > 4:
    flags = np.loadtxt(sys.argv[4]).astype(bool)
    colors[flags] = (214 / 255, 39 / 255, 40 / 255, 1.0)
coll = EllipseCollection(
    d, d, np.zeros_like(d), units="xy", offsets=np.column_stack([x, y]),
    offset_transform=ax.transData, facecolors=colors, edgecolors="none",
)
ax.add_collection(coll)
ax.set_xlim(x.min() - d.max(), x.max() + d.max())
ax.set_ylim(y.min() - d.max(), y.max() + d.max())
ax.set_aspect("equal")
fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap="viridis"), ax=ax, label="D")
fig.savefig(out, dpi=dpi)
t_draw = time.perf_counter() - t1
print(f"matplotlib {matplotlib.__version__}: read {t_read:.2f} s, draw and write {t_draw:.2f} s, "
      f"total {t_read + t_draw:.2f} s, {len(d)} disks")
