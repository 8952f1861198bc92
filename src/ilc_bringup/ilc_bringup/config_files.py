"""Where the shipped parameter files are: scenarios, robots (sim_<robot>.yaml,
controller_<robot>.yaml) and the scenarios' variants.

ilc_bringup owns them (a bringup's configuration beside its launch files): they live in the
package's ``params/`` (the workspace's ``params/`` is a link to it) and are installed into
``share/ilc_bringup/params/``. From a source checkout the package's own directory is used, in an
install the share; the launch files default to the share. No launch import: ``ilc run`` and the
tests use this too.
"""

from __future__ import annotations

import pathlib
from typing import List, Optional

PACKAGE = "ilc_bringup"
PARAMS = "params"


def source_params_directory() -> Optional[pathlib.Path]:
    """The package's params/ in a source checkout (beside this module, resolved through
    --symlink-install's links), or None when this module is an installed copy."""
    directory = pathlib.Path(__file__).resolve().parents[1] / PARAMS
    return directory if directory.is_dir() else None


def installed_params_directory() -> Optional[pathlib.Path]:
    """share/ilc_bringup/params of the installed package, or None when it is not installed
    (no ament index on the path: pip's core alone, say)."""
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
    except ImportError:
        return None
    try:
        directory = pathlib.Path(get_package_share_directory(PACKAGE)) / PARAMS
    except PackageNotFoundError:
        return None
    return directory if directory.is_dir() else None


def shipped_params_directory() -> pathlib.Path:
    """The shipped parameter files: the source checkout's, else the installed share's; an
    ILCInputError saying where it looked when there are none."""
    for directory in (source_params_directory(), installed_params_directory()):
        if directory is not None:
            return directory
    from ilc_formats.errors import ILCInputError
    source = pathlib.Path(__file__).resolve().parents[1] / PARAMS
    raise ILCInputError(f"no shipped parameter files: neither {source} nor the installed "
                        f"share/{PACKAGE}/{PARAMS} (source install/setup.bash)")


def params_search_path(working_directory: Optional[pathlib.Path] = None) -> List[pathlib.Path]:
    """Where scenario and robot files are looked for, in order: the working directory's params/
    (a user's own files, or the workspace's link), the source checkout's, the installed share's;
    each existing directory once."""
    candidates = [pathlib.Path(working_directory or pathlib.Path.cwd()) / PARAMS,
                  source_params_directory(), installed_params_directory()]
    found: List[pathlib.Path] = []
    for directory in candidates:
        if directory is None or not directory.is_dir():
            continue
        if all(directory.resolve() != seen.resolve() for seen in found):
            found.append(directory)
    return found
