"""The advance worker the served review starts (`python -m gazeiga.serve.worker RUN SERVER_PID
[WORKERS]`): one `advance_and_render` of the run, in a process group of its own that it kills whole
(its render processes with it) as soon as the server that started it is gone."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

# One BLAS thread, as the command line sets it: the assisted engine's results then do not depend on the cores.
for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")


NICE = 10


def _die_with(server_pid: int) -> None:
    while True:
        if os.getppid() != server_pid:
            os.killpg(0, signal.SIGKILL)
        time.sleep(0.2)


def main(argv: list) -> int:
    from gazeiga.errors import GazeigaError
    from gazeiga.farm import Farm
    from gazeiga.review.run import Run
    from gazeiga.review.workflow import advance_and_render

    run_dir, server_pid = argv[0], int(argv[1])
    farm = Farm(workers=int(argv[2]) if len(argv) > 2 else None)
    threading.Thread(target=_die_with, args=(server_pid,), daemon=True).start()
    os.nice(NICE)   # the renders (inherited by the farm's processes) yield the cores to the server's votes
    try:
        done = advance_and_render(Run(run_dir), farm=farm)
    except GazeigaError as e:
        print(f"advance failed: {e}", file=sys.stderr, flush=True)
        return 1
    for step in done.advanced.steps:
        print(step, flush=True)
    if done.rendered is not None:
        print(f"rendered {done.rendered['clips']} clips and {done.rendered['pairs']} pairs in {done.render_s:.1f} s",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
