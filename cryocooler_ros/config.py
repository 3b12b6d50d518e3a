"""Finding and reading the package's configuration files (ROS 2 params-file YAML).

Files are located through the ament index (``share/cryocooler_ros/config``) when the package is installed, and
through the package's installed data otherwise; never through a path relative to the current directory.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError
from .paramspec import ParamSpec, flatten, validate_params

PACKAGE = "cryocooler_ros"

__all__ = ["config_path", "load_node_params", "read_yaml", "share_dir"]


def share_dir() -> Path:
    """The package's share directory (``.../share/cryocooler_ros``).

    Order: ``CRYOCOOLER_SHARE_DIR`` (explicit override), the ament index, then the installing environment's
    ``share/`` (a plain ``pip install``).
    """
    env = os.environ.get("CRYOCOOLER_SHARE_DIR")
    if env:
        return Path(env)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(PACKAGE))
        except (PackageNotFoundError, OSError, ValueError):
            pass
    except ImportError:  # pragma: no cover - ament_index_python ships with rclpy
        pass
    prefix = Path(sys.prefix) / "share" / PACKAGE  # `pip install .` puts data_files under the environment
    if (prefix / "package.xml").is_file():
        return prefix
    raise ConfigError(f"cannot find the {PACKAGE} share directory: install the package (scripts/setup_env.sh) "
                      "or set AMENT_PREFIX_PATH / CRYOCOOLER_SHARE_DIR")


def config_path(name: str) -> Path:
    """Path of ``config/<name>`` in the share directory (``name`` may include a sub-folder)."""
    path = share_dir() / "config" / name
    if not path.is_file():
        raise ConfigError(f"configuration file {name!r} not found in {path.parent}")
    return path


#: PyYAML's safe loader, the libyaml one when available (the same documents, ~10x faster: node start-up reads several).
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(path: str | os.PathLike[str]) -> Any:
    """Parse a YAML file, turning every I/O or syntax problem into a :class:`ConfigError` naming the file."""
    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.load(fh, Loader=_SAFE_LOADER)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML: {' '.join(str(exc).split())}") from None


def load_node_params(
    path: str | os.PathLike[str], node_name: str, specs: Iterable[ParamSpec], *, require_all: bool = True
) -> dict[str, Any]:
    """Read ``<node_name>: ros__parameters: {...}`` from a params file and validate it against ``specs``.

    Also accepts the ``/**`` wildcard section. Returns flat dotted names mapped to checked values.
    """
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of node names, got {type(data).__name__}")
    section = data.get(node_name, data.get("/" + node_name, data.get("/**")))
    if not isinstance(section, dict) or "ros__parameters" not in section:
        raise ConfigError(f"{path}: no '{node_name}: ros__parameters:' section")
    params = section["ros__parameters"]
    if not isinstance(params, dict):
        raise ConfigError(f"{path}: '{node_name}.ros__parameters' must be a mapping")
    flat = flatten(params)
    flat.pop("use_sim_time", None)
    return validate_params(flat, specs, require_all=require_all, where=str(path))
