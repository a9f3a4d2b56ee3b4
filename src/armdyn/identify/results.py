"""The result files of an identification: -o as .urdf, .json or .toml, written atomically.

:func:`check_output` refuses a bad ``-o`` before the fit; :func:`write` writes a result by
its suffix: the identified URDF (:func:`armdyn.identify.physical.identified_urdf`), the
``--json`` object with the values by name (:func:`result_dict`), or the same as TOML
(:func:`toml_text`, a writer of the few TOML forms a result needs).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from armdyn.errors import ArmdynError, ConfigurationError
from armdyn.files import atomic_write_text, check_target
from armdyn.identify.physical import by_name, identified_urdf, problems
from armdyn.robot.model import Robot

SUFFIXES = (".urdf", ".toml", ".json")


def check_output(path: str | os.PathLike[str]) -> Path:
    """Refuse now (before a fit) an output path of an unknown suffix or a missing folder.

    Raises:
        ConfigurationError: The suffix is not .urdf, .toml or .json.
        InputFileError: The folder is missing or the target is not a regular file.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigurationError(
            f"-o {path}: unknown kind '{suffix or path}'; {', '.join(SUFFIXES)} are allowed",
            value=str(path),
            allowed=list(SUFFIXES),
        )
    return check_target(path)


def result_dict(result: Any) -> dict[str, Any]:
    """Return the ``--json`` object of a result plus "values" and "nominal" by name."""
    out = dict(result.as_dict())
    names = result.parameters
    out["values"] = by_name(names, result.values)
    out["nominal"] = by_name(names, result.nominal)
    return out


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_string(text: str) -> str:
    # json's escapes are TOML's (\" \\ \n \t \uXXXX …); DEL must be escaped in TOML too
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_key(key: str) -> str:
    return key if _BARE.match(key) else _toml_string(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return "nan" if math.isnan(x) else repr(x)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value if v is not None) + "]"
    raise ArmdynError(f"cannot write {type(value).__name__} to TOML", value=str(value)[:40])


def toml_text(obj: Mapping[str, Any]) -> str:
    """Return ``obj`` as TOML: strings, numbers, lists, tables and lists of tables.

    None values (JSON's null: a singular condition number, an undetermined σ %) are left
    out, TOML having no null.
    """
    plain, tables, arrays = [], [], []
    for key, value in obj.items():
        if value is None:
            continue
        if isinstance(value, Mapping):
            tables.append((key, value))
        elif isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
            arrays.append((key, value))
        else:
            plain.append(f"{_toml_key(key)} = {_toml_value(value)}")
    lines = plain
    for key, table in tables:
        lines += ["", f"[{_toml_key(key)}]"]
        lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items() if v is not None]
    for key, items in arrays:
        for item in items:
            lines += ["", f"[[{_toml_key(key)}]]"]
            lines += [
                f"{_toml_key(k)} = {_toml_value(v)}" for k, v in item.items() if v is not None
            ]
    return "\n".join(lines) + "\n"


def write(path: str | os.PathLike[str], result: Any, robot: Robot | None = None) -> Path:
    """Write an identification result to ``path`` by its suffix, atomically.

    ``.urdf``: the robot's URDF with the identified inertials (:func:`identified_urdf`;
    every body must be physically consistent); ``.json``: the ``--json`` object plus
    "values" and "nominal" ({standard name: value}); ``.toml``: the same keys as TOML.

    Args:
        path: The file to write.
        result: An :class:`~armdyn.identify.fit.Identification`.
        robot: The robot as loaded, before joints left out of the data were locked (its
            URDF is written, those joints still moving); default ``result.model_robot``.

    Raises:
        ConfigurationError: An unknown suffix.
        ArmdynError: A .urdf of a result with a body that is not physically consistent.
    """
    path = check_output(path)
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        used = result.model_robot
        bad = problems(result.parameters, result.values, used.joint_names)
        if bad:
            raise ArmdynError(
                f"{path}: not written: the identified bodies are not physically consistent "
                f"({'; '.join(bad)}); --method consistent keeps every body physical",
                value=bad,
            )
        text = identified_urdf(used, robot or used, result.parameters, result.values)
    elif suffix == ".json":
        text = json.dumps(result_dict(result), indent=1) + "\n"
    else:
        text = toml_text(result_dict(result))
    return atomic_write_text(path, text)
