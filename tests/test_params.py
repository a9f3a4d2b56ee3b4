"""Parameters: construction, validation messages, and the three file formats."""

from __future__ import annotations

import json
import math

import pytest
import yaml

from armdyn.errors import ArmdynError, InputFileError, ParameterError
from armdyn.robot.paramfile import arm_from_dict, read_params
from armdyn.robot.params import DEFAULT_GRAVITY, MAX_LINKS, Arm, JointLimits, Link, random_arm

LINKS = [{"L": 1.0, "r": 0.5, "m": 3.0, "Izz": 0.25}, {"L": 0.8, "r": 0.4, "m": 2.0, "Izz": 0.1}]


def toml_text(data: dict) -> str:
    lines = []
    for key in ("name", "gravity"):
        if key in data:
            lines.append(f"{key} = {json.dumps(data[key])}")
    for link in data["links"]:
        lines.append("[[links]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in link.items()]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("ext", [".toml", ".yaml", ".yml", ".json"])
def test_formats_give_the_same_arm(tmp_path, ext):
    data = {"name": "two", "gravity": [0.0, -9.8, 0.0], "links": LINKS}
    text = {".toml": toml_text(data), ".json": json.dumps(data)}.get(ext) or yaml.safe_dump(data)
    path = tmp_path / f"arm{ext}"
    path.write_text(text)
    arm = read_params(path)
    assert arm == arm_from_dict(data), f"{ext}: differs from the dict"
    assert arm.n == 2 and arm.name == "two" and arm.gravity == (0.0, -9.8, 0.0), ext
    assert [link.L for link in arm.links] == [1.0, 0.8], ext


def test_defaults_are_physical():
    link = Link(L=1.0, r=0.5, m=2.0, Izz=0.2)
    assert (link.Ixx, link.Iyy) == (0.2, 0.2), "Ixx, Iyy default to Izz"
    assert link.limits == JointLimits(), "default limits"
    arm = Arm(links=(link,))
    assert arm.gravity == DEFAULT_GRAVITY, "default gravity is (0, -9.81, 0)"


@pytest.mark.parametrize("n", [1, 2, 6, 30, MAX_LINKS])
def test_link_counts_accepted(n):
    assert random_arm(n, seed=n).n == n, f"n={n}"


@pytest.mark.parametrize(
    ("link", "needle"),
    [
        ({"L": -1.0}, "link 1: field 'L': -1 is not allowed; it must be >= 1e-12 m"),
        ({"L": 0.0}, "field 'L': 0 is not allowed; it must be >= 1e-12 m"),
        ({"m": 0}, "field 'm': 0 is not allowed; it must be >= 1e-12 kg"),
        ({"m": -2.0}, "field 'm': -2 is not allowed"),
        ({"Izz": -0.1}, "field 'Izz': -0.1 is not allowed; it must be >= 1e-12 kg·m²"),
        ({"m": math.nan}, "field 'm': nan is not finite"),
        ({"L": math.inf}, "field 'L': inf is not finite"),
        ({"r": -math.inf}, "field 'r': -inf is not finite"),
        ({"m": "heavy"}, "field 'm': 'heavy' is not a number"),
        ({"L": True}, "field 'L': True is not a number"),
        ({"Ixx": 0.01, "Iyy": 0.01}, "field 'Izz': 0.25 exceeds the sum of the other two"),
        ({"Ixx": -1.0}, "field 'Ixx': -1 is not allowed"),
    ],
)
def test_bad_link_values(link, needle):
    data = {"links": [dict(LINKS[0], **link)]}
    with pytest.raises(ParameterError) as info:
        arm_from_dict(data, source="arm.toml")
    message = str(info.value)
    assert needle in message, f"{link}: {message}"
    assert message.startswith("arm.toml: link 1: field"), f"{link}: names file and link"


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        (1e13, "field 'L': 1e+13 is too large; |value| <= 1e+12 is allowed"),
        (10**400, "field 'L': inf is not finite"),
        (1e-300, "field 'L': 1e-300 is not allowed; it must be >= 1e-12 m"),
    ],
)
def test_magnitudes_that_would_overflow_or_underflow(value, needle):
    with pytest.raises(ParameterError) as info:
        arm_from_dict({"links": [dict(LINKS[0], L=value)]})
    assert needle in str(info.value), f"L = {value:g}: {info.value}"


@pytest.mark.parametrize(
    ("names", "needle"),
    [
        (["a", "a"], "link 2: field 'name': 'a' is taken"),
        (["base_link", None], "link 1: field 'name': 'base_link' is taken"),
        (["link2", None], "link 2: field 'name': 'link2' is taken"),
        (["joint1", None], "'joint1' is taken"),
        (["a\u0001b", None], "is not allowed; a name of letters, digits"),
        (["has space", None], "is not allowed"),
    ],
)
def test_link_names_must_be_unique_and_safe(names, needle):
    links = [dict(LINKS[i], **({"name": n} if n else {})) for i, n in enumerate(names)]
    with pytest.raises(ParameterError) as info:
        arm_from_dict({"links": links})
    assert needle in str(info.value), f"{names}: {info.value}"


def test_arm_name_must_be_printable():
    with pytest.raises(ParameterError, match="is not a printable name"):
        arm_from_dict({"name": "a\nb", "links": LINKS})


def test_bad_link_names_the_link_number():
    data = {"links": [LINKS[0], dict(LINKS[1], m=-1.0)]}
    with pytest.raises(ParameterError, match=r"^a\.json: link 2: field 'm'") as info:
        arm_from_dict(data, source="a.json")
    assert (info.value.link, info.value.field, info.value.value) == (2, "m", -1.0), (
        f"the error's link, field and value: {info.value!r}"
    )


def test_missing_field():
    with pytest.raises(
        ParameterError,
        match=r"link 1: field 'Izz': missing; every link "
        r"needs L, r, m and Izz",
    ):
        arm_from_dict({"links": [{"L": 1.0, "r": 0.5, "m": 1.0}]})


@pytest.mark.parametrize(("key", "hint"), [("izz", "Izz"), ("mass", "m"), ("Lx", "L")])
def test_unknown_link_field_suggests(key, hint):
    with pytest.raises(ParameterError) as info:
        arm_from_dict({"links": [dict(LINKS[0], **{key: 1.0})]})
    message = str(info.value)
    assert f"unknown field '{key}'" in message, key
    assert "allowed: L, r, m, Izz" in message, key
    if hint:
        assert f"did you mean '{hint}'?" in message, key


def test_unknown_top_level_field():
    with pytest.raises(ParameterError, match=r"unknown field 'link' \(did you mean 'links'"):
        arm_from_dict({"link": LINKS})


@pytest.mark.parametrize("links", [[], None])
def test_zero_links(links):
    data = {"links": links} if links is not None else {}
    with pytest.raises(ParameterError) as info:
        arm_from_dict(data)
    assert "links" in str(info.value), links
    if links == []:
        assert f"0 links given; 1 to {MAX_LINKS} links are allowed" in str(info.value), links


def test_too_many_links():
    with pytest.raises(ParameterError, match=f"{MAX_LINKS + 1} links given"):
        arm_from_dict({"links": [LINKS[0]] * (MAX_LINKS + 1)})


@pytest.mark.parametrize("gravity", [[0, 1], "down", [0, "x", 0], [0, math.nan, 0]])
def test_bad_gravity(gravity):
    with pytest.raises(ParameterError, match="field 'gravity'"):
        arm_from_dict({"links": LINKS, "gravity": gravity})


def test_bad_limits():
    with pytest.raises(ParameterError, match="lower 1 is not below upper -1"):
        arm_from_dict({"links": [dict(LINKS[0], limits={"lower": 1.0, "upper": -1.0})]})
    with pytest.raises(ParameterError, match=r"unknown field 'low'.*did you mean 'lower'"):
        arm_from_dict({"links": [dict(LINKS[0], limits={"low": 1.0})]})


def test_visual_fields():
    arm = arm_from_dict({"links": [dict(LINKS[0], visual={"color": [1, 0, 0], "width": 0.1})]})
    assert (arm.links[0].color, arm.links[0].width) == ((1.0, 0.0, 0.0, 1.0), 0.1), (
        "visual: color (alpha 1 added) and width"
    )
    with pytest.raises(ParameterError, match=r"visual\.color"):
        arm_from_dict({"links": [dict(LINKS[0], visual={"color": [2, 0, 0]})]})


def test_link_table_must_be_a_table():
    with pytest.raises(ParameterError, match="link 1: a link must be a table of fields"):
        arm_from_dict({"links": [3.0]})


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        ("a.toml", "links = [", "a.toml: malformed TOML"),
        ("a.json", "{", "a.json: malformed JSON"),
        ("a.yaml", "links: [", "a.yaml: malformed YAML"),
        ("a.txt", "", "unknown extension '.txt'; allowed: .toml, .yaml, .yml, .json"),
    ],
)
def test_bad_files(tmp_path, name, text, needle):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InputFileError) as info:
        read_params(path)
    assert needle in str(info.value), name
    assert "\n" not in str(info.value), f"{name}: one line"


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        read_params(tmp_path / "absent.toml")


def test_every_error_is_an_armdyn_error():
    for cls in (InputFileError, ParameterError):
        assert issubclass(cls, ArmdynError), cls.__name__
