"""Process settings for a real-time loop: SCHED_FIFO, CPU affinity, locked memory, garbage
collector.

Each refusal is a warning, not an error: without an rtprio or memlock limit the loop still
runs, with more deadline misses on a busy machine (docs/performance.md). Each warning says how
to get the setting without running as root (docs/realtime.md). What was in force, and what the
kernel can do, go into summary.json, so that a run's timing can be read against them.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import functools
import gc
import os
import resource
import sys
from collections.abc import Iterator
from typing import Any

from ..config import LoopConfig

# Generation-2 threshold while frozen: young collections between two full ones, ~days of loop.
FULL_COLLECTION_HELD_OFF = 1_000_000

# mlockall(2)'s flags on Linux (asm-generic: x86, arm, riscv): the pages mapped now, and those
# mapped later. Only the first: with MCL_FUTURE every later mapping is populated and locked as
# it is made (a thread's 8 MiB stack, each of CPython's arenas), a page fault per page inside
# the loop's cycles (docs/realtime.md has the figure); the heap the loop runs on is mapped by then.
MCL_CURRENT = 1
MCL_FUTURE = 2
LOCK_FLAGS = MCL_CURRENT

# How a bench grants SCHED_FIFO and locked memory without root (docs/realtime.md): a limits
# file for a group, read by pam_limits at login.
LIMITS_DIR = "/etc/security/limits.d"
LIMITS_FILE = "99-vfc-hil.conf"
RT_GROUP = "realtime"
# The rtprio limit suggested: the highest but one, 99 being left to the kernel's own threads.
SUGGESTED_RTPRIO = 98
DOCS = "docs/realtime.md"
KIB = 1024  # RLIMIT_MEMLOCK is in bytes; `ulimit -l` and limits.conf count KiB


def _limit(which: int) -> int | None:
    """A resource's soft limit (RLIM_INFINITY for none), or None where it cannot be read."""
    try:
        return resource.getrlimit(which)[0]
    except (OSError, ValueError):
        return None


def _said(limit: int | None, unit: int = 1, suffix: str = "") -> str:
    if limit is None:
        return "unknown"
    if limit == resource.RLIM_INFINITY:
        return "unlimited"
    return f"{limit // unit}{suffix}"


def limits_lines(priority: int) -> str:
    """The limits.d file's two lines, for a loop at `priority`."""
    rtprio = max(SUGGESTED_RTPRIO, priority)
    return f"`@{RT_GROUP} - rtprio {rtprio}` and `@{RT_GROUP} - memlock unlimited`"


def sched_fifo_warning(priority: int, exc: BaseException, rtprio_limit: int | None) -> str:
    """Why SCHED_FIFO was refused and how to get it without root: an rtprio limit (or, as the
    alternative, CAP_SYS_NICE on the interpreter)."""
    said = _said(rtprio_limit)
    head = (
        f"SCHED_FIFO priority {priority} refused ({exc}; RLIMIT_RTPRIO is {said}); running "
        "without real-time priority"
    )
    allowed = rtprio_limit is not None and (
        rtprio_limit == resource.RLIM_INFINITY or rtprio_limit >= priority
    )
    if isinstance(exc, AttributeError):  # no sched_setscheduler: not Linux
        return f"{head} (this platform has no SCHED_FIFO)"
    if allowed:
        return (
            f"{head}. The rtprio limit allows it, so something else refuses: a container "
            "without CAP_SYS_NICE, or a cgroup with no real-time budget (cpu.rt_runtime_us "
            f"0); see {DOCS}"
        )
    interpreter = os.path.realpath(sys.executable)
    return (
        f"{head}. To allow it without root: an rtprio limit in {LIMITS_DIR}/ (a file "
        f"{LIMITS_FILE} with {limits_lines(priority)}), the user in group {RT_GROUP}, then a "
        f"new login; or CAP_SYS_NICE on the interpreter (`sudo setcap cap_sys_nice+ep "
        f"{interpreter}`); see {DOCS}"
    )


def memlock_warning(err: int, memlock_limit: int | None) -> str:
    """Why mlockall was refused and how to allow it: a memlock limit, or CAP_IPC_LOCK."""
    said = _said(memlock_limit, KIB, " KiB")
    head = f"memory not locked (mlockall: {os.strerror(err)}; RLIMIT_MEMLOCK is {said})"
    if err not in (errno.EPERM, errno.ENOMEM):
        return f"{head}; a page fault can still stall a cycle"
    return (
        f"{head}; a page fault can still stall a cycle. To allow it: a memlock line in "
        f"{LIMITS_DIR}/ (e.g. `@{RT_GROUP} - memlock unlimited` in {LIMITS_FILE}, the user in "
        f"group {RT_GROUP}, then a new login), or `ulimit -l unlimited` in the shell that "
        f"starts vfc-hil, or CAP_IPC_LOCK; loop.lock_memory: false stops asking ({DOCS})"
    )


@functools.cache
def _libc() -> Any:
    """The C library's functions (dlopen(NULL): the process's own symbols, libc's among them),
    with errno kept for ctypes.get_errno."""
    return ctypes.CDLL(None, use_errno=True)


def _lock_memory(warn: list[str]) -> bool:
    """mlockall(MCL_CURRENT); a refusal is a warning. True: locked."""
    try:
        mlockall = _libc().mlockall
    except (OSError, AttributeError) as exc:
        warn.append(f"memory not locked: no mlockall here ({exc})")
        return False
    if mlockall(LOCK_FLAGS) == 0:
        return True
    warn.append(memlock_warning(ctypes.get_errno(), _limit(resource.RLIMIT_MEMLOCK)))
    return False


@contextlib.contextmanager
def realtime_settings(
    loop: LoopConfig, warn: list[str], *, deadlines: bool = True
) -> Iterator[dict[str, Any]]:
    """Apply the loop's settings to the calling thread and process, and undo them after.

    Yields what is in force. `deadlines` false (the lockstep clock) leaves the scheduler and
    the memory alone: a loop that never sleeps must not run at SCHED_FIFO beside the drives it
    waits for, and has no deadline a page fault could cost.
    """
    in_force: dict[str, Any] = {
        "scheduler": "normal",
        "cpu_affinity": None,
        "gc": loop.gc,
        "memory_locked": False,
    }
    policy = None
    if loop.realtime_priority > 0 and not deadlines:
        in_force["scheduler"] = "normal (lockstep: no deadlines)"
    elif loop.realtime_priority > 0:
        try:
            policy = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(loop.realtime_priority))
            in_force["scheduler"] = f"SCHED_FIFO {loop.realtime_priority}"
        except (PermissionError, OSError, AttributeError) as exc:
            rtprio = _limit(resource.RLIMIT_RTPRIO)
            warn.append(sched_fifo_warning(loop.realtime_priority, exc, rtprio))
            in_force["scheduler"] = f"normal (SCHED_FIFO {loop.realtime_priority} refused)"
            policy = None
    affinity = None
    if loop.cpu_affinity:
        try:
            affinity = os.sched_getaffinity(0)
            os.sched_setaffinity(0, set(loop.cpu_affinity))
            in_force["cpu_affinity"] = sorted(loop.cpu_affinity)
        except (OSError, ValueError, AttributeError) as exc:
            warn.append(f"CPU affinity {list(loop.cpu_affinity)} refused ({exc}); not pinned")
            affinity = None
    gc_was_enabled = gc.isenabled()
    thresholds = gc.get_threshold()
    if loop.gc == "freeze":
        gc.collect()
        gc.freeze()
        # Young collections stay (they are short); full ones, which took ~2 ms every 2048
        # cycles here and so cost a cycle's feedback, are held off while the loop runs.
        gc.set_threshold(thresholds[0], thresholds[1], FULL_COLLECTION_HELD_OFF)
    elif loop.gc == "disable":
        gc.collect()
        gc.disable()
    # After the collection: the heap the loop starts with is faulted in and locked.
    locked = loop.lock_memory and deadlines and _lock_memory(warn)
    in_force["memory_locked"] = locked
    try:
        yield in_force
    finally:
        if locked:
            _libc().munlockall()
        if loop.gc == "freeze":
            gc.set_threshold(*thresholds)
            gc.unfreeze()
        if gc_was_enabled:
            gc.enable()
        if affinity is not None:
            os.sched_setaffinity(0, affinity)
        if policy is not None:
            os.sched_setscheduler(0, policy[0], policy[1])
