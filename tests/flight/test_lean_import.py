"""Flying needs only what flying needs: importing the flight side loads neither matplotlib nor
scipy (the `plots` / `tune` extras), checked in a fresh interpreter's sys.modules."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# the flight package (every module of it), the link it flies on, and the fly command's parser
FLIGHT_IMPORTS = """
import importlib, pkgutil
import asmc_offboard.flight
for mod in pkgutil.iter_modules(asmc_offboard.flight.__path__, "asmc_offboard.flight."):
    importlib.import_module(mod.name)
import asmc_offboard.link.pymavlink_backend, asmc_offboard.cli.fly_cmd
from asmc_offboard.cli import _command, build_parser
build_parser(_command(["fly", "hover"]))
"""
# a lean install (no extras): importing either of them fails, as it would without them
HIDE = """
import sys
class _Absent:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("matplotlib", "scipy"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, _Absent())
"""
REPORT = """
import json, sys
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("matplotlib", "scipy"))))
"""


def loaded(prelude: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", prelude + FLIGHT_IMPORTS + REPORT], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.e2e
def test_that_the_flight_side_imports_and_runs_without_matplotlib_or_scipy():
    assert loaded(HIDE) == []


@pytest.mark.e2e
def test_that_the_flight_side_loads_no_matplotlib_and_no_scipy_of_its_own():
    mods = loaded("")
    assert not [m for m in mods if m.startswith("matplotlib")]
    # numba itself runs `import scipy` (the top-level package, for a version check) whenever
    # scipy is installed; nothing of scipy's numerics is loaded
    assert not [m for m in mods if m.startswith(("scipy.optimize", "scipy.signal",
                                                  "scipy.linalg", "scipy.integrate"))]


@pytest.mark.e2e
def test_that_a_figure_without_matplotlib_says_which_extra_to_install(tmp_path):
    code = HIDE + f"""
from asmc_offboard.cli import main
raise SystemExit(main(["check", "hover", "--out", {str(tmp_path / "p.png")!r}]))
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120, check=False)
    assert out.returncode == 2
    assert "pip install 'asmc-offboard[plots]'" in out.stderr and "--no-plot" in out.stderr
