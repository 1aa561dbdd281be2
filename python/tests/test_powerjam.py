"""The Python module against the command line on the same files: read, structure_factor,
rattlers and fit give what `powerjam info/sq/rattlers/fit --json` give, and errors carry the
file and line."""

import gzip
import math

import numpy as np
import pytest

import powerjam
from conftest import DUMPS, cli, cli_json


def last_frame(path):
    """The last frame of a dump, parsed here independently of powerjam: (timestep, columns,
    rows, H, origin) with H built from LAMMPS's bounding-box rule for tilted cells."""
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt") as f:
        lines = f.read().splitlines()
    i = max(k for k, l in enumerate(lines) if l.startswith("ITEM: TIMESTEP"))
    timestep = int(lines[i + 1])
    n = int(lines[i + 3])
    style = lines[i + 4].split()[3:]
    b = [list(map(float, lines[i + 5 + k].split())) for k in range(3)]
    cols = lines[i + 8].split()[2:]
    rows = np.array([l.split() for l in lines[i + 9 : i + 9 + n]], dtype=float)
    if style[:3] == ["xy", "xz", "yz"]:
        (xlo, xhi, xy), (ylo, yhi, xz), (zlo, zhi, yz) = b
        xlo -= min(0.0, xy, xz, xy + xz)
        xhi -= max(0.0, xy, xz, xy + xz)
        ylo -= min(0.0, yz)
        yhi -= max(0.0, yz)
    else:
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = b
        xy = xz = yz = 0.0
    h = np.array([[xhi - xlo, xy, xz], [0, yhi - ylo, yz], [0, 0, zhi - zlo]])
    return timestep, cols, rows, h, np.array([xlo, ylo, zlo])


@pytest.mark.parametrize("name", DUMPS)
def test_read_gives_the_file_s_last_frame(files, name):
    path = files[name]
    p = powerjam.read(path)
    info = cli_json("info", path, "--json")
    assert p.dim == info["frame"]["dimension"]
    assert len(p) == info["frame"]["atoms"]
    assert p.timestep == info["timesteps"][-1]
    timestep, cols, rows, h, lo = last_frame(path)
    assert p.timestep == timestep
    d = p.dim
    col = {c: rows[:, k] for k, c in enumerate(cols)}
    np.testing.assert_array_equal(p.ids, col["id"].astype(np.int64))
    np.testing.assert_array_equal(p.types, col["type"].astype(np.int64))
    np.testing.assert_array_equal(p.diameters, col["diameter"])
    assert p.positions.shape == (len(p), d)
    xyz = np.stack([col[a] for a in "xyz"[:d]], axis=1)
    scale = np.abs(h).max()
    np.testing.assert_allclose(p.positions, xyz, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(p.cell, h[:d, :d], rtol=1e-14, atol=1e-14 * scale)
    np.testing.assert_allclose(p.origin, lo[:d], rtol=1e-14, atol=1e-14 * scale)
    assert p.cell.shape == (d, d) and p.origin.shape == (d,)
    # extra per-atom columns come along by name
    modeled = {"id", "type", "diameter", "x", "y", "z", "ix", "iy", "iz", "vx", "vy", "vz"}
    for c in set(cols) - modeled:
        np.testing.assert_array_equal(p.columns[c], col[c])
    # ρ as `powerjam rattlers` reports it
    if name.startswith("demo"):
        assert math.isclose(p.packing_fraction, cli_json("rattlers", path, "--json")["rho"],
                            rel_tol=1e-12)


def test_frames_are_chosen_as_on_the_command_line(files):
    path = files["traj3"]
    steps = cli_json("info", path, "--json")["timesteps"]
    assert len(steps) == 6
    assert powerjam.read(path).timestep == steps[-1]
    assert powerjam.read(path, frame=-1).timestep == steps[-1]
    assert powerjam.read(path, frame=0).timestep == steps[0]
    assert powerjam.read(path, frame=2).timestep == steps[2]
    assert powerjam.read(path, frame=-2).timestep == steps[-2]
    first = powerjam.read(path, frame=0)
    last = powerjam.read(path)
    assert not np.array_equal(first.cell, last.cell)  # the box moved during the run
    with pytest.raises(ValueError, match="has only 6 frames"):
        powerjam.read(path, frame=6)


def test_data_files_round_trip_through_convert(files):
    dump = powerjam.read(files["demo2"])
    data = powerjam.read(files["convdata2"])
    assert data.timestep is None and data.dim == 2
    order = np.argsort(data.ids)
    np.testing.assert_array_equal(data.ids[order], np.sort(dump.ids))
    np.testing.assert_array_equal(data.diameters[order], dump.diameters[np.argsort(dump.ids)])
    np.testing.assert_array_equal(data.cell, dump.cell)
    np.testing.assert_allclose(data.positions[order], dump.positions[np.argsort(dump.ids)],
                               rtol=0, atol=1e-12)
    assert powerjam.read(files["data3"], dim=3).dim == 3


def test_errors_name_the_file_and_line(tmp_path, files):
    text = open(files["final3"]).read().splitlines()
    # row 3 of the atoms (line 12) gets a bad x
    words = text[11].split()
    words[3] = "1.2.3"
    text[11] = " ".join(words)
    bad = tmp_path / "bad.dump"
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(powerjam.ParseError) as e:
        powerjam.read(bad)
    assert e.value.path == str(bad)
    assert e.value.line == 12
    assert str(e.value).startswith(f"{bad}:12: column x: expected a number")
    assert isinstance(e.value, ValueError)
    # the command line says the same
    r = cli("info", bad, check=False)
    assert r.returncode != 0 and f"{bad}:12: column x: expected a number" in r.stderr
    with pytest.raises(FileNotFoundError):
        powerjam.read(tmp_path / "missing.dump")
    with pytest.raises(ValueError):
        powerjam.read(files["demo3"], dim=4)


def sq_cli(path, *args):
    bins = cli_json("sq", path, "--json", *args)["result"]["bins"]
    return {
        "q": np.array([b["q"] for b in bins]),
        "S": np.array([b["s"] for b in bins]),
        "S_err": np.array([np.nan if b["s_err"] is None else b["s_err"] for b in bins]),
        "count": np.array([b["count"] for b in bins]),
        "q_lo": np.array([b["q_lo"] for b in bins]),
        "q_hi": np.array([b["q_hi"] for b in bins]),
    }


@pytest.mark.parametrize(
    "name,kw,args",
    [
        ("demo2", dict(qmax=3.0), ["--qmax", 3]),
        ("demo3", dict(qmax=4.0), ["--qmax", 4]),
        ("demo3", dict(qmax=2.0, method="direct"), ["--qmax", 2, "--method", "direct"]),
        ("traj3", dict(qmax=3.0, qmin=0.5, bins_per_decade=20, weights="volume"),
         ["--qmax", 3, "--qmin", 0.5, "--bins-per-decade", 20, "--weights", "volume"]),
        # flags from the file's rattler column, and computed from the contacts
        ("rattlers2", dict(qmax=3.0, exclude_rattlers=True), ["--qmax", 3, "--exclude-rattlers"]),
        ("demo3", dict(qmax=3.0, exclude_rattlers=True), ["--qmax", 3, "--exclude-rattlers"]),
    ],
)
def test_structure_factor_equals_the_cli(files, name, kw, args):
    res = powerjam.structure_factor(powerjam.read(files[name]), **kw)
    want = sq_cli(files[name], *args)
    assert set(res) == set(want)
    assert len(res["q"]) == len(want["q"]) > 3
    np.testing.assert_array_equal(res["count"], want["count"])
    for k in ["q", "q_lo", "q_hi", "S", "S_err"]:
        np.testing.assert_allclose(res[k], want[k], rtol=1e-10, atol=0, err_msg=k)


def test_excluding_rattlers_changes_the_particles_used(files):
    p = powerjam.read(files["demo3"])
    n_r = int(powerjam.rattlers(p).sum())
    assert n_r > 0
    used = cli_json("sq", files["demo3"], "--json", "--qmax", 2, "--exclude-rattlers")["used"]
    assert used == len(p) - n_r


def test_structure_factor_refuses_bad_settings(files):
    p = powerjam.read(files["demo2"])
    with pytest.raises(ValueError, match="method"):
        powerjam.structure_factor(p, method="fft")
    with pytest.raises(ValueError, match="memory"):
        powerjam.structure_factor(p, qmax=50.0, max_memory=1 << 20)


@pytest.mark.parametrize("name", ["demo2", "demo3", "final3"])
def test_rattlers_equal_the_cli(files, name, tmp_path):
    p = powerjam.read(files[name])
    flags = powerjam.rattlers(p)
    assert flags.dtype == bool and flags.shape == (len(p),)
    out = tmp_path / "r.dump"
    stats = cli_json("rattlers", files[name], "--json", "-o", out)
    assert int(flags.sum()) == stats["rattlers"]
    written = powerjam.read(out)
    np.testing.assert_array_equal(written.ids, p.ids)
    np.testing.assert_array_equal(written.columns["rattler"].astype(bool), flags)
    # a stricter threshold peels at least as many
    assert powerjam.rattlers(p, zmin=p.dim + 2).sum() >= flags.sum()


def fit_cli(csv, *args):
    r = cli_json("fit", csv, "--json", *args)
    for k in ["file", "window_source", "search", "lambda"]:  # the command's own inputs
        r.pop(k, None)
    return r


def assert_same_fit(got, want):
    assert got["window"] == (got["q_min"], got["q_max"])
    for k, v in want.items():
        if isinstance(v, float):
            assert math.isclose(got[k], v, rel_tol=1e-9, abs_tol=1e-14), k
        else:
            assert got[k] == v, k


def test_fit_of_computed_sq_equals_the_cli(files, tmp_path):
    csv = tmp_path / "s.csv"
    cli("sq", files["demo2"], "--qmax", 3, "-o", csv)
    res = powerjam.structure_factor(powerjam.read(files["demo2"]), qmax=3.0)
    got = powerjam.fit(res["q"], res["S"], res["S_err"], res["count"], qmin=0.2, qmax=2.0)
    assert_same_fit(got, fit_cli(csv, "--qmin", 0.2, "--qmax", 2))
    assert 0 < got["d_f"] < 2 and got["uncertainty"] > 0
    # the paper's window by default
    got = powerjam.fit(res["q"], res["S"], res["S_err"], res["count"])
    assert_same_fit(got, fit_cli(csv))
    # the automatic window refuses this tiny scene, as the command does
    r = cli("fit", csv, "--auto", check=False)
    assert r.returncode != 0 and "no fractal regime" in r.stderr
    with pytest.raises(ValueError, match="no fractal regime"):
        powerjam.fit(res["q"], res["S"], res["S_err"], res["count"], auto=True)


def test_auto_fit_finds_a_power_law(tmp_path):
    rng = np.random.default_rng(7)
    q = np.logspace(-2, 0.5, 60)
    s = 3.0 * q ** -1.7 * (1 + 0.01 * rng.standard_normal(q.size))
    err = 0.01 * s
    csv = tmp_path / "pl.csv"
    np.savetxt(csv, np.stack([q, s, err], axis=1), delimiter=",", header="q,S,S_err",
               comments="", fmt="%.17g")
    got = powerjam.fit(q, s, err, auto=True, lambda_=300.0, q_hi=3.0)
    assert_same_fit(got, fit_cli(csv, "--auto", "--lambda", 300, "--q-hi", 3))
    assert abs(got["d_f"] - 1.7) < 3 * got["uncertainty"]
    assert got["window"][1] / got["window"][0] > 10 ** 0.6
    # plain lists work too
    assert powerjam.fit(list(q), list(s), qmin=0.1, qmax=1.0)["points"] > 3
    with pytest.raises(ValueError):
        powerjam.fit(q, s, qmin=0.1, qmax=1.0, auto=True)
    with pytest.raises(ValueError, match="qmin"):
        powerjam.fit(q, s, qmin=1.0, qmax=0.1)
