"""The default configs and missions that ship with the package, found through importlib.resources.

The repository's top-level `configs/` folder is the package `asmc_offboard.defaults` (mapped in
pyproject.toml), so a wheel carries it and an editable install reads the checkout's files. Nothing
looks for configs beside the package on disk. `asmc-offboard configs export DIR` copies them out.
"""

from __future__ import annotations

import atexit
import shutil
from contextlib import ExitStack
from importlib import resources
from pathlib import Path

from asmc_offboard.errors import ConfigError, MissionError

DEFAULTS_PACKAGE = "asmc_offboard.defaults"
MISSIONS = "missions"
_SUFFIXES = (".yaml", ".yml")
_files = ExitStack()  # keeps extracted copies alive when the package is not a plain folder
atexit.register(_files.close)


def _root() -> Path:
    root = resources.files(DEFAULTS_PACKAGE)
    if isinstance(root, Path):
        return root
    return _files.enter_context(resources.as_file(root))  # pragma: no cover - zipped install


def config_dir() -> Path:
    """The folder of the bundled default configs (vehicle_os4.yaml, controller.yaml, ...)."""
    return _root()


def default_config(name: str) -> Path:
    """The bundled default config `name` (e.g. 'controller.yaml')."""
    return _root() / name


# The bundled default of each config, for the command lines (and the tests) to pass explicitly:
# no loader falls back on one (docs/architecture.md, rule 1).
DEFAULT_VEHICLE = default_config("vehicle_os4.yaml")
DEFAULT_CONTROLLER = default_config("controller.yaml")
DEFAULT_SCENARIOS = default_config("scenarios.yaml")
DEFAULT_OFFBOARD = default_config("offboard.yaml")
DEFAULT_SWEEP = default_config("sweep.yaml")
DEFAULT_TUNE = default_config("tune.yaml")
DEFAULT_REALISM = default_config("realism.yaml")


def bundled_missions() -> dict[str, Path]:
    """Bundled mission name (file stem) -> its file."""
    folder = _root() / MISSIONS
    return {p.stem: p for p in sorted(folder.iterdir()) if p.suffix in _SUFFIXES}


def mission_path(arg: str | Path) -> Path:
    """A mission argument as a file: an existing path as is, else a bundled mission's name
    (`rising_circle`, with or without `.yaml`). MissionError naming both readings otherwise."""
    path = Path(arg)
    if path.exists():
        return path
    missions = bundled_missions()
    name = path.stem if path.suffix in _SUFFIXES else path.name
    if path.parent == Path(".") and name in missions:
        return missions[name]
    raise MissionError(f"{arg}: is neither a mission file nor a bundled mission; bundled: "
                       + ", ".join(missions))


def export_defaults(dest: Path, force: bool = False) -> list[Path]:
    """Copy every bundled config and mission into dest (missions/ beneath it); refuses to
    overwrite an existing file unless force. Returns the files written."""
    root = _root()
    sources = [p for p in sorted(root.iterdir()) if p.suffix in _SUFFIXES]
    sources += [p for p in sorted((root / MISSIONS).iterdir()) if p.suffix in _SUFFIXES]
    targets = [dest / p.relative_to(root) for p in sources]
    existing = [t for t in targets if t.exists()]
    if existing and not force:
        raise ConfigError(str(dest), "<folder>",
                          f"already holds {len(existing)} of the default files (e.g. "
                          f"{existing[0].name}); pass --force to overwrite them")
    for src, dst in zip(sources, targets, strict=True):
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    return targets
