"""Command-line conventions: one error handler and its exit codes, --version, -q/-v, --json, the checks made
before any computing (--out, input files, memory), --seed and --jobs values."""
import json
import logging
import os
import re
from pathlib import Path

import pytest

from vvsteer.cli import main
from vvsteer.cli import common

ROOT = Path(__file__).resolve().parents[2]
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _err_line(capsys, command):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and lines[-1].startswith(f"vvsteer {command}: error:"), err
    assert "Traceback" not in err
    return lines[-1]


def test_version(capsys):
    from vvsteer import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"vvsteer {__version__}"


@pytest.mark.parametrize("command", ["simulate", "srr", "fit", "optimise", "reproduce", "freq", "bench"])
def test_unknown_flag_shows_the_sub_command_usage(command, capsys):
    positional = {"srr": ["log.csv"], "fit": ["log.csv"],
                  "optimise": ["--model", "continuous", "--params", "K", "--alpha", "0.5"]}.get(command, [])
    with pytest.raises(SystemExit) as exc:
        main([command, *positional, "--no-such-flag"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.startswith(f"usage: vvsteer {command}") and "--no-such-flag" in err


@pytest.mark.parametrize("argv", [
    ["simulate", "--seed", "-1"],
    ["optimise", "--model", "continuous", "--params", "K", "--alpha", "0.5", "--seed", "-1"],
    ["reproduce", "--seed", "-3"],
    ["kalman-vs-cue", "--seed", "-1"],
    ["motion-cueing", "--seed", "-1"],
    ["freq", "--seed", "-1"],
])
def test_negative_seed_is_named_before_any_work(argv, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out / ("r.json" if argv[0] == "optimise" else ""))]) == 2
    assert "--seed" in _err_line(capsys, argv[0])
    assert not out.exists()


def test_jobs_above_the_cpus_are_capped_with_one_warning(caplog):
    from vvsteer.model.sweep import _WARNED_JOBS, resolve_jobs, usable_cpu_count

    n = usable_cpu_count()
    _WARNED_JOBS.discard(n + 997)
    with caplog.at_level(logging.WARNING, logger="vvsteer.model.sweep"):
        assert resolve_jobs(n + 997, "--jobs") == n
        assert resolve_jobs(n + 997, "--jobs") == n
    warnings = [r for r in caplog.records if "usable CPU" in r.getMessage()]
    assert len(warnings) == 1 and "--jobs" in warnings[0].getMessage()
    assert resolve_jobs(-1) == n and resolve_jobs(1) == 1 and resolve_jobs(None) is None
    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(ValueError, match="n_jobs"):
            resolve_jobs(bad)


def test_jobs_cap_reaches_the_command(monkeypatch):
    from vvsteer.model import sweep

    monkeypatch.setattr(sweep, "usable_cpu_count", lambda: 2)
    seen = {}

    class Args:
        seed, jobs = 0, 1000

    common.check_values(Args)
    seen["jobs"] = Args.jobs
    assert seen["jobs"] == 2


def test_run_tasks_caps_workers(monkeypatch):
    """A huge n_jobs gives no more workers than CPUs (results unchanged, in task order)."""
    from vvsteer.model import sweep

    monkeypatch.setattr(sweep, "usable_cpu_count", lambda: 1)
    assert sweep.run_tasks(_square, [dict(x=i) for i in range(4)], n_jobs=1000, progress=False) == [0, 1, 4, 9]


def _square(x):
    return x * x


# ----------------------------------------------------------------------------------- checks before work
def test_out_that_is_a_file_is_refused_before_simulating(tmp_path, capsys, monkeypatch):
    target = tmp_path / "results.json"
    target.write_text("{}")
    import vvsteer.cli.simulate as sim

    monkeypatch.setattr(sim, "simulate", lambda *a, **k: pytest.fail("simulated before checking --out"))
    assert main(["simulate", "--runs", "100000", "--out", str(target)]) == 2
    line = _err_line(capsys, "simulate")
    assert "--out" in line and "results.json" in line and "not a folder" in line
    assert target.read_text() == "{}"


@pytest.mark.parametrize("argv", [["optimise", "--model", "continuous", "--params", "K", "--alpha", "0.5"],
                                  ["bench", "--runs", "2", "--plain-runs", "1"]])
def test_out_file_that_is_a_folder_is_refused(argv, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert "is a folder" in _err_line(capsys, argv[0])


@pytest.mark.parametrize("argv", [["simulate"], ["kalman-vs-cue"], ["motion-cueing"], ["freq"], ["reproduce"]])
def test_out_inside_a_file_is_refused(argv, tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main([*argv, "--out", str(tmp_path / "f" / "sub")]) == 2
    assert "is a file, not a folder" in _err_line(capsys, argv[0])


def test_out_the_current_folder_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--out", "."]) == 2
    assert "current folder" in _err_line(capsys, "simulate")


@pytest.mark.skipif(IS_ROOT, reason="root can write anywhere")
def test_read_only_out_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["simulate", "--out", str(ro / "run")]) == 2
        assert "not writable" in _err_line(capsys, "simulate")
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize("command", ["srr", "fit"])
def test_input_that_is_a_folder_or_missing_is_refused(command, tmp_path, capsys):
    folder = tmp_path / "x.csv"
    folder.mkdir()
    assert main([command, str(folder)]) == 2
    line = _err_line(capsys, command)
    assert "x.csv" in line and ("folder" in line.lower() or "directory" in line.lower())
    assert main([command, str(tmp_path / "missing.csv")]) == 2
    line = _err_line(capsys, command)
    assert "missing.csv" in line and ("does not exist" in line or "no such file" in line.lower())


@pytest.mark.skipif(IS_ROOT, reason="root can read a mode-000 file")
def test_unreadable_input_is_refused(tmp_path, capsys):
    f = tmp_path / "log.csv"
    f.write_text("t_s,steering_wheel_angle_deg\n0,0\n")
    f.chmod(0)
    try:
        assert main(["srr", str(f)]) == 2
        assert "not readable" in _err_line(capsys, "srr")
    finally:
        f.chmod(0o600)


@pytest.mark.parametrize("content,word", [(b"\x89PNG\r\n\x1a\n\x00\x00", "not a text"),
                                           (b'{"config": "oops"}', '"config" must be a JSON object'),
                                           (b"[1, 2]", "JSON object"), (b"{", "not valid JSON")])
def test_bad_config_file_is_named(content, word, tmp_path, capsys):
    cfg = tmp_path / "c.json"
    cfg.write_bytes(content)
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    line = _err_line(capsys, "simulate")
    assert "--config" in line and word in line
    assert main(["simulate", "--config", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "is a folder" in _err_line(capsys, "simulate")


def test_srr_rate_must_be_positive(tmp_path, capsys):
    f = tmp_path / "log.csv"
    f.write_text("steering_wheel_angle_deg\n0\n1\n")
    assert main(["srr", str(f), "--rate-hz", "-5"]) == 2
    assert "--rate-hz" in _err_line(capsys, "srr")


def test_memory_estimate_refuses_unless_forced(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(common, "available_memory_bytes", lambda: 1000)
    out = tmp_path / "o"
    assert main(["simulate", "--runs", "3", "--out", str(out)]) == 2
    line = _err_line(capsys, "simulate")
    assert "--runs 3" in line and re.search(r"about \d+\.\d+ GB", line) and "--force" in line
    assert not out.exists()
    assert main(["simulate", "--runs", "3", "--force", "--out", str(out)]) == 0
    assert "--force given" in capsys.readouterr().err and (out / "results.json").exists()


def test_memory_estimate_grows_with_runs_and_recording():
    from vvsteer import SteeringConfig

    cfg = SteeringConfig()
    small, big = common.estimate_memory_bytes(cfg, 10, 1), common.estimate_memory_bytes(cfg, 10_000_000, 1)
    assert 0 < small < big and big > 10e9  # ten million runs do not fit a laptop
    assert common.estimate_memory_bytes(cfg, 10, True) > common.estimate_memory_bytes(cfg, 10, 0)


# ------------------------------------------------------------------------------------ one error handler
@pytest.mark.parametrize("exc,code,word", [
    (ValueError("--alpha must be >= 0"), 2, "--alpha"),
    (FileNotFoundError(2, "No such file or directory", "log.csv"), 2, "log.csv"),
    (PermissionError(13, "Permission denied", "/ro/x"), 2, "/ro/x"),
    (IsADirectoryError(21, "Is a directory", "out"), 2, "Is a directory"),
    (FileExistsError(17, "File exists", "out"), 2, "File exists"),
    (OSError(28, "No space left on device", "out/fig.png"), 1, "No space left"),
    (KeyboardInterrupt(), 130, "interrupted"),
    (common.QualityError("K_s at its bound"), 3, "K_s at its bound"),
    (RuntimeError("Error in Function::call for 'solver' [IpoptInterface]\nInvalid_Number_Detected"), 3,
     "Invalid_Number_Detected"),
    (RuntimeError("boom"), 1, "RuntimeError"),
    (MemoryError(), 1, "out of memory"),
])
def test_every_error_is_one_line_with_its_exit_code(exc, code, word, capsys):
    common._STATE.update(verbose=0, interrupt_reported=False)
    assert common.handle_error(exc, "simulate") == code
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("vvsteer simulate: ") and word in err


def test_optimisation_error_exits_3(capsys):
    pytest.importorskip("casadi")
    from vvsteer.ocp.optimise import OptimisationError

    assert common.handle_error(OptimisationError("ipopt status Maximum_Iterations_Exceeded"), "optimise") == 3
    assert "did not converge" in capsys.readouterr().err


def test_an_error_inside_a_command_goes_through_the_handler(tmp_path, capsys, monkeypatch):
    import vvsteer.cli.simulate as sim

    def fail(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x"))

    monkeypatch.setattr(sim, "simulate", fail)
    assert main(["simulate", "--out", str(tmp_path / "o")]) == 2
    assert "Permission denied" in _err_line(capsys, "simulate")


def test_fit_problems_flags_bounds_failures_and_undefined_vaf():
    class Fit:
        notes = ["optimizer: Maximum_Iterations_Exceeded", "K at its bound [0.1, 10]: standard error not meaningful",
                 "alpha = 1: W_vis is not identifiable"]
        vaf = float("nan")

    problems = common.fit_problems(Fit)
    assert any("did not converge" in p and "Maximum_Iterations" in p for p in problems)
    assert any(p.startswith("K at its bound") for p in problems)
    assert any("VAF is undefined" in p for p in problems)
    assert not any("identifiable" in p for p in problems)

    class Good:
        notes, vaf = [], 0.93

    assert common.fit_problems(Good) == []


# ------------------------------------------------------------------------------ logging, --json, --quiet
def test_json_prints_only_json(tmp_path, capsys):
    assert main(["simulate", "--runs", "2", "--json", "--out", str(tmp_path / "o")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_runs"] == 2 and "J_tot" in doc


def test_quiet_prints_nothing(tmp_path, capsys):
    assert main(["simulate", "-q", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    assert (tmp_path / "o" / "manifest.json").exists()


def test_every_result_command_has_json_and_no_progress():
    from vvsteer.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        flags = {s for a in p._actions for s in a.option_strings}
        assert {"-q", "--quiet", "-v", "--no-progress"} <= flags, name
        assert "--json" in flags, name


def test_progress_off_when_stderr_is_not_a_terminal(monkeypatch):
    class Args:
        no_progress = False

    class Tty:
        def isatty(self):
            return True

    monkeypatch.setattr(common.sys, "stderr", Tty())
    common._STATE["quiet"] = False
    assert common.progress_enabled(Args)
    Args.no_progress = True
    assert not common.progress_enabled(Args)
    monkeypatch.setattr(common.sys, "stderr", open(os.devnull, "w"))
    Args.no_progress = False
    assert not common.progress_enabled(Args)


def test_no_bare_print_in_the_library():
    """The library reports through logging or return values; only the command line prints."""
    found = []
    for path in (ROOT / "vvsteer").rglob("*.py"):
        if "cli" in path.relative_to(ROOT / "vvsteer").parts:
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.match(r"\s*print\(", line):
                found.append(f"{path.relative_to(ROOT)}:{i}")
    assert not found, found


@pytest.mark.parametrize("optimum,status,word", [({"K_s": 10.0}, "Solve_Succeeded", "K_s = 10 at its bound"),
                                                 ({"K_s": 2.0}, "Maximum_Iterations_Exceeded", "did not converge"),
                                                 ({"W_vis": 1.0}, "Solve_Succeeded", None)])
def test_optimise_exits_3_when_not_an_optimum(optimum, status, word, tmp_path, capsys, monkeypatch):
    """The result file is written for inspection, and the exit code says it is not an optimum."""
    pytest.importorskip("casadi")
    import vvsteer.cli.optimise as opt

    def fake(model, params, alpha, config=None, **kw):
        return {"optimum": optimum, "status": status, "J_tot": 0.5, "J_tot_se": 0.01, "J_tot_model": 0.5,
                "n_eval_runs": 2, "iterations": 3, "n_cost_evaluations": 9, "n_simulated_runs": 0, "wall_s": 0.1,
                "method": "test", "grid_J_tot": None}

    monkeypatch.setattr(opt, "optimise_command", fake)
    dest = tmp_path / "r.json"
    code = main(["optimise", "--model", "continuous", "--params", "K" if "K_s" in optimum else "W_vis",
                 "--alpha", "0.5", "--out", str(dest)])
    assert json.loads(dest.read_text())["optimum"] == optimum
    if word is None:  # W_vis in [0, 1] is the parameter's own range: an optimum may lie on it
        assert code == 0
        return
    assert code == 3
    line = _err_line(capsys, "optimise")
    assert word in line and "not an optimum" in line


def test_srr_json_prints_only_json(tmp_path, capsys):
    import numpy as np

    t = np.arange(0, 20, 0.01)
    f = tmp_path / "log.csv"
    f.write_text("t_s,steering_wheel_angle_deg\n" + "".join(f"{a},{10 * np.sin(a)}\n" for a in t))
    assert main(["srr", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc[0]["name"] == "steering_wheel_angle_deg" and doc[0]["n_reversals"] > 0
