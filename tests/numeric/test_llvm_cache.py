"""The disk cache of SymEngine's LLVM functions (kinerr.numeric.llvm_cache): written on first use, read on
the second, damaged or foreign files ignored and rebuilt, the same numbers with and without it."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
import symengine as se

from kinerr.numeric import llvm_cache

pytestmark = pytest.mark.skipif(not getattr(se, "have_llvm", False), reason="SymEngine without LLVM")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("KINERR_CACHE_DIR", str(folder))
    return folder


def _problem(scale: float = 1.0):
    x, y = se.symbols("kinerr_arg_0 kinerr_arg_1")
    exprs = [se.sin(x) * y + scale, (x + y) ** 2 * se.cos(y)]
    return [x, y], exprs


def _function(exprs_args, calls: list | None = None):
    args, exprs = exprs_args

    def outputs():
        if calls is not None:
            calls.append(1)
        return exprs

    return llvm_cache.cached_lambdify(args, outputs, llvm_cache.expression_key(exprs, "test"))


def _files(folder):
    return sorted(p for p in folder.iterdir() if p.name.startswith("kinerr-lambdify-"))


ROWS = np.array([[0.5, 2.0], [1.0, -3.0], [2.5, 0.25]])


def test_written_on_first_use_and_read_on_the_second(cache):
    compiled, loaded, calls = llvm_cache.lambdify_compilations(), llvm_cache.lambdify_loads(), []
    first = _function(_problem(), calls)
    assert llvm_cache.lambdify_compilations() == compiled + 1
    assert llvm_cache.lambdify_loads() == loaded
    [path] = _files(cache)
    assert (cache.stat().st_mode & 0o777) == 0o700
    assert (path.stat().st_mode & 0o077) == 0
    assert ((cache / llvm_cache.SECRET_NAME).stat().st_mode & 0o077) == 0
    assert not [p for p in cache.iterdir() if p.name.startswith(".kinerr-")], "temporary files left behind"
    second = _function(_problem(), calls)
    assert llvm_cache.lambdify_compilations() == compiled + 1, "compiled again"
    assert llvm_cache.lambdify_loads() == loaded + 1
    assert calls == [1], "the outputs are made only for the compilation"
    assert np.array_equal(np.asarray(first(ROWS)), np.asarray(second(ROWS)))
    # other expressions: another key, another file
    _function(_problem(2.0))
    assert len(_files(cache)) == 2
    assert llvm_cache.lambdify_compilations() == compiled + 2


def test_the_key_is_the_same_in_every_process_and_follows_the_expressions():
    code = (
        "import kinerr, symengine as se;"
        "from kinerr.symbolic import derive_model;"
        "from kinerr.numeric.llvm_cache import expression_key;"
        "m = derive_model(kinerr.load_robot('puma-560', error_model='full'));"
        "print(expression_key(list(m.frame0['position']) + list(m.frame0['rotation']), 'k'))"
    )
    keys = set()
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        keys.add(
            subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
        )
    assert len(keys) == 1  # SymEngine's own serialization differs between these two processes
    x, y = se.symbols("x y")
    assert llvm_cache.expression_key([x + y], "a") == llvm_cache.expression_key([y + x], "a")
    assert llvm_cache.expression_key([x + y], "a") != llvm_cache.expression_key([x + y], "b")
    assert llvm_cache.expression_key([x + y]) != llvm_cache.expression_key([x - y])
    assert llvm_cache.expression_key([x * 0.1]) != llvm_cache.expression_key([x * 0.1000000000000001])


@pytest.mark.parametrize("damage", ["truncated", "flipped byte", "empty", "foreign format", "not a pickle"])
def test_a_damaged_file_is_ignored_and_rebuilt(cache, damage):
    expected = np.asarray(_function(_problem())(ROWS))
    [path] = _files(cache)
    data = path.read_bytes()
    if damage == "truncated":
        data = data[: len(data) // 2]
    elif damage == "flipped byte":
        data = data[:-10] + bytes([data[-10] ^ 0xFF]) + data[-9:]
    elif damage == "empty":
        data = b""
    elif damage == "foreign format":
        data = b"something else\n" + data
    else:
        data = data[: len(llvm_cache.MAGIC) + 32] + b"\x00garbage"
    path.write_bytes(data)
    compiled = llvm_cache.lambdify_compilations()
    again = _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 1, "the damaged file was trusted"
    assert np.array_equal(np.asarray(again(ROWS)), expected)
    # rebuilt: the next use reads the new file
    _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 1


class _Payload:
    """A pickle that would run code when loaded."""

    def __reduce__(self):
        return (exec, ("import kinerr.numeric.llvm_cache as c; c._loaded_a_foreign_pickle = True",))


def _ran() -> bool:
    return getattr(llvm_cache, "_loaded_a_foreign_pickle", False)


def test_a_file_not_written_by_kinerr_is_not_loaded(cache, monkeypatch):
    _function(_problem())
    [path] = _files(cache)
    key_hex = path.name  # the file's name holds only a prefix of the key: take the key from a spy
    seen = {}
    original = llvm_cache._load

    def spy(p, key, secret):
        seen["key"], seen["secret"] = key, secret
        return original(p, key, secret)

    monkeypatch.setattr(llvm_cache, "_load", spy)
    _function(_problem())
    key, secret = seen["key"], seen["secret"]
    assert key_hex.startswith("kinerr-lambdify-" + key[:40])

    payload = pickle.dumps(_Payload())
    # the right format, a keyed hash made with another secret (another cache, another user, a forger)
    path.write_bytes(llvm_cache.MAGIC + llvm_cache._signature(b"\1" * 32, key, payload) + payload)
    compiled = llvm_cache.lambdify_compilations()
    function = _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 1
    assert not _ran()
    assert callable(function)
    # a file made for another key (renamed into place) is refused as well
    path.write_bytes(llvm_cache.MAGIC + llvm_cache._signature(secret, "0" * 64, payload) + payload)
    _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 2
    assert not _ran()
    # even with the right keyed hash, the unpickler knows only SymEngine's two names
    path.write_bytes(llvm_cache.MAGIC + llvm_cache._signature(secret, key, payload) + payload)
    _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 3
    assert not _ran()


def test_a_file_others_may_write_or_a_link_is_not_loaded(cache):
    _function(_problem())
    [path] = _files(cache)
    os.chmod(path, 0o666)
    compiled = llvm_cache.lambdify_compilations()
    _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 1
    [path] = _files(cache)  # replaced by a private file
    assert (path.stat().st_mode & 0o077) == 0
    target = cache.parent / "elsewhere.pickle"
    target.write_bytes(path.read_bytes())
    path.unlink()
    path.symlink_to(target)
    _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 2


def test_a_shared_folder_is_neither_read_nor_written(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    monkeypatch.setenv("KINERR_CACHE_DIR", str(shared))
    compiled = llvm_cache.lambdify_compilations()
    f = _function(_problem())
    _function(_problem())
    assert llvm_cache.lambdify_compilations() == compiled + 2
    assert list(shared.iterdir()) == []
    assert np.asarray(f(ROWS)).shape == (3, 2)


def test_the_secret_is_kept(cache):
    _function(_problem())
    secret = (cache / llvm_cache.SECRET_NAME).read_bytes()
    assert len(secret) == 32
    _function(_problem(3.0))
    assert (cache / llvm_cache.SECRET_NAME).read_bytes() == secret
