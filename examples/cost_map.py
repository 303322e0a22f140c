"""Cost maps (the paper's Fig. 9): mean H over a grid of object positions, and the left/right choice.

Run: python examples/cost_map.py [--grid N] [--figure map.png]

Learns sugar_left and sugar_right, fills an N × N grid of sugar positions for each (all contexts in
one compiled batch), and prints where the controller with the lower H switches from one arm to the
other.
"""

import argparse

import numpy as np

from pbdqp import Robot, learn
from pbdqp.scenes import load
from pbdqp.scenes.maps import boundary_y, cost_map, selection


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=15)
    parser.add_argument("--figure", help="save the selection map here")
    args = parser.parse_args(argv)
    robot = Robot.hoap2()
    left, right = load("sugar_left"), load("sugar_right")
    region = left.scene | {"map": left.scene["map"]}
    H_left = cost_map(learn(left.demos), robot, region, n=args.grid, progress=False)
    H_right = cost_map(learn(right.demos), robot, right.scene | {"map": left.scene["map"]}, n=args.grid, progress=False)
    left_better = selection(H_left, H_right)
    b = boundary_y(H_left.xs, H_left.ys, left_better)
    print(f"{args.grid} × {args.grid} map: the left arm is chosen at {100 * left_better.mean():.0f} % of the positions; "
          f"boundary at y = {1e3 * np.nanmean(b):+.1f} mm on average")
    if args.figure:
        from pbdqp.viz import figures

        fig = figures.plot_selection_map(H_left.xs, H_left.ys, left_better)
        fig.savefig(args.figure, dpi=110)


if __name__ == "__main__":
    main()
