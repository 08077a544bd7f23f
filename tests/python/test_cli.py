import os

import numpy as np
import pytest

import sasc
from sasc.cli import main


def test_run_writes_table_figures_and_result(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "Optimal cost" in printed and "700.6111" in printed
    names = sorted(os.listdir(out))
    assert names == ["fig2_output.png", "fig3_states.png", "fig4_control.png", "fig5_stationary.png", "problem.toml",
                     "result.npz"]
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
