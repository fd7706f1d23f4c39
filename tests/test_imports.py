"""The import graph of usd_brdf, read from the source (imports inside functions count):
no cycles between modules, and lower layers import nothing above them."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import REPO

PACKAGE = REPO / "usd_brdf"
#: Modules exempt from the cycle rule: none.
PENDING: tuple[str, ...] = ()
#: Packages that must not import the ones listed (lower layers below higher ones).
NOT_ABOVE = {
    "usd_brdf.lighting": ("usd_brdf.render", "usd_brdf.compare", "usd_brdf.demo", "usd_brdf.cli"),
    "usd_brdf.latlong": ("usd_brdf.render", "usd_brdf.lighting"),
    "usd_brdf.color": ("usd_brdf.render", "usd_brdf.lighting", "usd_brdf.usd"),
    "usd_brdf.usd": ("usd_brdf.render", "usd_brdf.compare", "usd_brdf.demo", "usd_brdf.cli"),
    "usd_brdf.render": ("usd_brdf.compare", "usd_brdf.demo", "usd_brdf.cli"),
}


def _modules() -> dict[str, tuple[Path, bool]]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(REPO).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def _absolute(module: str | None, level: int, here: str, is_package: bool) -> str:
    if level == 0:
        return module or ""
    base = here.split(".")[: None if is_package else -1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _known(name: str, modules) -> str | None:
    """The longest prefix of ``name`` that is a usd_brdf module."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """Each usd_brdf module and the usd_brdf modules it imports anywhere in its file.
    ``from . import x`` imports submodule ``x``, not the package."""
    modules = _modules()
    graph = {}
    for name, (path, is_package) in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(node.module, node.level, name, is_package)
                targets.update(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names)
        graph[name] = {m for m in (_known(t, modules) for t in targets if t.startswith("usd_brdf")) if m and m != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def _pending(name: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in PENDING)


def test_no_import_cycle_between_modules():
    graph = {m: {d for d in deps if not _pending(d)} for m, deps in import_graph().items() if not _pending(m)}
    assert cycles(graph) == []


def test_the_cycle_finder_sees_imports_inside_functions():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    graph = import_graph()
    assert "usd_brdf.render.distributed" in graph["usd_brdf.render.render"]       # imported at the top
    assert "usd_brdf.color.ocio" in graph["usd_brdf.render.render"]               # inside metadata()


def test_lower_layers_import_nothing_above_them():
    graph = import_graph()
    upward = sorted((m, d) for m, deps in graph.items() for low, above in NOT_ABOVE.items()
                    if m == low or m.startswith(low + ".") for d in deps
                    if any(d == a or d.startswith(a + ".") for a in above))
    assert upward == []


def test_the_layer_contract_holds():
    """import-linter's contract of pyproject.toml ([tool.importlinter]; docs/architecture.md)."""
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("lint-imports")
    run = subprocess.run([str(exe)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and "1 kept, 0 broken" in run.stdout, run.stdout[-2000:] + run.stderr[-2000:]


def test_the_cli_is_thin_and_the_demo_does_not_drive_it():
    graph = import_graph()
    assert not (PACKAGE / "cli.py").exists()
    demo = {d for m, deps in graph.items() if m.startswith("usd_brdf.demo") for d in deps}
    assert not {d for d in demo if d.startswith("usd_brdf.cli")}
    long = {p.name: n for p in (PACKAGE / "cli").glob("*.py") if (n := len(p.read_text().splitlines())) > 200}
    assert long == {}


def test_the_cli_parser_loads_no_compiled_kernels():
    """``usd-brdf --help``, and a command that needs no table (``acquire``, ``raw``), start without
    importing numba or the table package: their kernels' import cost about 1.4 s per process."""
    import subprocess
    import sys

    probe = ("import sys; from usd_brdf.cli.main import build_parser; build_parser(); "
             "import usd_brdf.device.acquire, usd_brdf.raw.csv_io; "
             "print(sorted(m for m in ('numba', 'usd_brdf.table', 'pxr') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]", out.stdout
