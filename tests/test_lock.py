"""The locked install: requirements.lock pins what pyproject.toml asks for.

``make run`` and ``make test`` install exactly the lock's versions (with hashes);
``make lock`` regenerates it from pyproject.toml. These tests fail when the two
disagree: a dependency added, dropped or re-ranged in pyproject.toml without
``make lock``, or a lock edited by hand out of its ranges.
"""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
#: ``name==version \`` at the start of a line: one pinned package
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)")


def locked() -> dict[str, Version]:
    """The lock's pins, by canonical package name."""
    pins: dict[str, Version] = {}
    for line in LOCK.read_text().splitlines():
        m = _PIN.match(line)
        if m:
            pins[canonicalize_name(m.group(1))] = Version(m.group(2))
    return pins


def project_requirements() -> list[Requirement]:
    """pyproject.toml's dependencies and every optional extra."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        specs.extend(extra)
    return [Requirement(s) for s in specs]


def test_every_pyproject_requirement_is_pinned_by_the_lock_within_its_range() -> None:
    pins = locked()
    problems = []
    for req in project_requirements():
        if req.marker is not None and not req.marker.evaluate():
            continue
        name = canonicalize_name(req.name)
        if name not in pins:
            problems.append(f"{req} is not in requirements.lock")
        elif not req.specifier.contains(pins[name], prereleases=True):
            problems.append(f"{req}: the lock pins {pins[name]}")
    assert not problems, "pyproject.toml and requirements.lock disagree (run `make lock`):\n" + "\n".join(problems)


def test_the_lock_is_closed_under_the_installed_packages_requirements() -> None:
    """Every package the project's requirements pull in (extras included) is pinned too."""
    pins = locked()
    seen: set[str] = set()
    missing: list[str] = []
    todo = [(r, frozenset(r.extras)) for r in project_requirements()]
    while todo:
        req, extras = todo.pop()
        name = canonicalize_name(req.name)
        if name not in pins:
            missing.append(str(req))
            continue
        key = f"{name}[{','.join(sorted(extras))}]"
        if key in seen:
            continue
        seen.add(key)
        for spec in metadata.requires(req.name) or []:
            dep = Requirement(spec)
            wanted = dep.marker is None or any(dep.marker.evaluate({"extra": e}) for e in (extras or {""}))
            if wanted:
                todo.append((dep, frozenset(dep.extras)))
    assert not missing, "needed but not locked (run `make lock`): " + ", ".join(sorted(set(missing)))


def test_every_pin_carries_a_hash_and_torch_is_the_pinned_cpu_release() -> None:
    text = LOCK.read_text()
    blocks = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n", 2)[2] if text.startswith("#") else text)
    pinned = [b for b in blocks if _PIN.match(b)]
    assert len(pinned) == len(locked()) > 50
    assert all("--hash=sha256:" in b for b in pinned), "every pin is hashed (pip --require-hashes)"
    torch = locked()[canonicalize_name("torch")]
    assert torch.base_version == "2.13.0"


def test_make_installs_from_the_lock_and_nothing_else() -> None:
    makefile = (ROOT / "Makefile").read_text()
    installs = [line.strip() for line in makefile.splitlines() if "pip install" in line]
    project_installs = [line for line in installs if "uv==" not in line]
    assert any("--require-hashes" in line and "requirements.lock" in line for line in project_installs)
    # The project itself goes in without resolving anything: its dependencies are the lock's.
    assert all("requirements.lock" in line or "--no-deps" in line for line in project_installs)
    assert "requirements.lock" in makefile.split("$(STAMP):", 1)[1].splitlines()[0]
