"""OVITO opens every dump powerjam writes (convert, jam final and trajectory, demo, rattlers
with its extra columns) and sees the particles, cell and columns powerjam reads back.

Skipped, with the reason printed, only where the ovito wheel cannot be installed
(scripts/test installs it when it can)."""

import numpy as np
import pytest

import powerjam
from conftest import DUMPS

try:
    from ovito.io import import_file
except Exception as e:  # the wheel is missing or cannot load on this machine
    pytest.skip(f"OVITO's Python module is not available here: {e!r}", allow_module_level=True)

# OVITO's names for the columns powerjam writes
OVITO_NAME = {"id": "Particle Identifier", "type": "Particle Type"}


@pytest.mark.parametrize("name", DUMPS)
def test_ovito_reads_every_frame_as_powerjam_does(files, name):
    path = files[name]
    pipeline = import_file(str(path))
    frames = pipeline.source.num_frames
    assert frames >= 1
    for k in range(frames):
        p = powerjam.read(path, frame=k)
        data = pipeline.compute(k)
        assert data.particles.count == len(p)
        assert data.attributes["Timestep"] == p.timestep
        d = p.dim
        np.testing.assert_array_equal(np.asarray(data.particles["Particle Identifier"]), p.ids)
        np.testing.assert_array_equal(np.asarray(data.particles["Particle Type"]), p.types)
        scale = np.abs(p.cell).max()
        pos = np.asarray(data.particles.positions)
        np.testing.assert_allclose(pos[:, :d], p.positions, rtol=0, atol=1e-13 * scale)
        # OVITO keeps radii (float32 for display): half the diameters
        np.testing.assert_allclose(np.asarray(data.particles["Radius"]), p.diameters / 2,
                                   rtol=1e-6)
        cell = np.asarray(data.cell[...])
        np.testing.assert_allclose(cell[:d, :d], p.cell, rtol=1e-14, atol=1e-14 * scale)
        np.testing.assert_allclose(cell[:d, 3], p.origin, rtol=1e-14, atol=1e-14 * scale)
        assert data.cell.pbc[:d] == (True,) * d
        # extra columns (rattler, contacts, …) arrive as properties of the same name
        for c, v in p.columns.items():
            np.testing.assert_array_equal(np.asarray(data.particles[c]), v, err_msg=c)
    if name.startswith("rattlers"):
        assert {"rattler", "contacts"} <= set(data.particles.keys())
    if name == "traj3":
        assert frames == 6
