"""The package's shape: imports run one way, no private name crosses a module, files stay readable.

Reads the source with ``ast`` (nothing is imported), so a cycle hidden in a function-level
import is found too.
"""

import ast
import re
from pathlib import Path

import pytest

from conftest import ROOT

PACKAGE = ROOT / "src" / "mlflc"
MAX_LINES = 600


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def resolve(importer: str, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` statement reads from."""
    if node.level == 0:
        return node.module or ""
    package = importer if MODULES[importer].name == "__init__.py" else importer.rsplit(".", 1)[0]
    base = package.split(".")
    if node.level > 1:
        base = base[: -(node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(name: str):
    """(imported module, imported names) of every import statement in a module, at any depth."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, []
        elif isinstance(node, ast.ImportFrom):
            source = resolve(name, node)
            names = [alias.name for alias in node.names]
            # ``from . import model`` imports the module mlflc.model.
            submodules = [f"{source}.{n}" for n in names if f"{source}.{n}" in MODULES]
            for sub in submodules:
                yield sub, []
            rest = [n for n in names if f"{source}.{n}" not in MODULES]
            if rest:
                yield source, rest


def internal_graph():
    graph = {name: set() for name in MODULES}
    for name in MODULES:
        for target, _ in imports(name):
            if target in MODULES and target != name:
                graph[name].add(target)
    return graph


def test_there_is_no_import_cycle():
    graph = internal_graph()
    state = {}
    cycle = []

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycle.extend([*path[path.index(nxt) :], nxt])
                return True
            if nxt not in state and visit(nxt, [*path, nxt]):
                return True
        state[node] = "done"
        return False

    for start in sorted(graph):
        if start not in state and visit(start, [start]):
            break
    assert not cycle, "import cycle: " + " -> ".join(cycle)


def test_no_module_imports_another_modules_private_name():
    offences = []
    for name in MODULES:
        for target, names in imports(name):
            if target.startswith("mlflc") and target != name:
                offences += [
                    f"{name} imports {target}.{n}" for n in names if n.startswith("_") and not n.startswith("__")
                ]
    assert not offences, offences


def test_the_graph_has_the_expected_direction():
    """The data flow of the README: the compiled core never reaches up to files, sweeps, plots or the CLI."""
    graph = internal_graph()
    core = ("mlflc.model", "mlflc.gait", "mlflc.fuzzy", "mlflc.simulation", "mlflc.metrics", "mlflc.design")
    upper = ("mlflc.results", "mlflc.sweep", "mlflc.plots", "mlflc.cli")
    for module in core:
        reached = {t for t in graph[module] if t.startswith(upper)}
        assert not reached, f"{module} imports {reached}"
    # Sanity of the reader: these edges exist.
    assert "mlflc.metrics" in graph["mlflc.simulation"]
    assert "mlflc.sweep.store" in graph["mlflc.sweep.runner"]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_modules_stay_readable(name):
    lines = MODULES[name].read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"{MODULES[name]} has {lines} lines"


TICKET = re.compile(r"\bissues? #?\d+|\(#\d+\)|\bticket #?\d+", re.IGNORECASE)


def test_no_ticket_numbers_in_code_tests_or_help():
    files = list(PACKAGE.rglob("*.py")) + list((ROOT / "tests").glob("*.py")) + list((ROOT / "benchmarks").glob("*.py"))
    found = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in files
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if TICKET.search(line) and p.name != "test_structure.py"
    ]
    assert not found, found


def cited_notes(text: str) -> set[str]:
    return set(re.findall(r"\bE(\d{1,2})\b", text))


def test_every_cited_paper_note_exists():
    notes = (ROOT / "docs" / "paper-notes.md").read_text(encoding="utf-8")
    defined = set(re.findall(r"^## E(\d{1,2})\b", notes, flags=re.MULTILINE))
    documents = [ROOT / "README.md", *(ROOT / "docs" / "guide").glob("*.md"), *(ROOT / "examples").glob("*.py")]
    sources = [*PACKAGE.rglob("*.py"), *documents, *(ROOT / "configs").rglob("*.yaml")]
    missing = {}
    for path in sources:
        for number in cited_notes(path.read_text(encoding="utf-8")) - defined:
            missing.setdefault(f"E{number}", []).append(str(path.relative_to(ROOT)))
    assert not missing, missing
    assert len(defined) >= 11


def jitted_functions(name: str) -> list[str]:
    """The functions of a module decorated with ``jit`` (bare or called)."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    return [
        node.name
        for node in tree.body
        if isinstance(node, ast.FunctionDef) and any(_is_jit(d) for d in node.decorator_list)
    ]


def _is_jit(decorator) -> bool:
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    return isinstance(target, ast.Name) and target.id == "jit"


def test_the_compiled_modules_are_all_in_the_cache_key():
    """numba re-keys a cached function only on its own file; mlflc keys its cache folder on the sources of
    ``_jit.COMPILED_MODULES`` (found from the kernel's import statements), which must hold every module with
    compiled code and all they import from mlflc (found here from the decorators and the parsed imports)."""
    from mlflc._jit import COMPILED_MODULES

    listed = {f"mlflc.{name}" for name in COMPILED_MODULES}
    with_compiled_code = {name for name in MODULES if jitted_functions(name)}
    assert with_compiled_code, "no compiled function found: the check reads the decorators wrongly"
    assert with_compiled_code <= listed, sorted(with_compiled_code - listed)
    needed, todo = set(), list(with_compiled_code)
    while todo:
        name = todo.pop()
        if name in needed:
            continue
        needed.add(name)
        todo.extend(m for m, _ in imports(name) if m in MODULES and m != "mlflc")
    assert needed == listed, f"missing {sorted(needed - listed)}, not needed {sorted(listed - needed)}"


def test_a_change_to_any_compiled_module_moves_the_cache(tmp_path):
    from mlflc._jit import COMPILED_MODULES, sources_digest

    for name in COMPILED_MODULES:
        (tmp_path / f"{name}.py").write_bytes((PACKAGE / f"{name}.py").read_bytes())
    before = sources_digest(tmp_path)
    assert before == sources_digest(PACKAGE)
    for name in COMPILED_MODULES:
        path = tmp_path / f"{name}.py"
        original = path.read_bytes()
        path.write_bytes(original + b"\n")
        assert sources_digest(tmp_path) != before, name
        path.write_bytes(original)
    assert sources_digest(tmp_path) == before


def test_the_pre_commit_hooks_pin_the_lint_extras_versions():
    """The hooks install their tools themselves (a fresh clone has no .venv); they must be the
    versions ``make lint`` installs, or a commit hook and CI would judge the code differently."""
    import tomllib

    import yaml

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["lint"]
    pinned = dict(item.split("==") for item in extras if "==" in item)
    assert {"ruff", "mypy"} <= pinned.keys(), extras
    hooks = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())["repos"][0]["hooks"]
    assert hooks, "no hooks read"
    for hook in hooks:
        assert hook["language"] == "python", hook["id"]  # not .venv/bin: installed by pre-commit
        for requirement in hook["additional_dependencies"]:
            name, version = requirement.split("==")
            if name in pinned:
                assert version == pinned[name], (hook["id"], name, version, pinned[name])
        tool = hook["entry"].split()[0]
        assert any(r.startswith(f"{tool}==") for r in hook["additional_dependencies"]), hook["id"]


def test_runs_reach_an_executor_only_through_the_variants_engine():
    """Ensembles, sweeps and stability probes hand their runs to ``mlflc.batch.variants``: no other module
    sends work to an executor itself (``executor.submit(fn, work, tasks)``, ``executor.prepare(work)``)."""
    offences = []
    for name in MODULES:
        if name.startswith("mlflc.batch"):
            continue
        for node in ast.walk(ast.parse(MODULES[name].read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
                continue
            if (node.func.attr == "submit" and len(node.args) >= 3) or node.func.attr == "prepare":
                offences.append(f"{name}:{node.lineno} calls .{node.func.attr}")
    assert not offences, offences
    # The reader's sanity: the engine itself does.
    engine = ast.unparse(ast.parse(MODULES["mlflc.batch.variants"].read_text(encoding="utf-8")))
    assert "executor.submit(run_batch, self._prepared, batch)" in engine and "executor.prepare(self.work)" in engine
