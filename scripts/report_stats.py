#!/usr/bin/env python3
"""Per-throw figures of `mts-sim run` reports (report.json), as BENCHMARKS.md quotes them.

    scripts/report_stats.py OUT_DIR [OUT_DIR ...] [--count PHRASE] [--grasps]

For each run directory: four-throw successes; the world's exit error of the first throw and of
later throws and the entry error (mm, in the wound's plane, against the intended bite points:
median, p90, how many past 2 mm); the sideways cut per throw (mm^2, median / p90 / max) and the
torn throws; the world's first failure of each failed trial. With `--count PHRASE`, how many of
the state machine's transitions give a reason containing PHRASE, by throw (e.g. "as the left jaw
closed" for the second-grip re-grasps). With `--grasps`: the left arm's grasps at N_T against
their aim (`grasp_aims`: each trial's first one and the later ones, mm and degrees), the looks
at the needle that aimed them against the belief (perception samples of `s3 grasp/close`), and
the arms' refusals of the task's goals (failures naming "IK did not converge": trials, count,
range of the errors). Standard library only.
"""
import re
import json
import sys
from collections import Counter


def pct(xs, q):
    """Percentile with linear interpolation (numpy's default)."""
    xs = sorted(xs)
    if not xs:
        return float("nan")
    k = (len(xs) - 1) * q / 100.0
    lo = int(k)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def planar_mm(a, b):
    return 1e3 * ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5


def summary(name, xs, limit=None):
    if not xs:
        return f"{name} -"
    s = f"{name} med {pct(xs, 50):.2f} p90 {pct(xs, 90):.2f}"
    if limit is not None:
        s += f" >{limit:g}: {sum(x > limit for x in xs)}/{len(xs)}"
    return s


def grasp_stats(trials):
    """The `--grasps` lines of one run (see the module docs)."""
    first, later = [], []
    for t in trials:
        s3 = [a for a in t.get("grasp_aims", [])
              if a["arm"] == "left" and a["state"].startswith("s3 grasp/release")]
        for k, a in enumerate(s3):
            (first if k == 0 else later).append(a["aim_error"])
    out = []
    for name, v in (("first N_T grasp", first), ("later N_T grasps", later)):
        out.append(summary(f"{name} n={len(v)} mm", [1e3 * p for p, _ in v]) + " | "
                   + summary("deg", [r * 57.29578 for _, r in v]))
    looks = [p for t in trials for p in t["perception"]
             if p["state"].startswith("s3 grasp/close")]
    if looks:
        better = sum(p["estimate_tip_error"] < p["belief_tip_error"] for p in looks)
        out.append(summary(f"S3 looks n={len(looks)}: estimate tip mm",
                           [1e3 * p["estimate_tip_error"] for p in looks]) + " | "
                   + summary("belief tip mm", [1e3 * p["belief_tip_error"] for p in looks])
                   + f" | estimate better in {better}/{len(looks)}")
    refused, errs = set(), []
    for t in trials:
        for th in t["task"]["throws"]:
            for f in th["failures"]:
                arm = f["cause"].get("Arm") if isinstance(f["cause"], dict) else None
                m = arm and re.search(r"position error ([0-9.e+-]+) m, rotation error "
                                      r"([0-9.e+-]+) rad", arm["message"])
                if m:
                    refused.add(t["seed"])
                    errs.append((1e3 * float(m.group(1)), float(m.group(2)) * 57.29578))
    if errs:
        out.append(f"IK refusals: {len(errs)} in {len(refused)} trials, "
                   f"{min(e[0] for e in errs):.2f}-{max(e[0] for e in errs):.2f} mm / "
                   f"{min(e[1] for e in errs):.2f}-{max(e[1] for e in errs):.2f} deg")
    return out


def main(argv):
    grasps = "--grasps" in argv
    argv = [a for a in argv if a != "--grasps"]
    phrase = None
    if "--count" in argv:
        i = argv.index("--count")
        phrase = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    if not argv:
        sys.exit(__doc__)
    for d in argv:
        trials = json.load(open(f"{d}/report.json"))["trials"]
        exit0, exits, entries, cut, torn = [], [], [], [], 0
        for t in trials:
            for k, w in enumerate(t["world_throws"]):
                target = w.get("target")
                if not target or not w.get("exit") or not w.get("entry"):
                    continue
                e = planar_mm(w["exit"]["point"], target["exit"])
                (exit0 if k == 0 else exits).append(e)
                entries.append(planar_mm(w["entry"]["point"], target["entry"]))
                cut.append(w["lateral_cut_area"] * 1e6)
                torn += bool(w["torn"])
        ok = sum(t["success"] for t in trials)
        print(f"{d}: four-throw {ok}/{len(trials)}")
        print("  " + " | ".join([summary("exit0", exit0, 2), summary("exit1+", exits, 2),
                                 summary("entry", entries, 2)]))
        if cut:
            print(f"  cut mm2 med {pct(cut, 50):.2f} p90 {pct(cut, 90):.2f} max {max(cut):.2f}"
                  f", torn {torn} of {len(cut)} throws")
        for t in trials:
            if t["success"]:
                continue
            failed = [w for w in t["world_outcomes"] if w != "Succeeded"]
            first = json.dumps(failed[0]) if failed else f"FSM {t['fsm_failure_mode']}"
            print(f"  seed {t['seed']}: {t['throws_completed']} throws, first failure {first}")
        if phrase:
            by = Counter(x["throw"] for t in trials for x in t["task"]["transitions"]
                         if phrase in x["reason"])
            print(f"  transitions with {phrase!r}: {sum(by.values())}, by throw {dict(sorted(by.items()))}")
        if grasps:
            for line in grasp_stats(trials):
                print("  " + line)


if __name__ == "__main__":
    main(sys.argv[1:])
