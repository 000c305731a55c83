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

numba invalidates a cached function only when its own source file changes, not when a function it
calls (compiled into it) changes in another file: after an edit of ``_beam_kernel.py`` the slot
solver's cached kernel would go on running the old beam solver.  The cache is therefore kept in a
sub-folder named by a digest of every module that compiles kernels (:func:`kernel_sources`): any
edit of one compiles them all afresh (about 1.5 min), and going back to a version reuses its folder.
Old folders are not pruned; ``rm -rf ~/.cache/uavma/numba`` reclaims them.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def kernel_sources() -> list[Path]:
    """The package's modules that compile kernels (they import this module), sorted."""
    return sorted(p for p in _PACKAGE.rglob("*.py") if p.name != "_jit.py" and "uavma._jit" in p.read_text("utf-8"))


def kernel_digest() -> str:
    """16 hex digits of SHA-256 over the kernel modules' relative paths and contents."""
    digest = hashlib.sha256()
    for path in kernel_sources():
        digest.update(path.relative_to(_PACKAGE).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """The folder of every version's caches: ``NUMBA_CACHE_DIR`` as the user set it, else
    ``<user cache>/uavma/numba``."""
    if os.environ.get("UAVMA_NUMBA_ROOT"):  # set by a parent process that imported this module
        return Path(os.environ["UAVMA_NUMBA_ROOT"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "uavma" / "numba"


def cache_dir() -> Path:
    """Where numba caches this version's kernels: :func:`cache_root` / :func:`kernel_digest`."""
    return cache_root() / kernel_digest()


os.environ["UAVMA_NUMBA_ROOT"] = str(cache_root())
os.environ["NUMBA_CACHE_DIR"] = str(cache_dir())

import numba  # noqa: E402  (after the environment variable, which numba reads on import)

# numba imported earlier by someone else has read the environment already; its compiler re-reads it
# only at the next compile, after our decorators have chosen their cache folder
numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

from numba import guvectorize, njit  # noqa: E402

__all__ = ["cache_dir", "cache_root", "guvectorize", "kernel_digest", "kernel_sources", "njit"]
