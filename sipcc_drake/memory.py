"""How much memory a geometry build may take: checked before it allocates, not after.

The budget is a share (AVAILABLE_SHARE) of the memory available now (MemAvailable of
/proc/meminfo, else what os.sysconf reports; the room left under a cgroup's limit when the
process runs in one and that is less), capped by $SIPCC_DRAKE_MEMORY_LIMIT when that is set
(bytes, or with a suffix in powers of 1024: 512M, 8G, 1.5T). Messages give sizes in powers of
1000 (GB).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

from sipcc_drake.errors import InputError

#: Environment variable that caps the memory budget.
LIMIT_VARIABLE = "SIPCC_DRAKE_MEMORY_LIMIT"

#: Share of the available memory a build may plan to use: the rest is for everything else
#: running, and for what the estimates leave out.
AVAILABLE_SHARE = 0.8

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def parse_size(text: str, source: str = LIMIT_VARIABLE) -> int:
    """Bytes of a size such as 123456, 512M, 8G or 1.5T (powers of 1024); InputError if not one."""
    match = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*([KMGT]?)i?B?\s*", text, re.IGNORECASE)
    if not match:
        raise InputError(f"{source}={text!r}: expected a size in bytes, e.g. 8G, 512M or 1000000000")
    return int(float(match.group(1)) * _UNITS[match.group(2).upper()])


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room() -> int | None:
    """Bytes left under this process's cgroup memory limit (v2, else v1); None without one."""
    for limit_file, usage_file in (("memory.max", "memory.current"),
                                   ("memory/memory.limit_in_bytes", "memory/memory.usage_in_bytes")):
        try:
            limit = Path("/sys/fs/cgroup", limit_file).read_text().strip()
            usage = Path("/sys/fs/cgroup", usage_file).read_text().strip()
        except OSError:
            continue
        if limit == "max" or not limit.isdigit() or int(limit) >= 1 << 60:  # v1 says "no limit" so
            return None
        return max(int(limit) - int(usage), 0)
    return None


def _sysconf_available() -> int | None:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def memory_budget() -> tuple[int | None, str]:
    """(bytes a build may use now, where the figure comes from); None when nothing says."""
    candidates = []
    share = f"{AVAILABLE_SHARE:.0%} of "
    available = _meminfo_available()
    if available is not None:
        candidates.append((int(AVAILABLE_SHARE * available), share + "the available memory, MemAvailable"))
    else:
        available = _sysconf_available()
        if available is not None:
            candidates.append((int(AVAILABLE_SHARE * available), share + "the available memory"))
    room = _cgroup_room()
    if room is not None:
        candidates.append((int(AVAILABLE_SHARE * room), share + "the room under the cgroup's memory limit"))
    cap = os.environ.get(LIMIT_VARIABLE)
    if cap:
        candidates.append((parse_size(cap), LIMIT_VARIABLE))
    if not candidates:
        return None, "unknown"
    return min(candidates)


def round_up(x: float, digits: int = 2) -> float:
    """Round x up to ``digits`` significant digits (a limit that still holds once printed)."""
    if x <= 0 or not math.isfinite(x):
        return x
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / scale - 1e-9) * scale


def format_bytes(n: float) -> str:
    """Format a size for a message: 21.3 GB, 640 MB (powers of 1000)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"
