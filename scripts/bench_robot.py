"""One mj_step of a real robot (TIAGo) against one of the testbed's 2-link robot, measured in the same run.

    python scripts/bench_robot.py [--robot tiago] [--steps 1000] [--batches 9]

See mobman_mj/robots/bench.py for the states and the method.
"""

from mobman_mj.robots.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
