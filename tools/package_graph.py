"""Draw the packages of peekpass and the imports between them: ``docs/figures/packages.png``.

The parts are the layers of pyproject.toml's import-linter ``layers`` contract
(``app.cli``, ``bench``, ``app.web``, ..., ``planner``), stacked in its order,
top to bottom; every import between two parts is read from the source with
``ast`` (imports inside functions and under ``TYPE_CHECKING`` count, as they
do for import-linter), and an arrow runs from the importing part to the
imported one, as wide as the imports it stands for. ``check`` lists what the
contract forbids: an arrow that runs up, one between two independent parts of
a layer (``|``) and any circle among the parts; ``make test`` runs it
(tests/test_package_graph.py), so the picture and the contract cannot drift.

Usage (from the repository root):

    python tools/package_graph.py [--out docs/figures/packages.png] [--check]
"""

from __future__ import annotations

import argparse
import ast
import sys
import tomllib
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "docs" / "figures" / "packages.png"


@dataclass(frozen=True)
class Layer:
    """One row of the layers contract.

    Attributes:
        parts: its modules (packages or single modules), left to right.
        independent: True for ``a | b`` (they may not import each other), False for ``a : b``.
    """

    parts: tuple[str, ...]
    independent: bool


@dataclass
class Graph:
    """Parts, their layers and the imports between them.

    Attributes:
        layers: the contract's rows, top first.
        modules: part -> how many of the project's modules it holds.
        edges: (importing part, imported part) -> how many imports.
        unplaced: modules of a root package that no part holds (package roots excepted).
    """

    layers: list[Layer]
    modules: Counter[str] = field(default_factory=Counter)
    edges: Counter[tuple[str, str]] = field(default_factory=Counter)
    unplaced: list[str] = field(default_factory=list)

    def layer_of(self, part: str) -> int:
        """The row of a part (0: the top)."""
        return next(i for i, layer in enumerate(self.layers) if part in layer.parts)


def read_contract(pyproject: Path) -> tuple[list[str], list[Layer]]:
    """The root packages and the rows of the ``layers`` contract of ``pyproject``."""
    config = tomllib.loads(pyproject.read_text())["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["type"] == "layers")
    layers = []
    for row in contract["layers"]:
        independent = "|" in row
        parts = tuple(p.strip() for p in row.replace("|", ":").split(":"))
        layers.append(Layer(parts, independent))
    return list(config["root_packages"]), layers


def module_name(path: Path, root: Path) -> str:
    """The dotted name of a source file (``app/web/main.py`` -> ``app.web.main``)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(tree: ast.AST, module: str, is_package: bool) -> Iterable[str]:
    """Every module an ``import`` or ``from ... import`` of the tree names, at any depth."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            yield target
            # ``from pkg import sub`` names the submodule ``pkg.sub`` when there is one
            yield from (f"{target}.{alias.name}" for alias in node.names)


def part_of(module: str, parts: Sequence[str]) -> str | None:
    """The part holding a module: the longest part that is the module or a package above it."""
    best = None
    for part in parts:
        if (module == part or module.startswith(part + ".")) and (best is None or len(part) > len(best)):
            best = part
    return best


def build(root: Path = ROOT) -> Graph:
    """The graph of the source tree under ``root``, by the contract in its pyproject.toml."""
    roots, layers = read_contract(root / "pyproject.toml")
    graph = Graph(layers)
    parts = [p for layer in layers for p in layer.parts]
    sources = {module_name(path, root): path for top in roots for path in sorted((root / top).rglob("*.py"))}
    for module, path in sources.items():
        part = part_of(module, parts)
        if part is None:
            if module not in roots:
                graph.unplaced.append(module)
            continue
        graph.modules[part] += 1
        tree = ast.parse(path.read_text(), filename=str(path))
        seen = set()
        for target in imported_modules(tree, module, path.name == "__init__.py"):
            if target not in sources:
                continue
            other = part_of(target, parts)
            if other is not None and other != part and (target, other) not in seen:
                seen.add((target, other))
                graph.edges[part, other] += 1
    return graph


def cycles(edges: Iterable[tuple[str, str]]) -> list[list[str]]:
    """The circles among the parts (each once, as a path that returns to its start)."""
    succ: dict[str, set[str]] = {}
    for a, b in edges:
        succ.setdefault(a, set()).add(b)
    found: list[list[str]] = []
    seen: set[frozenset[str]] = set()

    def walk(path: list[str]) -> None:
        for nxt in sorted(succ.get(path[-1], ())):
            if nxt == path[0]:
                key = frozenset(path)
                if key not in seen:
                    seen.add(key)
                    found.append([*path, nxt])
            elif nxt not in path and nxt > path[0]:
                walk([*path, nxt])

    for start in sorted(succ):
        walk([start])
    return found


def check(graph: Graph) -> list[str]:
    """What the layers contract forbids, one line each (empty: the graph keeps it)."""
    problems = [f"{m} is in no layer of the contract" for m in graph.unplaced]
    for (a, b), n in sorted(graph.edges.items()):
        la, lb = graph.layer_of(a), graph.layer_of(b)
        if la > lb:
            problems.append(f"{a} -> {b} runs up ({n} imports)")
        elif la == lb and graph.layers[la].independent:
            problems.append(f"{a} -> {b} joins independent parts of one layer ({n} imports)")
    problems += [" -> ".join(c) + " is a circle" for c in cycles(graph.edges)]
    return problems


def draw(graph: Graph, out: Path) -> None:
    """The picture: a row per layer, a box per part, an arrow per imported part."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    rows = len(graph.layers)
    fig, ax = plt.subplots(figsize=(11, 1.05 * rows + 1.0))
    xy: dict[str, tuple[float, float]] = {}
    for i, layer in enumerate(graph.layers):
        y = float(rows - 1 - i)
        for j, part in enumerate(layer.parts):
            xy[part] = ((j + 1) / (len(layer.parts) + 1), y)
    heaviest = max(graph.edges.values(), default=1)
    sources = sorted({a for a, _ in graph.edges}, key=lambda p: (graph.layer_of(p), p))
    colours = {p: plt.get_cmap("tab20")(k % 20) for k, p in enumerate(sources)}
    for (a, b), n in sorted(graph.edges.items(), key=lambda e: e[1]):
        (xa, ya), (xb, yb) = xy[a], xy[b]
        skip = graph.layer_of(b) - graph.layer_of(a)
        # arrows past a layer bend out of the middle column, to the side of their source
        side = 1.0 if xa < 0.5 or (xa == 0.5 and xb < 0.5) else -1.0
        rad = 0.0 if skip <= 1 else side * min(0.08 * skip, 0.45)
        ax.add_patch(FancyArrowPatch(
            (xa, ya - 0.22), (xb, yb + 0.22), arrowstyle="-|>", mutation_scale=9,
            connectionstyle=f"arc3,rad={rad:.2f}", linewidth=0.4 + 2.6 * n / heaviest,
            color=colours[a], alpha=0.75, zorder=1))
    for i, layer in enumerate(graph.layers):
        for part in layer.parts:
            x, y = xy[part]
            width = 0.8 / (len(layer.parts) + 1)
            ax.add_patch(FancyBboxPatch((x - width / 2, y - 0.2), width, 0.4, boxstyle="round,pad=0.02",
                                        facecolor="#f4f1e8", edgecolor="#333333", zorder=2))
            count = graph.modules[part]
            ax.text(x, y, f"{part}\n{count} module{'s' if count != 1 else ''}", ha="center", va="center",
                    fontsize=9, zorder=3)
        if len(layer.parts) > 1:
            ax.text(0.005, rows - 1 - i, "independent" if layer.independent else "siblings",
                    fontsize=7, color="#777777", va="center")
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(-0.6, rows - 0.4)
    ax.axis("off")
    ax.set_title("peekpass packages: each arrow is imports of the part it points to (width: how many); "
                 "none runs up", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    """Draw the picture (``--out``); with ``--check``, exit 1 when the graph breaks the contract."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the PNG to write")
    parser.add_argument("--check", action="store_true", help="also list what breaks the contract")
    args = parser.parse_args(argv)
    graph = build()
    draw(graph, args.out)
    print(f"{args.out}: {sum(graph.modules.values())} modules in {len(graph.modules)} parts, "
          f"{len(graph.edges)} arrows")
    problems = check(graph) if args.check else []
    for line in problems:
        print(line, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
