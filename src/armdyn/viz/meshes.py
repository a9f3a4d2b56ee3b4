"""Mesh files of a URDF, resolved inside the robot's package folder and read only as data.

A mesh path (``package://``, ``file://`` or relative) must resolve, symlinks followed,
inside the robot's package folder; so must every file a mesh refers to (COLLADA
``<init_from>`` images, which meshcat embeds in the HTML). Meshes and images are regular
files of at most MAX_MESH_BYTES, and a COLLADA file with a DOCTYPE is refused (its XML is
parsed by meshcat's loader, which would expand entities). OBJ ``mtllib`` materials are
never read: meshcat embeds the OBJ text alone.
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from armdyn.errors import InputFileError, ModelError
from armdyn.files import read_user_bytes
from armdyn.limits import MAX_MESH_BYTES, clip

_OUTSIDE = "--allow-outside-meshes"


def _inside(path: Path, base: Path | None, allow_outside: bool, what: str) -> None:
    if not allow_outside and (base is None or not path.is_relative_to(base)):
        raise ModelError(
            f"{what} resolves to {clip(str(path))}, outside the robot's package "
            f"folder {base}; only files inside it are loaded (pass {_OUTSIDE} "
            "to allow it)",
            value=str(path),
            allowed=str(base),
        )


def mesh_file(name: str, package_dir: Path | None, allow_outside: bool = False) -> Path:
    """Resolve one URDF mesh ``filename`` inside ``package_dir`` and check what it refers to.

    Raises:
        ModelError: The mesh (or an image it names) lies outside the package folder, is
            missing, is not a regular file, is too large or declares a DOCTYPE.
    """
    base = package_dir.resolve() if package_dir is not None else None
    if name.startswith("package://"):
        pkg, _, rest = name[len("package://") :].partition("/")
        roots = [] if base is None else [base, *base.parents]
        found = [
            r if r.name == pkg else r / pkg for r in roots if r.name == pkg or (r / pkg).is_dir()
        ]
        path = (found[0] / rest) if found else Path(name)
    else:
        path = Path(name[len("file://") :] if name.startswith("file://") else name)
        if not path.is_absolute() and base is not None:
            path = base / path
    path = path.resolve()
    what = f"mesh '{clip(name)}'"
    _inside(path, base, allow_outside, what)
    if not path.exists():
        raise ModelError(f"{what}: no such file {clip(str(path))}", value=name)
    data = _read(path, what)
    if path.suffix.lower() == ".dae":
        for image in collada_images(data, what):
            target = (path.parent / image).resolve()
            label = f"{what}: image '{clip(image)}'"
            _inside(target, base, allow_outside, label)
            _read(target, label)
    return path


def _read(path: Path, what: str) -> bytes:
    try:
        return read_user_bytes(path, max_bytes=MAX_MESH_BYTES)
    except InputFileError as exc:
        raise ModelError(f"{what}: {exc}", value=str(path)) from None


def collada_images(data: bytes, what: str) -> list[str]:
    """Return the ``<init_from>`` paths of a COLLADA file's ``<library_images>``.

    These are the files meshcat's loader reads and embeds. Raises ModelError for a
    DOCTYPE, malformed XML or an empty ``<init_from>``.
    """
    parser = etree.XMLParser(
        resolve_entities=False, load_dtd=False, no_network=True, huge_tree=False
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"{what}: malformed COLLADA: {clip(str(exc))}", value=what) from None
    info = root.getroottree().docinfo
    if info.doctype or info.internalDTD is not None:
        raise ModelError(
            f"{what}: COLLADA declares a DOCTYPE; entities are never expanded, "
            "remove the declaration",
            value=what,
        )
    images = []
    for library in root.iter("{*}library_images"):
        for element in library.iter("{*}init_from"):
            if not element.text:  # taken verbatim, as meshcat's loader takes it
                raise ModelError(f"{what}: an image <init_from> is empty", value=what)
            images.append(element.text)
    return images
