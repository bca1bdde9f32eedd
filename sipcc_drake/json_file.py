"""Reading a JSON file a user named (start file, sidecar, cases file).

Every failure is one error naming the file and what was wrong, never a UnicodeDecodeError or
an IsADirectoryError.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from sipcc_drake.errors import InputError, SipccError


def read_json_file(path: str | os.PathLike, what: str, error: type[SipccError] = InputError) -> Any:
    """The parsed contents of the JSON file ``path`` (any JSON value: the caller checks its shape).

    what: how the message names the file ("start file", "object sidecar"). Raises ``error``
    when the file is missing, a directory, unreadable, not UTF-8 text (a byte-order mark is
    accepted) or not valid JSON.
    """
    path = Path(path)
    name = f"{what} {str(path)!r}"
    if path.is_dir():
        raise error(f"{name} is a directory; expected a JSON file")
    try:
        raw = path.read_bytes()
    except FileNotFoundError as e:
        raise error(f"{name} not found") from e
    except OSError as e:
        raise error(f"{name} could not be read: {e.strerror or e}") from e
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(f"{name} is not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); "
                    "JSON files must be UTF-8") from e
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise error(f"{name} is not valid JSON: {e}") from e
    except RecursionError as e:
        raise error(f"{name} is nested too deeply to parse") from e


def json_type(value: Any) -> str:
    """What a parsed JSON value is, in JSON's words ("a number", "an array"), for messages."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, (int, float)):
        return "a number"
    return {str: "a string", list: "an array", dict: "an object"}.get(type(value), type(value).__name__)
