"""One source of truth for the settings: the defaults, choices and limits are the C++ core's
(cpp/include/sasc/settings.hpp, step_rule.hpp), read through the bound structs, and the core's
check is the one that refuses a value, with the same message in both layers."""

import ast
import dataclasses
import importlib
import inspect
import math
import pathlib

import numpy as np
import pytest

import sasc
from sasc import _core

# sasc.monte_carlo, sasc.sweep and sasc.compare are the functions; these are their modules.
mc_module, sweep_module, compare_module = (importlib.import_module(f"sasc.{m}") for m in ("monte_carlo", "sweep",
                                                                                          "compare"))

#: sasc.Settings' fields and where each lives in _core.SascSettings.
SETTINGS_IN_CORE = {
    "variant": ("variant",), "step_rule": ("step_rule",), "estimator_step": ("estimator_rule",),
    "gain": ("a2", "schedule"), "estimator_gain": ("a1", "schedule"), "a1": ("a1", "a"), "a2": ("a2", "a"),
    "spall_A": ("a2", "A"), "spall_alpha": ("a2", "alpha"), "anderson_depth": ("anderson_depth",),
    "eps": ("eps",), "max_iter": ("max_iter",), "estimator": ("estimator",),
    "initial_estimate": ("initial_estimate",), "constraint_tol": ("constraints", "tol"),
    "penalty": ("constraints", "penalty"), "penalty_growth": ("constraints", "penalty_growth"),
    "penalty_max": ("constraints", "penalty_max"), "max_outer": ("constraints", "max_outer"),
}


def core_value(struct, path):
    for name in path:
        struct = getattr(struct, name)
    return struct


def test_every_settings_field_is_mapped():
    assert set(SETTINGS_IN_CORE) == {f.name for f in dataclasses.fields(sasc.Settings)}


@pytest.mark.parametrize("name", list(SETTINGS_IN_CORE))
def test_settings_defaults_are_the_cores(name):
    core = _core.SascSettings()
    assert getattr(sasc.Settings(), name) == core_value(core, SETTINGS_IN_CORE[name])
    field = next(f for f in dataclasses.fields(sasc.Settings) if f.name == name)
    assert field.default == core_value(core, SETTINGS_IN_CORE[name])


def test_python_shares_the_cores_spall_constants_between_a1_and_a2():
    core = _core.SascSettings()
    assert (core.a1.A, core.a1.alpha) == (core.a2.A, core.a2.alpha)


def test_the_default_settings_are_the_default_struct():
    assert repr(sasc.Settings().to_core()) == repr(_core.SascSettings())


def test_to_core_carries_every_field():
    s = sasc.Settings(variant="open_loop", step_rule="adam", estimator_step="gradient", gain="spall",
                      estimator_gain="spall", a1=0.25, a2=0.125, spall_A=3.0, spall_alpha=0.75, anderson_depth=2,
                      eps=1e-6, max_iter=77, estimator="ekf", initial_estimate="measured", constraint_tol=1e-5,
                      penalty=3.0, penalty_growth=4.0, penalty_max=1e6, max_outer=9)
    core = s.to_core()
    for name, path in SETTINGS_IN_CORE.items():
        assert core_value(core, path) == getattr(s, name), name
    assert (core.a1.A, core.a1.alpha) == (3.0, 0.75)


def test_the_default_structs_validate():
    for struct in (_core.SascSettings(), _core.IlqrSettings(), _core.MonteCarloSettings()):
        _core.validate(struct)


def test_choices_and_limits_are_the_cores():
    assert sasc.problem.VARIANTS == _core.VARIANTS
    assert sasc.problem.STEP_RULES == _core.STEP_RULES
    assert sasc.problem.GAINS == _core.GAIN_SCHEDULES
    assert sasc.problem.ESTIMATORS == _core.STATE_ESTIMATORS == mc_module.ESTIMATORS
    assert sasc.problem.INITIAL_ESTIMATES == _core.INITIAL_ESTIMATES
    assert sasc.problem.NOISE_MODES == sasc.solvers.NOISE_MODES == _core.NOISE_MODES
    assert sasc.problem.MAX_ITERATIONS == _core.MAX_ITERATIONS
    assert sasc.problem.MAX_ANDERSON_DEPTH == _core.MAX_ANDERSON_DEPTH == 8
    assert (mc_module.MAX_EPISODES, mc_module.MAX_THREADS) == (_core.MAX_EPISODES, _core.MAX_THREADS)


def defaults(fn):
    return {k: p.default for k, p in inspect.signature(fn).parameters.items() if p.default is not p.empty}


def test_the_solvers_defaults_are_the_cores():
    ilqr, core = defaults(sasc.ilqr), _core.IlqrSettings()
    assert (ilqr["max_iter"], ilqr["tol"], ilqr["second_order"]) == (core.max_iter, core.tol, core.second_order)
    mc, core = defaults(sasc.monte_carlo), _core.MonteCarloSettings()
    assert (mc["episodes"], mc["estimator"], mc["random_x0"], mc["noise"], mc["fall_limit"]) == (
        core.episodes, core.estimator, core.random_x0, core.noise, core.fall_limit)
    assert core.fall_limit == math.pi / 2
    sweep = defaults(sweep_module.sweep)
    assert (sweep["estimator"], sweep["random_x0"], sweep["fall_limit"]) == (core.estimator, core.random_x0,
                                                                             core.fall_limit)
    compare = defaults(compare_module.compare)
    assert (compare["episodes"], compare["random_x0"]) == (core.episodes, core.random_x0)
    solve, core = defaults(sasc.solve), _core.SascSettings()
    assert (solve["noise"], solve["random_x0"]) == (core.noise, core.random_x0)


def test_the_settings_docstring_states_the_cores_values():
    doc = sasc.Settings.__doc__
    assert "$" not in doc
    assert '{"newton", "adam", "gradient"}' in doc and "0 <= depth <= 8 (default\n        5;" in doc


# --- nothing restated in the Python sources -------------------------------------------------------

SOURCES = sorted(pathlib.Path(sasc.__file__).parent.glob("*.py"))
#: Parameters that share a setting's name but are not the core's setting: None means "all cores"
#: (threads), a sweep runs its own number of episodes per cell, and `simulate`'s switches are the
#: simulation's own.
OWN_DEFAULTS = {("sweep", "episodes"), ("simulate", "noise"), ("simulate", "random_x0")}
SETTING_NAMES = set(SETTINGS_IN_CORE) | set(_core.SascSettings._fields) | set(_core.IlqrSettings._fields) | set(
    _core.MonteCarloSettings._fields)


def literal_defaults(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
            for arg, default in pairs:
                yield node.name, arg.arg, default
        elif isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and stmt.value is not None:
                    yield node.name, stmt.target.id, stmt.value


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_no_setting_default_is_a_literal(path):
    for owner, name, default in literal_defaults(ast.parse(path.read_text())):
        if name in SETTING_NAMES and isinstance(default, ast.Constant) and default.value is not None:
            assert (owner, name) in OWN_DEFAULTS, f"{path.name}: {owner}.{name} = {ast.unparse(default)} restates " \
                                                  f"the core's default; read it from sasc._core"


CHOICES = [set(c) for c in (_core.VARIANTS, _core.STEP_RULES, _core.GAIN_SCHEDULES, _core.NOISE_MODES,
                            _core.STATE_ESTIMATORS, _core.INITIAL_ESTIMATES)]


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_no_choice_list_is_restated(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)) and len(node.elts) > 1 and all(
                isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts):
            values = {e.value for e in node.elts}
            assert values not in CHOICES, f"{path.name}:{node.lineno}: {ast.unparse(node)} restates the core's choices"


# --- one check, one message -------------------------------------------------------------------------

def message(fn):
    with pytest.raises(ValueError) as info:
        fn()
    return str(info.value)


@pytest.mark.parametrize("field, value, core_path, expected", [
    ("spall_A", -1.0, ("a1", "A"), "spall_A (a1.A) must be finite and >= 0, got -1"),
    ("spall_alpha", 0.0, ("a1", "alpha"), "spall_alpha (a1.alpha) must be finite and > 0, got 0"),
    ("a1", math.nan, ("a1", "a"), "a1 must be finite and > 0, got nan"),
    ("a2", -2.0, ("a2", "a"), "a2 must be finite and > 0, got -2"),
    ("eps", math.inf, ("eps",), "eps must be finite and > 0, got inf"),
    ("max_iter", 0, ("max_iter",), "max_iter must be >= 1, got 0"),
    ("anderson_depth", 9, ("anderson_depth",), "anderson_depth must be <= 8, got 9"),
])
def test_python_and_the_core_refuse_a_value_with_the_same_message(paper, field, value, core_path, expected):
    assert message(lambda: sasc.Settings(**{field: value})) == expected
    core = _core.SascSettings()
    parent = core_value(core, core_path[:-1])
    setattr(parent, core_path[-1], value)
    if field in ("spall_A", "spall_alpha"):
        setattr(core.a2, core_path[-1], value)
    assert message(lambda: _core.validate(core)) == expected
    p = paper
    assert message(lambda: _core.SascSolver(model=p.plant(), G=p.G, Q_w=p.Q_w, R_eta=p.R_eta, M0=p.M0, x0=p.x0,
                                            N=p.N, Q=p.Q, R=p.R, S=p.S, settings=core)) == expected


def test_an_int_too_wide_for_the_core_gets_the_range_message():
    assert message(lambda: sasc.Settings(max_iter=2**40)) == f"max_iter must be <= {_core.MAX_ITERATIONS}, got {2**40}"
    assert message(lambda: sasc.Settings(anderson_depth=-10**30)) == f"anderson_depth must be >= 0, got {-10**30}"
    core = _core.MonteCarloSettings()
    with pytest.raises(ValueError, match=f"^threads must be <= {_core.MAX_THREADS}, got 2147483648$"):
        core.threads = 2**31
    with pytest.raises(TypeError, match="^episodes must be an integer, got float$"):
        core.episodes = 10.0
    core.episodes = np.int64(7)
    assert core.episodes == 7


def test_the_bound_structs_name_their_choices():
    core = _core.SascSettings()
    with pytest.raises(ValueError, match="^estimator_rule must be one of 'newton', 'adam', 'gradient', got 'Newton'$"):
        core.estimator_rule = "Newton"
    with pytest.raises(ValueError, match="^schedule must be one of 'constant', 'spall', got None$"):
        core.a1.schedule = None
    core.a2.schedule = "spall"
    assert core.a2.schedule == "spall" and "schedule='spall'" in repr(core)
    assert message(lambda: sasc.Settings(estimator_step="Newton")) == (
        "estimator_step must be one of 'newton', 'adam', 'gradient', got 'Newton'")


def test_every_field_has_a_docstring():
    for cls in (_core.SascSettings, _core.IlqrSettings, _core.MonteCarloSettings, _core.GainSequence,
                _core.AdamParams):
        for name in cls._fields:
            assert getattr(cls, name).__doc__, f"{cls.__name__}.{name}"
