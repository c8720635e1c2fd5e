"""The picture of the packages (tools/package_graph.py) is drawn from the source, and the graph keeps the layers.

Issue 31, item 7: the parts are the rows of pyproject's layers contract; the
graph is read from every import in the source (inside functions too). No
arrow runs up, none joins two independent parts of a row, no circle, and
every module of the project sits in a part, so a new top-level module of
``app/`` must be placed in a layer before it lands.
"""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("package_graph", ROOT / "tools" / "package_graph.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["package_graph"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tool() -> ModuleType:
    return _tool()


def test_the_graph_of_the_source_keeps_the_layers_with_no_circle(tool: ModuleType) -> None:
    graph = tool.build(ROOT)
    assert tool.check(graph) == []
    assert graph.unplaced == []
    # the parts issue 31 cuts app/ into, each with modules, in the contract's order
    order = [part for layer in graph.layers for part in layer.parts]
    for upper, lower in [("app.cli", "bench"), ("bench", "app.web"), ("app.web", "app.runtime"),
                         ("app.runtime", "experiments"), ("experiments", "recording"), ("recording", "safety")]:
        assert order.index(upper) < order.index(lower)
        assert graph.modules[upper] > 0 and graph.modules[lower] > 0
    # arrows the cut made: the web calls the runtime, the command line routes to the benchmarks
    assert graph.edges["app.web", "app.runtime"] > 0
    assert graph.edges["app.cli", "bench"] > 0
    assert graph.edges["experiments", "recording"] > 0
    assert graph.edges["app.runtime", "app.web"] == 0


def test_check_names_an_upward_arrow_an_independent_pair_and_a_circle(tool: ModuleType) -> None:
    layers = [tool.Layer(("top",), False), tool.Layer(("left", "right"), True), tool.Layer(("low",), False)]
    graph = tool.Graph(layers, modules=Counter({"top": 1, "left": 1, "right": 1, "low": 1}),
                       edges=Counter({("top", "left"): 2, ("low", "top"): 1, ("left", "right"): 3}))
    problems = tool.check(graph)
    assert "low -> top runs up (1 imports)" in problems
    assert "left -> right joins independent parts of one layer (3 imports)" in problems
    assert not [p for p in problems if "circle" in p]
    graph.edges["left", "low"] = 1
    assert [p for p in tool.check(graph) if "circle" in p] == ["left -> low -> top -> left is a circle"]


def test_imports_inside_functions_and_relative_imports_count(tool: ModuleType, tmp_path: Path) -> None:
    (tmp_path / "pyproject.toml").write_text(
        '[tool.importlinter]\nroot_packages = ["hi", "lo"]\n'
        '[[tool.importlinter.contracts]]\nid = "layers"\nname = "x"\ntype = "layers"\nlayers = ["hi", "lo"]\n')
    for package in ("hi", "lo"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "hi" / "a.py").write_text("from . import b\n")
    (tmp_path / "hi" / "b.py").write_text("")
    (tmp_path / "lo" / "c.py").write_text("def f() -> None:\n    from hi import a\n")
    graph = tool.build(tmp_path)
    assert graph.edges == Counter({("lo", "hi"): 2})  # hi and hi.a
    assert tool.check(graph) == ["lo -> hi runs up (2 imports)"]


def test_the_script_draws_the_picture_into_the_given_file(tool: ModuleType, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "figures" / "packages.png"
    assert tool.main(["--out", str(out), "--check"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"{out}:" in capsys.readouterr().out


def test_the_committed_picture_exists() -> None:
    assert (ROOT / "docs" / "figures" / "packages.png").stat().st_size > 10_000
