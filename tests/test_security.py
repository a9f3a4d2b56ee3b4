"""Hostile robot and solution files through the command line: the one reader, YAML, JSON.

Each test runs the attack itself through ``armdyn``'s command line (run_armdyn) with a
timeout, so a regression that hangs fails instead of stalling the run.
"""

from __future__ import annotations

import os
import time

import pytest

from armdyn.limits import MAX_ROBOT_FILE_BYTES, MAX_SHOWN_CHARS
from armdyn.robot.params import planar_arm
from tests.helpers import assert_refused, run_armdyn, toml_text

LINK = "[[links]]\nL = 1.0\nr = 0.5\nm = 1.0\nIzz = 0.1\n"


def _attack(*args: str, budget: float = 30.0, cwd=None):
    start = time.monotonic()
    result = run_armdyn(*args, cwd=cwd, timeout=60)
    elapsed = time.monotonic() - start
    assert elapsed < budget, f"{args}: took {elapsed:.1f} s"
    return result


@pytest.mark.parametrize("ext", [".toml", ".yaml", ".json", ".urdf"])
@pytest.mark.parametrize("kind", ["devzero", "fifo", "folder"])
def test_robot_file_that_is_not_a_regular_file_is_refused(tmp_path, ext, kind):
    target = tmp_path / f"robot{ext}"
    if kind == "devzero":
        target.symlink_to("/dev/zero")
        word = "a character device"
    elif kind == "fifo":
        os.mkfifo(target)
        word = "a FIFO"
    else:
        target.mkdir()
        word = "a folder"
    result = _attack("explicit", str(target), "--q", "0", budget=20)
    assert_refused(result, str(target), word, "only a regular file", case=f"{kind}{ext}")


@pytest.mark.parametrize("ext", [".toml", ".urdf"])
def test_robot_file_above_the_cap_is_refused_while_reading(tmp_path, ext):
    target = tmp_path / f"big{ext}"
    target.write_bytes(b" " * (MAX_ROBOT_FILE_BYTES + 1))
    result = _attack("explicit", str(target), "--q", "0")
    assert_refused(result, f"larger than {MAX_ROBOT_FILE_BYTES:,} bytes", case=f"big{ext}")


def test_robot_file_that_is_not_utf8_is_refused(tmp_path):
    target = tmp_path / "latin.toml"
    target.write_bytes(b'name = "caf\xe9"\n' + LINK.encode())
    assert_refused(_attack("explicit", str(target), "--q", "0"), "not UTF-8", case="latin-1")


def test_solution_file_symlink_to_dev_zero_is_refused(tmp_path):
    target = tmp_path / "solution.toml"
    target.symlink_to("/dev/zero")
    result = _attack("check", "--solution", str(target), budget=20)
    assert_refused(result, "a character device", case="solution -> /dev/zero")


def test_solution_fifo_is_refused_without_blocking(tmp_path):
    target = tmp_path / "solution.json"
    os.mkfifo(target)
    assert_refused(
        _attack("check", "--solution", str(target), budget=20), "a FIFO", case="solution FIFO"
    )


def test_yaml_alias_bomb_is_refused_fast_and_small(tmp_path):
    rows = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    rows += [
        f"{chr(98 + i)}: &{chr(98 + i)} [" + ",".join([f"*{chr(97 + i)}"] * 9) + "]"
        for i in range(8)
    ]
    bomb = "\n".join(rows) + "\n"
    assert len(bomb) < 600, "case alias bomb: it is meant to be a few hundred bytes"
    target = tmp_path / "bomb.yaml"
    target.write_text(bomb)
    result = _attack("explicit", str(target), "--q", "0", budget=15)
    assert_refused(result, "malformed YAML", "anchors and aliases", case="alias bomb")
    assert len(result.stderr) < 400, f"alias bomb: error of {len(result.stderr)} characters"


def test_yaml_single_anchor_is_refused(tmp_path):
    target = tmp_path / "anchor.yaml"
    target.write_text("links:\n  - &one {L: 1.0, r: 0.5, m: 1.0, Izz: 0.1}\n  - *one\n")
    assert_refused(
        _attack("explicit", str(target), "--q", "0,0"), "line 2", "aliases", case="anchor"
    )


@pytest.mark.parametrize(
    "ext, text, key",
    [
        (".yaml", "links:\n  - {L: 1.0, r: 0.5, m: 1.0, m: 9.0, Izz: 0.1}\n", "'m'"),
        (".yaml", "name: a\nname: b\nlinks:\n  - {L: 1.0, r: 0.5, m: 1.0, Izz: 0.1}\n", "'name'"),
        (".json", '{"links": [{"L": 1, "r": 0.5, "m": 1, "m": 9, "Izz": 0.1}]}', "'m'"),
        (".json", '{"links": [], "links": [{"L": 1, "r": 0.5, "m": 1, "Izz": 0.1}]}', "'links'"),
    ],
)
def test_duplicate_keys_are_refused_in_yaml_and_json(tmp_path, ext, text, key):
    target = tmp_path / f"dup{ext}"
    target.write_text(text)
    assert_refused(
        _attack("explicit", str(target), "--q", "0"), "duplicate key", key, case=f"{ext} {key}"
    )


def test_duplicate_keys_are_refused_in_a_json_solution(tmp_path):
    target = tmp_path / "dup.json"
    target.write_text('{"M": [], "M": [], "B": [], "C": [], "G": []}')
    assert_refused(
        _attack("check", "--solution", str(target)), "duplicate key", "'M'", case="solution JSON"
    )


def test_yaml_that_is_well_formed_still_loads(tmp_path):
    target = tmp_path / "two.yaml"
    target.write_text(
        "name: two\nlinks:\n  - {L: 1.0, r: 0.5, m: 1.0, Izz: 1e-1}\n"
        "  - {L: 1.0, r: 0.5, m: 1.0, Izz: 0.1}\n"
    )
    result = _attack("explicit", str(target), "--q", "0,0")
    assert result.returncode == 0, f"plain YAML: {result.stderr}"


@pytest.mark.parametrize("field", ["name", "gravity"])
def test_error_lines_quote_at_most_a_short_prefix_of_a_value(tmp_path, field):
    value = '"' + "x" * 200_000 + '"' if field == "name" else "[" + "1.0, " * 100_000 + "1.0]"
    target = tmp_path / "long.toml"
    target.write_text(f"{field} = {value}\n" + LINK)
    result = _attack("explicit", str(target), "--q", "0")
    assert_refused(result, case=f"long {field}")
    assert len(result.stderr) < 200 + 2 * MAX_SHOWN_CHARS + len(str(target)), (
        f"long {field}: error line of {len(result.stderr)} characters"
    )


def test_error_lines_quote_a_long_solution_key_briefly(tmp_path):
    data = {"M" * 100_000: "0"}
    target = tmp_path / "keys.toml"
    target.write_text(toml_text(data).replace('"0"', '"0"', 1))
    result = _attack("check", "--solution", str(target))
    assert_refused(result, "unknown key", case="long key")
    assert len(result.stderr) < 600, f"long key: error line of {len(result.stderr)} characters"


def test_a_valid_parameters_file_reads_as_before(tmp_path):
    arm = planar_arm(2)
    target = tmp_path / "ok.toml"
    target.write_text(
        "".join(
            f"[[links]]\nL = {lk.L}\nr = {lk.r}\nm = {lk.m}\nIzz = {lk.Izz}\n" for lk in arm.links
        )
    )
    result = _attack("explicit", str(target), "--q", "0.1,0.2", "--json")
    assert result.returncode == 0 and '"M"' in result.stdout, f"valid TOML: {result.stderr}"


def test_a_parameters_file_above_the_link_cap_is_refused_fast(tmp_path):
    from armdyn.robot.params import MAX_LINKS

    target = tmp_path / "long.toml"
    target.write_text(LINK * (MAX_LINKS + 1))
    result = _attack("explicit", str(target), "--q", "0", budget=15)
    assert_refused(
        result, f"{MAX_LINKS + 1} links given", f"1 to {MAX_LINKS} links", case="65 links"
    )


def test_a_thousand_link_parameters_file_is_refused_fast(tmp_path):
    target = tmp_path / "huge.yaml"
    target.write_text("links:\n" + "  - {L: 1.0, r: 0.5, m: 1.0, Izz: 0.1}\n" * 1000)
    assert_refused(_attack("check", str(target), budget=15), "1000 links given", case="1000 links")
