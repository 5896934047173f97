"""Accuracy benchmark (issue 13): ATE against dead reckoning, map scores, loop closure on loop5.

    python benchmarks/bench_accuracy.py [--loop5 loop5.log] [--seeds 1,2,3,4,5] [--full]
                                        [--courses assault,long_loop] [--set group.name=value]
                                        [--json out.json]

Same as `fastmap bench --accuracy`. Prints a table and one line per target, met or MISSED.
The default suite takes about half an hour on one core; --full runs the whole grid.
"""

from __future__ import annotations

import sys

from fastmap_cli.cli import main

if __name__ == "__main__":
    main(["bench", "--accuracy", *sys.argv[1:]])
