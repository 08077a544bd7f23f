"""Monte Carlo runs that must not abort the interpreter, hang, run out of memory unannounced or print a
misleading number: threads at exit, failed thread starts, Ctrl-C, caps, argument vocabulary,
statistics of huge costs, and what "expected cost" means when some episodes blow up."""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import sasc
from conftest import signal_when_ready
from sasc.compare import compare
from sasc.monte_carlo import MAX_EPISODES, MAX_THREADS


def _python(script: str, *, limit_as: int | None = None, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    def limit() -> None:
        if limit_as is not None:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (limit_as, limit_as))

    return subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit)


@pytest.mark.parametrize("call", [
    "sasc.monte_carlo(p, pol, episodes=5_000_000, rng=0, threads=2, progress=False)",
    "sasc.monte_carlo(p, pol, episodes=5_000_000, rng=0, threads=1, progress=False, estimator='ekf')",
    "sasc.solve(p.replace(max_iter=1000000, eps=1e-300, anderson_depth=0), rng=0, noise='fresh')",
    "sasc.estimate(p.replace(N=2000, estimator_step='gradient', a1=1e-9, eps=1e-300, max_iter=1000000), "
    "np.zeros((2001, 2)), np.zeros(2000))",
])
def test_a_daemon_thread_computing_when_the_interpreter_exits_does_not_abort_it(call):
    # Before: "terminate called without an active exception", exit code 134, every time.
    run = _python(f"""
        import threading, time, numpy as np, sasc
        p = sasc.Problem.paper()
        pol = sasc.lqr(p).policy(p.N)
        started, finished = threading.Event(), threading.Event()
        def work():
            started.set()
            {call}
            finished.set()
        threading.Thread(target=work, daemon=True).start()
        started.wait()
        time.sleep(0.3)
        print("exiting", "while computing" if not finished.is_set() else "too late", flush=True)
    """)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "exiting while computing"
    assert "terminate" not in run.stderr


def test_daemon_threads_running_a_python_model_when_the_interpreter_exits_do_not_abort_it():
    # Issue 22: Monte Carlo runs in daemon threads (a built-in model and a Python model, 2 worker
    # threads each) while the interpreter exits: SIGSEGV or "Fatal Python error: PyEval_SaveThread"
    # (rc 134/139) in 5 of 8 runs, after a second of running. A worker waiting for the GIL inside a
    # callback was ended by the interpreter's finalization. Three exits per test, each must be clean.
    script = """
        import threading, time, numpy as np, sasc
        p = sasc.Problem.paper()
        model = sasc.Model.from_python(lambda x, u: x + 0.01 * np.array([x[1], u[0] - x[0]]), lambda x: x[:1],
                                       nx=2, nu=1, ny=1)
        pm = sasc.Problem(model=model, N=50, x0=np.array([0.5, 0.0]), Q=np.eye(2), R=0.1)
        runs = [(p, sasc.lqr(p).policy(p.N)), (pm, sasc.lqr(pm).policy(pm.N))]
        started = [threading.Event() for _ in runs]
        def work(i):
            started[i].set()
            sasc.monte_carlo(*runs[i], episodes=5_000_000, rng=0, threads=2, progress=False)
        for i in range(len(runs)):
            threading.Thread(target=work, args=(i,), daemon=True).start()
        for e in started:
            e.wait()
        time.sleep(1.0)
        print("exiting", flush=True)
    """
    for _ in range(3):
        run = _python(script)
        assert run.returncode == 0, run.stderr[-2000:]
        assert run.stdout.strip() == "exiting"
        assert "Fatal" not in run.stderr and "Traceback" not in run.stderr, run.stderr[-2000:]


def test_ctrl_c_in_join_on_a_computing_thread_exits_cleanly():
    # Before: once, an abort (rc 134) when Ctrl-C interrupted Thread.join() on such a thread.
    script = textwrap.dedent("""
        import threading, sasc
        p = sasc.Problem.paper()
        pol = sasc.lqr(p).policy(p.N)
        t = threading.Thread(target=lambda: sasc.monte_carlo(p, pol, 5_000_000, rng=0, threads=2, progress=False),
                             daemon=True)
        t.start()
        print("ready", flush=True)
        t.join()
    """)
    code, _, _, err = signal_when_ready([sys.executable, "-c", script], delay=0.5, timeout=30)
    # Python ends an uncaught KeyboardInterrupt by re-raising SIGINT: -2, not SIGABRT (-6).
    assert code == -signal.SIGINT, err
    assert err.strip().endswith("KeyboardInterrupt") and "terminate" not in err


def test_a_thread_that_cannot_start_is_an_error_not_an_abort():
    # 256 thread stacks (8 MB each) do not fit in 600 MB of address space (before: abort, rc 134).
    run = _python("""
        import sasc
        p = sasc.Problem.paper()
        pol = sasc.lqr(p).policy(p.N)
        try:
            sasc.monte_carlo(p, pol, episodes=256 * 64, rng=0, threads=256, progress=False)
        except (RuntimeError, MemoryError) as exc:
            print(type(exc).__name__, exc)
        # and the process goes on: a run that fits still works
        print(sasc.monte_carlo(p, pol, episodes=100, rng=0, threads=2, progress=False).episodes)
    """, limit_as=600_000_000)
    assert run.returncode == 0, run.stderr
    first, second = run.stdout.strip().splitlines()
    assert first.startswith("RuntimeError threads: could not start worker thread") or first.startswith("MemoryError")
    assert second == "100"


def test_ctrl_c_stops_a_long_monte_carlo_run_quickly():
    # Before: checked between batches of 4096 episodes, 13 s with N = 2e5. The core now polls every
    # 50 ms and its workers look at the stop flag every 1024 steps.
    script = textwrap.dedent("""
        import sys, sasc
        p = sasc.Problem.paper().replace(N=200_000)
        pol = sasc.Policy("zero", [0.0] * p.N, [[0.0] * 4] * p.N, [[0.0] * 4] * p.N)
        print("ready", flush=True)
        try:
            sasc.monte_carlo(p, pol, episodes=1000, rng=0, threads=2, progress=False)
        except KeyboardInterrupt:
            print("KeyboardInterrupt", flush=True)
            sys.exit(0)
        print("finished", flush=True)
    """)
    code, seconds, out, err = signal_when_ready([sys.executable, "-c", script], delay=1.0, timeout=30)
    assert code == 0, err
    assert out.strip() == "KeyboardInterrupt"
    assert seconds < 2.0  # generous for a loaded machine; measured about 0.05-0.1 s


def test_ctrl_c_returns_while_a_python_models_function_blocks_in_a_worker():
    # Issue 22, item 11: a model's function that blocks (here until the main thread lets it go)
    # held the run for ever: its worker was joined before KeyboardInterrupt could be raised.
    script = textwrap.dedent("""
        import sys, threading, time, numpy as np, sasc
        release = threading.Event()
        calls = [0]
        def f(x, u):
            calls[0] += 1
            if calls[0] == 500:
                print("ready", flush=True)
                release.wait()
            return 0.9 * x + np.array([0.0, 0.1]) * u[0]
        model = sasc.Model.from_python(f, lambda x: x[:1], nx=2, nu=1, ny=1)
        p = sasc.Problem(model=model, x0=np.array([1.0, 0.0]), N=50, Q=np.eye(2), S=np.eye(2))
        zero = sasc.Policy("zero", np.zeros(50), np.zeros((50, 2)), np.zeros((50, 2)))
        try:
            sasc.monte_carlo(p, zero, 1000, 0, threads=2, progress=False)
        except KeyboardInterrupt:
            before = calls[0]
            release.set()  # the blocked call returns; the stopped run makes no other
            time.sleep(0.5)
            print("KeyboardInterrupt", calls[0] - before, flush=True)
            sys.exit(0)
        print("finished", flush=True)
    """)
    code, seconds, out, err = signal_when_ready([sys.executable, "-c", script], delay=0.3)
    assert code == 0, err
    assert out.strip() == "KeyboardInterrupt 0"  # f not called again after the interrupt
    assert seconds < 2.5  # the run waits 0.5 s for its workers, then leaves the blocked one behind; then 0.5 s here


def test_a_run_that_would_not_fit_in_memory_is_refused_before_it_starts():
    run = _python(f"""
        import sasc
        p = sasc.Problem.paper()
        pol = sasc.lqr(p).policy(p.N)
        try:
            sasc.monte_carlo(p, pol, episodes={MAX_EPISODES}, rng=0, threads=1, progress=False)
        except ValueError as exc:
            print(exc)
    """, limit_as=1_500_000_000)
    assert run.returncode == 0, run.stderr
    assert "episodes, N, threads: a run of 100000000 episodes" in run.stdout and "MB available" in run.stdout


def _megabytes_needed(message: str) -> int:
    return int(re.search(r"needs about (\d+) MB, more than the \d+ MB available", message).group(1))


@pytest.mark.parametrize("call, what", [
    ("sasc.solve(big, rng=0)", "a SASC solver"),
    ("sasc.ilqr(big, np.zeros(20000))", "an iLQR solver"),
])
def test_a_solver_for_a_large_run_time_model_that_would_not_fit_is_refused_up_front(call, what):
    # Issue 22, item 12: nx = 300 and N = 2e4 were accepted, and the solver set out to allocate its
    # (nx, nx) matrices per time step: two per step (two passes' Jacobians A(k); iLQR: A(k) and its
    # trial's), 2 * 20000 * 300**2 * 8 bytes = 28800 MB, the floor the estimate must reach.
    run = _python(f"""
        import numpy as np, sasc
        nx = 300
        model = sasc.LinearModel(0.9 * np.eye(nx), np.ones((nx, 1)), np.eye(nx)[:2])
        big = sasc.Problem(model=model, x0=np.zeros(nx), N=20000, Q=np.eye(nx), S=np.eye(nx))
        try:
            {call}
        except ValueError as exc:
            print(exc)
    """, limit_as=4_000_000_000, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith(f"N, model: {what} of N = 20000 steps for the 300-state linear model needs about ")
    assert 28800 <= _megabytes_needed(run.stdout) <= 1.1 * 28800, run.stdout


def test_a_run_counts_a_copy_of_an_mpc_controller_per_thread():
    # Issue 22, item 12: a controller of horizon 1e6 copied by 16 threads needed 9-22 GB and was accepted.
    run = _python("""
        import sasc
        p = sasc.Problem.paper()
        controller = sasc.mpc(p, horizon=200_000)
        try:
            sasc.monte_carlo(p, controller, episodes=16 * 64, rng=0, threads=16, progress=False)
        except ValueError as exc:
            print(exc)
    """, limit_as=2_500_000_000, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("episodes, N, threads: a run of 1024 episodes of N = 100 steps on 16 threads (with a "
                                 "copy of the policy per thread and one for the run, "), run.stdout
    each = int(re.search(r"one for the run, (\d+) MB each", run.stdout).group(1))
    # A copy holds two SASC passes of 200000 steps: at least their (4, 4) Jacobians, 2 * 200000 * 128 bytes.
    assert 51 <= each <= 1000 and _megabytes_needed(run.stdout) >= 17 * (each - 1)  # each rounded up


def test_the_core_memory_needed_grows_with_episodes_by_18_bytes_not_with_chunks():
    def need(episodes):
        return sasc._core.monte_carlo_memory_bytes(N=1000, episodes=episodes, threads=2, nx=4, nu=1)

    per_episode = need(2_000_000) - need(1_000_000)
    assert per_episode == 18 * 1_000_000


@pytest.mark.parametrize("bad, error, match", [
    ({"episodes": 2**63}, ValueError, f"episodes must be <= {MAX_EPISODES}"),
    ({"episodes": 0}, ValueError, "episodes must be >= 1"),
    ({"episodes": 10.0}, TypeError, "episodes must be an integer"),
    ({"threads": 2**31}, ValueError, f"threads must be <= {MAX_THREADS}"),
    ({"threads": True}, TypeError, "threads must be an integer"),
    ({"noise": "no"}, ValueError, "noise must be"),
    ({"noise": 1}, TypeError, "noise must be"),
    ({"random_x0": "no"}, TypeError, "random_x0 must be True or False"),
    ({"fall_limit": True}, TypeError, "fall_limit must be a real number"),
    ({"fall_limit": "1.5"}, TypeError, "fall_limit must be a real number"),
    ({"fall_limit": -1.0}, ValueError, "fall_limit must be finite and > 0, got -1"),
    ({"estimator": 1}, TypeError, "estimator must be"),
    ({"estimator": "kalman"}, ValueError, "estimator must be one of"),
    ({"progress": "yes"}, TypeError, "progress must be True or False"),
])
def test_bad_arguments_are_refused_naming_the_parameter(paper, bad, error, match):
    pol = sasc.lqr(paper).policy(paper.N)
    args = {"episodes": 10, **bad}
    episodes = args.pop("episodes")
    with pytest.raises(error, match=match):
        sasc.monte_carlo(paper, pol, episodes, progress=args.pop("progress", False), **args)


def test_numpy_integers_are_integers(paper):
    pol = sasc.lqr(paper).policy(paper.N)
    a = sasc.monte_carlo(paper, pol, np.int64(10), threads=np.int32(1), progress=False, rng=0)
    b = sasc.monte_carlo(paper, pol, 10, threads=1, progress=False, rng=0)
    np.testing.assert_array_equal(a.cost, b.cost)
    assert a.episodes == 10 and type(a.episodes) is int


def test_noise_strings_mean_what_they_mean_in_solve(paper):
    pol = sasc.lqr(paper).policy(paper.N)
    run = {mode: sasc.monte_carlo(paper, pol, 20, rng=3, noise=mode, progress=False)
           for mode in (True, False, None, "none", "common", "fresh")}
    clean = run[False].cost
    assert np.all(clean == clean[0])  # noise-free: every episode the same
    for mode in (None, "none"):
        np.testing.assert_array_equal(run[mode].cost, clean)
    for mode in ("common", "fresh"):
        np.testing.assert_array_equal(run[mode].cost, run[True].cost)
    assert not np.array_equal(run[True].cost, clean)  # before: noise="none" ran with noise


def test_anything_with_a_policy_method_is_a_policy(paper):
    lq = sasc.lqr(paper)
    il = sasc.ilqr(paper)
    res = sasc.solve(paper, rng=0)
    for source in (lq, il, res):
        direct = sasc.monte_carlo(paper, source.policy(), 50, rng=1, progress=False)
        np.testing.assert_array_equal(sasc.monte_carlo(paper, source, 50, rng=1, progress=False).cost, direct.cost)
    with pytest.raises(TypeError, match="policy must be a sasc.Policy or have a .policy"):
        sasc.monte_carlo(paper, "lqr", 10, progress=False, rng=0)


def test_huge_finite_costs_give_finite_statistics_and_no_warning(paper):
    # Each episode costs about 5e306: their sum overflows double precision. Before: mean = inf,
    # ci95 = (nan, inf) and an overflow RuntimeWarning (an error under this suite's settings).
    # (With Q = I the LQR episodes cost about 100 each.)
    problem = paper.replace(Q=5e304 * np.eye(4), S=np.zeros((4, 4)))
    mc = sasc.monte_carlo(problem, sasc.lqr(paper).policy(paper.N), 200, rng=0, progress=False)
    assert mc.finite.all()
    assert 1e306 < mc.mean < 1e308 and math.isfinite(mc.std)
    assert mc.mean == pytest.approx(np.mean(mc.cost / 1e306) * 1e306, rel=1e-12)
    assert mc.ci95[0] <= mc.mean <= mc.ci95[1] and not any(math.isnan(c) for c in mc.ci95)
    assert (mc.mean, mc.std, mc.ci95) == (mc.mean_finite, mc.std_finite, mc.ci95_finite)


def test_expected_cost_is_infinite_when_episodes_blow_up(paper):
    # With x(0) ~ N(x0_bar, M0) about a quarter of the LQR episodes fall and blow up: the expected
    # cost of eq. (25) is then not finite; the mean over the finite episodes has its own name.
    mc = sasc.monte_carlo(paper, sasc.lqr(paper), 2000, rng=0, random_x0=True, progress=False)
    assert 0 < mc.nonfinite_rate < 1
    assert mc.mean == math.inf and mc.std == math.inf and mc.ci95 == (math.inf, math.inf)
    finite = mc.cost[mc.finite]
    assert mc.mean_finite == pytest.approx(finite.mean(), rel=1e-12)
    assert mc.std_finite == pytest.approx(finite.std(ddof=1), rel=1e-12)
    half = 1.96 * finite.std(ddof=1) / math.sqrt(finite.size)
    assert mc.ci95_finite == pytest.approx((finite.mean() - half, finite.mean() + half), rel=1e-12)


def test_compare_does_not_call_a_mean_over_finite_episodes_the_expected_cost(paper):
    comparison = compare(paper, episodes=500, rng=0, random_x0=True, progress=False)
    table = comparison.table()
    lqr_line = next(line for line in table.splitlines() if line.startswith("LQR"))
    assert "inf" in lqr_line  # the expected cost column
    row = next(r for r in comparison.rows if r.name == "LQR")
    assert f"{row.mc.mean_finite:.2f}" in lqr_line  # and the conditional mean beside it, labelled
    assert "mean over finite episodes" in table.lower()


def test_the_interval_of_non_negative_heavy_tailed_costs_never_goes_below_zero():
    # Issue 22: `sasc compare --mpc --scenario force_limit --episodes 200` printed iLQR with the EKF
    # as 57785.67 [-53964.19, 169535.53]. The same shape: 198 balanced episodes and 2 falls.
    from sasc.monte_carlo import _statistics

    costs = np.concatenate([np.full(198, 100.0) + np.linspace(0, 1, 198), np.full(2, 6e6)])
    mean, std, (lo, hi), method = _statistics(costs, seed=7)
    assert mean - 1.96 * std / math.sqrt(costs.size) < 0   # the normal interval would go below zero
    assert method == "bootstrap"
    assert costs.min() <= lo < mean < hi <= costs.max()
    # Independent of the code under test: a bootstrap written out here, with its own generator.
    rng = np.random.default_rng(123)
    means = np.array([rng.choice(costs, costs.size).mean() for _ in range(4000)])
    ref_lo, ref_hi = np.quantile(means, [0.025, 0.975])
    assert lo == pytest.approx(ref_lo, rel=0.25) and hi == pytest.approx(ref_hi, rel=0.1)
    assert _statistics(costs, seed=7) == (mean, std, (lo, hi), method)   # same seed, same interval
    # Light tails keep the normal interval.
    assert _statistics(np.linspace(90.0, 110.0, 200), seed=7)[3] == "normal"
    # Too many costs to resample: the normal interval, clipped at 0.
    from sasc.monte_carlo import BOOTSTRAP_MAX_EPISODES

    many = np.full(BOOTSTRAP_MAX_EPISODES + 1, 100.0)
    many[0] = 1e12
    mean, std, (lo, hi), method = _statistics(many, seed=7)
    assert method == "normal, clipped at 0" and lo == 0.0 and hi == pytest.approx(mean + 1.96 * std / math.sqrt(many.size))


@pytest.mark.parametrize("offset", [1e3, 1e5])
def test_the_spread_of_states_with_a_large_offset_keeps_its_precision(offset):
    # Issue 22: an offset of 1e3-1e5 with a spread of 1e-5 gave x_std 0 or 500 times too large (the
    # sum of squares minus the squared mean cancelled). The same run without the offset moves every
    # state by exactly -offset in the first entry (x1 only integrates x2), so it is the reference.
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([0.0, 0.1])
    def problem(x0):
        return sasc.Problem(model=sasc.LinearModel(A, B), N=20, x0=np.array(x0), Q=np.eye(2), R=1.0,
                            G=np.eye(2), Q_w=1e-10 * np.eye(2), M0=1e-10 * np.eye(2))
    zero = sasc.Policy.feedback("zero", np.zeros(20), np.zeros(2))
    run = dict(rng=1, progress=False, threads=2, random_x0=True)   # x(0) ~ N(x0, M0)
    near = sasc.monte_carlo(problem([0.0, 0.0]), zero, 500, **run)
    far = sasc.monte_carlo(problem([offset, 0.0]), zero, 500, **run)
    assert near.x_std[1:, 0].min() > 1e-6   # the spread: about 1e-5
    np.testing.assert_allclose(far.x_mean[:, 0] - offset, near.x_mean[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(far.x_std, near.x_std, rtol=1e-4, atol=1e-12)
    # and the reference itself against the closed form of the random walk x2(k) = x2(0) + k noises
    k = np.arange(21)
    np.testing.assert_allclose(near.x_std[:, 1], np.sqrt(1e-10 * (k + 1)), rtol=0.15)


def test_a_model_of_other_sizes_is_named_as_the_culprit():
    # Issue 22: the error blamed x0.
    p = sasc.Problem.paper()
    with pytest.raises(ValueError, match=r"model: nx = 6, ny = 3, but the problem's model \(cartpole\) has nx = 4, "
                                         r"ny = 2"):
        sasc.monte_carlo(p, sasc.lqr(p).policy(p.N), 10, rng=0, model=sasc.DoublePendulumCart())
