"""The kernel cache (codegen.cache): an entry is loaded without compiling; an entry altered,
replaced or planted, or a folder others could reach, costs a build, never a wrong number.

Every attack is run for real on a fresh ``ARMDYN_CACHE_DIR`` holding the 3-link arm's entry;
the build after it must equal Pinocchio and, bit for bit, the honest build.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import armdyn
from armdyn.codegen import cache, compiler, runtime
from armdyn.codegen import engine as closed
from armdyn.codegen.closed import closed_form_graph
from armdyn.robot.params import random_arm

Q = np.random.default_rng(3).uniform(-3.0, 3.0, (9, 3))  # two vectors of 4 and a tail


@pytest.fixture(autouse=True)
def need_a_compiler():
    """Kernels are cached only where they are compiled."""
    if compiler.compiler() is None:
        (pytest.fail if os.environ.get("ARMDYN_CI") else pytest.skip)("no C compiler on PATH")


@pytest.fixture(scope="module")
def other_library(tmp_path_factory):
    """Return the path of another 3-joint arm's compiled kernel (outside any cache)."""
    path = str(tmp_path_factory.mktemp("other") / "other.so")
    graph, cc = closed_form_graph(armdyn.load(random_arm(3, seed=5))), compiler.compiler()
    runtime.kernel_for_graph(graph, path, cc, compiler.vector_lanes())
    return path


@pytest.fixture
def honest(private_cache, monkeypatch):
    """Build the 3-link arm in a fresh cache; return (its batch at Q, the compiler runs)."""
    runs, real = [], compiler.compile_library
    monkeypatch.setattr(compiler, "compile_library", lambda *a: runs.append(a) or real(*a))
    form = closed.build(armdyn.load(None)).batch(Q, 1)
    assert len(runs) == 1, "a build in an empty cache compiles"
    return form, runs


def entry(cache):
    """Return (KEY.so, KEY.json) of the one entry in ``cache``."""
    (meta,) = (cache / "kernels").glob("*.json")
    return meta.with_suffix(".so"), meta


def sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def rebuilt_equal(honest, case, assert_pinocchio, compiled=True):
    """Build the 3-link arm again; assert it compiled (or not) and equals the honest build."""
    form, runs = honest
    before = len(runs)
    again = closed.build(armdyn.load(None))
    got = again.batch(Q, 1)
    assert len(runs) == before + compiled, (
        f"{case}: compiled {len(runs) - before} times, not {int(compiled)}"
    )
    for term in "qMBCG":
        assert np.array_equal(getattr(got, term), getattr(form, term)), f"{case}: {term} bits"
    singles = [again.single(q) for q in Q]
    assert_pinocchio(again.robot, Q, [[getattr(s, t) for s in singles] for t in "MBCG"], case)
    return again


def test_a_second_build_loads_the_entry_without_compiling(
    honest, private_cache, monkeypatch, assert_pinocchio
):
    so, meta = entry(private_cache)
    data = json.loads(meta.read_text())
    files = sorted(p.name for p in so.parent.iterdir())
    assert files == [f"{meta.stem}{x}" for x in (".c", ".json", ".so")], f"an entry: {files}"
    assert (data["key"], data["n"], data["library_sha256"]) == (meta.stem, 3, sha256(so)), data
    for folder in (private_cache, so.parent):
        assert folder.stat().st_mode & 0o777 == 0o700, f"{folder.name}: made private (0700)"

    def no_compiler(*args):
        raise AssertionError("compiled although the entry is in the cache")

    monkeypatch.setattr(compiler, "compile_library", no_compiler)
    loaded = rebuilt_equal(honest, "a second build", assert_pinocchio, compiled=False)
    assert loaded.kernel.graph is None, "the kernel is the cached library's"


def _replace(path, data: bytes) -> None:
    """Write ``data`` as a new file in ``path``'s place (a new inode: never loaded yet)."""
    tmp = path.with_name("planted.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _meta(meta, **changes) -> None:
    data = json.loads(meta.read_text())
    meta.write_text(json.dumps({**data, **changes}))


ATTACKS = {
    "another robot's library, its sha256 recorded": lambda so, meta, other: (
        _replace(so, open(other, "rb").read()),
        _meta(meta, library_sha256=sha256(so)),
    ),
    "another robot's library": lambda so, meta, other: _replace(so, open(other, "rb").read()),
    "garbage, its sha256 recorded": lambda so, meta, other: (
        _replace(so, b"\x7fELF" + os.urandom(4000)),
        _meta(meta, library_sha256=sha256(so)),
    ),
    "a truncated library": lambda so, meta, other: _replace(so, so.read_bytes()[:5000]),
    "a wrong sha256": lambda so, meta, other: _meta(meta, library_sha256="ab" * 32),
    "another joint count": lambda so, meta, other: _meta(meta, n=2),
    "other lanes": lambda so, meta, other: _meta(meta, lanes=1),
    "another key": lambda so, meta, other: _meta(meta, key="cd" * 32),
    "another format": lambda so, meta, other: _meta(meta, format=0),
    "metadata that is no JSON": lambda so, meta, other: meta.write_text("{not json"),
    "metadata of 2 MB": lambda so, meta, other: meta.write_text(" " * 2**21 + meta.read_text()),
    "a library others can write": lambda so, meta, other: so.chmod(0o666),
    "metadata others can write": lambda so, meta, other: meta.chmod(0o646),
    "a library that is a symlink": lambda so, meta, other: (
        shutil.copy(so, so.parent.parent / "elsewhere.so"),
        so.unlink(),
        so.symlink_to(so.parent.parent / "elsewhere.so"),
    ),
    "an entry planted by hand": lambda so, meta, other: (
        _replace(so, open(other, "rb").read()),
        meta.write_text(
            json.dumps(
                {"format": cache.FORMAT, "key": meta.stem, "n": 3}
                | {"lanes": compiler.vector_lanes(), "library_sha256": sha256(so)}
            )
        ),
    ),
}


@pytest.mark.parametrize("case", list(ATTACKS))
def test_an_entry_altered_replaced_or_planted_is_built_again(
    case, honest, private_cache, other_library, assert_pinocchio
):
    so, meta = entry(private_cache)
    ATTACKS[case](so, meta, other_library)
    for _ in range(50):  # freed memory of a block's size holds NaN, as np.empty may reuse
        junk = np.full((33, len(Q)), np.nan)
        del junk
    rebuilt_equal(honest, case, assert_pinocchio)
    so, meta = entry(private_cache)
    data = json.loads(meta.read_text())
    assert (data["key"], data["n"], data["library_sha256"]) == (meta.stem, 3, sha256(so)), (
        f"{case}: the entry is written again: {data}"
    )
    assert so.is_file() and not so.is_symlink() and so.stat().st_mode & 0o022 == 0, case


CHILD = """
import hashlib, json, os, pathlib, sys
import numpy as np
import armdyn
from armdyn.codegen import engine as closed
from armdyn.robot.params import random_arm

Q = np.random.default_rng(3).uniform(-3.0, 3.0, (9, 3))
want = closed.build(armdyn.load(None)).batch(Q, 1)
cache = pathlib.Path(os.environ["ARMDYN_CACHE_DIR"])
(meta,) = (cache / "kernels").glob("*.json")
so, data = meta.with_suffix(".so"), json.loads(meta.read_text())
if sys.argv[1] == "truncated":
    planted = so.read_bytes()[: so.stat().st_size // 2]
else:
    os.environ["ARMDYN_CACHE_DIR"] = str(cache / "other")
    closed.build(armdyn.load(random_arm(6, seed=5)))  # 174 block rows, not 33
    planted = next((cache / "other" / "kernels").glob("*.so")).read_bytes()
(cache / "planted.tmp").write_bytes(planted)
os.replace(cache / "planted.tmp", so)
meta.write_text(json.dumps({**data, "library_sha256": hashlib.sha256(planted).hexdigest()}))
os.environ["ARMDYN_CACHE_DIR"] = str(cache)
got = closed.build(armdyn.load(None)).batch(Q, 1)
print(all(np.array_equal(getattr(got, t), getattr(want, t)) for t in "MBCG"))
"""


@pytest.mark.parametrize("case", ["truncated", "another joint count"])
def test_a_library_that_would_crash_its_process_is_built_again(case, private_cache):
    """Run in a process of its own (a library mapped past its end is a SIGBUS, a kernel of
    more rows writes past its block): its sha256 recorded, the library of an entry is still
    checked before its code runs."""
    env = {**os.environ, "ARMDYN_CACHE_DIR": str(private_cache)}
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(CHILD), case],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, f"{case}: exit {done.returncode}, {done.stderr[-300:]}"
    assert done.stdout.split()[-1:] == ["True"], f"{case}: the honest numbers, {done.stdout}"


def test_a_cache_folder_that_is_a_symlink_is_not_used(
    honest, private_cache, tmp_path, monkeypatch, assert_pinocchio
):
    link = tmp_path / "link"
    link.symlink_to(private_cache, target_is_directory=True)
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(link))
    before = sorted(p.name for p in (private_cache / "kernels").iterdir())
    rebuilt_equal(honest, "a symlinked cache", assert_pinocchio)
    after = sorted(p.name for p in (private_cache / "kernels").iterdir())
    assert after == before, f"a symlinked cache: nothing written through it: {after}"


def test_a_cache_owned_by_another_user_is_not_used(
    honest, private_cache, monkeypatch, assert_pinocchio
):
    so, meta = entry(private_cache)
    stamps = [(p.name, p.stat().st_mtime_ns) for p in sorted(so.parent.iterdir())]
    monkeypatch.setattr(os, "getuid", lambda: os.stat(private_cache).st_uid + 1)
    rebuilt_equal(honest, "another user's cache", assert_pinocchio)
    again = [(p.name, p.stat().st_mtime_ns) for p in sorted(so.parent.iterdir())]
    assert again == stamps, "another user's cache: nothing written into it"


@pytest.mark.parametrize("mode", [0o770, 0o707, 0o777])
def test_a_cache_others_can_write_is_not_trusted(mode, honest, private_cache, assert_pinocchio):
    """Entries that sat in a folder others could write are not loaded: built again."""
    so, _ = entry(private_cache)
    for folder in (private_cache, so.parent):
        folder.chmod(mode)
    rebuilt_equal(honest, f"a cache of mode {mode:o}", assert_pinocchio)
