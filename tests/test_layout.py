"""The package's shape (docs/CODE.md): layers that import downwards, no import circle, small
modules, a docstring on every public name, no backend switch."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "ppftool"
MAX_LINES = 600


def _modules() -> dict[str, ast.Module]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = ast.parse(path.read_text(), filename=str(path))
    return out


MODULES = _modules()


def _imports(tree: ast.Module) -> set[str]:
    """Every ppftool module a module imports, at its top or inside a function."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
        else:
            continue
        for name in names:
            if name.startswith("ppftool"):
                while name not in MODULES and "." in name:
                    name = name.rsplit(".", 1)[0]
                found.add(name)
    return found


GRAPH = {name: _imports(tree) - {name} for name, tree in MODULES.items()}


def test_no_import_circle_even_through_imports_inside_functions():
    # the package's __init__ imports its API lazily by name (PEP 562), not through an import
    graph = {k: v - {"ppftool"} for k, v in GRAPH.items()}
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                raise AssertionError(" -> ".join([*path, node, nxt]))
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


@pytest.mark.parametrize(
    "layer, forbidden",
    [
        ("ppftool.numerics", ("ppftool.cli", "ppftool.stagefile", "ppftool.plotting",
                              "ppftool.summary", "ppftool.chapters", *[f"ppftool.{s}" for s in (
                                  "model", "measure", "identify", "design", "discretize",
                                  "run", "update")])),
        ("stages", ("ppftool.cli", "ppftool.stagefile", "ppftool.plotting", "ppftool.summary",
                    "ppftool.chapters")),
    ],
)  # fmt: skip
def test_layers_import_only_downwards(layer, forbidden):
    stage_names = ("model", "measure", "identify", "design", "discretize", "run", "update")
    for name, imports in GRAPH.items():
        top = name.split(".")[1] if name.count(".") else ""
        in_layer = (
            name.startswith(layer + ".")
            if layer != "stages"
            else name.count(".") == 1 and top.split("_")[0] in stage_names
        )
        if not in_layer:
            continue
        bad = {i for i in imports for f in forbidden if i == f or i.startswith(f + ".")}
        if layer != "stages":
            bad |= {i for i in imports for s in stage_names if i.startswith(f"ppftool.{s}_")}
        assert not bad, f"{name} imports {sorted(bad)}"


def test_no_module_is_over_the_size_limit():
    long = {
        name: len((PACKAGE.parent / (name.replace(".", "/") + ".py")).read_text().splitlines())
        for name in MODULES
        if (PACKAGE.parent / (name.replace(".", "/") + ".py")).exists()
    }
    assert {k: n for k, n in long.items() if n > MAX_LINES} == {}


def _public_definitions(tree: ast.Module):
    kinds = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
    for node in tree.body:
        if isinstance(node, kinds) and not node.name.startswith("_"):
            yield node.name, node
            if isinstance(node, ast.ClassDef):
                for member in node.body:
                    if isinstance(member, kinds) and not member.name.startswith("_"):
                        yield f"{node.name}.{member.name}", member


def test_every_public_name_has_a_docstring():
    missing = [
        f"{module}.{name}"
        for module, tree in MODULES.items()
        for name, node in _public_definitions(tree)
        if not ast.get_docstring(node)
    ]
    assert missing == []


def test_nothing_switches_the_matplotlib_backend_or_uses_pyplot():
    for name, tree in MODULES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "use":
                assert getattr(node.value, "id", "") != "matplotlib", name
            if isinstance(node, ast.ImportFrom | ast.Import):
                names = [a.name for a in node.names] + [getattr(node, "module", "") or ""]
                assert not any("pyplot" in n for n in names), name
