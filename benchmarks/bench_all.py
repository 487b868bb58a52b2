"""All speed figures in one table: the same as ``apf-mj bench`` (see apf_mj/bench.py).

.venv/bin/python benchmarks/bench_all.py [--json] [--repeats 3] [--sweep-episodes 20]
"""

import sys

import apf_mj  # noqa: F401
from apf_mj.bench import main

if __name__ == "__main__":
    sys.exit(main())
