"""Objects shared between Python threads (issue 22): an MpcController called from several threads at
once must neither corrupt memory nor hand back a control it did not compute for that call."""

import threading

import numpy as np

import sasc


def _linear_problem():
    # The reproducer: 2 states, |u| <= 3, horizon 30, DDP.
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([0.005, 0.1])
    return sasc.Problem(model=sasc.LinearModel(A, B), N=30, x0=np.array([1.0, 0.0]), Q=np.eye(2), R=0.1,
                        u_min=-3.0, u_max=3.0)


def _states(n, seed):
    return np.random.default_rng(seed).uniform(-4.0, 4.0, size=(n, 2))


def _run_threads(target, n_threads):
    errors = []

    def wrapped(i):
        try:
            target(i)
        except BaseException as e:   # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=wrapped, args=(i,)) for i in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []


def test_one_controller_shared_by_four_threads_corrupts_nothing():
    # The reproducer of issue 22: four threads each reset the one controller and call it, 300 times.
    # Unserialised, this corrupted the heap in 5 of 6 runs. Serialised, another thread's call may
    # still come between a reset and a call (the warm start is shared), so what each call must
    # satisfy is checked: a finite control within |u| <= 3, each solve counted once.
    p = _linear_problem()
    policy = sasc.mpc(p, horizon=30, solver="ddp")
    shared = policy.controller(p)
    states = _states(300, 0)
    out = np.full((4, len(states)), np.nan)

    def work(i):
        for j, x in enumerate(states):
            shared.reset()
            out[i, j] = shared(x)

    _run_threads(work, 4)
    assert np.isfinite(out).all()
    assert np.abs(out).max() <= 3.0
    assert shared.solves == 4 * len(states)


def test_a_controller_per_thread_gives_the_sequential_controls_bit_for_bit():
    p = _linear_problem()
    policy = sasc.mpc(p, horizon=30, solver="ddp")
    states = _states(300, 1)
    sequential = policy.controller(p)
    expected = np.array([sequential(x) for x in states])
    out = np.full((4, len(states)), np.nan)

    def work(i):
        own = policy.controller(p)
        for j, x in enumerate(states):
            out[i, j] = own(x)

    _run_threads(work, 4)
    for i in range(4):
        np.testing.assert_array_equal(out[i], expected)


def test_the_cart_pole_controller_shared_by_threads_keeps_its_bounds_and_counts():
    p = sasc.Problem.paper().replace(u_min=-6.0, u_max=6.0)
    shared = sasc.mpc(p, horizon=20, solver="sasc").controller(p)
    rng = np.random.default_rng(2)
    states = np.column_stack([rng.uniform(-0.3, 0.3, 100), rng.uniform(-0.5, 0.5, 100),
                              rng.uniform(-0.5, 0.5, 100), rng.uniform(-0.5, 0.5, 100)])
    out = np.full((4, len(states)), np.nan)

    def work(i):
        for j, x in enumerate(states):
            out[i, j] = shared(x)

    _run_threads(work, 4)
    assert np.isfinite(out).all() and np.abs(out).max() <= 6.0
    assert shared.solves == 4 * len(states)
