"""Whole output sets (``io.OutputSet``): the folder holds the previous complete set or the new one, never a
mix; ``manifest.json`` last; files follow the umask; large per-run results in a columnar file."""
import json
import os
import stat

import numpy as np
import pytest

from vvsteer import io
from vvsteer.cli import main


def _write_set(out, files, **kw):
    with io.OutputSet(out, command="vvsteer test", **kw) as s:
        for name, text in files.items():
            io.atomic_write_text(s.path / name, text)
    return s


def test_a_set_replaces_the_previous_one_whole(tmp_path):
    out = tmp_path / "D"
    _write_set(out, {"fig03.png": "seed1", "fig07.png": "seed1", "results.json": "seed1"})
    _write_set(out, {"fig03.png": "seed2", "results.json": "seed2"})
    assert sorted(p.name for p in out.iterdir()) == ["fig03.png", "manifest.json", "results.json"]
    assert {p.read_text() for p in out.iterdir() if p.name != "manifest.json"} == {"seed2"}
    assert [p.name for p in tmp_path.iterdir()] == ["D"]  # no temporary folder left


def test_an_interrupt_between_files_keeps_the_previous_set(tmp_path):
    out = tmp_path / "D"
    _write_set(out, {"fig03.png": "seed1", "fig07.png": "seed1", "results.json": "seed1"})
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(KeyboardInterrupt):
        with io.OutputSet(out) as s:
            io.atomic_write_text(s.path / "fig03.png", "seed2")
            raise KeyboardInterrupt  # Ctrl-C while the figures are written
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["D"]


def test_manifest_lists_every_file_with_size_and_hash(tmp_path):
    from vvsteer import SteeringConfig, __version__

    out = tmp_path / "D"
    cfg = SteeringConfig(alpha=0.5)
    _write_set(out, {"a.txt": "alpha", "b.csv": "1,2\n"}, config=cfg)
    m = json.loads((out / "manifest.json").read_text())
    assert m["command"] == "vvsteer test" and m["vvsteer_version"] == __version__
    assert m["config_sha256"] == io.config_hash(cfg) != io.config_hash(SteeringConfig())
    assert [f["path"] for f in m["files"]] == ["a.txt", "b.csv"]
    for f in m["files"]:
        assert f["size"] == (out / f["path"]).stat().st_size and f["sha256"] == io.file_sha256(out / f["path"])
    newest = max(out.iterdir(), key=lambda p: p.stat().st_mtime_ns)
    assert newest.name == "manifest.json"  # written last


def test_user_files_in_the_folder_are_kept_and_stale_set_members_dropped(tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    _write_set(out, {"fig03.png": "1", "fig10.png": "1"})
    _write_set(out, {"fig03.png": "2"})
    assert sorted(p.name for p in out.iterdir()) == ["fig03.png", "manifest.json", "notes.txt"]
    assert (out / "notes.txt").read_text() == "mine"


def test_a_set_left_aside_by_a_hard_kill_is_restored(tmp_path):
    out = tmp_path / "D"
    _write_set(out, {"a.txt": "old"})
    os.rename(out, tmp_path / ".D.previous-xyz")  # killed between the swap's two renames
    with pytest.raises(RuntimeError):
        with io.OutputSet(out):
            raise RuntimeError("failed run")
    assert (out / "a.txt").read_text() == "old"


def test_out_that_is_a_file_or_the_current_folder_is_refused(tmp_path, monkeypatch):
    (tmp_path / "f").write_text("x")
    with pytest.raises(FileExistsError):
        with io.OutputSet(tmp_path / "f"):
            pass
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="current folder"):
        with io.OutputSet("."):
            pass


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002])
def test_files_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        io.atomic_write_text(tmp_path / "one.txt", "x")
        _write_set(tmp_path / "D", {"a.txt": "x"})
    finally:
        os.umask(old)
    for p in (tmp_path / "one.txt", tmp_path / "D" / "a.txt", tmp_path / "D" / "manifest.json"):
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask, p
    assert stat.S_IMODE((tmp_path / "D").stat().st_mode) == 0o777 & ~mask


def test_columnar_parquet_and_csv_fallback(tmp_path, monkeypatch):
    cols = {"run": np.arange(3), "J_tot": np.array([0.1, 0.2, 0.3]), "diverged": np.array([False, True, False])}
    p = io.write_columnar(tmp_path / "runs.parquet", cols)
    pyarrow = pytest.importorskip("pyarrow.parquet")
    assert p.suffix == ".parquet"
    table = pyarrow.read_table(p).to_pydict()
    assert table["J_tot"] == [0.1, 0.2, 0.3] and table["diverged"] == [False, True, False]
    import sys

    monkeypatch.setitem(sys.modules, "pyarrow", None)
    p = io.write_columnar(tmp_path / "runs.parquet", cols)
    assert p.name == "runs.csv" and p.read_text().splitlines()[0] == "run,J_tot,diverged"
    with pytest.raises(ValueError, match="lengths"):
        io.write_columnar(tmp_path / "bad.parquet", {"a": [1, 2], "b": [1]})


def test_many_runs_go_to_a_columnar_file(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "LARGE_RUNS", 2)
    assert main(["simulate", "--runs", "3", "--seed", "5", "--out", str(tmp_path / "o")]) == 0
    res = json.loads((tmp_path / "o" / "results.json").read_text())
    assert not any(k.endswith("_runs") and k != "n_runs" for k in res) and res["n_runs"] == 3
    runs_file = tmp_path / "o" / res["runs_file"]
    assert runs_file.exists()
    if runs_file.suffix == ".parquet":
        import pandas as pd

        frame = pd.read_parquet(runs_file)
        assert len(frame) == 3 and {"J_tot", "J_path", "diverged", "param_alpha", "seed_spawn_key_0"} <= set(frame)
        assert frame["J_tot"].mean() == pytest.approx(res["J_tot"])
        assert list(frame["seed_spawn_key_0"]) == [0, 1, 2] and res["seeds"]["entropy"] == 5
    names = {f["path"] for f in json.loads((tmp_path / "o" / "manifest.json").read_text())["files"]}
    assert runs_file.name in names


def test_simulate_reruns_leave_one_set(tmp_path):
    out = tmp_path / "o"
    assert main(["simulate", "--runs", "2", "--seed", "1", "--out", str(out)]) == 0
    assert main(["simulate", "--runs", "2", "--seed", "2", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["seeds"][0]["entropy"] == 2
    m = json.loads((out / "manifest.json").read_text())
    assert "--seed 2" in m["command"] and {f["path"] for f in m["files"]} == {
        "results.json", "timeseries.csv", "simulation.png"}


def test_a_failed_quality_check_still_puts_the_set_in_place(tmp_path, capsys):
    """``in_output_set``: a fit that fails its checks (exit 3) leaves its complete files for inspection;
    printed paths name the final folder."""
    import argparse

    from vvsteer.cli import common

    out = tmp_path / "fit_out"

    def run(args):
        io.atomic_write_text(args.out + "/fit.json", "{}")
        common.say(f"wrote {args.out}/fit.json")
        raise common.QualityError("K at its bound")

    with pytest.raises(common.QualityError):
        common.in_output_set(argparse.Namespace(out=str(out)), run)
    assert sorted(p.name for p in out.iterdir()) == ["fit.json", "manifest.json"]
    assert capsys.readouterr().out.strip() == f"wrote {out}/fit.json"

    def crash(args):
        io.atomic_write_text(args.out + "/fit.json", "{\"new\": 1}")
        raise ValueError("bad log")

    with pytest.raises(ValueError):
        common.in_output_set(argparse.Namespace(out=str(out)), crash)
    assert (out / "fit.json").read_text() == "{}"


def test_simulate_in_batches_gives_the_numbers_of_one_call(tmp_path, monkeypatch):
    import vvsteer.cli.simulate as sim

    assert main(["simulate", "--runs", "7", "--seed", "3", "--alpha", "0.6", "--out", str(tmp_path / "one")]) == 0
    monkeypatch.setattr(sim, "BATCH_RUNS", 3)
    assert main(["simulate", "--runs", "7", "--seed", "3", "--alpha", "0.6", "--out", str(tmp_path / "three")]) == 0
    one, three = ((tmp_path / d / "results.json").read_text() for d in ("one", "three"))
    assert one == three
    assert (tmp_path / "one" / "timeseries.csv").read_bytes() == (tmp_path / "three" / "timeseries.csv").read_bytes()


def test_a_linked_folder_is_replaced_behind_its_link(tmp_path):
    real = tmp_path / "real"
    _write_set(real, {"a.txt": "1"})
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    _write_set(link, {"a.txt": "2"})
    assert link.is_symlink() and (link / "a.txt").read_text() == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]
