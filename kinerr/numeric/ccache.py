"""The system C compiler, its flags and the on-disk cache of compiled kernels.

:func:`plan` decides whether a kernel can be compiled here (not on Windows,
``cc`` on ``PATH``, at most :data:`MAX_DAG_SIZE` distinct subexpressions),
writes its source (:func:`kinerr.numeric.kernel_source.c_source`) and names its
library in the cache; :func:`compile_library` runs the compiler.

The cache. The library is kept in ``$KINERR_CACHE_DIR``, else
``$XDG_CACHE_HOME/kinerr/kernels``, else ``~/.cache/kinerr/kernels``, named by
the SHA-256 of the C source, the compiler (its path and ``--version``) and the
flags (with ``-march=native``, the processor's flags too); it is compiled into
a temporary file of that folder and moved into place with :func:`os.replace`,
so processes compiling the same model at once are safe. A folder that others
may write into is not used (the kernel is then compiled into a private
temporary folder).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path

from kinerr.symbolic.cse import dag_size

from .cprint import NotCompilable
from .kernel_source import c_source, vector_math_available

#: Models with more distinct subexpressions than this (nodes of the expression
#: graph, :func:`kinerr.symbolic.cse.dag_size`) are not compiled. The built-in
#: robots have 286 (FANUC) to 1,113 (the Panda's torques) and compile in
#: 0.4 to 0.8 s; ``cc -O2`` grows faster than the model (measured on the
#: chains of ``benchmarks/long_chains.py``, on a loaded machine: 786 nodes
#: 0.8 s, 2,046 3.1 s, 4,147 7.1 s, 8,346 23 s): this bound, a chain of about
#: 70 joints, keeps a compilation under about 15 s, once per model.
MAX_DAG_SIZE = 6000
#: A compilation that takes longer than this (s) is abandoned (fallback).
COMPILE_TIMEOUT_S = 300.0
#: The compiler's flags. ``-march=native``: the widest vectors of this
#: processor (measured on an AVX-512 machine, the FANUC's kernel on one core:
#: 23 ns a row against 65 with the default SSE2; the processor's flags are part
#: of the cache key, and a compiler that refuses the flag is asked again
#: without it); ``-fopenmp-simd``: the SIMD pragmas without the OpenMP runtime;
#: ``-fno-builtin-sin -fno-builtin-cos`` so that the ``declare simd`` of the
#: source (:mod:`kinerr.numeric.kernel_source`) is used; ``-fno-math-errno`` so that
#: ``sqrt`` is one instruction (it sets no ``errno``; the values are the same);
#: ``-ffp-contract=off``: no fused multiply-add, each operation rounded as in
#: the LLVM route. No ``-ffast-math``.
FLAGS = (
    "-std=c99",
    "-O2",
    "-march=native",
    "-fopenmp-simd",
    "-fno-builtin-sin",
    "-fno-builtin-cos",
    "-fno-math-errno",
    "-ffp-contract=off",
    "-fPIC",
    "-shared",
)
#: The environment variable naming the cache folder.
CACHE_ENV = "KINERR_CACHE_DIR"

_state = {"compilations": 0}
_lock = threading.Lock()
_compiler_ids: dict = {}


def compilations() -> int:
    """How many kernels this process has compiled (not found in the cache)."""
    return _state["compilations"]


def cache_folder() -> Path:
    """Where compiled kernels are kept (see the module's documentation)."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "kinerr" / "kernels"


def _private_folder(folder: Path) -> bool:
    """``folder`` exists (created if need be, mode 0700), is a directory of this
    user that no one else may write into."""
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = folder.stat()
    except OSError:
        return False
    if not stat.S_ISDIR(info.st_mode):
        return False
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return False
    return not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _compiler_identity(compiler: str) -> str:
    """The compiler's real path and first line of ``--version`` (once per process)."""
    if compiler not in _compiler_ids:
        try:
            proc = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30)
            version = proc.stdout.splitlines()[0] if proc.stdout else ""
        except (OSError, subprocess.SubprocessError):
            version = ""
        _compiler_ids[compiler] = f"{os.path.realpath(compiler)}\n{version}"
    return _compiler_ids[compiler]


def _processor_identity() -> str:
    """The processor's feature flags (for ``-march=native``)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("flags", "Features")):
                    return line.strip()
    except OSError:
        pass
    return platform.machine() + " " + platform.processor()


def _library_suffix() -> str:
    return ".dll" if sys.platform.startswith(("win", "cygwin")) else ".so"


def compile_library(source: str, compiler: str, flags: Sequence[str], libraries: Sequence[str], target: Path) -> None:
    """``compiler flags -o target source libraries``, written atomically into ``target``.

    Raises
    ------
    NotCompilable
        The compiler failed, did not run or took more than :data:`COMPILE_TIMEOUT_S`.
    """
    folder = target.parent
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=".kinerr-", suffix=_library_suffix())
    os.close(handle)
    source_handle, source_path = tempfile.mkstemp(dir=folder, prefix=".kinerr-", suffix=".c")
    try:
        with os.fdopen(source_handle, "w", encoding="utf-8") as f:
            f.write(source)
        try:
            proc = subprocess.run(
                [compiler, *flags, "-o", temporary, source_path, *libraries],
                capture_output=True,
                text=True,
                timeout=COMPILE_TIMEOUT_S,
            )
        except subprocess.TimeoutExpired:
            raise NotCompilable(f"{compiler} took more than {COMPILE_TIMEOUT_S:g} s") from None
        except OSError as exc:
            raise NotCompilable(f"{compiler} did not run: {exc.strerror or exc}") from None
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["no message"])[0]
            raise NotCompilable(f"{compiler} failed: {first[:200]}")
        with _lock:
            _state["compilations"] += 1
        os.replace(temporary, target)
    finally:
        for path in (temporary, source_path):
            try:
                os.unlink(path)
            except OSError:
                pass


def _compiler() -> str:
    """The C compiler (``cc`` on ``PATH``).

    Raises
    ------
    NotCompilable
        On Windows, or without ``cc`` on ``PATH``.
    """
    if sys.platform.startswith(("win", "cygwin")):
        raise NotCompilable("no supported C compiler setup on Windows")
    compiler = shutil.which("cc")
    if compiler is None:
        raise NotCompilable("no C compiler: cc is not on PATH")
    return compiler


def plan(args: Sequence, outputs: Sequence, flags: Sequence[str], options: dict) -> dict:
    """What is compiled: the source, the compiler, the libraries, the key and
    the library's path in the cache (``private``: a temporary folder used
    instead of a cache folder others may write into).

    Raises
    ------
    NotCompilable
        On Windows, without ``cc`` on ``PATH``, for a model larger than
        :data:`MAX_DAG_SIZE`, or an expression with no C form.
    """
    _compiler()
    size = dag_size([*outputs, *options.get("extra", ())], cap=MAX_DAG_SIZE + 1)
    if size > MAX_DAG_SIZE:
        raise NotCompilable(f"the model has more than {MAX_DAG_SIZE} distinct subexpressions")
    vector_math = vector_math_available()
    return plan_source(c_source(args, outputs, vector_math=vector_math, **options), flags, vector_math)


def plan_source(source: str, flags: Sequence[str], vector_math: bool) -> dict:
    """:func:`plan` of a kernel's C ``source`` already written (with libmvec's
    declarations if ``vector_math``).

    Raises
    ------
    NotCompilable
        On Windows, or without ``cc`` on ``PATH``.
    """
    compiler = _compiler()
    libraries = ["-lmvec", "-lm"] if vector_math else ["-lm"]
    key = hashlib.sha256()
    for part in (source, _compiler_identity(compiler), "\0".join(flags), "\0".join(libraries)):
        key.update(part.encode("utf-8"))
        key.update(b"\0\0")
    if "-march=native" in flags:
        key.update(_processor_identity().encode("utf-8"))
    digest = key.hexdigest()
    folder, private = cache_folder(), None
    if not _private_folder(folder):
        private = tempfile.TemporaryDirectory(prefix="kinerr-kernel-")
        folder = Path(private.name)
    target = folder / f"kinerr-{digest[:40]}{_library_suffix()}"
    return {
        "source": source,
        "compiler": compiler,
        "libraries": libraries,
        "digest": digest,
        "target": target,
        "private": private,
    }
