"""Parameters files: TOML, YAML or JSON (chosen by extension) read into an Arm.

The file holds an optional ``name``, an optional ``gravity``, an optional ``convention``
(``"planar"``, the default, or ``"dh"``/``"mdh"`` for a Denavit–Hartenberg table) and one
``links`` table per link, base to tip (DESIGN.md). Unknown fields are refused with the
nearest allowed name; a field of the other convention says which convention it belongs to.
"""

from __future__ import annotations

import difflib
import json
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from armdyn.errors import InputFileError, ParameterError, near_names
from armdyn.files import read_user_text
from armdyn.limits import MAX_ROBOT_FILE_BYTES, shown
from armdyn.robot.dh import CONVENTIONS, DHArm, DHLink
from armdyn.robot.params import EXTENSIONS, Arm, JointLimits, Link

_LINK_FIELDS = ("L", "r", "m", "Izz", "Ixx", "Iyy", "name", "limits", "visual")
_DH_LINK_FIELDS = (
    "joint",
    "a",
    "alpha",
    "d",
    "theta",
    "m",
    "com",
    "Ixx",
    "Iyy",
    "Izz",
    "Ixy",
    "Ixz",
    "Iyz",
    "name",
    "limits",
    "visual",
    "Jm",
    "gear",
)
_LIMIT_FIELDS = ("lower", "upper", "effort", "velocity")
_VISUAL_FIELDS = ("color", "width")
_ARM_FIELDS = ("name", "gravity", "convention", "links")
_ALL_CONVENTIONS = ("planar", *CONVENTIONS)
# Long or other libraries' names of fields (lower-cased, without "_", "-" and spaces), each
# with the fields it may mean, first the planar one: "did you mean" names the first that
# the table allows, where difflib finds no close spelling (mass → m, com → r).
_ALIASES: dict[str, tuple[str, ...]] = {
    "mass": ("m",),
    "masses": ("m",),
    "weight": ("m",),
    "length": ("L", "a"),
    "len": ("L", "a"),
    "linklength": ("L", "a"),
    "inertia": ("Izz",),
    "izz": ("Izz",),
    "inertiazz": ("Izz",),
    "momentofinertia": ("Izz",),
    "com": ("r", "com"),
    "cm": ("r", "com"),
    "centerofmass": ("r", "com"),
    "centreofmass": ("r", "com"),
    "rcom": ("r", "com"),
    "lc": ("r", "com"),
    "r": ("r", "com"),
    "twist": ("alpha",),
    "angle": ("theta",),
    "offset": ("theta", "d"),
    "type": ("joint",),
    "jointtype": ("joint",),
    "kind": ("joint",),
    "gearratio": ("gear",),
    "ratio": ("gear",),
    "motorinertia": ("Jm",),
    "armature": ("Jm",),
    "limit": ("limits",),
    "color": ("visual",),
    "colour": ("visual", "color"),
    "rgb": ("visual", "color"),
    "rgba": ("visual", "color"),
    "min": ("lower",),
    "max": ("upper",),
    "low": ("lower",),
    "high": ("upper",),
    "torque": ("effort",),
    "force": ("effort",),
    "speed": ("velocity",),
    "g": ("gravity",),
    "link": ("links",),
}


def _alias(key: str, allowed: Sequence[str], *, fuzzy: bool = False) -> str | None:
    """Return the allowed field a long name (fuzzy: or a misspelling of one) means, or None."""
    word = "".join(ch for ch in key if ch not in " _-").lower()
    if fuzzy and word not in _ALIASES:
        close = difflib.get_close_matches(word, list(_ALIASES), n=1, cutoff=0.8)
        word = close[0] if close else word
    name = next((name for name in _ALIASES.get(word, ()) if name in allowed), None)
    return name if name != key else None


def near_fields(key: str, allowed: Sequence[str]) -> str:
    """Return ``" (did you mean 'm'?)"`` for a misspelt field or a long name (mass → m), or ``""``.

    The common long names come first (``_ALIASES``: mass → m, length → L (a in DH tables),
    inertia and izz → Izz, com and centre_of_mass → r (com in DH tables) …), then a close
    spelling of an allowed field (:func:`armdyn.errors.near_names`), then a close spelling
    of a long name (lenght → L).
    """
    name = _alias(key, allowed)
    hint = f" (did you mean '{name}'?)" if name else near_names(key, allowed)
    if not hint:
        name = _alias(key, allowed, fuzzy=True)
        hint = f" (did you mean '{name}'?)" if name else ""
    return hint


def _check_keys(
    data: Any,
    allowed: Sequence[str],
    *,
    source: str,
    link: int | None,
    what: str,
    field_name: str | None = None,
    other: tuple[Sequence[str], str] | None = None,
) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise ParameterError(
            f"{what} must be a table of fields, not {type(data).__name__}",
            source=source,
            link=link,
            field=field_name,
            value=data,
            allowed="a table",
        )
    for key in data:
        if key in allowed:
            continue
        if other is not None and key in other[0]:
            name = _alias(str(key), allowed)
            hint = f" (did you mean '{name}'?)" if name else ""
            why = f"belongs to {other[1]}, not to this file's convention{hint}"
        else:
            why = f"unknown field '{key}'{near_fields(str(key), allowed)}"
        raise ParameterError(
            f"{why}; allowed: " + ", ".join(allowed),
            source=source,
            link=link,
            field=str(key),
            value=key,
            allowed=list(allowed),
        )
    return data


def arm_from_dict(data: Any, *, source: str = "<python>") -> Arm | DHArm:
    """Build an :class:`Arm` (or a :class:`~armdyn.robot.dh.DHArm`) from a file's data."""
    data = _check_keys(data, _ARM_FIELDS, source=source, link=None, what="the file")
    convention = data.get("convention", "planar")
    if convention not in _ALL_CONVENTIONS:
        raise ParameterError(
            f"{convention!r} is not a convention; allowed: " + ", ".join(_ALL_CONVENTIONS),
            source=source,
            field="convention",
            value=convention,
            allowed=list(_ALL_CONVENTIONS),
        )
    if "links" not in data:
        raise ParameterError(
            "missing; one [[links]] table per link is required",
            source=source,
            field="links",
            allowed="1 or more links",
        )
    raw_links = data["links"]
    if not isinstance(raw_links, list):
        raise ParameterError(
            "must be a list of link tables",
            source=source,
            field="links",
            value=raw_links,
            allowed="a list of tables",
        )
    kwargs: dict[str, Any] = {}
    if "name" in data:
        kwargs["name"] = data["name"]
    if "gravity" in data:
        kwargs["gravity"] = data["gravity"]
    if convention != "planar":
        links = [_dh_link_from_dict(raw, source, i) for i, raw in enumerate(raw_links, start=1)]
        return DHArm(links=tuple(links), convention=convention, source=source, **kwargs)
    links = [_link_from_dict(raw, source, i) for i, raw in enumerate(raw_links, start=1)]
    return Arm(links=tuple(links), source=source, **kwargs)


def _dh_link_from_dict(raw: Any, source: str, index: int) -> DHLink:
    raw = _check_keys(
        raw,
        _DH_LINK_FIELDS,
        source=source,
        link=index,
        what="a link",
        other=(_LINK_FIELDS, 'the planar convention (convention = "planar")'),
    )
    for required in ("joint", "m"):
        if required not in raw:
            raise ParameterError(
                "missing; every link of a DH table needs joint and m "
                "(a, alpha, d, theta, com and the inertia default to 0)",
                source=source,
                link=index,
                field=required,
                allowed=["joint", "m"],
            )
    kwargs = {k: raw[k] for k in _DH_LINK_FIELDS if k in raw and k not in ("limits", "visual")}
    kwargs.update(_limits_and_visual(raw, source, index))
    return DHLink(**kwargs, source=source, index=index)


def _limits_and_visual(raw: Mapping[str, Any], source: str, index: int) -> dict[str, Any]:
    """Return the Link/DHLink keyword arguments of a link's ``limits`` and ``visual``."""
    kwargs: dict[str, Any] = {}
    if "limits" in raw:
        limits = _check_keys(
            raw["limits"],
            _LIMIT_FIELDS,
            source=source,
            link=index,
            what="limits",
            field_name="limits",
        )
        kwargs["limits"] = JointLimits(**limits, source=source, link=index)
    if "visual" in raw:
        visual = _check_keys(
            raw["visual"],
            _VISUAL_FIELDS,
            source=source,
            link=index,
            what="visual",
            field_name="visual",
        )
        if "color" in visual:
            color = visual["color"]
            if isinstance(color, (str, bytes)) or not isinstance(color, Sequence):
                raise ParameterError(
                    f"{color!r} is not a list of numbers",
                    source=source,
                    link=index,
                    field="visual.color",
                    value=color,
                    allowed="[r, g, b] or [r, g, b, a] in [0, 1]",
                )
            kwargs["color"] = tuple(color)
        if "width" in visual:
            kwargs["width"] = visual["width"]
    return kwargs


def _link_from_dict(raw: Any, source: str, index: int) -> Link:
    raw = _check_keys(
        raw,
        _LINK_FIELDS,
        source=source,
        link=index,
        what="a link",
        other=(_DH_LINK_FIELDS, 'the DH conventions (convention = "dh" or "mdh")'),
    )
    for required in ("L", "r", "m", "Izz"):
        if required not in raw:
            raise ParameterError(
                "missing; every link needs L, r, m and Izz",
                source=source,
                link=index,
                field=required,
                allowed=["L", "r", "m", "Izz"],
            )
    kwargs = {k: raw[k] for k in ("L", "r", "m", "Izz", "Ixx", "Iyy", "name") if k in raw}
    kwargs.update(_limits_and_visual(raw, source, index))
    return Link(**kwargs, source=source, index=index)


def read_params(path: str | os.PathLike[str]) -> Arm | DHArm:
    """Read a parameters file (.toml, .yaml/.yml or .json) into an Arm or a DHArm.

    The file is read through :func:`armdyn.files.read_user_text` (a regular file of at
    most MAX_ROBOT_FILE_BYTES); duplicate keys are refused in every format, and YAML
    aliases and anchors are refused.

    Raises:
        InputFileError: The file is missing, of an unknown kind or malformed.
        ParameterError: A field is missing, unknown or invalid.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in EXTENSIONS:
        raise InputFileError(
            f"{path}: unknown extension '{path.suffix}'; allowed: " + ", ".join(EXTENSIONS),
            value=path.suffix,
            allowed=EXTENSIONS,
        )
    text = read_user_text(path, max_bytes=MAX_ROBOT_FILE_BYTES)
    try:
        if ext == ".toml":
            data = tomllib.loads(text)
        elif ext == ".json":
            data = json_load(text)
        else:
            data = _yaml_load(text)
    except Exception as exc:  # noqa: BLE001 - each parser has its own error types
        detail = " ".join(str(exc).split())[:200]
        kind = {".toml": "TOML", ".json": "JSON"}.get(ext, "YAML")
        raise InputFileError(f"{path}: malformed {kind}: {detail}", value=str(path)) from None
    return arm_from_dict(data, source=str(path))


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` of :func:`json_load`: refuse a key given twice."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {shown(key)}; each key may be given once")
        out[key] = value
    return out


def json_load(text: str) -> Any:
    """``json.loads`` that refuses duplicate keys (as TOML does) and deep nesting."""
    try:
        return json.loads(text, object_pairs_hook=_unique_pairs)
    except RecursionError:
        raise ValueError("nested too deeply") from None


def _yaml_load(text: str) -> Any:
    """``yaml.safe_load`` without aliases, anchors or duplicate keys.

    It also reads ``1e-3`` as a number (YAML 1.2, not 1.1). Aliases are refused so that a
    few hundred bytes cannot expand into gigabytes.
    """
    import yaml  # yaml: ~40 ms at start-up, only for .yaml files

    class Loader(yaml.SafeLoader):
        def compose_node(self, parent: Any, index: Any) -> Any:
            event = self.peek_event()
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                mark = event.start_mark
                raise ValueError(
                    f"line {mark.line + 1}: YAML anchors and aliases (&, *) are "
                    "not allowed; write each value out"
                )
            return super().compose_node(parent, index)

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            seen: set[Any] = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if key in seen:
                    raise ValueError(
                        f"line {key_node.start_mark.line + 1}: duplicate key "
                        f"{shown(key)}; each key may be given once"
                    )
                if isinstance(key, (str, int, float, bool)) or key is None:
                    seen.add(key)
            return super().construct_mapping(node, deep=deep)

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
        list("-+0123456789."),
    )
    return yaml.load(text, Loader=Loader)  # noqa: S506 - a SafeLoader subclass
