"""Where a URDF's meshes are: ``package://NAME/...``, ``file://...`` and plain paths.

ROS URDFs name their meshes ``package://NAME/meshes/x.stl``. NAME is found, in this order, in
the folders given as ``--package-path`` (:class:`MeshOptions`), ``HARVEST_ARM_PACKAGE_PATH``,
``ROS_PACKAGE_PATH`` (both ``os.pathsep`` lists) and the folders above the URDF. A folder is a
package NAME when it holds a ``package.xml`` whose ``<name>`` is NAME (or, without a
``package.xml``, when the folder itself is called NAME); a search folder may be the package
itself, hold it, or hold it a few levels down (as a ROS workspace's ``src/`` does).
``file:///abs/x.stl`` is that absolute path; relative paths are relative to the URDF's folder.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from arm.errors import FileFormatError, InvalidInput

PACKAGE_ENV = "HARVEST_ARM_PACKAGE_PATH"
ROS_ENV = "ROS_PACKAGE_PATH"
SEARCH_DEPTH = 3  # folders below a search folder in which a package.xml is looked for
COLLISION_MODELS = ("meshes", "capsules")


@dataclass(frozen=True)
class MeshOptions:
    """How a URDF arm's collision geometry is found.

    Attributes:
        package_path: folders searched first for ``package://`` packages (``--package-path``).
        collision: ``meshes`` (the URDF's collision elements; refuse when a mesh is missing) or
            ``capsules`` (capsules along the chain's links when a mesh is missing).
    """

    package_path: tuple[str, ...] = ()
    collision: str = "meshes"

    def __post_init__(self) -> None:
        if self.collision not in COLLISION_MODELS:
            raise InvalidInput("--collision", self.collision, " or ".join(COLLISION_MODELS))
        for folder in self.package_path:
            if not Path(folder).is_dir():
                raise InvalidInput("--package-path", folder, "an existing folder")


def search_folders(urdf_path: str | Path, options: MeshOptions | None = None) -> list[Path]:
    """Folders searched for packages, in order (duplicates and missing folders removed):
    the given ones and the environment's (searched below too), then the URDF's parents."""
    options = options or MeshOptions()
    folders = [Path(p) for p in options.package_path]
    for var in (PACKAGE_ENV, ROS_ENV):
        folders += [Path(p) for p in os.environ.get(var, "").split(os.pathsep) if p.strip()]
    folders += list(Path(urdf_path).resolve().parents)
    seen, out = set(), []
    for folder in folders:
        if folder.is_dir() and folder.resolve() not in seen:
            seen.add(folder.resolve())
            out.append(folder)
    return out


def _parents(urdf_path: str | Path) -> set[Path]:
    return set(Path(urdf_path).resolve().parents)


def package_name(folder: Path) -> str | None:
    """The ``<name>`` of ``folder/package.xml``; None without one (or when it is unreadable)."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        name = ET.parse(manifest).getroot().findtext("name")
    except (ET.ParseError, OSError):
        return None
    return name.strip() if name else None


def _is_package(folder: Path, name: str) -> bool:
    declared = package_name(folder)
    return declared == name if declared is not None else folder.name == name


def find_package(name: str, folders: list[Path], shallow: set[Path] = frozenset()) -> Path | None:
    """The folder of package ``name``: a search folder itself, a child, or deeper (up to
    ``SEARCH_DEPTH`` levels, except in the ``shallow`` folders: the URDF's parents)."""
    for folder in folders:
        if _is_package(folder, name):
            return folder
        if (folder / name).is_dir() and _is_package(folder / name, name):
            return folder / name
    for folder in folders:
        if folder.resolve() in shallow:
            continue
        found = _search_below(folder, name, SEARCH_DEPTH)
        if found is not None:
            return found
    return None


def _search_below(folder: Path, name: str, depth: int) -> Path | None:
    if depth <= 0:
        return None
    try:
        children = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return None
    for child in children:
        if package_name(child) == name:
            return child
    for child in children:
        if (child / "package.xml").is_file():
            continue  # a package does not hold other packages
        found = _search_below(child, name, depth - 1)
        if found is not None:
            return found
    return None


def resolve_mesh(uri: str, urdf_path: str | Path, folders: list[Path]) -> Path | None:
    """The file a URDF mesh ``filename`` names, or None when it does not exist."""
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        root = find_package(name, folders, _parents(urdf_path))
        path = None if root is None else root / rest
    elif uri.startswith("file://"):
        path = Path(uri[len("file://") :])
        if not path.is_absolute():
            path = Path(urdf_path).resolve().parent / path
    else:
        path = Path(uri)
        if not path.is_absolute():
            path = Path(urdf_path).resolve().parent / path
    return path if path is not None and path.is_file() else None


@dataclass(frozen=True)
class ResolvedUrdf:
    """A URDF whose collision mesh file names are absolute paths.

    Attributes:
        xml: the URDF text with every found mesh's ``filename`` replaced by its absolute path.
        missing: the mesh names not found, in file order (duplicates removed).
        folders: the folders that were searched.
    """

    xml: str
    missing: tuple[str, ...]
    folders: tuple[Path, ...]


def resolve_urdf_meshes(urdf_path: str | Path, options: MeshOptions | None = None) -> ResolvedUrdf:
    """Resolve every ``<mesh filename>`` of ``urdf_path`` (see the module docstring)."""
    folders = search_folders(urdf_path, options)
    tree = ET.parse(urdf_path)
    missing: list[str] = []
    for mesh in tree.getroot().iter("mesh"):
        uri = mesh.get("filename", "")
        found = resolve_mesh(uri, urdf_path, folders)
        if found is None:
            if uri not in missing:
                missing.append(uri)
        else:
            mesh.set("filename", str(found.resolve()))
    xml = ET.tostring(tree.getroot(), encoding="unicode")
    return ResolvedUrdf(xml, tuple(missing), tuple(folders))


def missing_mesh_error(urdf_path: str | Path, resolved: ResolvedUrdf) -> FileFormatError:
    """The one-line error for a missing mesh: which, where it was looked for, how to fix it."""
    first = resolved.missing[0]
    more = f" ({len(resolved.missing) - 1} more missing)" if len(resolved.missing) > 1 else ""
    hint = ""
    if first.startswith("package://"):
        name = first[len("package://") :].split("/", 1)[0]
        hint = f"pass --package-path DIR (the folder holding {name}/, or a workspace above it) "
        hint += f"or set {PACKAGE_ENV} or {ROS_ENV}, "
    return FileFormatError(
        f"{urdf_path}: collision mesh",
        first,
        f"a file found in the {len(resolved.folders)} searched folders{more}: {hint}"
        "or plan without meshes with --collision capsules",
    )
