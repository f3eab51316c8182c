"""Reading a TOML file for people: one helper so every file the project reads fails the same clear way.

Used by the robot description (:mod:`kinematics.geometry`), the doll file (:mod:`voodoo.doll`) and the simulator
configuration (:mod:`robot_bridge.sim.config`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_toml_file(path: str | Path, what: str, error: type[Exception]) -> dict[str, Any]:
    """Read and parse a TOML file.

    Args:
        path: the file.
        what: what the file is, for the message (``"the robot description"``).
        error: the exception type to raise (a ``ValueError`` subclass of the caller's room).

    Returns:
        The parsed tables.

    Raises:
        error: the file cannot be read (``"<path>: cannot read <what> (No such file or directory)"``) or is not
            valid TOML (``"<path>: not valid TOML (<where and why>)"``).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror or exc})") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from exc
