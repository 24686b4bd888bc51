"""Every pythonfmu / pythonfmu3 slave script imports its own bundled copies of legsea_fmi and
legsea_core before anything else (legsea_fmi.use_bundle): an FMU loaded after another FMU's
copy was imported, and that FMU's folder deleted, must not run the other copy (docs/fmus.md)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SLAVES = sorted(ROOT.glob("src/*_fmu/*_slave*.py"))


def test_there_are_slave_scripts():
    assert len(SLAVES) >= 13, [p.name for p in SLAVES]


def _ours(node) -> bool:
    """An import of the project's packages (legsea_core, legsea_fmi and their submodules)."""
    names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
        [node.module or ""] if isinstance(node, ast.ImportFrom) else []
    return any(n.split(".")[0] in ("legsea_core", "legsea_fmi") for n in names)


def test_every_slave_script_uses_its_own_bundle_first():
    """``import legsea_fmi`` then ``legsea_fmi.use_bundle(__file__)`` before any other import of
    legsea_core or legsea_fmi (pythonfmu's own imports may come first)."""
    late = []
    for path in SLAVES:
        body = ast.parse(path.read_text()).body
        calls = [i for i, n in enumerate(body) if ast.unparse(n) == "legsea_fmi.use_bundle(__file__)"]
        ours = [i for i, n in enumerate(body) if _ours(n) and ast.unparse(n) != "import legsea_fmi"]
        plain = [i for i, n in enumerate(body) if ast.unparse(n) == "import legsea_fmi"]
        if not calls or not plain or plain[0] > calls[0] or (ours and ours[0] < calls[0]):
            late.append(path.relative_to(ROOT).as_posix())
    assert not late, late


# the FMI calls a slave inherits and must not override (legsea_fmi.common: "it overrides no FMI
# method"; what it may override are the lifecycle hooks _on_output, _on_initialized,
# _step_component and _on_terminate)
FMI_METHODS = {"setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step",
               "terminate", "reset", "get_real", "set_real", "get_float64", "set_float64", "get_string",
               "set_string", "get_integer", "set_integer", "get_int32", "set_int32", "_output", "_set_input",
               "_do_step", "_exit_initialization", "_get_values", "_set_values", "_get_fmu_state", "_set_fmu_state",
               "__get_fmu_state", "__set_fmu_state"}


def test_no_slave_overrides_an_fmi_call_only_the_lifecycle_hooks():
    bad = []
    for path in SLAVES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                own = {f.name for f in node.body if isinstance(f, ast.FunctionDef)}
                bad += [f"{path.name}: {node.name}.{m}" for m in sorted(own & FMI_METHODS)]
    assert not bad, bad
