"""Where the shipped configuration lives, from a source tree or an installed ament package."""

from __future__ import annotations

from pathlib import Path


def config_dir() -> Path:
    """Locate the shipped ``config/`` folder.

    The installed share dir when ament knows the package, else the repository's ``config/``
    next to the package (source checkouts and plain ``pip -e``).
    """
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        pass
    else:
        try:  # PackageNotFoundError is a KeyError; no AMENT_PREFIX_PATH raises OSError
            shared = Path(get_package_share_directory("tasched_ros")) / "config"
        except (LookupError, OSError, ValueError):
            shared = None
        if shared is not None and shared.is_dir():
            return shared
    return Path(__file__).resolve().parents[3] / "config"
