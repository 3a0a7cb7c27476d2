"""The package's layers, as docs/ARCHITECTURE.md draws them: every import inside
`ism_lab` (at the top of a module or inside a function) goes to the module's own layer
or one below it, and no two modules import each other, even through others."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "ism_lab"

# Lowest first. A module belongs to the entry that names it or the package it is in
# (the longest such name); "ism_lab" stands for the package's own __init__.py only.
LAYERS = [
    (
        "data",
        [
            "ism_lab",
            "ism_lab.errors",
            "ism_lab.files",
            "ism_lab.layouts",
            "ism_lab.config",
            "ism_lab.ppo_config",
            "ism_lab.experiment_flags",
            "ism_lab.methods",
        ],
    ),
    ("world", ["ism_lab.world"]),
    ("sensing and ISM", ["ism_lab.ism"]),
    ("drawing", ["ism_lab.drawing"]),
    ("environment API", ["ism_lab.env"]),
    ("interventions", ["ism_lab.interventions"]),
    ("learning", ["ism_lab.policies", "ism_lab.rl", "ism_lab.integrations"]),
    ("sweep", ["ism_lab.sweep"]),
    ("report", ["ism_lab.report"]),
    ("theatre", ["ism_lab.theatre"]),
    ("dashboard", ["ism_lab.dashboard"]),
    ("benchmarks and soak", ["ism_lab.bench"]),
    ("command line", ["ism_lab.cli", "ism_lab.commands", "ism_lab.__main__"]),
]


def module_names() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = module_names()


def layer_of(module: str) -> int:
    """Index into LAYERS; the longest matching name wins (rl.config before rl)."""
    best, best_len = None, -1
    for i, (_, names) in enumerate(LAYERS):
        for name in names:
            inside = module.startswith(name + ".") and name != "ism_lab"
            if (module == name or inside) and len(name) > best_len:
                best, best_len = i, len(name)
    assert best is not None, f"{module} is in no layer: add it to LAYERS and to docs/ARCHITECTURE.md"
    return best


def imports_of(module: str, path: Path) -> set[str]:
    """The ism_lab modules `module` imports, each resolved to a file of the package."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in MODULES:
                name = name.rpartition(".")[0]
            if name.startswith("ism_lab") and name != module:
                found.add(name)
    return found


GRAPH = {m: imports_of(m, p) for m, p in MODULES.items()}


def test_every_import_goes_down_the_layers():
    upward = []
    for module, targets in GRAPH.items():
        for target in sorted(targets):
            if layer_of(target) > layer_of(module):
                upward.append(
                    f"{module} ({LAYERS[layer_of(module)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})"
                )
    assert not upward, "imports against the layers:\n" + "\n".join(upward)


def test_no_import_cycles():
    cycles, state = [], {}

    def visit(module: str, stack: list[str]) -> None:
        state[module] = "open"
        for target in sorted(GRAPH[module]):
            if state.get(target) == "open":
                cycles.append(" -> ".join(stack[stack.index(target) :] + [target]))
            elif target not in state:
                visit(target, stack + [target])
        state[module] = "done"

    for module in sorted(GRAPH):
        if module not in state:
            visit(module, [module])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_the_check_sees_lazy_imports():
    # a function-level import counts: commands import their layers lazily, and so did the
    # old config -> layouts circle
    assert "ism_lab.sweep.driver" in GRAPH["ism_lab.commands.reproduce"]
    assert "ism_lab.layouts" in GRAPH["ism_lab.config"] and "ism_lab.config" not in GRAPH["ism_lab.layouts"]


def test_the_root_holds_the_data_layer_and_the_entry_points_only():
    # each layer above the data has a folder of its own, so the root reads as the map
    root_modules = sorted(p.stem for p in PACKAGE.glob("*.py"))
    assert len(root_modules) <= 10, f"{len(root_modules)} modules in ism_lab/: {root_modules}"
    for name in root_modules:
        module = "ism_lab" if name == "__init__" else f"ism_lab.{name}"
        assert layer_of(module) in (0, len(LAYERS) - 1), f"{module} belongs in its layer's folder"
