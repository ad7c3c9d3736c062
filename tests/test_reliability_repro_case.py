"""Reproducibility of a case study (docs/reliability.md): the four project FMUs on the sine give byte-identical
results.csv twice."""

from __future__ import annotations

from vesselpf.runner import simulate


def test_case_study_runs_are_byte_identical(tmp_path):
    """The four project FMUs on the sine case, 2 s twice."""
    for d in ("a", "b"):
        simulate("sine", stop=2.0, output_interval=0.1, out_dir=tmp_path / d)
    a, b = (tmp_path / "a" / "results.csv").read_bytes(), (tmp_path / "b" / "results.csv").read_bytes()
    assert a == b and len(a.splitlines()) == 2 + 21
