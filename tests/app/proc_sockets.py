"""Which TCP ports a process tree listens on, from ``/proc`` (Linux).

``/proc/net/tcp`` and ``/proc/net/tcp6`` list every socket of the network
namespace with its state and inode; ``/proc/<pid>/fd`` links name the socket
inodes a process holds. A port is a process's when the listening socket's
inode is among its descriptors.
"""

from __future__ import annotations

import os
from pathlib import Path

#: ``st`` of a listening socket in /proc/net/tcp
LISTEN = "0A"


def listening_inodes() -> dict[int, int]:
    """Inode -> port of every TCP socket listening in this network namespace (IPv4 and IPv6)."""
    found: dict[int, int] = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[3] == LISTEN:
                found[int(fields[9])] = int(fields[1].rsplit(":", 1)[1], 16)
    return found


def socket_inodes(pid: int) -> set[int]:
    """Inodes of the sockets process ``pid`` holds."""
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir() if fd_dir.is_dir() else ():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[len("socket:["):-1]))
    return inodes


def descendants(pid: int) -> list[int]:
    """``pid``'s children, grandchildren, ... (from each process's parent id)."""
    parents: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        parents.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def listening_ports(pid: int) -> set[int]:
    """TCP ports process ``pid`` itself listens on."""
    listening = listening_inodes()
    return {listening[i] for i in socket_inodes(pid) if i in listening}
