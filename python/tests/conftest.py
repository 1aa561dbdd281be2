"""Shared files for the Python tests: a quick demo run, a short trajectory and converted files,
all written by the powerjam command line (POWERJAM_BIN, default target/release/powerjam)."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def powerjam_bin() -> str:
    exe = os.environ.get("POWERJAM_BIN") or str(ROOT / "target" / "release" / "powerjam")
    if not Path(exe).is_file():
        raise RuntimeError(
            f"{exe} does not exist: build it with `cargo build --release` or set POWERJAM_BIN"
        )
    return exe


def cli(*args, check=True):
    """Runs `powerjam ARGS`; returns the completed process (stdout and stderr as text)."""
    r = subprocess.run(
        [powerjam_bin(), *map(str, args)],
        capture_output=True,
        text=True,
        env={**os.environ, "POWERJAM_NO_PROGRESS": "1"},
    )
    if check and r.returncode != 0:
        raise AssertionError(f"powerjam {' '.join(map(str, args))} failed:\n{r.stderr}")
    return r


def cli_json(*args):
    return json.loads(cli(*args).stdout)


@pytest.fixture(scope="session")
def files(tmp_path_factory):
    """Every kind of dump powerjam writes, plus data files: keyed by a short name."""
    d = tmp_path_factory.mktemp("pj")
    cli("demo", "--quick", "-o", d / "demo")
    out = {
        "demo2": d / "demo" / "2d-quick" / "jam" / "final.dump",
        "demo3": d / "demo" / "3d-quick" / "jam" / "final.dump",
        "rattlers2": d / "demo" / "2d-quick" / "rattlers.dump",
        "rattlers3": d / "demo" / "3d-quick" / "rattlers.dump",
        "data2": d / "demo" / "2d-quick" / "jam" / "final.data",
        "data3": d / "demo" / "3d-quick" / "jam" / "final.data",
    }
    # a short run with a trajectory (several frames, changing box)
    cli("generate", "--dim", 3, "--beta", 3, "--lambda", 2, "--n", 100, "--seed", 3,
        "-o", d / "g3.data")
    cli("jam", d / "g3.data", "-o", d / "j3", "--dump-every", 1000, "--max-steps", 5000)
    out["traj3"] = d / "j3" / "traj.dump"
    out["final3"] = d / "j3" / "final.dump"
    # convert: data → dump (plain and gzip), dump → data
    cli("convert", out["data3"], d / "conv3.dump")
    cli("convert", out["data2"], d / "conv2.dump.gz")
    cli("convert", out["demo2"], d / "conv2.data")
    out["conv3"] = d / "conv3.dump"
    out["conv2gz"] = d / "conv2.dump.gz"
    out["convdata2"] = d / "conv2.data"
    for k, p in out.items():
        assert p.is_file(), f"{k}: {p} was not written"
    return out


DUMPS = ["demo2", "demo3", "rattlers2", "rattlers3", "traj3", "final3", "conv3", "conv2gz"]
