#!/usr/bin/env python3
"""Where a policy succeeds: `umr drive --json` reports, grouped by how far the carried object
started from the table's centre.

    bench/success_by_placement.py REPORT.json [REPORT.json ...] [--bands-cm 3,6,10]

For each report (one policy) and each band of the object's start offset (the larger of |x| and
|y| of the task's first object, `objects_start_m` in each episode; the scene places objects in a
square around the world origin, the table's centre), one markdown row: episodes, successes,
grasps, the median closest approach of the grip site to the object in the episodes that never
grasped it, and, of those that closed the gripper without a grasp, how many and how far beside the
object they closed (the median horizontal distance of the grip site from its centre at the first
closing command, `closed_at_m`; the simulator's `progress`). Then, per report, how far the reach
follows the object: over the episodes that closed the gripper, the least-squares slope of where
the grip site was at the first closing (the object's start plus `closed_at_m`, so an object pushed
before the closing counts as a miss) against where the object started, per horizontal axis (1:
the hand goes where the object is; 0: to the same place whatever the placement). For a task
whose object goes onto a target (`over_target_m` in the progress: Stack-on-target), how many
episodes carried it above the target's top and how close to the target's centre. Standard
library only. An episode without
`objects_start_m` (a report from before the drive kept it) is counted under "unknown".
"""

import argparse
import json
import math
import sys


def start_xy(episode):
    """The carried object's start (x, y) in metres, from `objects_start_m`; None if absent."""
    starts = episode.get("objects_start_m")
    if not isinstance(starts, list) or not starts or not isinstance(starts[0], list):
        return None
    xy = starts[0][:2]
    if len(xy) < 2 or not all(isinstance(v, (int, float)) for v in xy):
        return None
    return xy


def offset_cm(episode):
    """The carried object's start offset from the table's centre (max of |x|, |y|), cm."""
    xy = start_xy(episode)
    return None if xy is None else 100.0 * max(abs(xy[0]), abs(xy[1]))


def band_of(offset, edges):
    if offset is None:
        return "unknown"
    low = 0.0
    for edge in edges:
        if offset <= edge:
            return f"{low:g}-{edge:g} cm"
        low = edge
    return f"> {low:g} cm"


def rows(report, edges):
    bands = {}
    for episode in report.get("episodes", []):
        bands.setdefault(band_of(offset_cm(episode), edges), []).append(episode)
    order = [band_of(e - 1e-9, edges) for e in edges] + [f"> {edges[-1]:g} cm", "unknown"]
    for band in order:
        episodes = bands.get(band)
        if not episodes:
            continue
        s = summary(episodes)
        yield (f"| {band} | {len(episodes)} | {s['succeeded']} | {s['grasped']} | "
               f"{s['closest_cm']} | {s['closed_beside']} |")


def closed_at(progress):
    """Whether the progress holds a closing offset (three numbers)."""
    offset = progress.get("closed_at_m")
    return (
        isinstance(offset, list)
        and len(offset) == 3
        and all(isinstance(v, (int, float)) for v in offset)
    )


def summary(episodes):
    """Successes, grasps, episodes reporting progress, the median closest approach (cm, text) of
    those that never grasped, and those that closed without a grasp with the median horizontal
    offset of their first closing (text: "k, d cm"); also what `bench/success_rates.sh`'s table
    row shows."""
    progress = [e["progress"] for e in episodes if isinstance(e.get("progress"), dict)]
    missed = sorted(
        p["closest_m"]
        for p in progress
        if not p.get("grasped") and isinstance(p.get("closest_m"), (int, float))
    )
    beside = sorted(
        math.hypot(p["closed_at_m"][0], p["closed_at_m"][1])
        for p in progress
        if not p.get("grasped") and closed_at(p)
    )
    return {
        "closed_beside": (
            f"{len(beside)}, {100 * beside[len(beside) // 2]:.1f} cm" if beside else "-"
        ),
        "succeeded": sum(1 for e in episodes if e.get("succeeded")),
        "grasped": sum(1 for p in progress if p.get("grasped")),
        "reported": len(progress),
        "closest_cm": f"{100 * missed[len(missed) // 2]:.1f}" if missed else "-",
    }


def reach_slopes(episodes):
    """(episodes, slope x, slope y) of the grip site's position at the first closing against the
    object's start position (least squares with an intercept); None with fewer than 3 episodes
    or no spread of the starts."""
    pairs = []
    for e in episodes:
        progress = e.get("progress")
        start = start_xy(e)
        if start is None or not (isinstance(progress, dict) and closed_at(progress)):
            continue
        pairs.append((start, [start[i] + progress["closed_at_m"][i] for i in range(2)]))
    if len(pairs) < 3:
        return None
    slopes = []
    for axis in range(2):
        xs = [p[0][axis] for p in pairs]
        hs = [p[1][axis] for p in pairs]
        mean_x, mean_h = sum(xs) / len(xs), sum(hs) / len(hs)
        var = sum((x - mean_x) ** 2 for x in xs)
        if var <= 0.0:
            return None
        slopes.append(sum((x - mean_x) * (h - mean_h) for x, h in zip(xs, hs)) / var)
    return len(pairs), slopes[0], slopes[1]


def over_target(episodes):
    """For a task with a target (`progress.over_target_m`, A onto B): (episodes reporting it,
    episodes whose carried object was ever above the target's top, the median of their least
    horizontal distance from the target's centre in cm); None when no episode reports it."""
    progress = [e["progress"] for e in episodes if isinstance(e.get("progress"), dict)]
    reporting = [p for p in progress if "over_target_m" in p]
    if not reporting:
        return None
    over = sorted(
        p["over_target_m"] for p in reporting if isinstance(p["over_target_m"], (int, float))
    )
    median_cm = 100 * over[len(over) // 2] if over else None
    return len(reporting), len(over), median_cm


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("reports", nargs="+")
    parser.add_argument("--bands-cm", default="3,6,10")
    args = parser.parse_args(argv)
    try:
        edges = sorted(float(v) for v in args.bands_cm.split(","))
    except ValueError:
        print(f"--bands-cm {args.bands_cm!r}: not comma-separated numbers", file=sys.stderr)
        return 2
    if not edges or edges[0] <= 0:
        print(f"--bands-cm {args.bands_cm!r}: the edges must be positive", file=sys.stderr)
        return 2
    for path in args.reports:
        try:
            with open(path, encoding="utf-8") as f:
                report = json.load(f)
        except (OSError, json.JSONDecodeError) as error:
            print(f"{path}: {error}", file=sys.stderr)
            return 1
        print(f"{report.get('model', path)}:")
        print()
        print("| object's offset | episodes | succeeded | grasped | "
              "closest approach when never grasped, median (cm) | "
              "closed without a grasp: episodes, median offset at closing |")
        print("|---|---|---|---|---|---|")
        for row in rows(report, edges):
            print(row)
        print()
        slopes = reach_slopes(report.get("episodes", []))
        if slopes is not None:
            # Rounded first, so that a slope of -0.001 reads 0.00, not -0.00.
            count, x, y = slopes[0], round(slopes[1], 2) + 0.0, round(slopes[2], 2) + 0.0
            print(f"Where the gripper first closed against where the object started, over the "
                  f"{count} episodes that closed it: slope {x:.2f} in x, {y:.2f} in y (1: the "
                  f"reach follows the object; 0: the same place whatever the placement).")
            print()
        over = over_target(report.get("episodes", []))
        if over is not None:
            reporting, carried, median_cm = over
            closest = "" if median_cm is None else (
                f"; the least horizontal distance of its centre from the target's, median "
                f"{median_cm:.1f} cm")
            print(f"Carried above the target's top: {carried} of {reporting} episodes{closest}.")
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
