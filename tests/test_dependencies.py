"""The layers (docs/design-choices.md, "Layout"): an ordered list, each layer importing only
itself and the layers before it — checked on every import statement of every module, those
inside functions included, with no exemption; and no import cycle between modules at all."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT  # noqa: E402

#: the installed import names (the wheel holds these and nothing else)
PACKAGES = ("mas_envs", "controllers", "training")

#: bottom to top; a module belongs to the layer of its longest matching prefix
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("files and validation", ("mas_envs.files", "mas_envs.config")),
    ("model components and kernels", ("mas_envs.core",)),
    ("scenario", ("mas_envs.scenario", "mas_envs.presets")),
    (
        "batched simulation",
        ("mas_envs.sharing", "mas_envs.external", "mas_envs.step_result", "mas_envs.batched"),
    ),
    ("views", ("mas_envs.envs",)),
    ("adversary game", ("mas_envs.adversary",)),
    ("integrations", ("mas_envs.integrations",)),
    ("public API", ("mas_envs",)),
    ("controllers", ("controllers",)),
    ("evaluation", ("training.evaluation",)),
    ("training", ("training",)),
    ("command line", ("training.cli",)),
)
#: third-party packages and the layers allowed to import them: the optional-library adapters
#: (SB3 VecEnv, TorchRL, BenchMARL) and training; nothing else loads torch
THIRD_PARTY = {
    "torch": ("integrations", "training"),
    "stable_baselines3": ("integrations", "training"),
    "sb3_contrib": ("training",),
    "torchrl": ("integrations", "training"),
    "tensordict": ("integrations", "training"),
    "benchmarl": ("integrations",),
}
#: the modules that need an optional library to import: the integrations (``import
#: mas_envs`` never loads them; ``mas_envs.torchrl_env`` imports its module when called)
OPTIONAL = ("mas_envs.integrations",)


def layer_of(module: str) -> int:
    best, depth = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > depth:
                best, depth = i, len(p)
    if best is None:
        raise AssertionError(f"module {module} is in no layer; add its package to LAYERS")
    return best


def modules(root: Path = ROOT) -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (root / pkg).rglob("*.py"):
            name = ".".join(path.relative_to(root).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = path
    return out


def imports(name: str, source: str, is_package: bool) -> list[tuple[int, str]]:
    """``(line, imported module)`` of every import statement of ``source`` (in functions too)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            out += [(node.lineno, f"{prefix}.{a.name}") for a in node.names]
    return out


def graph(sources: dict[str, tuple[str, bool]]) -> dict[str, dict[str, int]]:
    """module -> {project module it imports: line}; ``from pkg import submodule`` and
    ``from module import name`` both resolve to the module."""
    known = set(sources)
    edges: dict[str, dict[str, int]] = {m: {} for m in sources}
    for m, (src, is_pkg) in sources.items():
        for line, target in imports(m, src, is_pkg):
            while target not in known and "." in target:
                target = target.rsplit(".", 1)[0]
            if target in known:
                edges[m].setdefault(target, line)
    return edges


def back_arrows(sources: dict[str, tuple[str, bool]]) -> list[str]:
    """Every import of a module from a higher layer, and every module importing itself."""
    bad = []
    for m, targets in graph(sources).items():
        for t, line in targets.items():
            if t == m:
                bad.append(f"{m}:{line} imports itself")
            elif layer_of(t) > layer_of(m):
                bad.append(f"{m}:{line} ({LAYERS[layer_of(m)][0]}) imports {t} "
                           f"({LAYERS[layer_of(t)][0]})")  # fmt: skip
    return bad


def cycles(sources: dict[str, tuple[str, bool]]) -> list[list[str]]:
    """The import cycles: strongly connected components of more than one module (Tarjan)."""
    edges = {m: [t for t in ts if t != m] for m, ts in graph(sources).items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return found


def project_sources() -> dict[str, tuple[str, bool]]:
    return {m: (p.read_text(), p.name == "__init__.py") for m, p in modules().items()}


def test_every_import_points_down_the_layers():
    """Not even a lazy import inside a function points up."""
    assert back_arrows(project_sources()) == []


def test_no_import_cycle_between_modules():
    assert cycles(project_sources()) == []


def test_the_check_fails_on_a_back_arrow_and_on_a_cycle():
    """The rule itself: a lazy upward import and a two-module cycle are both found."""
    fake = {
        "mas_envs.core.kernel": (
            "def f():\n    from training.evaluation.rollout import rollout\n",
            False,
        ),
        "training.evaluation.rollout": ("import mas_envs.core.kernel\n", False),
        "training.evaluation.compare": ("from training.evaluation import sweep\n", False),
        "training.evaluation.sweep": ("from . import compare\n", False),
    }
    assert back_arrows(fake) == [
        "mas_envs.core.kernel:2 (model components and kernels) imports "
        "training.evaluation.rollout (evaluation)"
    ]
    assert sorted(cycles(fake)) == [
        ["mas_envs.core.kernel", "training.evaluation.rollout"],
        ["training.evaluation.compare", "training.evaluation.sweep"],
    ]


def test_third_party_heavyweights_stay_in_their_layers():
    """torch, SB3 and the client libraries only in the integrations and training: evaluating
    never trains."""
    for m, (src, is_pkg) in project_sources().items():
        for line, target in imports(m, src, is_pkg):
            allowed = THIRD_PARTY.get(target.split(".")[0])
            if allowed is not None:
                assert LAYERS[layer_of(m)][0] in allowed, f"{m}:{line} imports {target}"


def test_the_walk_finds_modules_by_file():
    """Every ``.py`` file of the packages is a module of the walk, also in a folder without
    ``__init__.py`` (which ``pkgutil`` would skip), and every folder with modules is a
    package."""
    found = modules()
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            assert name.removesuffix(".__init__") in found
            assert (path.parent / "__init__.py").exists(), f"{path.parent} is not a package"


def test_every_package_module_is_in_a_layer():
    for m in modules():
        layer_of(m)


def _loaded_after(code: str, names: tuple[str, ...]) -> list[str]:
    probe = f"{code}\nimport sys\nprint('loaded:' + ','.join(m for m in {names!r} if m in sys.modules))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return [m for m in out.stdout.splitlines()[-1].removeprefix("loaded:").split(",") if m]


@pytest.mark.parametrize(
    "code, forbidden",
    [
        ("import mas_envs", ("torch", "stable_baselines3", "controllers", "training")),
        ("import controllers", ("torch", "stable_baselines3", "training")),
        ("import training.evaluation.compare, training.evaluation.sweep, "
         "training.evaluation.benchmark", ("torch", "stable_baselines3", "training.policy")),
        # `mas-envs list` and `--help` build every subparser, train's included
        ("from training.cli.main import main\nmain(['list'])", ("torch", "stable_baselines3")),
    ],
)  # fmt: skip
def test_import_does_not_pull(code, forbidden):
    assert _loaded_after(code, forbidden) == []


def _import_every_module(prefixes: tuple[str, ...]) -> str:
    names = sorted(m for m in modules() if m.startswith(prefixes) and not m.startswith(OPTIONAL))
    return f"import importlib\nfor m in {names!r}:\n    importlib.import_module(m)\n"


def test_no_module_of_mas_envs_pulls_in_training_code():
    """Every module of the simulation layer but the integrations, found by file and
    imported: no torch, no SB3, no controllers or training."""
    forbidden = ("torch", "stable_baselines3", "controllers", "training")
    assert _loaded_after(_import_every_module(("mas_envs",)), forbidden) == []


def test_controllers_and_evaluation_import_without_torch():
    """Every module of the controllers and the evaluation layer, found by file: no torch,
    no SB3, no training module outside the evaluation layer."""
    code = _import_every_module(("controllers", "training.evaluation"))
    code += "import sys\nbad = [m for m in sys.modules if m.startswith('training.')"
    code += " and not m.startswith('training.evaluation')]\nassert not bad, bad\n"
    assert _loaded_after(code, ("torch", "stable_baselines3")) == []


def test_the_repository_stands_alone():
    """No docstring, doc or test points at files outside the repository (the shared spec,
    design or style notes the project started from): docs/ holds what they said."""
    import re

    notes = "|".join(("DESIGN", "STYLE", "MODEL"))  # spelled apart: this file is scanned too
    outside = re.compile(r"\.\./shared|/work/" + "shared" + r"|\.\./paper|\b(" + notes + r")\.md")
    for path in ROOT.rglob("*"):
        if path.suffix not in (".py", ".md", ".yaml", ".sh", ".toml") or ".ci-venv" in str(path):
            continue
        for n, line in enumerate(path.read_text(errors="ignore").splitlines(), 1):
            assert not outside.search(line), f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
