"""Clear errors instead of tracebacks (docs/reliability.md, "Arguments"): every argument of ``vesselpf run``,
``build`` and ``swap-hull`` is checked before anything is built, created or printed; one ``error:`` line, exit 2."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from vesselpf import __version__
from vesselpf.cli import main


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def one_error(err: str, *words: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--stop", "-5"], ["--stop -5", "finite time after the start time 0 s"]),
        (["--stop", "inf"], ["--stop inf", "finite"]),
        (["--stop", "nan"], ["--stop nan"]),
        (["--step", "0"], ["--step 0", "above 0"]),
        (["--step", "-0.02"], ["--step -0.02"]),
        (["--step", "0.03"], ["--step 0.03", "not a whole number of macro steps"]),
        (["--step", "100000"], ["--step 100000", "longer than the simulated time 1200 s"]),
        (["--step", "1e-12", "--stop", "1000"], ["macro steps", "more than the bound"]),
        (["--output-interval", "0.03"], ["--output-interval 0.03", "not a whole number"]),
        (["--timeout", "0"], ["--timeout 0"]),
    ],
)
def test_bad_numbers_are_one_error_before_anything(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "run", "sine", *argv)
    assert code == 2 and out == ""
    one_error(err, *words)  # and no Lemma 3 warning before it
    assert not (tmp_path / "results").exists()


def test_an_unknown_system_leaves_no_results_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "run", "sien")
    assert code == 2
    one_error(err, "sien: not a built-in case (sine, zigzag, sine-limited, zigzag-limited)")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where", ["file", "under a file"])
def test_an_out_that_is_or_is_under_a_file(tmp_path, capsys, where):
    f = tmp_path / "afile"
    f.write_text("x")
    out = f if where == "file" else f / "sub"
    code, _, err = run_cli(capsys, "run", "sine", "--out", str(out))
    assert code == 2
    one_error(err, f"--out {out}", f"{f} is a file, not a folder" if where != "file" else "is a file, not a folder")
    assert f.read_text() == "x"


def _read_only(path: Path) -> bool:
    """``path`` made a folder that cannot be written (a read-only tmpfs as root, else mode 0o500)."""
    path.mkdir()
    if os.geteuid() == 0:
        return subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(path)]).returncode == 0
    path.chmod(0o500)
    return True


def test_an_unwritable_out(tmp_path, capsys):
    ro = tmp_path / "ro"
    if not _read_only(ro):
        pytest.skip("cannot make a read-only folder here")
    try:
        code, _, err = run_cli(capsys, "run", "sine", "--out", str(ro / "x"))
        assert code == 2
        one_error(err, f"--out {ro / 'x'}", "cannot create the folder")
        assert "read-only file system" in err or "permission denied" in err
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(ro)])
        else:
            ro.chmod(0o700)


def test_build_into_a_file(tmp_path, capsys):
    f = tmp_path / "dist"
    f.write_text("x")
    code, _, err = run_cli(capsys, "build", "--dest", str(f))
    assert code == 2
    one_error(err, f"--dest {f}: is a file, not a folder")


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"vesselpf {__version__}"


def test_swap_hull_with_a_missing_hull_file_builds_nothing(tmp_path, capsys):
    fmus = tmp_path / "ours"
    code, out, err = run_cli(
        capsys,
        "swap-hull",
        "--fmu",
        str(tmp_path / "missing.fmu"),
        "--map",
        str(tmp_path / "ports.toml"),
        "--params",
        str(tmp_path / "hull.ssv"),
        "--out",
        str(tmp_path / "theirs.ssp"),
        "--fmus",
        str(fmus),
    )
    assert code == 2 and "building" not in out
    assert f"--fmu {tmp_path / 'missing.fmu'}: no such file" in err
    assert not fmus.exists()
