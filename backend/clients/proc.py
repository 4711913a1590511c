"""What Linux's /proc tells of a server process: its CPU time, memory and descriptors."""

import os
from pathlib import Path


def _stat(pid: int) -> list[str]:
    """/proc/PID/stat's fields after the command's name (the state first)."""
    return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (NaN where /proc cannot tell)."""
    try:
        fields = _stat(pid)
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def tree_cpu_seconds(pid: int) -> float:
    """CPU time of a process and of its children, those running and those it has reaped
    (a server's backends come and go: each one's time counts, whenever it ended)."""
    ticks = 0
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = _stat(int(entry.name))
        except OSError:  # ended meanwhile: its parent has reaped it, and counts it
            continue
        if int(entry.name) == pid or int(fields[1]) == pid:
            ticks += sum(int(f) for f in fields[11:15])  # its own and its reaped children's
    return ticks / os.sysconf("SC_CLK_TCK")


def idle_cpu_seconds() -> float:
    """CPU time the whole machine has spent idle since it started, all cores together."""
    cpu = Path("/proc/stat").read_text().split("\n", 1)[0]  # cpu user nice system idle iowait …
    fields = cpu.split()
    return (int(fields[4]) + int(fields[5])) / os.sysconf("SC_CLK_TCK")


def resident_mb(pid: int) -> float:
    """Resident memory (VmRSS), MB."""
    status = Path(f"/proc/{pid}/status").read_text()
    return next(int(line.split()[1]) for line in status.splitlines() if line[:6] == "VmRSS:") / 1024


def open_descriptors(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))
