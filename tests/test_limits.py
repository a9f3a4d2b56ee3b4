"""armdyn.limits: the caps and the functions that enforce them (no subprocess)."""

from __future__ import annotations

import pytest

from armdyn.errors import ArmdynError, ConfigurationError, ModelError
from armdyn.limits import (
    DERIVE_MAX_DOF,
    MAX_CHECK_WORK,
    MAX_JOINTS,
    MAX_SAMPLES,
    MAX_SHOWN_CHARS,
    check_cost,
    check_derive_size,
    check_joint_count,
    check_samples,
    check_work,
    clip,
    shown,
    special_configurations,
)


@pytest.mark.parametrize(
    "value",
    ["x" * 10**6, list(range(10**6)), {"k" * 10**5: 1}, b"\x00" * 10**6, (("a",) * 1000,) * 1000],
)
def test_shown_is_short_for_any_value(value):
    text = shown(value)
    assert len(text) <= MAX_SHOWN_CHARS, f"{type(value).__name__}: {len(text)} characters"


def test_shown_keeps_a_short_value_as_its_repr():
    assert shown("m1") == "'m1'", "short strings are their repr"
    assert shown([1.0, 2.0]) == "[1.0, 2.0]", "short lists are their repr"


def test_clip_cuts_and_marks_the_cut():
    assert clip("abc") == "abc", "short text unchanged"
    long = clip("y" * 1000)
    assert len(long) == MAX_SHOWN_CHARS and long.endswith("..."), f"cut: {long!r}"


def test_joint_cap_allows_the_cap_and_refuses_one_more():
    check_joint_count(MAX_JOINTS, "robot")
    with pytest.raises(ModelError, match=f"at most MAX_JOINTS = {MAX_JOINTS}"):
        check_joint_count(MAX_JOINTS + 1, "robot")


def test_samples_cap():
    check_samples(MAX_SAMPLES)
    for bad in (-1, MAX_SAMPLES + 1):
        with pytest.raises(ConfigurationError, match=f"MAX_SAMPLES = {MAX_SAMPLES}"):
            check_samples(bad)


@pytest.mark.parametrize("n", [1, 3, 6, 9, 24, 48])
def test_check_work_accepts_exactly_what_fits(n):
    room = MAX_CHECK_WORK // check_cost(n) - special_configurations(n)
    if room < 0:
        with pytest.raises(ConfigurationError, match="does not fit even without"):
            check_work(n, 0)
        return
    check_work(n, min(room, MAX_SAMPLES))
    if room < MAX_SAMPLES:
        with pytest.raises(ConfigurationError, match=f"--samples {room} or fewer fits"):
            check_work(n, room + 1)


def test_check_cost_grows_as_n_cubed_for_large_robots():
    assert check_cost(64) == 64**3 + 1000 * 64, "64 joints: n³ + 1000 n"
    assert check_cost(9) == 9**3 + 9000 + 25 * 2**9, "9 joints: with the symbolic solver"


def test_derive_size_needs_force_above_the_cap():
    check_derive_size(DERIVE_MAX_DOF, False)
    check_derive_size(DERIVE_MAX_DOF + 5, True)
    with pytest.raises(ArmdynError, match="--force"):
        check_derive_size(DERIVE_MAX_DOF + 1, False)
