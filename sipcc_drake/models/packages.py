"""Where the files a robot description names live: package://, package:///, file:// and plain paths.

A description names its meshes ``package://NAME/rest`` (ROS), ``package:///NAME/rest`` (an
empty package field: the first path segment is the package, as some ROS tools write it),
``model://NAME/rest`` (Gazebo), ``file:///abs/path`` or a path relative to the description.
A package NAME is looked up, first hit wins, in

1. ``package_paths``: (NAME, folder) pairs the caller gives (``--package-path NAME=DIR``);
2. ``package.xml`` files in the folders above the description (the package they name);
3. the layout of installed description packages: a folder above the description that is
   named NAME, or that holds a folder NAME (``share/NAME/...`` of ament, catkin and cmeel
   installs: example-robot-data's URDFs say ``package://example-robot-data/robots/...`` while
   its package.xml is named ``example_robot_descriptions``);
4. ``$ROS_PACKAGE_PATH``: each folder on it that is named NAME or holds a folder NAME, then
   the package.xml files below them (Drake's PackageMap.PopulateFromRosPackagePath).

The lookups go through Drake's PackageMap, the library made for this. A package found nowhere
is an UnresolvedPackageError (an InputError) naming the package and every place searched.
"""

from __future__ import annotations

import logging
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path
from urllib.parse import unquote

from pydrake.multibody.parsing import PackageMap

from sipcc_drake.errors import InputError, ModelError, UnresolvedPackageError

logger = logging.getLogger(__name__)

#: URI schemes whose first path segment names a package.
PACKAGE_SCHEMES = ("package://", "model://")


def parse_package_path(text: str) -> tuple[str, Path]:
    """(NAME, folder) of a ``NAME=DIR`` given on the command line (``--package-path``).

    InputError naming the text and what is accepted unless NAME is non-empty and DIR a folder.
    """
    name, sep, folder = str(text).partition("=")
    name, folder = name.strip(), folder.strip()
    if not sep or not name or not folder or "/" in name:
        raise InputError(f"--package-path {text!r}: expected NAME=DIR (a package name without '/', "
                         "then '=', then its folder), e.g. example-robot-data=/opt/share/example-robot-data")
    path = Path(folder).expanduser()
    if not path.is_dir():
        raise InputError(f"--package-path {text!r}: {str(path)!r} is not a folder")
    return name, path.resolve()


def package_paths_of(values: Iterable[str | tuple[str, str | os.PathLike]] | Mapping | None
                     ) -> tuple[tuple[str, Path], ...]:
    """The (NAME, folder) pairs of ``NAME=DIR`` strings, pairs or a {NAME: DIR} mapping (checked)."""
    if values is None:
        return ()
    if isinstance(values, Mapping):
        values = list(values.items())
    if isinstance(values, str):
        values = [values]
    out = []
    for value in values:
        if isinstance(value, str):
            out.append(parse_package_path(value))
        else:
            name, folder = value
            out.append(parse_package_path(f"{name}={folder}"))
    return tuple(out)


def _package_xml_name(path: Path) -> str | None:
    try:
        name = ET.parse(path).getroot().findtext("name")
    except (ET.ParseError, OSError) as e:
        logger.warning("package file %s not readable (%s); ignored", path, e)
        return None
    return name.strip() if name else None


class PackageResolver:
    """Resolves the URIs of one description file (see the module docstring for the order).

    description_path: the URDF or SDFormat file whose URIs are resolved (relative paths are
    relative to its folder). package_paths: (NAME, folder) pairs, searched first. environ: the
    environment whose ROS_PACKAGE_PATH is read (default os.environ).
    """

    def __init__(self, description_path: str | os.PathLike,
                 package_paths: Iterable[tuple[str, Path]] = (),
                 environ: Mapping[str, str] | None = None) -> None:
        self.description_path = Path(description_path).resolve()
        self.package_paths = tuple((name, Path(folder)) for name, folder in package_paths)
        self.environ = os.environ if environ is None else environ
        self.map = PackageMap.MakeEmpty()
        for name, folder in self.package_paths:
            if not self.map.Contains(name):
                self.map.Add(name, str(folder))
        self._xml_folders: list[Path] = []
        for folder in self.description_path.parents:
            xml = folder / "package.xml"
            if xml.is_file():
                self._xml_folders.append(folder)
                name = _package_xml_name(xml)
                if name and not self.map.Contains(name):
                    self.map.Add(name, str(folder))
        self._ros_map: PackageMap | None = None

    def ros_package_path(self) -> list[Path]:
        """The folders on $ROS_PACKAGE_PATH (empty entries dropped)."""
        text = self.environ.get("ROS_PACKAGE_PATH", "")
        return [Path(p) for p in text.split(os.pathsep) if p.strip()]

    def package_folder(self, name: str) -> Path:
        """The folder of package ``name``; UnresolvedPackageError naming where it was looked for."""
        if self.map.Contains(name):
            return Path(self.map.GetPath(name))
        for folder in self.description_path.parents:  # installed layout: share/NAME/...
            for candidate in (folder, folder / name):
                if candidate.name == name and candidate.is_dir():
                    self.map.Add(name, str(candidate))
                    return candidate
        for folder in self.ros_package_path():
            for candidate in (folder, folder / name):
                if candidate.name == name and candidate.is_dir():
                    self.map.Add(name, str(candidate))
                    return candidate
        ros = self._ros_packages()
        if ros is not None and ros.Contains(name):
            self.map.Add(name, ros.GetPath(name))
            return Path(ros.GetPath(name))
        raise UnresolvedPackageError(self._not_found(name))

    def _ros_packages(self) -> PackageMap | None:
        """The package.xml packages below $ROS_PACKAGE_PATH (crawled once, when first needed)."""
        if self._ros_map is None and self.ros_package_path():
            self._ros_map = PackageMap.MakeEmpty()
            for folder in self.ros_package_path():
                if folder.is_dir():
                    try:
                        self._ros_map.PopulateFromFolder(str(folder))
                    except Exception as e:  # Drake raises on conflicting package.xml names
                        logger.warning("ROS_PACKAGE_PATH folder %s not crawled: %s", folder, e)
        return self._ros_map

    def _not_found(self, name: str) -> str:
        given = ", ".join(f"{n}={p}" for n, p in self.package_paths) or "none given"
        xmls = ", ".join(f"{p}/package.xml" for p in self._xml_folders) or "none found"
        ros = os.pathsep.join(str(p) for p in self.ros_package_path()) or "unset"
        return (f"robot description {str(self.description_path)!r} names package {name!r}, which was "
                f"found nowhere; searched: --package-path ({given}); package.xml files above the "
                f"description ({xmls}); folders above it named {name!r} or holding a folder {name!r} "
                f"(up to {self.description_path.anchor}); ROS_PACKAGE_PATH ({ros}). Give its folder "
                f"with --package-path {name}=DIR (or package_paths={{{name!r}: DIR}})")

    def resolve(self, uri: str, *, what: str = "file") -> Path:
        """The absolute path of a file named by ``uri`` in the description.

        ModelError when the path it resolves to is not a file; UnresolvedPackageError when its
        package is found nowhere.
        """
        text = uri.strip()
        for scheme in PACKAGE_SCHEMES:
            if text.startswith(scheme):
                rest = unquote(text[len(scheme):]).lstrip("/")  # package:///NAME/...: NAME first
                name, _, relative = rest.partition("/")
                if not name:
                    raise ModelError(f"robot description {str(self.description_path)!r}: {what} URI "
                                     f"{uri!r} names no package")
                path = self.package_folder(name) / relative
                break
        else:
            if text.startswith("file://"):
                path = Path(unquote(text[len("file://"):]))
            elif "://" in text:
                raise ModelError(f"robot description {str(self.description_path)!r}: {what} URI {uri!r} "
                                 "has an unsupported scheme; accepted: package://, package:///, "
                                 "model://, file:// or a path")
            else:
                path = Path(text)
            if not path.is_absolute():
                path = self.description_path.parent / path
        if not path.is_file():
            raise ModelError(f"robot description {str(self.description_path)!r}: {what} {uri!r} "
                             f"resolves to {str(path)!r}, which does not exist (or is not a file)")
        return path.resolve()
