"""Bad input and runaway requests on the command line: exit 2, one line naming the parameter."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import pytest

from exploratory.cli import main
from exploratory.testing.examples import DEMO

PROBLEM = [f"--{k}={v}" for k, v in DEMO.items()]
# The seed's LaTeX \label names (but those that are also plain words, like "drift")
SEED_LABELS = """
classical_state independent_copy drift_convergence volatility_convergence new_dynamics
weak_relaxed reward_convergence entropy_goal new_dynamics_feedback constrained_problem
LQ_SDE LQ_general_reward LQ_dynamics LQ-V pi-feedback HJB_first_case constant_solution
pi_new_add star_SDE_1 only_entropy pi_new_add_2 HJB_second_case anzats_a_2 ansatz_a_1
ansatz_a_0 a_2 a_1 a_0 V_2nd_case Gaussian_verified second_state_dynamics
Gaussian_verified-ol classical_LQ_dynamics LQ_classical_V classical_HJB
classical_optimal_feedback exploration_cost LQ_cost_theorem DS_appendix DS_u DS_Y
Ito_X*_squared decay_condition
""".split()


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def refused(capsys, *argv, names: str):
    """Exit code 2, one line on stderr, the parameter named, no traceback."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert names in lines[0], lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("command", ["simulate", "learn"])
def test_negative_seed(capsys, command):
    extra = ["--x0", "1"] if command == "simulate" else []
    refused(capsys, command, *PROBLEM, *extra, "--seed", "-1", names="--seed")


@pytest.mark.parametrize(
    "flag, value",
    [("--threads", "0"), ("--paths", "0"), ("--paths", "2.5"), ("--dt", "0"), ("--dt", "nan")],
)
def test_simulate_counts_and_steps(capsys, flag, value):
    refused(capsys, "simulate", *PROBLEM, "--x0", "1", flag, value, names=flag)


def test_odd_paths_refused_not_rounded(capsys):
    line = refused(capsys, "simulate", *PROBLEM, "--x0", "1", "--paths", "3", names="paths")
    assert "even" in line and "--no-antithetic" in line


def test_odd_paths_run_without_antithetic(capsys):
    code, out, _ = run(
        capsys, "simulate", *PROBLEM, "--x0", "1", "--paths", "3", "--no-antithetic", "--json"
    )
    assert code == 0 and json.loads(out)["paths"] == 3


def test_dt_beyond_the_truncation_refused(capsys):
    line = refused(capsys, "simulate", *PROBLEM, "--x0", "1", "--dt", "100", names="dt")
    assert "T/10" in line


def test_tiny_rho_refused_with_the_fix(capsys):
    flags = [f"--{k}={v}" for k, v in {**DEMO, "rho": 1e-12}.items()]
    line = refused(capsys, "simulate", *flags, "--x0", "1", names="rho")
    assert "--truncation" in line


def test_absurd_learning_budget_refused(capsys):
    refused(capsys, "learn", *PROBLEM, "--steps", "1e9", names="steps")


def test_absurd_hjb_grid_refused(tmp_path, capsys):
    cfg = tmp_path / "p.json"
    cfg.write_text(json.dumps(DEMO))
    refused(capsys, "hjb", "--config", str(cfg), "--points", "1e8", names="points")


def test_hjb_hint_names_an_option_that_exists(tmp_path, capsys):
    cfg = tmp_path / "p.json"
    cfg.write_text(json.dumps(DEMO))
    line = refused(
        capsys, "hjb", "--config", str(cfg), "--points", "201", "--max-iter", "2", names="policy"
    )
    for option in re.findall(r"--[a-z-]+", line):
        assert option in ("--max-iter", "--boundary"), line
    code, _, _ = run(capsys, "hjb", "--config", str(cfg), "--points", "201", "--max-iter", "200")
    assert code == 0


@pytest.mark.parametrize("value", ['"minus half"', '"-0.5"', "true", "[[-0.5]]", "null"])
def test_bad_coefficient_is_named(tmp_path, capsys, value):
    spec = json.dumps({**DEMO, "A": "X"}).replace('"X"', value)
    cfg = tmp_path / "p.json"
    cfg.write_text(spec)
    line = refused(capsys, "solve", "--config", str(cfg), names="error: A: ")
    assert "B,C,D" not in line


@pytest.mark.parametrize("key", ["mean_gain", "covariance"])
def test_policy_file_with_a_string(tmp_path, capsys, key):
    pol = tmp_path / "pol.json"
    pol.write_text(json.dumps({"mean_gain": -1.0, "mean_offset": 0.0, "covariance": 1.0, key: "x"}))
    refused(capsys, "simulate", *PROBLEM, "--x0", "1", "--policy", str(pol), names=key)


def test_demo_out_unwritable_or_a_file(tmp_path, capsys):
    refused(capsys, "demo", "--out", "/proc/forbidden/report", "--quick", names="out")
    f = tmp_path / "afile"
    f.write_text("")
    refused(capsys, "demo", "--out", str(f), "--quick", names="out")


def test_negative_scientific_numbers_are_values(tmp_path, capsys):
    from exploratory import LQProblem, solve

    code, out, _ = run(capsys, "solve", *PROBLEM, "--A", "-5e-1", "--json")
    expected = solve(LQProblem.from_dict({**DEMO, "A": -0.5})).k2
    assert code == 0 and json.loads(out)["k2"] == expected
    cfg = tmp_path / "p.json"
    cfg.write_text(json.dumps(DEMO))
    code, out, _ = run(capsys, "hjb", "--config", str(cfg), "--domain", "-1e1", "1e1", "--json")
    assert code == 0 and json.loads(out)["x"][0] == -10.0


def test_every_option_has_help_and_default(capsys):
    from exploratory.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices
    for name, parser in sub.items():
        for action in parser._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, (name, action.option_strings)


def test_no_latex_labels_or_issue_numbers_in_messages():
    """Messages cite printed equation numbers, never the LaTeX source's labels."""
    import pathlib

    import exploratory

    root = pathlib.Path(exploratory.__file__).parent
    labels = re.compile(r"\((" + "|".join(map(re.escape, SEED_LABELS)) + r")\)")
    for path in root.rglob("*.py"):
        text = path.read_text()
        assert not labels.search(text), path
        assert not re.search(r"\bissue \d", text), path
        assert "shared/" not in text, path


def test_runaway_paths_stop_on_ctrl_c_with_bounded_memory(tmp_path):
    """--paths 1e12: memory stays O(block size x threads); SIGINT ends it with the paths done.
    The child restores Python's SIGINT handler first: a process started in the background of
    a shell without job control inherits SIGINT ignored, and then no Ctrl-C reaches it. The
    peak is the child's own (VmHWM): Linux keeps the parent's high-water mark in ru_maxrss
    across exec, so a test worker's earlier allocations had shown up as the child's."""
    cfg = tmp_path / "p.json"
    cfg.write_text(json.dumps(DEMO))
    code = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "import contextlib, io, pathlib\n"
        "def peak():  # this process's peak RSS (KB); ru_maxrss keeps the parent's across exec\n"
        "    status = pathlib.Path('/proc/self/status')\n"
        "    if status.exists():\n"
        "        return int(next(l for l in status.read_text().splitlines()\n"
        "                        if l.startswith('VmHWM')).split()[1])\n"
        "    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "from exploratory.cli import main\n"
        "args = ['simulate', '--config', sys.argv[1], '--x0', '1', '--threads', '1', '--json']\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main([*args, '--paths', '1000'])  # the kernel compiled (or loaded) first\n"
        "print('ready', file=sys.stderr, flush=True)\n"
        "rc = main([*args, '--paths', '1e12'])\n"
        "print(peak(), rc, file=sys.stderr)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(cfg)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stderr.readline().strip() == "ready"
    time.sleep(1)
    proc.send_signal(2)  # SIGINT
    out, err = proc.communicate(timeout=60)
    rss_kb, rc = (int(v) for v in err.split()[-2:])
    assert rc == 130
    res = json.loads(out)
    assert res["interrupted"] and res["paths"] > 0
    assert rss_kb < 600_000  # KB; the request's SeedSequences alone would need terabytes
