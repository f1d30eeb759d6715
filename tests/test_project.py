"""The project's public promises: README set-up commands, CI script, documented interfaces, and
the generated reference pages."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    return [ln.strip() for ln in lines[:12] if ln.strip().startswith("python3 -m venv")]


def test_readme_opens_with_two_setup_commands():
    cmds = _setup_commands()
    assert len(cmds) == 2
    assert "batchstill reproduce" in cmds[0]
    assert "pytest" in cmds[1] and "[test]" in cmds[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = _setup_commands()[1]
    # .ci/run may upgrade pip quietly, but must install the test extras and run pytest the same way
    for part in ('pip install -q -e ".[test]"', ".venv/bin/python -m pytest", "python3 -m venv .venv"):
        assert part.replace(" -q", "") in test_cmd.replace(" -q", "") and part in ci


def _reference_module():
    """``docs/_ext/batchstill_reference.py``, which makes the generated reference pages."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("batchstill_reference", ROOT / "docs" / "_ext" / "batchstill_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_cli_reference_documents_every_command_and_option():
    import typer

    from batchstill.cli import app

    text = _reference_module().cli_reference()
    group = typer.main.get_command(app)
    assert set(group.commands) == {"list", "run", "vle", "fit-wilson", "bench", "reproduce", "tune-pi", "tune",
                                   "config", "sweep"}
    for name, cmd in group.commands.items():
        section = text.split(f"### `batchstill {name}`", 1)[1].split("\n### ", 1)[0]
        for p in cmd.params:
            if p.name != "help":
                shown = (p.metavar or p.name.upper()) if p.param_type_name == "argument" else p.opts[0]
                assert f"`{shown}" in section, (name, shown)
    assert "`--quiet" in text and "`--version" in text


def test_the_configuration_reference_lists_every_key_of_every_scenario_file():
    import tomllib

    from batchstill.configfile import scenario_to_toml
    from batchstill.scenarios import SCENARIOS

    text = _reference_module().configuration_reference()
    tables = {}
    for block in text.split("## `[")[1:]:
        name, rows = block.split("]`", 1)
        tables[name.strip("[]")] = {r.split("`")[1] for r in rows.splitlines() if r.startswith("| `")}

    def keys(doc, prefix=""):
        for k, v in doc.items():
            if isinstance(v, dict):
                yield from keys(v, f"{prefix}{k}.")
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for item in v:
                    yield from keys(item, f"{prefix}{k}.")
            else:
                yield prefix.rstrip("."), k

    for sid, scn in SCENARIOS.items():
        for table, key in keys(tomllib.loads(scenario_to_toml(scn))):
            if not table.endswith("sources"):
                assert key in tables.get(table, ()), (sid, table, key)


def test_the_readme_is_a_front_door_whose_links_resolve():
    import re

    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert len(links) >= 15
    for link in links:
        if "://" not in link:
            assert (ROOT / link).exists(), link
    assert (ROOT / "CITATION.cff").exists()


def test_deviations_document_is_shipped_and_linked():
    from batchstill.report import deviations_text

    text = deviations_text()
    assert text.startswith("# Deviations from the paper")
    assert (ROOT / "docs" / "deviations.md").read_text() == text


#: The pages whose Python examples a user pastes: each must run as written.
GUIDE = ("README.md", "docs/getting-started.md", "docs/controllers.md", "docs/simulator.md")


def _python_snippets():
    import re

    return [(page, code) for page in GUIDE
            for code in re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), flags=re.S)]


def test_the_guides_python_snippets_run_as_written(tmp_path, monkeypatch, capsys):
    snippets = _python_snippets()
    assert len(snippets) >= 6
    monkeypatch.chdir(tmp_path)
    for page, code in snippets:
        exec(compile(code, page, "exec"), {"__name__": "__guide__"})  # each one alone, as a user pastes it
    out = capsys.readouterr().out
    assert "random policy: return" in out and "x_D_sp" in out
    assert (tmp_path / "out" / "my_servo" / "manifest.json").exists()


def _import_graph():
    """Module -> the package's modules it imports at its top level (``if``/``try`` blocks
    included, function bodies and ``if TYPE_CHECKING:`` blocks not), from the source."""
    import ast

    root = ROOT / "src" / "batchstill"
    mods = {}
    for p in root.rglob("*.py"):
        parts = p.relative_to(root.parent).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph = {}
    for name, p in mods.items():
        pkg = name if p.name == "__init__.py" else name.rsplit(".", 1)[0]
        body, nodes = list(ast.parse(p.read_text()).body), []
        while body:
            n = body.pop()
            nodes.append(n)
            if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test):
                body += n.orelse  # imports for type checkers only never run
            elif isinstance(n, (ast.If, ast.Try)):
                body += n.body + n.orelse + getattr(n, "finalbody", []) + [s for h in getattr(n, "handlers", [])
                                                                         for s in h.body]
        targets = set()
        for n in nodes:
            if isinstance(n, ast.Import):
                targets |= {a.name for a in n.names}
            elif isinstance(n, ast.ImportFrom):
                base = pkg.split(".")[: len(pkg.split(".")) - n.level + 1] if n.level else []
                mod = ".".join(base + ([n.module] if n.module else []))
                subs = {f"{mod}.{a.name}" for a in n.names} & set(mods)
                targets |= subs or {mod}
        graph[name] = {t for t in targets if t in mods and t != name}
    return graph


def test_the_import_graph_has_no_cycle_and_at_most_ten_levels():
    graph = _import_graph()
    levels, active = {}, []

    def level(name):  # 1 + the deepest module it imports; a module met again on the path is a cycle
        if name in active:
            raise AssertionError("import cycle: " + " -> ".join(active[active.index(name):] + [name]))
        if name not in levels:
            active.append(name)
            levels[name] = 1 + max((level(m) for m in graph[name]), default=0)
            active.pop()
        return levels[name]

    deepest = max(graph, key=level)
    assert levels[deepest] <= 10, (deepest, levels[deepest])
    assert levels["batchstill.validation"] == 1 and levels["batchstill.thermo.mixture"] == 2


def _api_reference():
    """The objects ``docs/api.rst`` documents: ``(name, object)`` for every auto-directive, and
    the methods its ``:members:`` lists."""
    import importlib
    import re

    text = (ROOT / "docs" / "api.rst").read_text()
    out = []
    for kind, path, members in re.findall(r"\.\. auto(class|function|exception):: (\S+)\n(?:   :members:(.*)\n)?", text):
        mod, name = path.rsplit(".", 1)
        obj = getattr(importlib.import_module(mod), name)
        out.append((path, obj))
        for m in (members or "").replace(",", " ").split():
            out.append((f"{path}.{m}", getattr(obj, m)))
    return out


def test_every_name_of_the_api_reference_documents_its_parameters_and_returns():
    import enum
    import inspect
    import re

    api = _api_reference()
    assert len(api) >= 90
    lacking = []
    for path, obj in api:
        target = obj.fget if isinstance(obj, property) else obj
        doc = inspect.getdoc(target) or ""
        if not doc:
            lacking.append(f"{path}: no docstring")
            continue
        if isinstance(obj, property) or (inspect.isclass(obj) and issubclass(obj, enum.Enum)):
            continue
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue
        params = [p for p in sig.parameters.values() if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        if params and not ({"Parameters", "Attributes"} & set(re.findall(r"^(\w+)\n-{3,}$", doc, re.M))):
            lacking.append(f"{path}: no Parameters (or Attributes) section")
        if not inspect.isclass(obj) and sig.return_annotation not in (None, "None", inspect.Signature.empty) \
                and not re.search(r"^(Returns|Yields)\n-{3,}$", doc, re.M):
            lacking.append(f"{path}: no Returns section")
    assert not lacking, "\n".join(lacking)


#: Test files about no one module: the adversarial campaign across every surface, the
#: repository itself, the documentation build, the report in a browser.
_ACROSS = {"test_campaign.py", "test_project.py", "test_docs.py", "test_report_browser.py"}


def test_the_test_files_mirror_the_package():
    src = ROOT / "src" / "batchstill"
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        rel = path.relative_to(ROOT / "tests")
        if rel.name in _ACROSS and len(rel.parts) == 1:
            continue
        folder, name = src.joinpath(*rel.parts[:-1]), rel.stem.removeprefix("test_")
        assert folder.is_dir(), f"tests/{rel}: batchstill has no package {'/'.join(rel.parts[:-1])}"
        assert ((folder / f"{name}.py").is_file() or (folder / f"_{name}.py").is_file()
                or (folder / name / "__init__.py").is_file()
                or folder.name == name), f"tests/{rel} mirrors no module of batchstill"


def _compiled(node) -> bool:
    """Whether a function is numba-compiled (a numeric kernel)."""
    import ast

    return any("njit" in ast.unparse(d) or "cfunc" in ast.unparse(d) for d in node.decorator_list)


def test_functions_and_modules_stay_readable_outside_the_numeric_kernels():
    import ast

    long_functions, long_modules = [], []
    for path in sorted((ROOT / "src" / "batchstill").rglob("*.py")):
        text = path.read_text()
        tree = ast.parse(text)
        functions = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        kernel_module = any(_compiled(f) for f in functions)
        for f in functions:
            body = f.body[1:] if ast.get_docstring(f) is not None else f.body
            if body and not _compiled(f) and body[-1].end_lineno - body[0].lineno + 1 > 60:
                long_functions.append(f"{path.relative_to(ROOT)}:{f.name}")
        if not kernel_module and len(text.splitlines()) > 600:
            long_modules.append(str(path.relative_to(ROOT)))
    assert not long_functions, long_functions
    assert not long_modules, long_modules
