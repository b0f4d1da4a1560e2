"""The layer rules of the package, checked on the AST import graph (every import, also inside functions)."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "nanotune"

# lower rank = lower layer; a module may import its own package and lower ranks only
RANK = {
    "errors": 0, "interrupts": 0, "__init__": 0, "frd": 0,
    "io": 1, "parallel": 1,
    "config": 2,
    "plant": 3, "noise": 3, "params": 3, "measure": 3, "motion": 3,
    "design": 4,
    "analysis": 5,
    "deb": 6,
    "kinds": 7,
    "pipeline": 8,
    "optimize": 9, "fit": 9, "simulate": 9, "robust": 9, "encoder": 9,
    "report": 10, "export": 10,
    "runs": 11,
    "sweep": 12, "api": 12,
    "cli": 13,
    "__main__": 14,
}
PURE = ("plant", "noise", "design", "analysis", "deb", "pipeline", "measure", "motion")
FORBIDDEN_FOR_PURE = ("io", "report", "runs", "cli", "sweep")
#: the numerical core takes arrays and core dataclasses, never config specs: the kind registry translates
CORE = ("plant", "noise", "design", "analysis", "deb", "measure", "motion")
CONFIG_MAY_IMPORT = ("config", "errors", "io")


def module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(path: Path, name: str, is_pkg: bool, files) -> set[str]:
    """Modules imported by a file; ``from pkg import sub`` counts as an import of ``pkg.sub`` only."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("nanotune")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")[: len(name.split(".")) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("nanotune"):
                subs = {f"{mod}.{a.name}" for a in node.names} & set(files)
                out |= subs if len(subs) == len(node.names) else subs | {mod}
    return out


def graph(root: Path) -> dict[str, set[str]]:
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    g = {}
    for name, p in files.items():
        deps = imports(p, name, p.name == "__init__.py", files)
        g[name] = {d for d in deps if d in files and d != name}
    return g


def layer(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def violations(g: dict[str, set[str]]) -> list[str]:
    out = []
    for mod, deps in sorted(g.items()):
        a = layer(mod)
        for d in sorted(deps):
            b = layer(d)
            if d == "nanotune" or b == "__init__":
                continue
            if a != b and RANK[b] >= RANK[a]:
                out.append(f"{mod} -> {d}: {b} is not below {a}")
            if a in PURE and b in FORBIDDEN_FOR_PURE:
                out.append(f"{mod} -> {d}: the numerical core never imports {b}")
            if a == "config" and b not in CONFIG_MAY_IMPORT:
                out.append(f"{mod} -> {d}: config imports only errors and io")
            if a in CORE and b == "config":
                out.append(f"{mod} -> {d}: the numerical core takes arrays, not config specs (the kind registry "
                           "translates)")
    out += [f"import cycle: {' -> '.join(c)}" for c in cycles(g)]
    return out


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for d in sorted(g.get(n, ())):
            if d == "nanotune":
                continue
            if state.get(d) == 1:
                found.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n)
    return found


def test_every_layer_is_known():
    assert {layer(m) for m in graph(PKG)} <= set(RANK)


def test_no_upward_import_and_no_cycle():
    assert violations(graph(PKG)) == []


@pytest.mark.parametrize(("files", "needle"), [
    ({"plant/bad.py": "from nanotune.io import results\n"}, "the numerical core never imports io"),
    ({"design/bad.py": "def f():\n    from nanotune.runs import budget\n"}, "runs is not below design"),
    ({"config/bad.py": "import nanotune.plant.vca\n"}, "config imports only errors and io"),
    ({"design/bad.py": "from nanotune.config import schema\n"}, "the numerical core takes arrays"),
    ({"fit/a.py": "from nanotune.fit import b\n", "fit/b.py": "from nanotune.fit import a\n"}, "import cycle"),
])
def test_an_injected_violation_is_named(tmp_path, files, needle):
    root = tmp_path / "nanotune"
    for pkg in ("plant", "design", "config", "fit", "io", "runs"):
        (root / pkg).mkdir(parents=True)
        (root / pkg / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "io" / "results.py").write_text("")
    (root / "runs" / "budget.py").write_text("")
    (root / "plant" / "vca.py").write_text("")
    for rel, text in files.items():
        (root / rel).write_text(text)
    found = violations(graph(root))
    assert any(needle in v for v in found), found


def test_no_nanotune_import_hidden_inside_a_function_outside_the_cli():
    """Hidden imports hide cycles: outside the CLI every nanotune import is at module level."""
    hidden = []
    for p in PKG.rglob("*.py"):
        if "cli" in p.relative_to(PKG).parts:  # the command line imports lazily: --help must not load numpy
            continue
        for fn in ast.walk(ast.parse(p.read_text())):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    mod = getattr(node, "module", None) if isinstance(node, ast.ImportFrom) else None
                    names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
                    if (mod or "").startswith("nanotune") or any(n.startswith("nanotune") for n in names):
                        hidden.append(f"{p.relative_to(PKG)}:{node.lineno}")
    assert hidden == []


#: a module a reader can hold in mind: past this it is split by concept (issue of the compute/write layering)
MAX_MODULE_LINES = 600


def test_no_module_over_the_line_limit():
    long = {str(p.relative_to(PKG)): n for p in PKG.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, long
