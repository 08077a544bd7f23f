"""The paper's cart-pole example: solve it, print Table 3, save Figures 2-5 and the result.

Run from a checkout with the package installed (make setup)::

    .venv/bin/python examples/paper_example.py --out out/paper   # default: a new temporary directory
    .venv/bin/python examples/paper_example.py --seed 3 --noise none

Writes into the directory it is given, and nowhere else: fig2_output.png .. fig5_stationary.png,
result.npz (every array and number of the result) and problem.toml (the configuration solved).
"""

import argparse
import os
import tempfile

import sasc
import sasc.plot


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise realisation (default 0)")
    parser.add_argument("--noise", default="common", choices=["common", "none"],
                        help="one noise realisation reused in every iteration (default), or no noise")
    args = parser.parse_args(argv)
    out = args.out or tempfile.mkdtemp(prefix="sasc-paper-")
    os.makedirs(out, exist_ok=True)

    problem = sasc.Problem.paper()                      # Tables 1-2, with our defaults for what they leave open
    result = sasc.solve(problem, noise=args.noise, rng=args.seed)
    print(result.table())                               # the paper's Table 3 row beside ours

    paths = sasc.plot.save_figures(result, out, problem=problem)  # problem: eq. (45) in Figure 5 too
    paths += [os.path.join(out, "result.npz"), os.path.join(out, "problem.toml")]
    result.save(paths[-2])
    problem.to_toml(paths[-1])
    print("\n".join("wrote " + path for path in paths))
    return 0 if result.status == "converged" else 1


if __name__ == "__main__":
    raise SystemExit(main())
