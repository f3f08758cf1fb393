"""One front end per study: each root ``comparisons/*.py`` script is its ``vvsteer`` sub-command, with
exactly the same options, the same help and the same errors."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Root script → its sub-command of ``vvsteer``.
SCRIPTS = {"kalman_vs_cue.py": "kalman-vs-cue", "motion_cueing.py": "motion-cueing", "reproduce.py": "reproduce"}


#: Help width of both front ends (argparse wraps to $COLUMNS).
COLUMNS = "100"


def _run(*args):
    """``python *args`` on this checkout (not an installed copy of the package)."""
    env = dict(os.environ, COLUMNS=COLUMNS, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)


def _help_options(help_text: str) -> set:
    """The option strings a help text lists: its usage block, and the invocations of its options section."""
    usage, _, rest = help_text.partition("\n\n")
    found = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", usage))
    section = rest.split("options:", 1)[1] if "options:" in rest else rest
    for line in section.splitlines():
        m = re.match(r"  (-\S.*?)(?:\s{2,}|$)", line)
        if m:
            found |= set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", m.group(1)))
    return found


def _parser_options(command: str) -> set:
    from vvsteer.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {s for a in sub.choices[command]._actions for s in a.option_strings}


def test_every_root_script_is_listed():
    assert {p.name for p in (ROOT / "comparisons").glob("*.py")} == set(SCRIPTS)


@pytest.mark.parametrize("script,command", sorted(SCRIPTS.items()))
def test_script_help_lists_the_sub_command_options(script, command, capsys, monkeypatch):
    via_script = _run(str(ROOT / "comparisons" / script), "--help")
    assert via_script.returncode == 0, via_script.stderr
    from vvsteer.cli import main

    monkeypatch.setenv("COLUMNS", COLUMNS)
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    via_cli = capsys.readouterr().out
    assert exc.value.code == 0
    options = _parser_options(command)
    assert {"-h", "--help", "--out", "--seed"} <= options
    assert _help_options(via_script.stdout) == options
    assert _help_options(via_cli) == options
    assert via_script.stdout == via_cli


@pytest.mark.parametrize("script,command", sorted(SCRIPTS.items()))
def test_bad_flag_exits_2_naming_it(script, command, capsys):
    out = _run(str(ROOT / "comparisons" / script), "--no-such-flag")
    assert out.returncode == 2 and "--no-such-flag" in out.stderr and not out.stdout, out.stderr
    from vvsteer.cli import main

    with pytest.raises(SystemExit) as exc:
        main([command, "--no-such-flag"])
    assert exc.value.code == 2 and "--no-such-flag" in capsys.readouterr().err


@pytest.mark.parametrize("args,flag", [
    (["kalman-vs-cue", "--jobs", "0"], "--jobs"),
    (["kalman-vs-cue", "--runs", "1"], "--runs"),
    (["motion-cueing", "--n-runs", "1"], "--n-runs"),
    (["motion-cueing", "--n-confirm", "0"], "--n-confirm"),
    (["motion-cueing", "--yaw-limit-deg", "0"], "--yaw-limit-deg"),
])
def test_bad_values_exit_2_naming_the_flag(args, flag, tmp_path, capsys):
    from vvsteer.cli import main

    assert main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert flag in err and err.startswith(f"vvsteer {args[0]}: error:")
    assert not any(tmp_path.iterdir())  # nothing run, nothing written


def test_bad_choice_names_the_flag():
    out = _run(str(ROOT / "comparisons" / "motion_cueing.py"), "--order", "4")
    assert out.returncode == 2 and "--order" in out.stderr


def test_kalman_script_runs_and_prints_the_table(tmp_path):
    """The README's headline command, at a size that runs in seconds: same table as the library's."""
    out = _run(str(ROOT / "comparisons" / "kalman_vs_cue.py"), "--quick", "--runs", "2", "--no-progress",
               "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    table = (tmp_path / "table.md").read_text()
    assert out.stdout.startswith(table) and "| driver | perception | K (s) |" in table
    assert (tmp_path / "kalman_vs_cue.png").exists() and (tmp_path / "results.json").exists()
    assert "s; wrote " in out.stdout
