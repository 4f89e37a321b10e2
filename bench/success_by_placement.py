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
episodes carried it above the target's top and how close to the target's centre, and where the
object was last let go (`released_at_m`: its centre minus the target's at the latest opening of
the gripper while it held the object): the median horizontal offset from the target's centre,
the mean offset per axis, and the least-squares slopes of the release point (the target's start
plus the offset) per axis against the target's start (1: the carry goes to the target wherever
it is; 0: it ignores the target) and against the carried object's own start (1: it is put down
at a fixed offset from where it was picked up). From the reports' chunk logs (`chunk_log`, the
simulator's progress after each chunk): after which chunk the fingers first held the object, in
the episodes that succeeded and in those that grasped and failed, and of the latter how many
still held it at their end and how high it was then (`held_now`, `rise_m`), so a grasp that came
too late reads apart from one that was lost. Standard library only. An episode without
`objects_start_m` (a report from before the drive kept it) is counted under "unknown".
"""

import argparse
import json
import math
import sys


def start_xy(episode, index=0):
    """The start (x, y) in metres of the task's object `index` (0: the carried one), from
    `objects_start_m`; None if absent."""
    starts = episode.get("objects_start_m")
    if not isinstance(starts, list) or len(starts) <= index or not isinstance(starts[index], list):
        return None
    xy = starts[index][:2]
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


def slopes_of(pairs):
    """(pairs, slope x, slope y) of least-squares lines, with an intercept, through
    (start, reached) pairs of (x, y) points; None with fewer than 3 pairs or no spread."""
    if len(pairs) < 3:
        return None
    slopes = []
    for axis in range(2):
        xs = [p[0][axis] for p in pairs]
        hs = [p[1][axis] for p in pairs]
        mean_x, mean_h = sum(xs) / len(xs), sum(hs) / len(hs)
        var = sum((x - mean_x) ** 2 for x in xs)
        # Starts that differ by rounding only (under 0.01 mm apart) have no spread.
        if var <= 1e-10 * len(xs):
            return None
        slopes.append(sum((x - mean_x) * (h - mean_h) for x, h in zip(xs, hs)) / var)
    return len(pairs), slopes[0], slopes[1]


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
    return slopes_of(pairs)


def released_at(progress):
    """`released_at_m` as a horizontal (dx, dy) in metres, or None."""
    offset = progress.get("released_at_m")
    if not isinstance(offset, list) or len(offset) < 2:
        return None
    if not all(isinstance(v, (int, float)) for v in offset[:2]):
        return None
    return offset[0], offset[1]


def releases(episodes):
    """For a task with a target: (episodes that let the object go after a grasp, median
    horizontal offset of the object's centre from the target's in cm, mean offset (x, y) in cm,
    the release point's slopes against the target's start and against the carried object's
    start, each as `slopes_of` gives them or None); None when no episode let go."""
    offsets, pairs, own = [], [], []
    for e in episodes:
        progress = e.get("progress")
        offset = released_at(progress) if isinstance(progress, dict) else None
        if offset is None:
            continue
        offsets.append(offset)
        target = start_xy(e, 1)
        if target is not None:
            released = [target[i] + offset[i] for i in range(2)]
            pairs.append((target, released))
            carried = start_xy(e)
            if carried is not None:
                own.append((carried, released))
    if not offsets:
        return None
    apart = sorted(math.hypot(dx, dy) for dx, dy in offsets)
    mean = [100 * sum(o[i] for o in offsets) / len(offsets) for i in range(2)]
    return len(offsets), 100 * apart[len(apart) // 2], mean, slopes_of(pairs), slopes_of(own)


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


def first_held_chunk(episode):
    """The 1-based chunk after which the episode's progress first says grasped (None: no chunk
    log, or never)."""
    for i, entry in enumerate(episode.get("chunk_log") or []):
        progress = entry.get("progress") if isinstance(entry, dict) else None
        if isinstance(progress, dict) and progress.get("grasped"):
            return i + 1
    return None


def median(values):
    values = sorted(values)
    return values[len(values) // 2] if values else None


def grasp_timing(episodes):
    """From the chunk logs: (median first-held chunk of the successes and their count, the same
    for the failed grasps, the failed grasps with a log, how many of those held the object at
    their end, the median rise at the end in cm); None when no episode has a chunk log."""
    logged = [e for e in episodes if e.get("chunk_log")]
    if not logged:
        return None
    won = [c for e in logged if e.get("succeeded") and (c := first_held_chunk(e)) is not None]
    lost = [e for e in logged if not e.get("succeeded") and first_held_chunk(e) is not None]
    ends = [e["chunk_log"][-1].get("progress") for e in lost]
    ends = [p for p in ends if isinstance(p, dict)]
    held = sum(1 for p in ends if p.get("held_now") is True)
    rises = [100 * p["rise_m"] for p in ends if isinstance(p.get("rise_m"), (int, float))]
    return (median(won), len(won), median([first_held_chunk(e) for e in lost]), len(lost),
            held, median(rises))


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
        timing = grasp_timing(report.get("episodes", []))
        if timing is not None:
            won, n_won, lost, n_lost, held, rise_cm = timing
            text = (f"First held (from the chunk logs): after chunk {won} (median) in the "
                    f"{n_won} successes" if n_won else "First held (from the chunk logs): no success")
            if n_lost:
                text += (f"; after chunk {lost} in the {n_lost} that grasped and failed, of "
                         f"which {held} still held the object at their end")
                if rise_cm is not None:
                    text += f", the object then {rise_cm:.1f} cm above its start (median)"
            print(text + ".")
            print()
        let_go = releases(report.get("episodes", []))
        if let_go is not None:
            count, median_cm, mean_cm, place, own = let_go
            slope = lambda s: f"{round(s[1], 2) + 0.0:.2f} in x, {round(s[2], 2) + 0.0:.2f} in y"
            slope_text = "" if place is None else (
                f"; the release point against where the target started: slope {slope(place)} "
                f"over {place[0]} episodes (1: the carry goes to the target; 0: it ignores the "
                f"target)")
            if own is not None:
                slope_text += (
                    f"; against where the carried object started: {slope(own)} (1: it is put "
                    f"down at a fixed offset from where it was picked up)")
            print(f"Let go after a grasp (the last time): {count} episodes; the object's "
                  f"centre a median {median_cm:.1f} cm from the target's, on average "
                  f"{mean_cm[0]:+.1f} cm in x and {mean_cm[1]:+.1f} cm in y{slope_text}.")
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
