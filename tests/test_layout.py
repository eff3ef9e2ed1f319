"""The package's layout (docs/design.md, "Package layout"): sub-packages in one dependency
direction, no import cycle between modules, and the commands under their old names."""

import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = "mjx_preafford"
# Lowest first: a sub-package imports only from itself and the ones before it.
LAYERS = ("core", "objects", "sim", "nets", "perception", "data", "learning", "policy", "evaluation", "experiment")
# `python -m mjx_preafford.<command>` under the names the commands had before the sub-packages:
# a package at the top whose __main__ runs the tool's main, and nothing else.
COMMANDS = {"collect": "data", "train": "learning", "relay": "policy", "evaluate": "evaluation",
            "pipeline": "experiment", "report": "experiment"}


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for path in sorted((ROOT / PACKAGE).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(name: str, path: pathlib.Path, modules: dict) -> set[str]:
    """The package's modules that module `name` imports, lazy imports inside functions included
    (they run as well); those under `if TYPE_CHECKING:` are left out (they never run).
    `from pkg import sub` counts as importing sub, not pkg's __init__."""
    tree = ast.parse(path.read_text())
    unrun = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING")
             for n in ast.walk(node)}
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in unrun:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            subs = {f"{base}.{a.name}" for a in node.names}
            found |= (subs & modules.keys()) | ({base} if subs - modules.keys() else set())
    return {m for m in found if m in modules and m != name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _top(name: str) -> str:
    return name.split(".")[1] if "." in name else ""


def test_every_module_lives_in_a_layer_or_is_a_command():
    tops = {_top(name) for name in _modules()}
    assert tops == set(LAYERS) | set(COMMANDS) | {"", "__main__"}


def test_sub_packages_import_only_themselves_and_lower_layers():
    upward = [f"{name} imports {dep}" for name, deps in _graph().items() if _top(name) in LAYERS for dep in deps
              if _top(dep) not in LAYERS or LAYERS.index(_top(dep)) > LAYERS.index(_top(name))]
    assert upward == []


def test_no_import_cycle_between_modules():
    graph = _graph()
    cycles, state = [], {}

    def visit(name, stack):
        state[name] = "open"
        for dep in sorted(graph[name]):
            if state.get(dep) == "open":
                cycles.append(" -> ".join(stack[stack.index(dep):] + [dep]))
            elif dep not in state:
                visit(dep, stack + [dep])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert cycles == []


def test_the_commands_only_run_their_tools_main():
    modules = _modules()
    runs = {"__main__": "data.collect", **{c: f"{layer}.{c}" for c, layer in COMMANDS.items()}}
    for command, tool in runs.items():
        main = modules[f"{PACKAGE}.{command}" if command == "__main__" else f"{PACKAGE}.{command}.__main__"]
        assert ast.unparse(ast.parse(main.read_text())) == f"from {PACKAGE}.{tool} import main\nmain()", command
        if command != "__main__":  # the package itself holds only its docstring
            body = ast.parse(modules[f"{PACKAGE}.{command}"].read_text()).body
            assert len(body) == 1 and isinstance(body[0].value, ast.Constant), command


def test_every_command_answers_help_under_its_old_name():
    """As `python -m mjx_preafford.<command> --help` would (runpy runs a package's __main__ as
    -m does), all in one fresh process: a process per command would import JAX six times
    (tests/test_cli.py runs one of them as a real `python -m`)."""
    script = ("import runpy, sys\n"
              "for command in sys.argv[1:]:\n"
              "    sys.argv = [command, '--help']\n"
              "    try:\n"
              "        runpy.run_module(f'mjx_preafford.{command}', run_name='__main__')\n"
              "    except SystemExit as exit_:\n"
              "        print(f'{command} exited {exit_.code}', file=sys.stderr)\n")
    run = subprocess.run([sys.executable, "-c", script, *COMMANDS], capture_output=True, text=True, cwd=ROOT,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    assert [line for line in run.stderr.splitlines() if " exited " in line] == [f"{c} exited 0" for c in COMMANDS]
    for command in COMMANDS:
        assert f"python -m mjx_preafford.{command}" in run.stdout
