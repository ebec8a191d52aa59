"""Where a package's installed files are: ``share/<package>/...`` through the ament index, or
the same path in its source directory when it runs from source (tests, benchmarks, tools)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from agv_common.errors import ConfigError

__all__ = ['share_path']


def share_path(package: str, *parts: str) -> Path:
    """``share/<package>/<parts...>`` of the installed package if it is there, else the same
    relative path in the package's source tree (setup.py installs ``config/`` from there)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory(package)).joinpath(*parts)
        if installed.exists():
            return installed
    except (ImportError, LookupError, ValueError, OSError):
        pass  # not installed, or no ament index on this path: the source tree has the file
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        msg = f'package {package!r} is neither installed nor importable'
        raise ConfigError(msg)
    return Path(spec.origin).resolve().parents[1].joinpath(*parts)
