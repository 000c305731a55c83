"""numba, with the compiled kernels' on-disk cache outside the installed package.

By default numba caches a compiled function in a ``__pycache__`` folder beside its module.  For an
installed uavma that is ``site-packages/uavma/solvers/__pycache__``: pip does not know those files,
so uninstalling (or replacing a regular install by an editable one) leaves the folder behind, and
``site-packages/uavma`` then shadows the real package as a namespace package ("No module named
'uavma.solvers.beams'").  The kernels are therefore cached under the user's cache folder,
``$XDG_CACHE_HOME/uavma/numba`` (``~/.cache/uavma/numba``), unless ``NUMBA_CACHE_DIR`` is already set:
numba keeps one sub-folder per source folder there, so installs never share a file.  Importing this
module sets ``NUMBA_CACHE_DIR`` for the process, which numba's other users then share (harmlessly:
the sub-folders are per source folder).
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """Where numba caches the kernels: ``NUMBA_CACHE_DIR`` if set, else ``<user cache>/uavma/numba``."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "uavma" / "numba"


os.environ["NUMBA_CACHE_DIR"] = str(cache_dir())

import numba  # noqa: E402  (after the environment variable, which numba reads on import)

# numba imported earlier by someone else has read the environment already; its compiler re-reads it
# only at the next compile, after our decorators have chosen their cache folder
numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

from numba import guvectorize, njit  # noqa: E402

__all__ = ["cache_dir", "guvectorize", "njit"]
