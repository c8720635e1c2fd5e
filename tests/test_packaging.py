"""The package as users install it: a wheel, without the source tree or the dev extras.

``pip install .`` (or from a git URL) installs only what pyproject.toml lists:
the dashboard's top-level ``static/`` folder ships as ``app/static``. The slow
test builds the wheel from a copy of the tree, installs it into a fresh
virtualenv with only the runtime dependencies (torch pinned, from pip's cache
or the local wheel), starts ``peekpass serve`` on a free 127.0.0.1 port from a
neutral folder and loads the page.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import httpx
import pytest
from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[1]
#: the top-level packages: the six of the design, the consumers cut by role (issue 14), perception
#: (issue 33) and safety (the governor, below experiments: issue 30)
PACKAGES = ("app", "backend", "bench", "drivers", "experiments", "perception", "planner", "recording", "safety", "sim",
            "training")
#: what a wheel is built from (what pyproject.toml and its package-dir mapping read)
TREE = (*PACKAGES, "static", "pyproject.toml", "README.md")


def _pyproject() -> dict:  # type: ignore[type-arg]
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_python_package_is_listed_for_the_wheel() -> None:
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = set(find_packages(str(ROOT), include=[f"{name}*" for name in PACKAGES]))
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"
    data_only = {"planner.weights", "planner.prediction.weights", "planner.baselines.weights"}
    assert listed - found == {"app.static", *data_only}


def test_every_top_level_package_is_listed_and_in_the_import_contracts() -> None:
    tops = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file() and p.name != "tests"}
    assert tops == set(PACKAGES)
    assert set(_pyproject()["tool"]["importlinter"]["root_packages"]) == tops
    assert set(_pyproject()["tool"]["mypy"]["packages"]) == tops


def test_the_stable_entry_points_name_the_new_layout() -> None:
    # DESIGN.md section 6: the console script and the app factory's address stay as they were
    assert _pyproject()["project"]["scripts"] == {"peekpass": "app.cli:main"}
    import app.cli
    import app.main
    import app.web.main

    assert app.main.create_app is app.web.main.create_app
    assert (app.main.STATIC_DIR / "index.html").is_file()
    assert callable(app.cli.main)
    done = subprocess.run([sys.executable, "-m", "app.cli", "--help"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0 and "serve" in done.stdout, done.stderr


def test_the_dashboard_files_are_package_data() -> None:
    setuptools = _pyproject()["tool"]["setuptools"]
    assert setuptools["package-dir"]["app.static"] == "static"
    patterns = setuptools["package-data"]["app.static"]
    shipped = {p.name for p in (ROOT / "static").iterdir()
               if any(p.match(pattern) for pattern in patterns)}
    assert {"index.html", "app.js", "draw.js", "style.css"} <= shipped


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _run(cmd: list[str], cwd: Path, timeout_s: float) -> None:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout_s,
                          env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert done.returncode == 0, f"{' '.join(cmd)}\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_wheel_serves_the_dashboard_without_the_source_tree(tmp_path: Path) -> None:
    src = tmp_path / "src"
    for name in TREE:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(path, src / name)
    dist = tmp_path / "dist"
    # the dev venv's setuptools builds it (no isolated build environment to fetch)
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
          "-w", str(dist), str(src)], tmp_path, 300)
    wheels = list(dist.glob("peekpass-*.whl"))
    assert len(wheels) == 1
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path, 120)
    python = venv / "bin" / "python"
    _run([str(python), "-m", "pip", "install", "-q", "torch==2.13.0", str(wheels[0])], tmp_path, 600)

    run_dir = tmp_path / "run"  # neither the checkout nor the copy is importable from here
    run_dir.mkdir()
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PEEKPASS_") and k != "PYTHONPATH"}
    env.update(PEEKPASS_VISER="false", PEEKPASS_DATA_DIR=str(run_dir / "data"))
    server = subprocess.Popen(
        [str(venv / "bin" / "peekpass"), "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=run_dir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        page = None
        deadline = time.monotonic() + 120.0
        while page is None and time.monotonic() < deadline and server.poll() is None:
            try:
                page = httpx.get(f"http://127.0.0.1:{port}/", timeout=5.0)
            except httpx.TransportError:
                time.sleep(0.5)
        assert page is not None, f"server did not answer (exit {server.poll()})"
        assert page.status_code == 200
        assert "<title>peekpass dashboard</title>" in page.text
        script = httpx.get(f"http://127.0.0.1:{port}/static/app.js", timeout=5.0)
        assert script.status_code == 200 and "data-param" in script.text
        origin = subprocess.run(
            [str(python), "-c", "import app.main as m; print(m.STATIC_DIR)"],
            cwd=run_dir, env=env, capture_output=True, text=True, timeout=120,
        )
        assert Path(origin.stdout.strip()).is_relative_to(venv), origin.stdout + origin.stderr
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=10)


def test_the_shipped_predictor_weights_are_package_data() -> None:
    patterns = _pyproject()["tool"]["setuptools"]["package-data"]["planner.prediction.weights"]
    weights = sorted((ROOT / "planner" / "prediction" / "weights").iterdir())
    assert weights, "no shipped predictor weights"
    missing = [p.name for p in weights if not any(p.match(pat) for pat in patterns)]
    assert not missing, f"add to [tool.setuptools.package-data] planner.prediction.weights: {missing}"
