"""Command line: `sasc run` solves the paper's example (or a configuration file) and writes the
Table 3 comparison, Figures 2-5, the convergence history and the saved result (and, with
--animate, an animated GIF of the cart-pole)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from typing import Any, NoReturn

from . import __version__
from .problem import _DEFAULTS as _SASC_DEFAULTS
from .problem import NOISE_MODES, PRESETS, VARIANTS, Problem
from .compare import SCENARIOS
from .monte_carlo import _DEFAULTS as _MC_DEFAULTS
from .plot import ANIMATED_MODELS, DEFAULT_DPI, DEFAULT_FORMAT, FIGURE_FORMATS, MAX_DPI
from .solvers import solve


class Terminated(BaseException):
    """Raised by the SIGTERM handler of `main`, so that cleanups (atomic_write's) run on the way out.

    A BaseException, like KeyboardInterrupt, so that no `except Exception` swallows it.
    """


#: Set by the SIGTERM handler. The exception it raises can be lost: raised while Python runs a
#: __del__ or a garbage-collector callback, it is printed as "Exception ignored" and the command
#: goes on; main() then still ends with 143.
_sigterm_received = threading.Event()


def _on_sigterm(signum: int, frame: Any) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: a second SIGTERM does not cut the cleanup short
    _sigterm_received.set()
    raise Terminated


def _drop_stdout() -> None:
    """Stdout was closed by its reader (`sasc run | head -1`): send the rest to devnull, so that
    neither later prints nor the interpreter's final flush fail (Python docs, "Note on SIGPIPE")."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, sys.stdout.fileno())
        finally:
            os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass  # no file descriptor behind sys.stdout (an in-process capture): nothing to redirect


#: `sasc run`'s exit status when the run ends with a bound violated beyond constraint_tol.
EXIT_BOUNDS_VIOLATED = 4


def _say(text: str) -> None:
    """Print a line of output; a reader that went away loses the output, not the run."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        _drop_stdout()


def _flush_stdout() -> None:
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _drop_stdout()


def _bound(text: str) -> float | list[float]:
    """A bound on the command line: a number ("5", "-inf") or one per entry, comma-separated
    ("inf,inf,1.2,inf"); the Problem checks the sizes and the order."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or comma-separated numbers (inf for none), got {text!r}")
    return values[0] if len(values) == 1 else values


def _add_bound_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("bounds", "override the configuration's bounds (numbers, or one per entry, "
                                                "comma-separated; inf for none)")
    group.add_argument("--u-min", type=_bound, metavar="U", help="lower bound on the applied control")
    group.add_argument("--u-max", type=_bound, metavar="U", help="upper bound on the applied control")
    group.add_argument("--x-min", type=_bound, metavar="X",
                       help="lower bounds on the states, e.g. --x-min=-inf,-inf,-1.2,-inf (with =: the value starts "
                            "with -)")
    group.add_argument("--x-max", type=_bound, metavar="X", help="upper bounds on the states")


def _add_mpc_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    from .mpc import _DEFAULTS as mpc_defaults

    parser.add_argument("--mpc", action="store_true", help=what)
    parser.add_argument("--horizon", type=int, default=mpc_defaults.horizon,
                        help=f"MPC: the steps of each re-solved problem (default {mpc_defaults.horizon})")


def _seed(text: str) -> int:
    """--seed: a whole number in [0, 2**64), the range of numpy's seeds."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= value < 2**64:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**64), got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse, with a hint where a bound's value starting with '-' was taken for an option."""

    def error(self, message: str) -> NoReturn:
        for option in ("--u-min", "--u-max", "--x-min", "--x-max"):
            if f"argument {option}: expected one argument" in message:
                message += f" (a value that starts with '-' needs '=': {option}=-inf,-1.2)"
        super().error(message)


def _dpi(text: str) -> int:
    """--dpi: a whole number of dots per inch in [1, MAX_DPI]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of dots per inch, got {text!r}") from None
    if not 1 <= value <= MAX_DPI:
        raise argparse.ArgumentTypeError(f"must be in [1, {MAX_DPI}] dots per inch, got {value}")
    return value


def _add_figure_arguments(parser: argparse.ArgumentParser) -> None:
    """--format and --dpi of every command that writes figures (choices and defaults: sasc.plot)."""
    parser.add_argument("--format", choices=FIGURE_FORMATS, default=DEFAULT_FORMAT,
                        help=f"file format of the figures (default {DEFAULT_FORMAT})")
    parser.add_argument("--dpi", type=_dpi, default=DEFAULT_DPI, metavar="N",
                        help=f"resolution of the figures in dots per inch, 1 to {MAX_DPI} (default {DEFAULT_DPI}; "
                             "a PNG's pixel size is its size in inches times N)")


#: The output folders this main() holds locked (file descriptors), released when it returns.
_held_folders: list[int] = []


def _output_folder(path: str) -> None:
    """Create the output folder and lock it (flock on the folder itself, no file added) until main()
    returns: a second command writing into the same folder at the same time would mix the two runs'
    files. A folder in use is a ValueError (exit status 2)."""
    from ._io import lock_folder

    os.makedirs(path, exist_ok=True)
    fd = lock_folder(path)
    if fd is None:
        raise ValueError(f"--out {path}: the folder is in use by another sasc command writing into it; wait for "
                         f"it to end or choose another folder")
    _held_folders.append(fd)


def _release_folders() -> None:
    while _held_folders:
        os.close(_held_folders.pop())


def _with_bounds(problem: Problem, args: argparse.Namespace) -> Problem:
    changes = {name: getattr(args, name) for name in ("u_min", "u_max", "x_min", "x_max")
               if getattr(args, name, None) is not None}
    return problem.replace(**changes) if changes else problem


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sasc", description=__doc__)
    parser.add_argument("--version", action="version", version=f"sasc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="solve the paper's example and write the table and Figures 2-5")
    source = run.add_mutually_exclusive_group()
    source.add_argument("--config", metavar="FILE", help="problem as TOML (see sasc.Problem.to_toml); default: the "
                        "preset")
    source.add_argument("--preset", choices=PRESETS, default=next(iter(PRESETS)),
                        help="paper (default): Tables 1-2 with our defaults (sasc.Problem.paper); literal: the "
                             "iteration as the article writes it, plain steps on u (sasc.Problem.literal); "
                             "double_pendulum: the second built-in plant (sasc.Problem.double_pendulum)")
    run.add_argument("--seed", type=_seed, default=0, help="seed of the real system's noise (default 0)")
    run.add_argument("--variant", choices=VARIANTS, help="override the configuration's variant")
    run.add_argument("--noise", choices=NOISE_MODES, default=_SASC_DEFAULTS.noise,
                     help=f"noise of the real system: {', '.join(NOISE_MODES)} (default {_SASC_DEFAULTS.noise})")
    run.add_argument("--out", metavar="DIR", default="out", help="output folder (default: out)")
    run.add_argument("--no-figures", action="store_true", help="skip the figures (not the GIF of --animate)")
    _add_figure_arguments(run)
    run.add_argument("--animate", action="store_true",
                     help="also write an animated GIF of the real system and its estimate, cartpole.gif "
                          "(double_pendulum.gif for that preset; with --mpc also mpc_closed_loop.gif, the MPC "
                          "episode; sasc.plot.animate)")
    _add_bound_arguments(run)
    _add_mpc_arguments(run, "also run one closed-loop episode of receding-horizon control (sasc.mpc) beside the "
                            "open-loop SASC force sequence, on the same noise, and draw it (mpc_closed_loop.png)")
    cmp = sub.add_parser("compare", help="SASC beside LQR and iLQR: noise-free and expected cost, fall rate, ...")
    cmp.add_argument("--config", metavar="FILE", help="problem as TOML; default: the paper")
    cmp.add_argument("--episodes", type=int, default=_MC_DEFAULTS.episodes,
                     help=f"Monte Carlo episodes per method (default {_MC_DEFAULTS.episodes})")
    cmp.add_argument("--seed", type=_seed, default=0, help="seed of the noise (default 0)")
    cmp.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
    cmp.add_argument("--random-x0", action="store_true", help="draw x(0) from N(x0_bar, M0) (eq. 24)")
    cmp.add_argument("--out", metavar="DIR", default="out", help="output folder (default: out)")
    _add_figure_arguments(cmp)
    _add_bound_arguments(cmp)
    _add_mpc_arguments(cmp, "add rows for receding-horizon control with SASC and with DDP inside (sasc.mpc)")
    cmp.add_argument("--scenario", choices=(*SCENARIOS, "all"),
                     help="instead of --config: one of the MPC comparison's settings (sasc.compare.scenarios: the "
                          "paper, a 6 N force limit, ten times the process noise with a random x0), or all three")
    rep = sub.add_parser("reproduce", help="Table 3 and Figures 2-5 under each reading of the paper's open choices")
    rep.add_argument("--out", metavar="DIR", required=True, help="folder for report.md and the data")
    rep.add_argument("--seeds", type=int, default=100, help="noise seeds 0..N-1 per hypothesis (default 100)")
    swp = sub.add_parser("sweep", help="a robustness map: expected cost and fall rate over a grid of parameters")
    swp.add_argument("--config", metavar="FILE", required=True, help="sweep file (TOML; see examples/sweep.toml)")
    swp.add_argument("--scheduler", metavar="ADDRESS", help="run the cells on this Dask scheduler (default: here)")
    swp.add_argument("--out", metavar="DIR", default="out", help="output folder (default: out); the finished cells "
                     "go to DIR/cells, so a rerun resumes")
    swp.add_argument("--episodes", type=int, help="override the file's episodes per cell")
    _add_figure_arguments(swp)
    return parser


def sweep_command(args: argparse.Namespace) -> int:
    from .sweep import read_config, save, sweep, table
    from ._io import atomic_write_text
    from .plot import figure_file, save_sweep_figure

    config = read_config(args.config)
    if args.episodes is not None:
        config["episodes"] = args.episodes
    x, y = config.pop("x"), config.pop("y")
    _output_folder(args.out)
    ds = sweep(**config, scheduler=args.scheduler, store=os.path.join(args.out, "cells"))
    written = [save(ds, os.path.join(args.out, "sweep.nc"))]
    frame = table(ds)
    atomic_write_text(os.path.join(args.out, "sweep.csv"), frame.to_csv(index=False))
    written.append(os.path.join(args.out, "sweep.csv"))
    if x is not None and y is not None:
        written.append(save_sweep_figure(ds, os.path.join(args.out, figure_file("sweep.png", args.format)), x, y,
                                         dpi=args.dpi, format=args.format))
    _say(frame.drop(columns=["solve_s", "mc_s"]).to_string(index=False))
    _say("wrote " + ", ".join(written))
    return 0


def run(args: argparse.Namespace) -> int:
    problem = Problem.from_toml(args.config) if args.config else PRESETS[args.preset]()
    if args.variant:
        problem = problem.replace(variant=args.variant)
    problem = _with_bounds(problem, args)
    model = problem.plant().name
    if args.animate and model not in ANIMATED_MODELS:
        raise ValueError(f"--animate: the model {model!r} has no drawing (sasc.plot.animate draws "
                         f"{' and '.join(ANIMATED_MODELS)})")
    result = solve(problem, rng=args.seed, noise=args.noise)
    _say(result.table())
    _output_folder(args.out)
    problem.to_toml(os.path.join(args.out, "problem.toml"))
    result.save(os.path.join(args.out, "result.npz"))
    written = [os.path.join(args.out, "problem.toml"), os.path.join(args.out, "result.npz")]
    if not args.no_figures:
        from .plot import CONVERGENCE_FIGURE, figure_convergence, figure_file, save_figure, save_figures

        written += save_figures(result, args.out, problem=problem, dpi=args.dpi, format=args.format)
        written.append(save_figure(figure_convergence(result, problem),
                                   os.path.join(args.out, figure_file(CONVERGENCE_FIGURE, args.format)),
                                   dpi=args.dpi, format=args.format))
    if args.animate:
        from .plot import animate

        written.append(animate(result, os.path.join(args.out, f"{model}.gif"), problem=problem))
    if args.mpc:
        written += _run_mpc_episode(problem, result, args)
    _say("wrote " + ", ".join(written))
    if result.status == "diverged":
        return 3
    tol = problem.settings.constraint_tol
    if max(result.control_violation, result.state_violation) > tol:
        print(f"sasc: the run ended ({result.status}) with its bounds violated: control by "
              f"{result.control_violation:.3e}, state by {result.state_violation:.3e}, beyond constraint_tol = "
              f"{tol:g} (exit status {EXIT_BOUNDS_VIOLATED})", file=sys.stderr)
        return EXIT_BOUNDS_VIOLATED
    return 0


def _run_mpc_episode(problem: Problem, result: Any, args: argparse.Namespace) -> list[str]:
    """One episode of the real system (seed args.seed) under MPC and under the open-loop SASC force
    sequence, the SA estimator in the loop: their realised costs, and the figure."""
    from .monte_carlo import monte_carlo
    from .mpc import mpc

    noisy = args.noise != "none"
    controller = mpc(problem, horizon=args.horizon)
    episodes = {}
    for policy in (controller, result.policy()):
        name = policy.name
        episodes[name] = monte_carlo(problem, policy, 1, args.seed, threads=1, noise=noisy, progress=False)
    _say(f"one closed-loop episode, seed {args.seed}, noise {'on' if noisy else 'off'}, SA estimator in the loop:")
    for name, mc in episodes.items():
        assert mc.state_violation is not None  # for mypy: MonteCarloResult.__post_init__ sets it
        extra = ""
        if mc.mpc_solves:
            extra = (f", {1e6 * mc.mpc_seconds / mc.mpc_solves:.1f} us per control step (tau = "
                     f"{problem.sampling_time * 1e6:.0f} us), {mc.mpc_iterations / mc.mpc_solves:.1f} inner "
                     f"iterations per step, {mc.mpc_fallbacks} fallbacks")
        _say(f"  {name}: cost {mc.cost[0]:.4f}, fell {'yes' if mc.fell[0] else 'no'}, largest state-bound violation "
             f"{mc.state_violation[0]:.3g}{extra}")
    written = []
    if not args.no_figures:
        from .plot import figure_closed_loop, figure_file, save_figure

        fig = figure_closed_loop(episodes, problem.sampling_time, problem.plant().name, bounds=problem.bounds)
        written.append(save_figure(fig, os.path.join(args.out, figure_file("mpc_closed_loop.png", args.format)),
                                   dpi=args.dpi, format=args.format))
    if args.animate:
        from .plot import animate

        episode = episodes[controller.name]
        if episode.finite[0]:
            written.append(animate(episode, os.path.join(args.out, "mpc_closed_loop.gif"), problem=problem))
        else:
            _say(f"  {controller.name}: the episode blew up (non-finite), so mpc_closed_loop.gif is not written")
    return written


def compare_command(args: argparse.Namespace) -> int:
    from .compare import compare
    from .plot import save_comparison_figures

    from ._io import atomic_write_text
    from .compare import scenarios

    if args.scenario and args.config:
        raise ValueError("--scenario and --config: give one of them")
    base = _with_bounds(Problem.from_toml(args.config) if args.config else Problem.paper(), args)
    if args.scenario:
        chosen = scenarios(base)
        runs = chosen if args.scenario == "all" else {args.scenario: chosen[args.scenario]}
    else:
        runs = {"": (base, args.random_x0)}
    _output_folder(args.out)
    written, tables = [], []
    for name, (problem, random_x0) in runs.items():
        comparison = compare(problem, episodes=args.episodes, rng=args.seed, threads=args.threads,
                             random_x0=random_x0 or args.random_x0, with_mpc=args.mpc, horizon=args.horizon)
        table = comparison.table()
        tables.append((f"## scenario: {name}\n\n" if name else "") + table)
        _say(tables[-1])
        folder = os.path.join(args.out, name) if name else args.out
        written += save_comparison_figures(comparison, folder, problem.sampling_time, dpi=args.dpi, format=args.format)
    atomic_write_text(os.path.join(args.out, "compare.txt"), "\n\n".join(tables) + "\n")
    written.insert(0, os.path.join(args.out, "compare.txt"))
    _say("wrote " + ", ".join(written))
    return 0


def reproduce_command(args: argparse.Namespace) -> int:
    import time

    from . import reproduce
    from ._io import atomic_write_text

    start = time.perf_counter()
    command = f"sasc reproduce --out {args.out} --seeds {args.seeds}"
    rows = reproduce.study(seeds=args.seeds)
    written = reproduce.write(rows, args.out, args.seeds, command)
    elapsed = time.perf_counter() - start
    timing = os.path.join(args.out, "timing.txt")
    atomic_write_text(timing, f"{command}: {elapsed:.1f} s wall time ({len(rows)} hypotheses x {args.seeds} seeds)\n")
    _say(f"{len(rows)} hypotheses x {args.seeds} seeds in {elapsed:.1f} s")
    _say("wrote " + ", ".join(written + [timing]))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    0: done; 3: `run` diverged; 4: `run` ended with a bound violated beyond constraint_tol (not
    diverged, but no answer within the bounds; the message on stderr); 2: bad input or a file error
    (the message on stderr);
    130: interrupted (SIGINT); 143: terminated (SIGTERM). On 130 and 143 no temporary file is left
    and a file being written keeps its old content. A closed stdout is no error: the output is
    dropped and every file is still written.
    """
    try:
        args = _parser().parse_args(argv)
    except SystemExit:
        _flush_stdout()  # --help, --version
        raise
    # Signal handlers can only be set from the main thread (a main() in another thread keeps its own).
    handle = threading.current_thread() is threading.main_thread()
    if handle:
        _sigterm_received.clear()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if handle else None
    commands = {"run": run, "compare": compare_command, "reproduce": reproduce_command, "sweep": sweep_command}
    rc = 1
    try:
        rc = commands[args.command](args)
    except (ValueError, TypeError, OSError, ImportError) as exc:
        print(f"sasc: error: {exc}", file=sys.stderr)
        rc = 2
    except KeyboardInterrupt:
        print("sasc: interrupted", file=sys.stderr)
        rc = 130
    except Terminated:
        rc = 143
    finally:
        if handle:  # None: a handler installed from C, which Python cannot put back
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
        _release_folders()
        _flush_stdout()
    if handle and _sigterm_received.is_set() and rc != 130:
        rc = 143  # the exception may have been lost (see _sigterm_received): a SIGTERM always ends with 143
    if rc == 143:
        print("sasc: terminated", file=sys.stderr)
    _flush_stdout()
    return rc


if __name__ == "__main__":
    sys.exit(main())
