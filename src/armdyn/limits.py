"""The bounds armdyn puts on every input, and the functions that enforce them.

Robot, solution, mesh and cache files are hostile: each is read through
:func:`armdyn.files.read_user_bytes` with one of the byte caps below, robots are refused
above :data:`MAX_JOINTS`, and the work of ``check`` and ``derive`` is bounded up front so
that any accepted input finishes well under a minute and 1 GB on a small machine. Error
messages quote user values through :func:`shown`, which never builds a whole ``repr``.
"""

from __future__ import annotations

import reprlib
from typing import Any

from armdyn.errors import ArmdynError, ConfigurationError, ModelError

MAX_ROBOT_FILE_BYTES = 8_000_000  # [bytes] parameters and URDF files (erd's largest: 211 kB)
MAX_SOLUTION_FILE_BYTES = 4_000_000  # [bytes] solution files
MAX_MESH_BYTES = 64_000_000  # [bytes] one mesh or texture (erd's largest mesh: 29 MB)
MAX_JOINTS = 128  # movable joints of any robot (erd's largest, tiago_dual, has 101)
MAX_URDF_ELEMENTS = 1024  # <link> plus <joint> elements of a URDF, fixed joints included
MAX_SAMPLES = 10_000  # `check --samples`
DEFAULT_SAMPLES = 100  # random configurations of `check` when --samples is not given
MAX_CHECK_WORK = 16_000_000  # configurations × check_cost(n) of one `check` (16 s, 0.5 GB)
DERIVE_MAX_DOF = 9  # `derive` above this many joints needs --force (erd:panda has 9)
SYMBOLIC_MAX_DOF = DERIVE_MAX_DOF  # `check` skips its symbolic solver above this many joints
DERIVE_SECONDS = {6: 12.0, 8: 37.0, 10: 130.0}  # [s] measured: random planar arms, 2 cores
MAX_DIFFERENCE_TERMS = 2_000  # terms of one expanded `yours − expected` of check --solution
MAX_DIFFERENCES_TOTAL = 6_000  # terms of all the expanded differences of one check
MAX_DATA_FILE_BYTES = 256_000_000  # [bytes] identification DATA (CSV or .npz)
MAX_DATA_ROWS = 2_000_000  # samples of one DATA file (33 min at 1 kHz)
MAX_DATA_CELL_CHARS = 64  # characters of one CSV cell
MAX_SHOWN_CHARS = 80  # characters of a user value quoted in an error message

_REPR = reprlib.Repr()
_REPR.maxstring = MAX_SHOWN_CHARS
_REPR.maxother = MAX_SHOWN_CHARS
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxlevel = 3


def shown(value: Any) -> str:
    """Return a ``repr`` of ``value`` of at most about MAX_SHOWN_CHARS characters.

    Built with :mod:`reprlib`, so a huge list or string is never turned into text whole.
    """
    text = _REPR.repr(value)
    if len(text) > MAX_SHOWN_CHARS:
        text = text[: MAX_SHOWN_CHARS - 3] + "..."
    return text


def clip(text: str) -> str:
    """Return ``text`` cut to MAX_SHOWN_CHARS characters (``...`` marks a cut), unquoted."""
    text = str(text)
    return text if len(text) <= MAX_SHOWN_CHARS else text[: MAX_SHOWN_CHARS - 3] + "..."


def check_joint_count(n: int, source: str) -> None:
    """Refuse a robot of more than MAX_JOINTS movable joints.

    Raises:
        ModelError: ``n`` is above the cap.
    """
    if n > MAX_JOINTS:
        raise ModelError(
            f"{source}: {n} movable joints; at most MAX_JOINTS = {MAX_JOINTS} "
            "joints are supported (larger robots would exhaust memory)",
            value=n,
            allowed=f"<= {MAX_JOINTS} joints",
        )


def check_urdf_size(elements: int, source: str) -> None:
    """Refuse a URDF of more than MAX_URDF_ELEMENTS links and joints (before parsing it).

    Raises:
        ModelError: ``elements`` is above the cap.
    """
    if elements > MAX_URDF_ELEMENTS:
        raise ModelError(
            f"{source}: {elements} <link> and <joint> elements; at most "
            f"MAX_URDF_ELEMENTS = {MAX_URDF_ELEMENTS} are supported (and at most "
            f"{MAX_JOINTS} movable joints)",
            value=elements,
            allowed=f"<= {MAX_URDF_ELEMENTS} elements",
        )


def check_samples(samples: int) -> None:
    """Refuse a ``--samples`` count above MAX_SAMPLES.

    Raises:
        ConfigurationError: ``samples`` is negative or above the cap.
    """
    if not 0 <= samples <= MAX_SAMPLES:
        raise ConfigurationError(
            f"--samples {samples}: 0 to MAX_SAMPLES = {MAX_SAMPLES} is "
            "allowed (more would take minutes)",
            value=samples,
            allowed=f"0..{MAX_SAMPLES}",
        )


def special_configurations(n: int) -> int:
    """Return how many special configurations ``check`` adds to the random ones (3 + 2n)."""
    return 3 + 2 * n


def check_cost(n: int) -> int:
    """Return the work of one configuration of ``check`` on n joints.

    n³: the finite-difference Christoffel symbols and B hold n³ numbers per configuration
    (memory); 1000 n: the per-joint Pinocchio calls (time); 25·2ⁿ up to SYMBOLIC_MAX_DOF
    joints: evaluating the symbolic closed form, whose size doubles with each joint. One
    unit is about 1 µs and 30 bytes (measured: erd:ur5, erd:panda, a 64-link arm).
    """
    return n**3 + 1000 * n + (25 * 2**n if n <= SYMBOLIC_MAX_DOF else 0)


def check_work(n: int, samples: int) -> None:
    """Refuse a ``check`` whose work (configurations × cost) is above MAX_CHECK_WORK.

    Raises:
        ConfigurationError: The check would exceed the budget; the message says the
            largest ``--samples`` that fits, or that the robot is too large for ``check``.
    """
    check_samples(samples)
    configurations = samples + special_configurations(n)
    work = configurations * check_cost(n)
    if work <= MAX_CHECK_WORK:
        return
    room = MAX_CHECK_WORK // check_cost(n) - special_configurations(n)
    hint = (
        f"--samples {room} or fewer fits"
        if room >= 0
        else f"a robot of {n} joints does not fit even without random samples"
    )
    raise ConfigurationError(
        f"check of {n} joints at {configurations} configurations is {work:,} units of work "
        f"({check_cost(n):,} per configuration); the limit is MAX_CHECK_WORK = "
        f"{MAX_CHECK_WORK:,} (about 16 s and 0.5 GB); {hint}",
        value=samples,
        allowed=f"configurations × {check_cost(n)} <= {MAX_CHECK_WORK}",
    )


def derive_estimate(n: int) -> str:
    """Return the rough time ``derive`` takes for n joints, in words (from DERIVE_SECONDS)."""
    known = max(k for k in DERIVE_SECONDS if k <= max(n, min(DERIVE_SECONDS)))
    seconds = DERIVE_SECONDS[known] * 2.0 ** (max(n - known, 0))
    if seconds < 120:
        return f"about {seconds:.0f} s"
    if seconds < 7200:
        return f"about {seconds / 60:.0f} minutes"
    return f"about {seconds / 3600:.0f} hours or more"


def check_derive_size(n: int, force: bool) -> None:
    """Refuse deriving more than DERIVE_MAX_DOF joints symbolically unless ``force``.

    Raises:
        ArmdynError: ``n`` is above DERIVE_MAX_DOF and ``force`` is false.
    """
    if n > DERIVE_MAX_DOF and not force:
        raise ArmdynError(
            f"derive of {n} joints would take {derive_estimate(n)} (measured "
            f"on symbolic arms); at most DERIVE_MAX_DOF = {DERIVE_MAX_DOF} "
            "joints are derived without --force (pass --force to go ahead)",
            value=n,
            allowed=f"<= {DERIVE_MAX_DOF} joints, or --force",
        )
