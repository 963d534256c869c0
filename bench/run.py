"""`make bench`: every benchmark, printed as one report (copy the numbers into docs/benchmarks.md)."""

from __future__ import annotations

import sys

from bench import (
    bench_charuco,
    bench_load,
    bench_pool,
    bench_realdata,
    bench_rerender,
    bench_robots,
    bench_sigma_frames,
    bench_solve,
    bench_speed,
    realdata_gate,
)


def main() -> None:
    argv = sys.argv[1:]
    sys.argv = [sys.argv[0], *argv]
    print("# exocal benchmarks")
    bench_solve.main()
    bench_rerender.main([])  # 10 re-rendered pose sets (~3 min CPU; renders cached in /tmp)
    sys.argv = [sys.argv[0]]
    bench_pool.main()
    bench_robots.main()
    sys.argv = [sys.argv[0]]
    bench_charuco.main()
    sys.argv = [sys.argv[0]]
    bench_realdata.main()
    realdata_gate.main()
    sys.argv = [sys.argv[0]]
    bench_speed.main()
    sys.argv = [sys.argv[0]]
    bench_sigma_frames.main()  # renders 320 frames at 720p once (cached in /tmp), then solves
    sys.argv = [sys.argv[0]]
    bench_load.main()  # over bench_sigma_frames' renders


if __name__ == "__main__":
    main()
