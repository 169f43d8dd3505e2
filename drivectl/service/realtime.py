"""What control daemons on Linux ask of the kernel: a real-time scheduling policy, CPU
affinity and memory locked in RAM (``realtime:`` of the config; each optional).

The shell's: it changes the calling process (the per-sample thread: the main one).  A
setting the kernel refuses is a ``RealtimeError`` of one line (the daemon does not start
without what its config asks for).  A setting already in force (systemd's
``CPUSchedulingPolicy=``, ``CPUAffinity=``: ``config/systemd/drivectl.service.d/``) is
not asked for again, so the hardened unit's system-call filter may keep refusing it.
"""

from __future__ import annotations

import ctypes
import errno
import os

from drivectl.config.service import RealtimeConfig, Scheduler
from drivectl.errors import RealtimeError

MCL_CURRENT = 1  # <sys/mman.h>
MCL_FUTURE = 2
POLICIES = {Scheduler.FIFO: os.SCHED_FIFO, Scheduler.RR: os.SCHED_RR}


def apply_realtime(cfg: RealtimeConfig, source: str) -> list[str]:
    """Apply ``cfg`` to this process; what is in force after it, one phrase each."""
    done: list[str] = []
    if cfg.scheduler is not Scheduler.OTHER:
        policy = POLICIES[cfg.scheduler]
        name = f"SCHED_{cfg.scheduler.value.upper()} priority {cfg.priority}"
        # (systemd's CPUSchedulingResetOnFork= adds the flag to the policy it reports)
        current = os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK
        if (current, os.sched_getparam(0).sched_priority) == (policy, cfg.priority):
            done.append(f"{name} (already set)")
        else:
            try:
                os.sched_setscheduler(0, policy, os.sched_param(cfg.priority))
            except OSError as exc:
                raise _refused(source, "realtime.scheduler", name, exc, _RT_HINT) from None
            done.append(name)
    if cfg.cpus is not None:
        want = set(cfg.cpus)
        cpus = ", ".join(str(c) for c in sorted(want))
        if os.sched_getaffinity(0) == want:
            done.append(f"CPUs {cpus} (already set)")
        else:
            try:
                os.sched_setaffinity(0, want)
            except OSError as exc:
                raise _refused(source, "realtime.cpus", f"CPUs {cpus}", exc, "") from None
            done.append(f"CPUs {cpus}")
    if cfg.lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            code = ctypes.get_errno()
            hint = " (raise LimitMEMLOCK=, ulimit -l)" if code == errno.ENOMEM else _MLOCK_HINT
            refused = OSError(code, os.strerror(code))
            raise _refused(source, "realtime.lock_memory", "mlockall", refused, hint)
        done.append(f"memory locked ({locked_kib()} kB)")
    return done


_RT_HINT = " (needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO; or systemd's CPUSchedulingPolicy=)"
_MLOCK_HINT = " (a system-call filter may refuse it: systemd's SystemCallFilter=@memlock)"


def _refused(source: str, key: str, what: str, exc: OSError, hint: str) -> RealtimeError:
    code = errno.errorcode.get(exc.errno or 0, str(exc.errno))
    return RealtimeError(
        f"{source}: {key}: expected the kernel to grant {what}, got {code} ({exc.strerror}){hint}"
    )


def locked_kib() -> int:
    """This process's locked memory (VmLck of /proc/self/status), in kB."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmLck:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0
