"""The kernels' cache folder follows every kernel module's source (numba alone misses a callee's edit)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import uavma
from uavma import _jit

PACKAGE = Path(uavma.__file__).resolve().parent


def test_every_module_that_compiles_is_a_kernel_source():
    compiling = {p for p in PACKAGE.rglob("*.py")
                 if p.name != "_jit.py" and re.search(r"\b(njit|guvectorize)\b", p.read_text("utf-8"))}
    assert compiling, "the package compiles kernels"
    assert compiling <= set(_jit.kernel_sources())


def test_digest_changes_with_any_kernel_source_and_comes_back(tmp_path, monkeypatch):
    (tmp_path / "solvers").mkdir()
    callee, caller = tmp_path / "solvers" / "_callee.py", tmp_path / "_caller.py"
    callee.write_text("from uavma._jit import njit\nX = 1\n")
    caller.write_text("from uavma._jit import njit\nfrom solvers._callee import X\n")
    (tmp_path / "plain.py").write_text("Y = 2\n")
    monkeypatch.setattr(_jit, "_PACKAGE", tmp_path)
    assert _jit.kernel_sources() == sorted([callee, caller])
    first = _jit.kernel_digest()
    (tmp_path / "plain.py").write_text("Y = 3\n")  # not a kernel module: the same folder
    assert _jit.kernel_digest() == first
    callee.write_text("from uavma._jit import njit\nX = 2\n")  # only the callee's file changes
    assert _jit.kernel_digest() != first
    callee.write_text("from uavma._jit import njit\nX = 1\n")
    assert _jit.kernel_digest() == first


def test_cache_folder_under_the_root_and_shared_with_child_processes():
    assert _jit.cache_dir() == _jit.cache_root() / _jit.kernel_digest()
    assert os.environ["NUMBA_CACHE_DIR"] == str(_jit.cache_dir())
    # a worker process inherits the environment: it must find the same folder, not root/digest/digest
    child = subprocess.run([sys.executable, "-c", "from uavma import _jit; print(_jit.cache_dir())"],
                           capture_output=True, text=True, check=True, env=dict(os.environ))
    assert child.stdout.strip() == str(_jit.cache_dir())


def test_user_numba_cache_dir_is_the_root(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("UAVMA_NUMBA_ROOT", "NUMBA_CACHE_DIR")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", "from uavma import _jit; print(_jit.cache_dir())"],
                         capture_output=True, text=True, check=True, env=env).stdout.strip()
    assert Path(out).parent == tmp_path and Path(out).name == _jit.kernel_digest()
