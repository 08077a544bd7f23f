import numpy as np

import sasc


def test_noise_sample_covariances_match(paper):
    p = paper.replace(N=2000, Q_w=np.diag([1e-5, 2e-5, 3e-5, 0.0]), R_eta=np.array([[2e-5, 5e-6], [5e-6, 1e-5]]))
    sims = [sasc.simulate(p, rng=s) for s in range(10)]
    w = np.concatenate([s.w for s in sims])
    eta = np.concatenate([s.eta for s in sims])
    n = len(w)
    # Standard deviation of a sample covariance entry: sqrt((S_ii S_jj + S_ij^2) / n); allow 5 of them.
    for sample, cov in ((np.cov(w.T, bias=True), p.Q_w), (np.cov(eta.T, bias=True), p.R_eta)):
        d = np.diag(cov)
        sd = np.sqrt((np.outer(d, d) + cov**2) / n)
        assert np.all(np.abs(sample - cov) <= 5 * sd + 1e-30)
    assert np.all(np.abs(w.mean(axis=0)) <= 5 * np.sqrt(np.diag(p.Q_w) / n) + 1e-30)


def test_state_noise_enters_through_G(paper):
    p = paper.replace(G=np.diag([0.0, 1.0, 0.0, 2.0]))
    sim = sasc.simulate(p, rng=3)
    model = p.plant()
    pred = model.step(sim.x[:-1], sim.u)
    np.testing.assert_allclose(sim.x[1:] - pred, sim.w @ p.G.T, atol=1e-15)
    np.testing.assert_allclose(sim.y - sim.x[:, [0, 2]], sim.eta, atol=1e-15)


def test_same_seed_same_trajectory_different_seed_different(paper):
    a, b, c = (sasc.simulate(paper, rng=s, random_x0=True) for s in (11, 11, 12))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.x, c.x)
    gen = np.random.default_rng(5)
    d, e = sasc.simulate(paper, rng=gen), sasc.simulate(paper, rng=gen)
    assert not np.array_equal(d.y, e.y)
    f = sasc.simulate(paper, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(d.y, f.y)


def test_initial_state_mean_or_drawn(paper):
    np.testing.assert_array_equal(sasc.simulate(paper, rng=1).x[0], paper.x0)
    x0 = np.array([sasc.simulate(paper.replace(N=1), rng=s, random_x0=True).x[0] for s in range(4000)])
    assert np.all(np.abs(x0.mean(axis=0) - paper.x0) < 5 * np.sqrt(0.2 / 4000))
    assert np.all(np.abs(x0.var(axis=0) - 0.2) < 5 * 0.2 * np.sqrt(2 / 4000))


def test_noise_free_is_the_deterministic_model(paper):
    u = np.linspace(-1, 1, paper.N)
    sim = sasc.simulate(paper, u, noise=False, rng=0)
    x = paper.x0.copy()
    model = paper.plant()
    for k in range(paper.N):
        x = model.step(x, u[k])
    np.testing.assert_array_equal(sim.x[-1], x)
    assert not sim.w.any() and not sim.eta.any()
