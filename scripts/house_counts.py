"""The structure's numbers, measured from the code of a checkout (ARCHITECTURE.md and the
closing notes quote them): modules and import arrows, import circles, modules over 400
lines, functions over 80, function-local imports (and how many say why they defer),
`# fmt: skip` markers, axis-name literals outside their owners, and the code files that
name each axis (its name or the experiment input it feeds).

Usage: .venv/bin/python scripts/house_counts.py [CHECKOUT] [--json]
CHECKOUT defaults to this one; give another worktree to compare commits (its axis table is
read from its own pipeline/, in a subprocess).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

AXES_CODE = """
import json, sys
sys.path.insert(0, sys.argv[1])
from pipeline import axes
print(json.dumps([[a.name, a.column, a.exp or ""] for a in axes.AXES]))
"""


def _module(root: Path, f: Path) -> str:
    parts = list(f.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(root: Path, f: Path, tree: ast.AST, modules: set[str]) -> set[str]:
    """The project modules `f` imports (relative imports resolved)."""
    me = _module(root, f).split(".")
    pkg = me if f.name == "__init__.py" else me[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = pkg[: len(pkg) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            subs = [f"{mod}.{a.name}" for a in node.names]
            # `from pkg import submodule` imports the submodule; the package only for names
            names = subs + ([mod] if any(s not in modules for s in subs) else [])
        else:
            continue
        for n in names:
            while n and n not in modules:
                n = n.rpartition(".")[0]
            if n and n != _module(root, f):
                out.add(n)
    return out


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in graph:
        if v not in index:
            visit(v)
    return out


# the packages a '# deferred: loads ...' comment may name (their import names)
HEAVY = (
    "pandas pyarrow PIL matplotlib taichi scipy polars statsmodels SALib jax numba dask "
    "distributed tqdm cma"
).split()


def _load_time(root: Path, f: Path, tree: ast.Module, modules: set[str]) -> tuple[set, set]:
    """(project modules, external top-level packages) that importing `f` runs: its imports
    outside functions and outside ``if TYPE_CHECKING:``."""
    body: list[ast.stmt] = []
    todo = list(tree.body)
    while todo:
        st = todo.pop()
        if isinstance(st, ast.If) and "TYPE_CHECKING" in ast.unparse(st.test):
            todo += st.orelse
        elif isinstance(st, (ast.If, ast.Try, ast.With)):
            todo += [x for x in ast.iter_child_nodes(st) if isinstance(x, ast.stmt)]
        elif not isinstance(st, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body.append(st)
    mod = ast.Module(body=body, type_ignores=[])
    ext = set()
    for node in body:
        if isinstance(node, ast.Import):
            ext |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            ext.add(node.module.split(".")[0])
    return _imports(root, f, mod, modules), ext - {m.split(".")[0] for m in modules}


def _false_deferrals(root, files, trees, modules) -> list[tuple[str, str]]:
    """'# deferred: loads X' comments whose X the module has loaded already, at its own
    import (through any project module it imports): (file:line, X)."""
    load = {_module(root, f): _load_time(root, f, trees[f], modules) for f in files}

    def closure(m: str) -> set[str]:
        seen, todo, ext = set(), [m], set()
        while todo:
            x = todo.pop()
            parts = x.split(".")  # importing a.b.c runs a and a.b first
            for y in [".".join(parts[: k + 1]) for k in range(len(parts))]:
                if y in load and y not in seen:
                    seen.add(y)
                    todo += load[y][0]
                    ext |= load[y][1]
        return ext

    out = []
    for f in files:
        loaded = None
        for i, line in enumerate(f.read_text().split("\n"), 1):
            if "# deferred:" not in line:
                continue
            named = [
                h for h in HEAVY if h in line.split("# deferred:")[1].replace(",", " ").split()
            ]
            if named:
                loaded = closure(_module(root, f)) if loaded is None else loaded
                out += [(f"{f.relative_to(root)}:{i}", h) for h in named if h in loaded]
    return out


RAW = (
    {f"x{i}" for i in range(1, 7)}
    | {f"dx{i}" for i in range(1, 7)}
    | {f"{c}{i}" for c in "uv" for i in range(1, 17)}
    | {"knee_a", "knee_b"}
)  # the body's and the network's raw coordinate names


def _raw_names(tree: ast.AST) -> int:
    """Raw coordinate names a module writes in code (attributes, strings; not docstrings)."""
    docs = {
        id(n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)
    }
    return sum(
        1
        for n in ast.walk(tree)
        if (isinstance(n, ast.Attribute) and n.attr in RAW)
        or (isinstance(n, ast.Constant) and n.value in RAW and id(n) not in docs)
    )


def counts(root: Path) -> dict:
    files = sorted(root.glob("kernels/**/*.py")) + sorted(root.glob("pipeline/**/*.py"))
    files = [f for f in files if "__pycache__" not in f.parts]
    modules = {_module(root, f) for f in files}
    graph: dict[str, set[str]] = {}
    big, long, local, deferred, fmt_skip = [], [], 0, 0, 0
    texts, trees = {}, {}
    for f in files:
        text = f.read_text()
        texts[f] = text
        lines = text.split("\n")
        tree = trees[f] = ast.parse(text)
        graph[_module(root, f)] = _imports(root, f, tree, modules)
        rel = str(f.relative_to(root))
        if rel.startswith("pipeline/") and len(lines) > 400:
            big.append((rel, len(lines)))
        fmt_skip += text.count("# fmt: skip")
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = fn.end_lineno - fn.lineno + 1
                if n > 80:
                    long.append((f"{rel}:{fn.name}", n))
                for st in ast.walk(fn):
                    if isinstance(st, (ast.Import, ast.ImportFrom)):
                        local += 1
                        above = [lines[i].strip() for i in range(st.lineno - 2, -1, -1)]
                        block = next(
                            (x for x in above if not x.startswith(("from ", "import "))), ""
                        )
                        deferred += block.startswith("# deferred")
    axes = json.loads(
        subprocess.run(
            [sys.executable, "-c", AXES_CODE, str(root)], capture_output=True, text=True, check=True
        ).stdout
    )
    per_axis = {}
    for name, column, exp in axes:
        keys = {f'"{name}"', f'"{column}"'} | ({f'"{exp}"'} if exp else set())
        per_axis[name] = sum(1 for t in texts.values() if any(k in t for k in keys))
    return {
        "modules": len(modules),
        "import_arrows": sum(len(v) for v in graph.values()),
        "import_circles": _circles(graph),
        "pipeline_modules_over_400_lines": sorted(big, key=lambda x: -x[1]),
        "functions_over_80_lines": sorted(long, key=lambda x: -x[1]),
        "function_local_imports": local,
        "of_them_marked_deferred": deferred,
        "false_deferrals": _false_deferrals(root, files, trees, modules),
        "raw_coordinate_names_in_pipeline": {
            str(f.relative_to(root)): n
            for f in files
            if str(f.relative_to(root)).startswith("pipeline/") and (n := _raw_names(trees[f]))
        },
        "fmt_skip_markers": fmt_skip,
        "code_files_per_axis": per_axis,
    }


def main(argv: list[str]) -> int:
    root = Path(next((a for a in argv if not a.startswith("--")), HERE)).resolve()
    c = counts(root)
    if "--json" in argv:
        print(json.dumps(c, indent=1))
        return 0
    print(
        f"{root}: {c['modules']} modules, {c['import_arrows']} import arrows, "
        f"{len(c['import_circles'])} import circles {c['import_circles'] or ''}"
    )
    print(
        f"pipeline/ modules over 400 lines: {len(c['pipeline_modules_over_400_lines'])} "
        f"{c['pipeline_modules_over_400_lines']}"
    )
    print(
        f"functions over 80 lines: {len(c['functions_over_80_lines'])} "
        f"{c['functions_over_80_lines']}"
    )
    print(
        f"function-local imports: {c['function_local_imports']} "
        f"({c['of_them_marked_deferred']} marked '# deferred'; "
        f"{len(c['false_deferrals'])} of those defer what is loaded already: "
        f"{c['false_deferrals']})"
    )
    print(f"'# fmt: skip' markers: {c['fmt_skip_markers']}")
    raw = c["raw_coordinate_names_in_pipeline"]
    print(f"raw coordinate names in pipeline/ code: {sum(raw.values())} {raw}")
    print("code files naming each axis (its name, column or experiment input):")
    for name, n in c["code_files_per_axis"].items():
        print(f"  {name}: {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
