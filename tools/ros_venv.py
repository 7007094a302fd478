"""Make a plain venv with the ROS 2 Jazzy PyPI wheels usable as an ament/colcon-like prefix.

Run with the venv's own interpreter (``.venv/bin/python tools/ros_venv.py COMMAND``):

``fix-cmake``
    The wheels' exported CMake targets name the include directories of the machine that built
    them (``/opt/python/cp3XX-cp3XX/...``); CMake refuses include directories that do not exist.
    Rewrite them to this interpreter's ``sysconfig`` include dir and ``numpy.get_include()``.
    Idempotent.

``install-share``
    An editable ``pip install -e .`` does not run ``data_files``, so put what
    ``ament_index_python.get_package_share_directory('tasched_ros')`` needs into the prefix:
    the ament index marker, ``share/tasched_ros/package.xml`` and ``share/tasched_ros/config``
    (symlinks into the source tree, so config edits show up without reinstalling). Idempotent.

``freeze``
    Print the venv's installed PyPI distributions as ``name==version`` lines for
    ``constraints.txt`` (skips the egg-info metadata the ROS wheels carry inside them and any
    editable/local install).
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import sysconfig
from pathlib import Path

PACKAGE = "tasched_ros"
SOURCE = Path(__file__).resolve().parent.parent

_PY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
_NP_INCLUDE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include"
)


def fix_cmake(prefix: Path) -> int:
    """Rewrite foreign include paths in ``prefix/share/*/cmake/*.cmake``; return files changed."""
    import numpy

    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    for path in (py_include, np_include):
        if not Path(path).is_dir():
            raise SystemExit(f"include directory {path} does not exist (python headers missing?)")
    changed = 0
    for cmake_file in sorted(prefix.glob("share/*/cmake/*.cmake")):
        text = cmake_file.read_text()
        if "/opt/python/" not in text:
            continue
        new = _NP_INCLUDE.sub(np_include, text)
        new = _PY_INCLUDE.sub(py_include, new)
        if new != text:
            cmake_file.write_text(new)
            changed += 1
    return changed


def _link(target: Path, link: Path) -> None:
    if link.is_symlink() or link.is_file():
        link.unlink()
    elif link.is_dir():
        shutil.rmtree(link)
    link.symlink_to(target)


def install_share(prefix: Path) -> None:
    """Install the ament index marker, package.xml and config/ of tasched_ros into ``prefix``."""
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(SOURCE / "resource" / PACKAGE, index / PACKAGE)
    share = prefix / "share" / PACKAGE
    share.mkdir(parents=True, exist_ok=True)
    _link(SOURCE / "package.xml", share / "package.xml")
    _link(SOURCE / "config", share / "config")


def freeze() -> list[str]:
    """Pinned ``name==version`` lines of the real (dist-info) distributions of this venv."""
    import importlib.metadata as md

    rows = {}
    for dist in md.distributions():
        if not str(getattr(dist, "_path", "")).endswith(".dist-info"):
            continue
        name = dist.metadata["Name"]
        if name.lower() in ("pip", "setuptools", "wheel") or dist.read_text("direct_url.json"):
            continue
        rows[name.lower()] = f"{name}=={dist.version}"
    return [rows[key] for key in sorted(rows)]


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["fix-cmake", "install-share", "freeze"])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix))
    args = parser.parse_args(argv)
    if args.command == "fix-cmake":
        n = fix_cmake(args.prefix)
        print(f"fix-cmake: rewrote include paths in {n} file(s) under {args.prefix}/share")
    elif args.command == "freeze":
        print("\n".join(freeze()))
    else:
        install_share(args.prefix)
        print(f"install-share: {PACKAGE} share files linked into {args.prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main())
