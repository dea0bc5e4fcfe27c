"""Optional parts of the install: figures need matplotlib (extra `plots`), tuning needs scipy
(extra `tune`); `pip install 'asmc-offboard[analysis]'` brings both. Flying needs neither, so the
commands import them only when they are used, through `optional`."""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from asmc_offboard.errors import MissingExtra

# module -> (the extra that installs it, the third-party package it needs)
EXTRAS: dict[str, tuple[str, str]] = {
    "asmc_offboard.sim.plots": ("plots", "matplotlib"),
    "asmc_offboard.sim.sweep_plots": ("plots", "matplotlib"),
    "asmc_offboard.sim.disturbance_plots": ("plots", "matplotlib"),
    "asmc_offboard.sim.tune": ("tune", "scipy"),
}



def optional(module: str, purpose: str, alternative: str = "") -> ModuleType:
    """Import one of our modules that needs an extra; MissingExtra says what to install."""
    extra, package = EXTRAS[module]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if exc.name != package and not (exc.name or "").startswith(package + "."):
            raise
        hint = f", or {alternative}" if alternative else ""
        raise MissingExtra(f"{purpose} needs {package}, which is not installed: "
                           f"pip install 'asmc-offboard[{extra}]'{hint}") from None


def draw(skip: bool, module: str, function: str, *args: Any, flag: str = "--no-plots") -> Any:
    """The figures of `module.function(*args)` (a module of the `plots` extra), or [] when the
    command was told not to draw (`flag`, also named in the error when matplotlib is missing)."""
    if skip:
        return []
    return getattr(optional(module, "the figures", f"pass {flag}"), function)(*args)
