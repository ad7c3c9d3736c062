"""``python -m benchmarks.many_runs [N]``: N (default 1000) short ``simulate()`` runs of the built-in sine in one
process, as a user's own loop would make them (issue 14): the resident memory after run 100 and after the last,
the files left in the process's temp folder, and whether the interpreter exits cleanly. The loop runs in a child
process with its own ``TMPDIR``; the result goes to ``benchmarks/results/many_runs.json``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from .__main__ import RESULTS, machine

LOOP = textwrap.dedent(
    """
    import json, sys, time
    from vesselpf.runner import simulate

    def rss():
        return int([l for l in open("/proc/self/status") if l.startswith("VmRSS")][0].split()[1]) / 1024

    n, marks, t0, c0 = int(sys.argv[1]), {}, time.perf_counter(), time.process_time()
    for i in range(1, n + 1):
        assert simulate("sine", stop=1.0).complete
        if i in (1, 10, 100, n) or i % 250 == 0:
            marks[i] = rss()
    print(json.dumps({"rss_mb": marks, "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}))
    """
)


def main(argv=None) -> int:
    n = int((argv if argv is not None else sys.argv[1:])[0]) if (argv or sys.argv[1:]) else 1000
    with tempfile.TemporaryDirectory(prefix="bench_many_runs_") as tmp:
        start = time.perf_counter()
        run = subprocess.run(
            [sys.executable, "-c", LOOP, str(n)],
            capture_output=True,
            text=True,
            env={**os.environ, "TMPDIR": tmp},
        )
        left = sorted(p.name for p in Path(tmp).iterdir())
    out = {"runs": n, "exit_code": run.returncode, "files_left_in_tmp": left, "machine": machine()}
    out["wall_with_startup_s"] = time.perf_counter() - start
    if run.returncode == 0:
        out.update(json.loads(run.stdout.splitlines()[-1]))
    else:
        out["stderr_tail"] = run.stderr[-2000:]
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "many_runs.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0 if run.returncode == 0 and not left else 1


if __name__ == "__main__":
    sys.exit(main())
