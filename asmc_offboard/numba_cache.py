"""Where numba keeps the compiled kernels: a per-user cache folder, never the installed package.

numba's default for ``cache=True`` kernels is the ``__pycache__`` folder beside each source file,
i.e. inside site-packages: that fails on read-only or system-wide installs, mixes several users'
files, and leaves folders behind that ``pip uninstall`` does not remove (an ``asmc_offboard/``
without ``__init__.py`` then shadows a later editable install as a namespace package).

`configure()` runs when the package is imported (``asmc_offboard/__init__.py``), before any module
of it imports numba: it sets ``NUMBA_CACHE_DIR`` unless the user already set it. numba keys each
cached kernel by the full path of its source file, so several checkouts or installs share the
folder without mixing their kernels.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import MutableMapping
from pathlib import Path

SUBDIR = Path("asmc-offboard") / "numba"


def default_cache_dir(environ: MutableMapping[str, str]) -> Path:
    """$XDG_CACHE_HOME/asmc-offboard/numba (an absolute XDG_CACHE_HOME only, as the XDG base
    directory spec says), else ~/.cache/asmc-offboard/numba."""
    xdg = environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path(environ.get("HOME") or
                                                               Path.home()) / ".cache"
    return base / SUBDIR


def fallback_cache_dir() -> Path:
    """A private folder under the temporary directory, for a home without a usable cache."""
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    return Path(tempfile.gettempdir()) / f"asmc-offboard-{uid}" / "numba"


def _usable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()  # what numba itself checks before caching
    except OSError:
        return False
    return True


def configure(environ: MutableMapping[str, str] = os.environ) -> str:
    """Set NUMBA_CACHE_DIR (unless already set and non-empty) and return it.

    The default folder is created if needed; if it cannot be written (a read-only home), the
    private temporary folder is used instead, so nothing ever falls back to the package's own
    ``__pycache__``.
    """
    chosen = environ.get("NUMBA_CACHE_DIR", "")
    if not chosen:
        folder = default_cache_dir(environ)
        if not _usable(folder):
            folder = fallback_cache_dir()
            _usable(folder)
        chosen = str(folder)
        environ["NUMBA_CACHE_DIR"] = chosen
    # numba reads its environment when it is first imported: if something imported it before
    # this package, make it read the folder now (kernels are decorated after this runs)
    config = sys.modules.get("numba.core.config")
    if config is not None and environ is os.environ:
        config.reload_config()
    return chosen
