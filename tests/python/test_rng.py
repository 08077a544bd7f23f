"""rng as numpy's default_rng reads it (SPEC 7): None is fresh OS entropy, an int that seed, a
Generator one draw; the seed used is recorded, so a fresh-entropy run can be repeated."""

import importlib
import inspect

import numpy as np
import pytest

import sasc
from sasc import cli
from sasc._rng import RNG_DOC, seed_from

# the modules: sasc.sweep is the function
compare_module, sweep_module = (importlib.import_module(f"sasc.{m}") for m in ("compare", "sweep"))

SMALL = sasc.Problem.paper().replace(N=20, max_iter=5)

#: Every public function that takes rng.
TAKES_RNG = {"solve": sasc.solve, "simulate": sasc.simulate, "monte_carlo": sasc.monte_carlo,
             "compare": compare_module.compare, "sweep": sweep_module.sweep}


@pytest.mark.parametrize("name", TAKES_RNG)
def test_rng_defaults_to_none_and_the_docstring_says_what_it_takes(name):
    fn = TAKES_RNG[name]
    assert inspect.signature(fn).parameters["rng"].default is None
    assert RNG_DOC in " ".join(fn.__doc__.split())


def test_seed_from():
    assert seed_from(0) == 0 and seed_from(2**64 - 1) == 2**64 - 1
    drawn = {seed_from(None) for _ in range(8)}
    assert len(drawn) == 8 and all(isinstance(s, int) and 0 <= s < 2**64 for s in drawn)
    assert seed_from(np.random.default_rng(3)) == seed_from(np.random.default_rng(3))


def test_solve_with_fresh_entropy_differs_and_its_seed_repeats_it():
    a, b = sasc.solve(SMALL), sasc.solve(SMALL, rng=None)
    assert a.seed != b.seed and not np.array_equal(a.y, b.y)
    again = sasc.solve(SMALL, rng=a.seed)
    assert again.seed == a.seed
    for name in ("y", "x_true", "x_hat", "u"):
        np.testing.assert_array_equal(getattr(again, name), getattr(a, name))
    assert again.cost == a.cost


def test_an_int_seed_is_still_that_seed():
    zero = sasc.solve(SMALL, rng=0)
    assert zero.seed == 0
    np.testing.assert_array_equal(zero.y, sasc.solve(SMALL, 0).y)
    np.testing.assert_array_equal(sasc.simulate(SMALL, rng=0).y, sasc.simulate(SMALL, rng=0).y)


def test_simulate_with_fresh_entropy_differs_and_its_seed_repeats_it():
    a, b = sasc.simulate(SMALL), sasc.simulate(SMALL)
    assert a.seed != b.seed and not np.array_equal(a.y, b.y)
    again = sasc.simulate(SMALL, rng=a.seed)
    assert again.seed == a.seed
    np.testing.assert_array_equal(again.y, a.y)
    np.testing.assert_array_equal(again.w, a.w)
    assert sasc.simulate(SMALL, rng=5).seed == 5


def test_monte_carlo_with_fresh_entropy_differs_and_its_seed_repeats_it():
    policy = sasc.lqr(SMALL).policy(SMALL.N)
    a, b = (sasc.monte_carlo(SMALL, policy, 20, threads=1, progress=False) for _ in range(2))
    assert a.seed != b.seed and not np.array_equal(a.cost, b.cost)
    again = sasc.monte_carlo(SMALL, policy, 20, rng=a.seed, threads=1, progress=False)
    assert again.seed == a.seed
    np.testing.assert_array_equal(again.cost, a.cost)
    assert sasc.monte_carlo(SMALL, policy, 5, 7, threads=1, progress=False).seed == 7


def test_compare_records_the_one_seed_it_used():
    problem = SMALL.replace(max_iter=3)
    a = compare_module.compare(problem, episodes=4, threads=1, progress=False)
    assert all(r.mc.seed == a.seed and r.mc_ekf.seed == a.seed for r in a.rows)
    again = compare_module.compare(problem, episodes=4, rng=a.seed, threads=1, progress=False)
    for r, s in zip(a.rows, again.rows):
        np.testing.assert_array_equal(r.mc.cost, s.mc.cost)
    generator = compare_module.compare(problem, episodes=4, rng=np.random.default_rng(1), threads=1, progress=False)
    assert isinstance(generator.seed, int)


def test_sweep_records_its_root_seed():
    pytest.importorskip("xarray")
    args = dict(grid={"m": [0.3]}, policies=["lqr"], episodes=10, threads=1, progress=False)
    ds = sasc.sweep(SMALL, **args)
    again = sasc.sweep(SMALL, rng=int(ds.attrs["rng"]), **args)
    np.testing.assert_array_equal(ds["expected_cost"].values, again["expected_cost"].values)


def test_a_sweep_file_without_a_seed_means_seed_0(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text("episodes = 5\n[grid]\nm = [0.2]\n")
    assert sweep_module.read_config(path)["rng"] == 0


def test_the_command_line_seed_stays_0():
    parser = cli._parser()
    for command in (["run"], ["compare"]):
        assert parser.parse_args(command).seed == 0


@pytest.mark.parametrize("rng, error", [("0", TypeError), (1.0, TypeError), (True, TypeError), ([0], TypeError),
                                        (-1, ValueError), (2**64, ValueError)])
def test_bad_rng_is_refused_naming_rng(rng, error):
    policy = sasc.lqr(SMALL).policy(SMALL.N)
    for call in (lambda: sasc.solve(SMALL, rng=rng), lambda: sasc.simulate(SMALL, rng=rng),
                 lambda: sasc.monte_carlo(SMALL, policy, 2, rng=rng, progress=False),
                 lambda: compare_module.compare(SMALL, episodes=2, rng=rng, progress=False)):
        with pytest.raises(error, match="rng must be"):
            call()


def test_a_store_rerun_with_a_fresh_root_says_which_seed_resumes_it(tmp_path):
    pytest.importorskip("xarray")
    args = dict(grid={"m": [0.3]}, policies=["lqr"], episodes=5, threads=1, progress=False, store=tmp_path)
    first = sasc.sweep(SMALL, **args)   # rng=None: a fresh root, recorded in the store
    seed = first.attrs["rng"]
    with pytest.raises(ValueError, match=f"differs in: rng\\); use another folder or remove it; to resume it pass "
                                         f"rng={seed}, its root seed"):
        sasc.sweep(SMALL, rng=np.random.default_rng(), **args)   # a Generator: one draw, another root
    for rng in (None, int(seed)):   # None takes the store's root; so does that root given explicitly
        resumed = sasc.sweep(SMALL, rng=rng, **args)
        assert resumed.attrs["rng"] == seed
        np.testing.assert_array_equal(resumed["expected_cost"].values, first["expected_cost"].values)
