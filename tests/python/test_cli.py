import os
import shlex
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import sasc
from sasc.cli import main


def test_a_run_that_ends_with_a_bound_violated_exits_4(tmp_path, capsys):
    # Issue 22: this run ends at max_iterations with |u| > 1 and exited 0.
    out = tmp_path / "out"
    rc = main(["run", "--u-max", "1", "--u-min=-1", "--no-figures", "--out", str(out)])
    err = capsys.readouterr().err
    saved = sasc.Result.load(out / "result.npz")
    tol = sasc.Problem.from_toml(out / "problem.toml").settings.constraint_tol
    # Independently of the run's own numbers: the saved controls leave the bounds by more than tol.
    assert np.abs(saved.u).max() - 1.0 > tol
    assert saved.status != "diverged"
    assert rc == 4
    assert "bounds violated" in err and "constraint_tol" in err


def test_a_bounded_run_within_its_bounds_exits_0(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--u-max", "6", "--u-min=-6", "--no-figures", "--out", str(out)]) == 0
    saved = sasc.Result.load(out / "result.npz")
    assert np.abs(saved.u).max() <= 6.0 + sasc.Problem.paper().settings.constraint_tol
    assert capsys.readouterr().err == ""


def test_run_writes_table_figures_and_result(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "Optimal cost" in printed and "700.6111" in printed
    names = sorted(os.listdir(out))
    assert names == ["convergence.png", "fig2_output.png", "fig3_states.png", "fig4_control.png", "fig5_stationary.png",
                     "problem.toml", "result.npz"]
    for name in names:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = sasc.Result.load(out / "result.npz")
    again = sasc.solve(sasc.Problem.from_toml(out / "problem.toml"), rng=3)
    np.testing.assert_array_equal(saved.u, again.u)
    assert f"{saved.cost:.4f}" in printed


def test_run_with_config_and_variant(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    sasc.Problem.paper().replace(N=40).to_toml(cfg)
    code = main(["run", "--config", str(cfg), "--variant", "open_loop", "--out", str(tmp_path), "--no-figures"])
    assert code == 3  # diverged: said in the table and by the exit code
    assert "diverged" in capsys.readouterr().out


def test_run_bad_config_is_a_clear_error(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text("taus = 1\n")
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path)]) == 2
    assert "unknown key(s): taus" in capsys.readouterr().err


def test_unknown_option_exits_with_usage():
    with pytest.raises(SystemExit) as info:
        main(["run", "--bogus"])
    assert info.value.code == 2


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out == f"sasc {sasc.__version__}\n"


def test_a_config_nested_too_deeply_is_a_clear_error(tmp_path, capsys):
    cfg = tmp_path / "deep.toml"
    cfg.write_text("Q = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err and "nested too deeply" in err


CLI = [sys.executable, "-c", "import sys; from sasc.cli import main; sys.exit(main(sys.argv[1:]))"]


def run_with_stdout_closed(args, cwd):
    """Run the command line with its stdout a pipe whose read end is closed before it prints."""
    with subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd) as proc:
        proc.stdout.close()
        try:
            err = proc.stderr.read()
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    return proc.returncode, err.decode()


@pytest.mark.parametrize("args, code, files", [
    (["run", "--no-figures"], 0, ["problem.toml", "result.npz"]),
    (["run", "--no-figures", "--variant", "open_loop"], 3, ["problem.toml", "result.npz"]),
    (["compare", "--episodes", "10"], 0, ["compare.txt", "compare_costs.png", "compare_trajectories.png"]),
])
def test_a_closed_stdout_loses_no_file_and_is_no_error(tmp_path, args, code, files):
    returncode, err = run_with_stdout_closed(args + ["--out", "out"], tmp_path)
    assert (returncode, err) == (code, "")
    assert sorted(os.listdir(tmp_path / "out")) == files
    if "run" in args:
        assert sasc.Result.load(tmp_path / "out" / "result.npz").status in ("converged", "diverged")


def test_head_through_a_shell(tmp_path):
    script = f"set -o pipefail; {shlex.join(CLI)} run --no-figures --out out | head -c 1"
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (0, "")
    assert len(done.stdout) == 1
    assert sorted(os.listdir(tmp_path / "out")) == ["problem.toml", "result.npz"]


def short_config(tmp_path, **changes):
    cfg = tmp_path / "short.toml"
    sasc.Problem.paper().replace(N=30, **changes).to_toml(cfg)
    return str(cfg)


def gif(path):
    from PIL import Image

    with Image.open(path) as im:
        return im.format, im.n_frames, im.size


def test_run_animate_writes_the_gif(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--config", short_config(tmp_path), "--animate", "--out", str(out)]) == 0
    assert "cartpole.gif" in capsys.readouterr().out
    assert gif(out / "cartpole.gif") == ("GIF", 31, (420, 210))  # k = 0..N, 6 x 3 inch at 70 dpi
    assert (out / "convergence.png").exists()


def test_run_animate_with_mpc_animates_the_closed_loop_too(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "--config", short_config(tmp_path), "--animate", "--mpc", "--horizon", "10", "--no-figures",
                 "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == ["cartpole.gif", "mpc_closed_loop.gif", "problem.toml", "result.npz"]
    assert gif(out / "mpc_closed_loop.gif") == ("GIF", 31, (420, 210))


def test_run_animate_of_a_model_without_a_drawing_is_refused_before_the_solve(tmp_path, capsys, monkeypatch):
    import sasc.cli

    linear = sasc.Problem(model=sasc.LinearModel(np.eye(2), np.ones(2)), N=10, x0=np.ones(2), Q=np.eye(2), R=0.1)
    monkeypatch.setattr(sasc.Problem, "from_toml", staticmethod(lambda path: linear))
    monkeypatch.setattr(sasc.cli, "solve", lambda *a, **k: pytest.fail("solved"))
    assert main(["run", "--config", "any.toml", "--animate", "--out", str(tmp_path)]) == 2
    assert "--animate: the model 'linear' has no drawing" in capsys.readouterr().err


def svg_files(folder):
    names = sorted(n for n in os.listdir(folder) if n.endswith((".png", ".svg", ".pdf")))
    for name in names:
        with open(os.path.join(folder, name), "rb") as fh:
            start = fh.read(4000)
        assert name.endswith(".svg") and start.startswith(b"<?xml") and b"<svg" in start, name
    return names


def test_format_svg_writes_svg_files(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--config", short_config(tmp_path), "--format", "svg", "--mpc", "--horizon", "10",
                 "--out", str(out)]) == 0
    assert svg_files(out) == ["convergence.svg", "fig2_output.svg", "fig3_states.svg", "fig4_control.svg",
                              "fig5_stationary.svg", "mpc_closed_loop.svg"]
    out = tmp_path / "compare"
    assert main(["compare", "--config", short_config(tmp_path), "--episodes", "10", "--threads", "1", "--format", "svg",
                 "--out", str(out)]) == 0
    assert svg_files(out) == ["compare_costs.svg", "compare_trajectories.svg"]


def test_sweep_format_and_dpi(tmp_path):
    pytest.importorskip("xarray")
    config = tmp_path / "sweep.toml"
    config.write_text(textwrap.dedent("""
        episodes = 5
        policies = ["lqr"]
        x = "m"
        y = "R"
        [grid]
        m = [0.2, 0.4]
        R = [0.1, 0.2]
        [problem]
        N = 20
    """))
    assert main(["sweep", "--config", str(config), "--format", "svg", "--out", str(tmp_path / "svg")]) == 0
    assert svg_files(tmp_path / "svg") == ["sweep.svg"]
    sizes = []
    for dpi in ("40", "80"):
        assert main(["sweep", "--config", str(config), "--dpi", dpi, "--out", str(tmp_path / dpi)]) == 0
        sizes.append(png_size(tmp_path / dpi / "sweep.png"))
    assert sizes[1] == (2 * sizes[0][0], 2 * sizes[0][1])


def png_size(path):
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_dpi_sets_the_pixel_size_of_the_pngs(tmp_path):
    sizes = {}
    for dpi in (50, 100):
        out = tmp_path / str(dpi)
        assert main(["run", "--config", short_config(tmp_path), "--dpi", str(dpi), "--out", str(out)]) == 0
        sizes[dpi] = {name: png_size(out / name) for name in ("fig2_output.png", "fig4_control.png", "convergence.png")}
    for name, (w, h) in sizes[50].items():
        assert sizes[100][name] == (2 * w, 2 * h), name
    assert sizes[100]["fig4_control.png"] == (500, 320)  # 5 x 3.2 inches at 100 dpi
    out = tmp_path / "compare"
    assert main(["compare", "--config", short_config(tmp_path), "--episodes", "10", "--threads", "1", "--dpi", "50",
                 "--out", str(out)]) == 0
    assert png_size(out / "compare_costs.png") == (400, 160)  # 8 x 3.2 inches at 50 dpi


@pytest.mark.parametrize("command", ["run", "compare", "sweep"])
@pytest.mark.parametrize("args, message", [
    (["--format", "jpg"], "argument --format: invalid choice: 'jpg'"),
    (["--dpi", "0"], "argument --dpi: must be in [1, 1200] dots per inch, got 0"),
    (["--dpi", "2000"], "argument --dpi: must be in [1, 1200] dots per inch, got 2000"),
    (["--dpi", "high"], "argument --dpi: expected a whole number of dots per inch, got 'high'"),
])
def test_bad_format_or_dpi_is_an_argparse_error(command, args, message, capsys):
    extra = ["--config", "sweep.toml"] if command == "sweep" else []
    with pytest.raises(SystemExit) as info:
        main([command, *extra, *args])
    assert info.value.code == 2
    assert message in capsys.readouterr().err


def test_the_defaults_and_choices_are_sasc_plots():
    from sasc import plot
    from sasc.cli import _parser

    for command in (["run"], ["compare"], ["sweep", "--config", "x.toml"]):
        args = _parser().parse_args(command)
        assert (args.format, args.dpi) == (plot.DEFAULT_FORMAT, plot.DEFAULT_DPI) == ("png", 120)
    assert plot.FIGURE_FORMATS == ("png", "pdf", "svg")


def test_a_config_that_is_a_device_or_too_large_is_refused_without_reading_it_all(tmp_path, capsys):
    # Issue 22: --config /dev/zero read without bound.
    assert main(["run", "--config", "/dev/zero", "--no-figures", "--out", str(tmp_path / "a")]) == 2
    assert "/dev/zero: not a regular file or a pipe" in capsys.readouterr().err
    from sasc.problem import MAX_TOML_BYTES

    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_TOML_BYTES + 1)   # sparse: nothing written
    assert main(["run", "--config", str(big), "--no-figures", "--out", str(tmp_path / "b")]) == 2
    assert "too large for a problem or sweep file" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_negative_seed_is_named_as_the_option(capsys):
    # Issue 22: reported as "rng must be in [0, 2**64)".
    with pytest.raises(SystemExit) as exc:
        main(["run", "--seed", "-1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --seed: must be in [0, 2**64), got -1" in err and "rng" not in err


def test_a_bound_value_taken_for_an_option_gets_the_equals_hint(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--x-min", "-inf,-inf,-1.2,-inf"])
    assert exc.value.code == 2
    assert "needs '=': --x-min=-inf,-1.2" in capsys.readouterr().err


def test_a_sigterm_whose_exception_is_lost_still_ends_the_command_with_143(monkeypatch, capsys):
    # Issue 22: in 2 of about 28 signal storms `sasc run` finished with rc 0. The handler's
    # exception is lost when it is raised inside a __del__ (Python prints "Exception ignored").
    import signal

    from sasc import cli

    class RaisesInDel:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10000):   # the handler runs here, inside __del__
                pass

    def command(args):
        RaisesInDel()
        return 0

    lost = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: lost.append(u.exc_type))
    monkeypatch.setattr(cli, "run", command)
    assert cli.main(["run", "--no-figures"]) == 143
    assert lost == [cli.Terminated]   # the exception was lost, and the exit status says so anyway
    assert "sasc: terminated" in capsys.readouterr().err


def test_a_second_command_writing_into_a_folder_in_use_is_refused(tmp_path, capsys):
    # Issue 22: two `sasc run --out SAME` at once mixed their files (result.npz of one seed, the
    # figures of the other). The folder is locked while a command writes into it.
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)   # as another sasc command holds it
        assert main(["run", "--no-figures", "--out", str(out)]) == 2
        assert "the folder is in use by another sasc command" in capsys.readouterr().err
        assert main(["compare", "--episodes", "10", "--out", str(out)]) == 2
        assert os.listdir(out) == []
    finally:
        os.close(fd)
    assert main(["run", "--no-figures", "--out", str(out)]) == 0   # free again
    assert sorted(os.listdir(out)) == ["problem.toml", "result.npz"]
    capsys.readouterr()
