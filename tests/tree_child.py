"""Subprocess of test_resume_tree: trace or resume a bigon tree, SIGKILLing itself at a set moment.

    python tree_child.py PATH trace|resume POINTS BRANCHES

``POINTS > 0``: SIGKILL at the POINTS-th accepted point this process records
(right after that point's row is committed, before anything else: for a special
point that is before its ``special`` row). ``BRANCHES > 0``: SIGKILL once this
process has finished that many branches of the tree (between two children).
"""

import math
import os
import signal
import sys

import rodnet.study as study
from rodnet.scenes import build_scene

TREE = dict(w_over_t=2.0, start_deg=1.0, end_deg=100.0, switch="all")


def main(path, mode, points, branches):
    counts = {"points": 0, "branches": 0}

    def on_point(branch, index):
        counts["points"] += 1
        if points and counts["points"] >= points:
            os.kill(os.getpid(), signal.SIGKILL)

    display = study.Progress.done

    def on_branch(self, branch):
        display(self, branch)
        counts["branches"] += 1
        if branches and counts["branches"] >= branches:
            os.kill(os.getpid(), signal.SIGKILL)

    study.Progress.done = on_branch
    if mode == "trace":
        scene = build_scene("bigon", w_over_t=TREE["w_over_t"])
        study.trace_tree(scene, "gamma", math.radians(TREE["start_deg"]), math.radians(TREE["end_deg"]),
                         path=path, name="main", switch=TREE["switch"], callback=on_point, progress=False)
    else:
        original = study._displays
        study._displays = lambda problem, param, progress, callback: original(problem, param, False, on_point)
        for branch, how in study.resume_file(path, progress=False):
            print(f"{branch.name} {how} {len(branch)} {branch.status}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
