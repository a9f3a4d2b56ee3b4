"""The derivation cache holds data only: planted or hostile entries never run and are rebuilt."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import entry_data, seal_entry

import armdyn
from armdyn.params import random_arm
from armdyn.symbolic import cache, cachefile, exprdata
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.derived import Derivation


@pytest.fixture(scope="module")
def default_arm_entry(tmp_path_factory):
    """A cache folder holding the default arm's entry and the folder's key, derived once."""
    folder = tmp_path_factory.mktemp("primed") / "cache"
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("ARMDYN_CACHE_DIR", str(folder))
        derive(armdyn.load(None))
    return folder


@pytest.fixture
def primed_cache(private_cache, default_arm_entry):
    """A private cache already holding the default arm's entry (a copy, key included), as
    an honest derivation leaves it; returns its path."""
    shutil.copytree(default_arm_entry, private_cache)
    return private_cache


def entry_path(folder, robot):
    return folder / f"{cache.key(robot, True)}.json"


def loaded(key, robot=None):
    """Return the cached derivation of ``key`` for ``robot`` (default arm), or None."""
    robot = robot or armdyn.load(None)
    expect = {"n": robot.n, "gravity": tuple(robot.gravity.tolist()), "symbolic": True}
    return cache.load(key, Derivation, expect, robot_name="x", source="x")


def planted(folder, robot, change):
    """Derive once (the entry is written), then rewrite the entry with ``change(data)``."""
    honest = derive(robot)
    path = entry_path(folder, robot)
    data = entry_data(path)
    change(data)
    seal_entry(path, data)
    return honest, path


def _point_g_at(data, *nodes):
    """Append ``nodes`` to the entry's table (indices relative to the first one appended)
    and make the last entry (G's) the last of them."""
    table = data["table"]
    base = len(table["nodes"])
    for node in nodes:
        table["nodes"].append([node[0], *[base + a if isinstance(a, int) else a for a in node[1:]]])
    table["roots"][-1] = len(table["nodes"]) - 1


HOSTILE = {
    "python in a symbol name": lambda d: _point_g_at(
        d, ["S", "__import__('os').system('touch PWNED')"]
    ),
    "huge power": lambda d: _point_g_at(d, ["I", "10"], ["I", "100000000000"], ["Pow", 0, 1]),
    "power tower": lambda d: _point_g_at(
        d, ["I", "9" * 40], ["I", "64"], *[["Pow", k, 1] for k in [0, 2, 3, 4, 5, 6, 7]]
    ),
    "huge integer": lambda d: _point_g_at(d, ["I", "9" * 5000]),
    "unknown node": lambda d: _point_g_at(d, ["S", "q1"], ["exec", 0]),
    "a later node": lambda d: _point_g_at(d, ["Add", 5, 6]),
    "itself": lambda d: (
        _point_g_at(d, ["Mul", 0, 0])
        or d["table"]["nodes"][-1].__setitem__(1, len(d["table"]["nodes"]) - 1)
    ),
    "a product of numbers": lambda d: _point_g_at(d, ["I", "7"], ["I", "3"], ["Mul", 0, 1]),
    "a bool index": lambda d: _point_g_at(d, ["S", "q1"], ["cos", True]),
    "deep nesting": lambda d: _point_g_at(
        d, ["S", "q1"], *[["Add" if k % 2 else "Mul", 0, k - 1] for k in range(1, 2001)]
    ),
    "too many joints": lambda d: d.__setitem__("n", 100000),
    "parameters of other names": lambda d: d.__setitem__(
        "parameters", [[f"Lx{k}", v] for k, (_, v) in enumerate(d["parameters"])]
    ),
    "a parameter that is not a number": lambda d: d["parameters"][0].__setitem__(1, float("nan")),
    "roots of the wrong count": lambda d: d["table"]["roots"].pop(),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_entries_are_refused_and_rebuilt(case, primed_cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    robot = armdyn.load(None)
    honest, path = planted(primed_cache, robot, HOSTILE[case])
    start = time.perf_counter()
    assert loaded(cache.key(robot, True)) is None, f"{case}: refused"
    assert time.perf_counter() - start < 30, f"{case}: refused without long work"
    again = derive(robot)
    assert again.G == honest.G, f"{case}: derived again, the same G"
    assert "__import__" not in path.read_text(), f"{case}: the entry is rewritten"
    assert not (tmp_path / "PWNED").exists(), f"{case}: nothing ran"


def test_a_table_of_too_many_nodes_is_refused(primed_cache):
    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(primed_cache, robot)
    text, head = json.dumps(entry_data(path)), '"nodes": ['
    assert head in text, "the entry's node table"
    seal_entry(path, text.replace(head, head + '["pi"], ' * (exprdata.MAX_NODES + 1), 1))
    assert loaded(cache.key(robot, True)) is None, "more than MAX_NODES nodes: refused"
    assert derive(robot).G == honest.G, "derived again, the same G"


def test_a_symlink_or_a_file_others_can_write_is_not_read(primed_cache, tmp_path):
    robot = armdyn.load(None)
    derive(robot)
    path = entry_path(primed_cache, robot)
    key = cache.key(robot, True)
    assert loaded(key) is not None, "an honest entry is read"
    path.chmod(0o666)
    assert loaded(key) is None, "group/world-writable entry refused"
    path.chmod(0o600)
    target = tmp_path / "elsewhere.json"
    target.write_text(path.read_text())
    path.unlink()
    path.symlink_to(target)
    assert loaded(key) is None, "a symlink is not followed"


def test_a_cache_root_others_can_write_is_refused_with_one_line(tmp_path, monkeypatch, capsys):
    root = tmp_path / "shared"
    root.mkdir()
    root.chmod(0o777)
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(root))
    monkeypatch.setattr(cachefile, "_WARNED", set())
    d = derive(armdyn.load(None))
    assert d.n == 3, "derived without the cache"
    assert os.listdir(root) == [], "nothing written to a shared folder"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("armdyn: warning: cache folder"), err


def test_planted_python_files_in_the_cache_never_run(primed_cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    robot = armdyn.load(None)
    derive(robot)
    pycache = primed_cache / "__pycache__"
    pycache.mkdir()
    for name in ("fast.py", "__pycache__/fast.cpython-311.pyc"):
        (primed_cache / name).write_text("open('PWNED', 'w').close()\n")
    form = armdyn.explicit_form(robot, [[0.1, 0.2, 0.3]] * 2, engine="closed-form")
    assert form.engine == "closed-form", "the closed form is built in memory"
    assert not (tmp_path / "PWNED").exists(), "no file from the cache folder ran"


def test_a_cache_entry_that_fails_the_build_check_is_made_again(primed_cache, tmp_path):
    """A valid entry with a wrong m11 (m12's expression) passes the reader; the closed form
    made from it disagrees with Pinocchio, so it is made again without the cache, which is
    rewritten."""
    from armdyn.apps.engines import compile_closed_form

    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(primed_cache, robot)
    data = entry_data(path)
    data["table"]["roots"][0] = data["table"]["roots"][1]
    seal_entry(path, data)
    assert loaded(cache.key(robot, True)).M[0, 0] == honest.M[0, 1], "the wrong m11 is read"
    q = np.array([0.3, -0.2, 0.5])
    engine = compile_closed_form(armdyn.load(None))
    ref = armdyn.explicit_form(robot, q, engine="pinocchio")
    assert np.allclose(engine.single(q).M, ref.M, rtol=1e-12, atol=0), "the honest entries"
    assert loaded(cache.key(robot, True)).M == honest.M, "entry rewritten"


@pytest.mark.parametrize("n", [1, 3, 4])
def test_planar_arms_of_n_links_share_one_entry_with_their_own_values(private_cache, n):
    """The entries of a symbolic planar arm depend on n and gravity only: a second arm of n
    links reads the first one's, with its own parameter values (and never the first's),
    and its own fingerprint (never the first one's eliminated code, numbers included)."""
    from armdyn.symbolic.derivation import numeric

    first, second = (armdyn.load(random_arm(n, seed=seed)) for seed in (11, 12))
    numeric(derive(first))  # the first arm's eliminated code is cached too
    steps = []
    got = derive(second, progress=steps.append)
    assert steps == [f"read the derivation of 'random_{n}_12' from the cache"], (
        f"n={n}: the second arm's derivation is read from the cache: {steps}"
    )
    entries = [f.name for f in private_cache.glob("*.json") if "-code" not in f.name]
    assert entries == [f"{cache.key(first, True)}.json"], f"n={n}: one entry for both arms"
    fresh = derive(second, use_cache=False)
    assert got.parameters == fresh.parameters, f"n={n}: the second arm's own values"
    assert cache.fingerprint(got) == cache.fingerprint(fresh), f"n={n}: its own fingerprint"
    assert cache.fingerprint(got) != cache.fingerprint(derive(first)), f"n={n}: not arm 1's"
    for term in "MBCG":
        assert getattr(got, term) == getattr(fresh, term), f"n={n}: {term} as derived afresh"
    q = np.linspace(0.3, -0.7, n)
    ref = armdyn.explicit_form(second, q, engine="pinocchio")
    for term, value in zip("MBCG", numeric(got)(q)):
        want = getattr(ref, term)
        scale = max(np.abs(want).max(initial=0.0), 1e-300)
        assert np.abs(value - want).max(initial=0.0) <= 1e-12 * scale, f"n={n}: {term} of arm 2"


SHARED = {
    # (q1 + q2) doubled 40 times by sharing: 2^40 terms written out, 43 nodes in the file
    "a doubling shared subtree": lambda d: _point_g_at(
        d,
        ["S", "q1"],
        ["S", "q2"],
        ["Add", 0, 1],
        *[["Add", 2 + k, 2 + k] for k in range(40)],
    ),
    # a product of distinct factors that doubles: canonical, caught by the tree size
    "an alternating doubling": lambda d: _point_g_at(
        d,
        ["S", "q1"],
        ["S", "q2"],
        ["S", "q3"],
        ["Add", 0, 1],
        *[
            node
            for k in range(30)
            for node in (
                ["Mul", 1, 3 + 3 * k],
                ["Mul", 2, 3 + 3 * k],
                ["Add", 4 + 3 * k, 5 + 3 * k],
            )
        ],
    ),
    "a float that is not finite": lambda d: _point_g_at(d, ["F", "nan"]),
    "a rational of denominator 0": lambda d: _point_g_at(d, ["R", "1", "0"]),
    "i from a power": lambda d: _point_g_at(d, ["I", "-1"], ["R", "1", "2"], ["Pow", 0, 1]),
    "a power of a power": lambda d: _point_g_at(
        d, ["S", "q1"], ["I", "16"], ["Pow", 0, 1], ["Pow", 2, 1]
    ),
    "a symbolic exponent": lambda d: _point_g_at(d, ["S", "q1"], ["Pow", 0, 0]),
    "gravity of another robot": lambda d: d.__setitem__("gravity", [0.0, -1.0, 0.0]),
    "n as a float": lambda d: d.__setitem__("n", 3.0),
    "a huge gravity": lambda d: d.__setitem__("gravity", [0.0, 10**400, 0.0]),
    "a symbol that is no joint or parameter": lambda d: _point_g_at(d, ["S", "q7"]),
    "a power of a product": lambda d: _point_g_at(
        d, ["S", "q1"], ["S", "q2"], ["Mul", 0, 1], ["I", "2"], ["Pow", 2, 3]
    ),
    # sympy distributes (x1 ⋯ xK)^e over K factors: K·P objects from P small nodes
    "powers of a long product": lambda d: _point_g_at(
        d,
        *[["S", f"L{k}"] for k in range(1, 3001)],
        ["Mul", *range(3000)],
        *[
            node
            for e in range(2, 40)
            for node in (["I", str(e)], ["Pow", 3000, 3001 + 2 * (e - 2)])
        ],
    ),
}


@pytest.mark.parametrize("case", list(SHARED))
def test_entries_costly_or_not_this_robots_are_refused(case, primed_cache):
    robot = armdyn.load(None)
    honest, path = planted(primed_cache, robot, SHARED[case])
    start = time.perf_counter()
    assert loaded(cache.key(robot, True)) is None, f"{case}: refused"
    assert time.perf_counter() - start < 30, f"{case}: refused without long work"
    assert derive(robot).G == honest.G, f"{case}: derived again, the same G"


def _swap_parameters(path):
    """Double every parameter value of the entry, keeping its old MAC line."""
    head, _, body = path.read_text().partition("\n")
    data = json.loads(body)
    data["parameters"] = [[name, 2.0 * value] for name, value in data["parameters"]]
    path.write_text(f"{head}\n{json.dumps(data)}")


def test_an_entry_changed_without_the_key_is_ignored_by_derive(primed_cache):
    """Other numbers in an honest-looking entry (L1 = 2 for 1, say) fail its MAC: derive
    prints the robot's own entries and rewrites the entry."""
    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(primed_cache, robot)
    _swap_parameters(path)
    assert loaded(cache.key(robot, True)) is None, "a changed entry: refused"
    again = derive(robot)
    assert again.parameters == honest.parameters, "derived again with the robot's values"
    assert entry_data(path)["parameters"] == [[s.name, v] for s, v in honest.parameters.items()]
    assert loaded(cache.key(robot, True)) is not None, "the rewritten entry is read"


@pytest.mark.parametrize("case", ["no MAC line", "a MAC of other text", "a truncated MAC"])
def test_an_entry_without_its_mac_is_refused(case, primed_cache):
    robot = armdyn.load(None)
    derive(robot)
    path = entry_path(primed_cache, robot)
    head, _, body = path.read_text().partition("\n")
    text = {
        "no MAC line": body,
        "a MAC of other text": f"{head}\n{body} ",
        "a truncated MAC": f"{head[:-1]}\n{body}",
    }[case]
    path.write_text(text)
    assert loaded(cache.key(robot, True)) is None, f"{case}: refused"


def test_an_entry_under_another_name_or_from_another_cache_is_refused(tmp_path, monkeypatch):
    one, two = armdyn.load(None), armdyn.load(random_arm(4, seed=5))
    assert cache.key(one, True) != cache.key(two, True), "two entries, under two names"
    first, second = tmp_path / "first", tmp_path / "second"
    for folder in (first, second):
        monkeypatch.setenv("ARMDYN_CACHE_DIR", str(folder))
        derive(one), derive(two)
    assert (first / "key").read_text() != (second / "key").read_text(), "a key per folder"
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(second))
    entry_path(first, one).replace(entry_path(second, one))  # another folder's entry
    assert loaded(cache.key(one, True), one) is None, "an entry of another cache: refused"
    entry_path(second, two).replace(entry_path(second, one))  # the other arm's, renamed
    assert loaded(cache.key(one, True), one) is None, "another entry under this name: refused"
    assert derive(one).G == derive(armdyn.load(None)).G, "derived again"
    assert loaded(cache.key(one, True), one) is not None, "and sealed again"


@pytest.mark.parametrize("mode", [0o640, 0o604])
def test_a_key_others_can_read_disables_the_cache_with_one_line(
    mode, primed_cache, monkeypatch, capsys
):
    robot = armdyn.load(None)
    derive(robot)
    key = primed_cache / "key"
    key.chmod(mode)
    monkeypatch.setattr(cachefile, "_WARNED", set())
    capsys.readouterr()
    assert loaded(cache.key(robot, True)) is None, f"key mode {mode:o}: the cache unused"
    before = entry_path(primed_cache, robot).read_text()
    derive(armdyn.load(random_arm(2, seed=1)))
    assert entry_path(primed_cache, robot).read_text() == before, "nothing rewritten"
    assert len(list(primed_cache.glob("*.json"))) == 1, "nothing new written"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("armdyn: warning: cache key"), err


def test_a_lost_key_makes_every_entry_stale(primed_cache):
    robot = armdyn.load(None)
    honest = derive(robot)
    (primed_cache / "key").unlink()
    assert loaded(cache.key(robot, True)) is None, "entries of the lost key: refused"
    assert derive(robot).G == honest.G, "derived again"
    assert (primed_cache / "key").stat().st_mode & 0o777 == 0o600, "a new private key"
    assert loaded(cache.key(robot, True)) is not None, "sealed under the new key"


@pytest.mark.parametrize(
    "head",
    ["\ufeffarmdyn-hmac-sha256 ", "armdyn-hmac-sha256 é", "\u2028", "é no line break"],
    ids=["BOM", "accent", "line separator", "no newline"],
)
def test_a_first_line_of_any_characters_is_refused_and_rebuilt(head, primed_cache):
    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(primed_cache, robot)
    body = path.read_text().partition("\n")[2]
    path.write_text(head + ("" if "no line" in head else "\n" + body))
    assert loaded(cache.key(robot, True)) is None, f"{head!r}: refused, no exception"
    assert derive(robot).G == honest.G, f"{head!r}: derived again"
    assert loaded(cache.key(robot, True)) is not None, f"{head!r}: sealed again"


@pytest.mark.parametrize("content", ["", "not hex", "ab" * 31, "ab" * 33])
def test_a_private_key_that_is_no_key_is_made_again(content, primed_cache, capsys):
    robot = armdyn.load(None)
    derive(robot)
    key = primed_cache / "key"
    key.write_text(content)
    assert loaded(cache.key(robot, True)) is None, f"key {content!r}: nothing read with it"
    honest = derive(robot)
    fresh = key.read_text()
    assert len(bytes.fromhex(fresh)) == 32 and fresh != content, f"key {content!r}: made again"
    assert loaded(cache.key(robot, True)).G == honest.G, "entries sealed under the new key"
    assert "warning" not in capsys.readouterr().err, f"key {content!r}: repaired silently"


def test_a_key_with_a_line_break_is_read_as_it_is(primed_cache):
    robot = armdyn.load(None)
    derive(robot)
    key = primed_cache / "key"
    key.write_text(key.read_text() + "\n")
    assert loaded(cache.key(robot, True)) is not None, "hex digits and a newline: the same key"


def test_a_signal_while_the_key_is_made_leaves_no_temporary_file(tmp_path):
    """SIGTERM sent from inside the key's creation (an audit hook on os.link): the
    temporary key file is removed, then the process ends with status 143."""
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    script = (
        "import os, signal, sys\n"
        "def hook(event, args):\n"
        "    if event == 'os.link':\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "sys.addaudithook(hook)\n"
        "from armdyn.symbolic import cachefile\n"
        f"cachefile._key(__import__('pathlib').Path({str(folder)!r}), create=True)\n"
        "print('not reached')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 128 + signal.SIGTERM, f"SIGTERM: status {done.returncode}"
    assert "not reached" not in done.stdout, "the signal ended the process"
    assert [f for f in os.listdir(folder) if f != "key"] == [], f"left: {os.listdir(folder)}"


@pytest.mark.parametrize("kind", ["fifo", "symlink", "empty folder"])
def test_an_entry_path_that_is_no_file_is_replaced_by_the_entry(kind, primed_cache, tmp_path):
    """Ignored when read, then the next derivation writes a sealed entry in its place; a
    symlink loses its name only, its target is untouched."""
    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(primed_cache, robot)
    path.unlink()
    target = tmp_path / "target.json"
    target.write_text("keep me")
    {"fifo": lambda: os.mkfifo(path), "symlink": lambda: path.symlink_to(target)}.get(
        kind, lambda: path.mkdir()
    )()
    assert loaded(cache.key(robot, True)) is None, f"{kind}: not read (and no blocking)"
    assert derive(robot).G == honest.G, f"{kind}: derived again"
    assert path.is_file() and not path.is_symlink(), f"{kind}: an entry file in its place"
    assert loaded(cache.key(robot, True)) is not None, f"{kind}: the new entry is read"
    assert target.read_text() == "keep me", f"{kind}: a link's target is never written"


def test_a_table_read_again_is_decoded_once_and_given_in_new_containers(private_cache):
    """The memory of decoded tables is keyed by their content: the same entry read again
    gives equal, separate matrices; a re-sealed entry with other content is decoded anew."""
    robot = armdyn.load(random_arm(2, seed=8))
    first = derive(robot)
    calls = []
    real = exprdata.decode

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    cache._DECODED.clear()
    try:
        exprdata.decode = counted
        again, third = derive(robot), derive(robot)
        assert len(calls) == 1, f"random_arm(2, 8): decoded {len(calls)} times, not once"
        assert again.M == first.M and third.M == again.M, "random_arm(2, 8): the same entries"
        again.M[0, 0] = 0
        assert third.M[0, 0] != 0, "random_arm(2, 8): each derivation has its own matrices"
        path = entry_path(private_cache, robot)
        data = entry_data(path)
        data["table"]["roots"][-1] = data["table"]["roots"][0]  # G2 := m11
        seal_entry(path, data)
        changed = derive(robot)
        assert len(calls) == 2, "random_arm(2, 8): an entry of other content is decoded"
        assert changed.G[1] == first.M[0, 0], "random_arm(2, 8): the changed entry is read"
        for k in range(cache.DECODED_KEEP + 2):
            other = armdyn.load(random_arm(2, seed=20 + k))
            derive(other, symbolic=False)  # derived and written
            derive(other, symbolic=False)  # read and decoded
        assert len(cache._DECODED) == cache.DECODED_KEEP, "at most DECODED_KEEP kept"
    finally:
        exprdata.decode = real
