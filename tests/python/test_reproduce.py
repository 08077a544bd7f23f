"""The reproduction study (`sasc reproduce`): files, columns, statistics recomputed from `sasc.solve`."""

import csv
import json

import numpy as np
import pytest

import sasc
from sasc import reproduce
from sasc.cli import main

SEEDS = 3
FILES = ("report.md", "results.csv", "results.json", "runs.csv")


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(["reproduce", "--out", str(out), "--seeds", str(SEEDS)]) == 0
    return out


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_writes_report_and_data_one_row_per_hypothesis(study_dir):
    for name in FILES + ("timing.txt",):
        assert (study_dir / name).stat().st_size > 0
    rows = _rows(study_dir / "results.csv")
    assert [r["name"] for r in rows] == [h.name for h in reproduce.HYPOTHESES]
    for column in ("name", "seeds", "cost_mean", "cost_std", "cost_min", "cost_max", "mse_mean", "iterations_mean",
                   "share_converged", "paper_cost_in_range"):
        assert column in rows[0]
    assert all(r["seeds"] == str(SEEDS) for r in rows)
    data = json.loads((study_dir / "results.json").read_text())
    assert [h["name"] for h in data["hypotheses"]] == [r["name"] for r in rows]
    assert len(_rows(study_dir / "runs.csv")) == SEEDS * len(reproduce.HYPOTHESES)
    report = (study_dir / "report.md").read_text()
    for h in reproduce.HYPOTHESES:
        assert f"| {h.name} |" in report
    assert "700.6111" in report and "-1.14" in report


def test_names_are_unique_and_readings_known():
    names = [h.name for h in reproduce.HYPOTHESES]
    assert len(set(names)) == len(names)
    assert all(h.cost_on in reproduce.COST_READINGS for h in reproduce.HYPOTHESES)
    assert reproduce.HYPOTHESES[0].name == "default" and not reproduce.HYPOTHESES[0].problem


def _stats(costs):
    c = np.array(costs)
    return c.mean(), c.std(ddof=1), c.min(), c.max()


@pytest.mark.parametrize("name", ["default", "S_Q", "R_half_J_on_x_true", "open_loop"])
def test_statistics_equal_direct_solves(study_dir, name):
    """Recompute the row from sasc.solve for the same seeds, with the cost on x_true written out in numpy."""
    row = next(r for r in _rows(study_dir / "results.csv") if r["name"] == name)
    paper = sasc.Problem.paper()
    problem, kwargs, on_true = {
        "default": (paper, {}, False),
        "S_Q": (paper.replace(S=np.diag([10.0, 1.0, 100.0, 1.0])), {}, False),
        "R_half_J_on_x_true": (paper.replace(R=0.05), {}, True),
        "open_loop": (paper, {"variant": "open_loop"}, False),
    }[name]
    results = [sasc.solve(problem, rng=s, **kwargs) for s in range(SEEDS)]
    used = [r for r in results if r.status != "diverged"]
    assert int(row["runs_in_stats"]) == len(used)
    assert float(row["share_converged"]) == sum(r.status == "converged" for r in results) / SEEDS
    if not used:
        assert row["cost_mean"] == "" and row["paper_cost_in_range"] == "false"
        return
    S = problem.terminal_weight()

    def cost(r):
        if not on_true:
            return r.cost
        x = r.x_true
        return (sum(0.5 * x[k] @ problem.Q @ x[k] + problem.R * r.u[k] ** 2 for k in range(problem.N))
                + 0.5 * x[-1] @ S @ x[-1])

    mean, std, lo, hi = _stats([cost(r) for r in used])
    for col, want in (("cost_mean", mean), ("cost_std", std), ("cost_min", lo), ("cost_max", hi)):
        assert float(row[col]) == pytest.approx(want, rel=1e-12), col
    assert float(row["mse_mean"]) == pytest.approx(np.mean([r.mse for r in used]), rel=1e-12)
    assert float(row["iterations_mean"]) == pytest.approx(np.mean([r.iterations for r in used]))
    assert (row["paper_cost_in_range"] == "true") == (lo <= 700.6111 <= hi)


def test_cost_on_x_bar_is_result_cost(paper):
    r = sasc.solve(paper, rng=1)
    assert reproduce.cost_on(paper, r, "x_bar") == pytest.approx(r.cost, rel=1e-12)
    assert reproduce.cost_on(paper, r, "x_true") != pytest.approx(r.cost, rel=1e-6)


def test_figure_values_on_a_known_trajectory(paper):
    r = sasc.solve(paper, rng=0)
    v = reproduce.figure_values(r)
    assert v["theta_max"] == r.x_hat[:, 0].max() and v["cart_min"] == r.x_hat[:, 2].min()
    assert v["u_first"] == r.u[0] and v["u_max"] == r.u.max() and v["k_u_max"] == int(np.argmax(r.u))
    assert v["u_dip"] <= 0 and v["k_u_dip"] > v["k_u_max"]
    # settled: from that step on within 5% of the peak, and the step before it is not
    k = v["k_settle_cart"]
    peak = np.abs(r.x_hat[:, 2]).max()
    assert np.all(np.abs(r.x_hat[k:, 2]) <= 0.05 * peak) and abs(r.x_hat[k - 1, 2]) > 0.05 * peak
    agree, total, off = reproduce.figure_agreement(v)
    assert total == len(reproduce.PAPER_FIGURES) + len(reproduce.PAPER_STEPS) and agree + len(off) == total
    assert "dH_du_min" in off  # converged: the stationary condition is ~0, not the paper's -1.45


def test_same_seeds_same_files(study_dir, tmp_path):
    again = tmp_path / "again"
    assert main(["reproduce", "--out", str(again), "--seeds", str(SEEDS)]) == 0
    for name in ("results.csv", "runs.csv"):
        assert (again / name).read_bytes() == (study_dir / name).read_bytes(), name
    # report.md and results.json name the output folder in the command they quote; nothing else differs
    for name in ("report.md", "results.json"):
        assert ((again / name).read_text().replace(str(again), "DIR")
                == (study_dir / name).read_text().replace(str(study_dir), "DIR")), name


def test_bad_seed_count(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--seeds", "0"]) == 2
    assert "seeds must be an integer >= 1" in capsys.readouterr().err


def test_a_preset_function_is_a_hypothesis_too():
    """A hypothesis may map the paper's Problem to its own (a preset); it gives the same rows as the overrides."""
    hyps = (reproduce.Hypothesis("S_Q", "overrides", {"S": np.diag([10.0, 1.0, 100.0, 1.0])}),
            reproduce.Hypothesis("S_Q_preset", "function", lambda p: p.replace(S=p.Q, a2=0.4)))
    a, b = reproduce.study(seeds=2, hypotheses=hyps)
    assert set(b.overrides) == {"S", "a2"}
    np.testing.assert_array_equal(b.overrides["S"], a.overrides["S"])
    direct = [sasc.solve(sasc.Problem.paper().replace(S=np.diag([10.0, 1.0, 100.0, 1.0]), a2=0.4), rng=s).cost
              for s in range(2)]
    assert [r.cost for r in b.runs] == direct
    assert [r.cost for r in a.runs] != direct  # a2 changes the iterate the tolerance stops at
