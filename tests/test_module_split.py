"""The split of the SSP reader, results, comparison and command line into modules of one concept
each (docs/cosim.md, "The master's parts"): every name the old module had is still importable from
it, and a function or class there is the very object of the module that defines it (so that
patching that module takes effect; the old module defines only its entry points, ``OWN``); the
parts import one another without a cycle; none of them is over 400 lines."""
import ast
import importlib
from pathlib import Path

import pytest

COSIM = Path(__file__).resolve().parent.parent / "cosim"

# every top-level name of each module before the split (git show 514591c:cosim/<module>.py)
NAMES = {
    "cosim.ssp": """NS _PREFIX ANNOTATION_TYPE LEGACY_ANNOTATION_TYPES OSP_ANNOTATION_TYPE OSP_NS Value FMU_TYPE
        SSP_TYPES CSV_TYPE IMPLEMENTATIONS ComponentSpec ConnectionSpec ConnectorSignal SystemSpec _schema_problems
        _ssp1_schema_path _ssp2_schema_path _schema_for _SCHEMAS _validate _float_attr _q _UNDERSTOOD _TYPE_TAGS
        _OUR_ANNOTATIONS _OTHER_TOOLS _ignored_elements _ignored_line _INT_TAGS _REAL_TAGS _PV _value _Conn _Node
        _Loc _Loader _ignored_elements_in _connectors _parse_parameter_set _parse_mapping _parse_bindings
        _connections _parse_system _parse_component _type_class _check_connectors _file_units _Leaf _settable
        _typed _type_fits _behind_connector _system_connector _apply _flatten _endpoint _collect_edges _name
        _unit_step _resolve_connections load_system _load_system system_from_fmu""",
    "cosim.compare": """CompareError Tolerance _LIBCOSIM_STAMP read_result _checked _typed_columns compare_strings
        _rename tube_size _RangeExtremum _interp _interp_index _interp_at envelope SignalResult Comparison
        compare_signal _tolerance_for compare_frames compare_files nominals_from_fmus format_table
        check_report_dir write_report _write_report_files _esc _sidecar_units failing_span _plot_signal benchmark""",
    "cosim.results": """CHUNK sidecar_path find_sidecar is_sidecar is_result _input_problem check_output _rescue_dirs
        _pid_alive _recover_crashed CsvRecorder _CsvRows ParquetRecorder PARQUET_CHUNK _ParquetRows recorder_for
        _FolderLock _copy_fd _file_time _write_all _unlink _atomic_text _joined _formatter write_csv versions
        columns _variables sidecar write_sidecar""",
    "cosim.cli": """EXIT_CODES REPORT_HINT _Parser _Usage _add_run_options parse_algorithm_options
        _apply_implementations _parser _hook _progress _log _load_spec _hard_abort _cmd_run run_inputs
        _check_plugin_outputs _is_png _mark_failed _finish_run _add_metrics _cmd_check _cmd_validate _cmd_doctor
        _parse_tol _cmd_compare main _SafeStream _guard_streams _leave _main""",
}
# what each old module still defines itself (everything else is a part's, re-exported)
OWN = {
    "cosim.ssp": {"load_system", "_load_system", "system_from_fmu"},
    "cosim.compare": {"compare_files", "nominals_from_fmus", "benchmark"},
    "cosim.results": {"recorder_for"},
    "cosim.cli": {"main", "_SafeStream", "_guard_streams", "_leave", "_main"},
}
FAMILIES = ("ssp", "compare", "results", "cli")


def _parts():
    return sorted(p.stem for p in COSIM.glob("*.py") if p.stem.split("_")[0] in FAMILIES)


@pytest.mark.parametrize("module", sorted(NAMES))
def test_every_old_name_is_importable_from_the_old_module_and_is_the_parts_own(module):
    m = importlib.import_module(module)
    missing = [n for n in NAMES[module].split() if not hasattr(m, n)]
    assert missing == []
    own = set()
    for n in NAMES[module].split():
        obj = getattr(m, n)
        home = getattr(obj, "__module__", None)
        if callable(obj) and home == module:
            own.add(n)
        if callable(obj) and home and home.startswith("cosim."):
            # the object of the module that defines it: patching that module is what takes effect
            assert getattr(importlib.import_module(home), obj.__name__) is obj, (module, n, home)
    assert own == OWN[module]


def _imports(stem):
    """The cosim modules ``stem`` imports, at the top level and inside functions (relative imports)."""
    out = set()
    for node in ast.walk(ast.parse((COSIM / f"{stem}.py").read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out |= {node.module.split(".")[0]} if node.module else {a.name for a in node.names}
    return {d for d in out if (COSIM / f"{d}.py").exists()}


def test_the_parts_import_one_another_without_a_cycle():
    graph = {p: _imports(p) for p in (q.stem for q in COSIM.glob("*.py"))}

    def reaches(start):
        seen, todo = set(), list(graph[start])
        while todo:
            d = todo.pop()
            if d not in seen:
                seen.add(d)
                todo += graph.get(d, ())
        return seen
    cyclic = [p for p in _parts() if p in reaches(p)]
    assert cyclic == []


def test_no_part_is_over_400_lines():
    long = {p: n for p in _parts() if (n := len((COSIM / f"{p}.py").read_text().splitlines())) > 400}
    assert long == {}
