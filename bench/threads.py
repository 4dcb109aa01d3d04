#!/usr/bin/env python3
"""One thread against two, for one or more sealdem binaries, in interleaved rounds.

    bench/threads.py [--case dilute] [--particles 20000] [--steps 2000] [--rounds 6] BIN...

Each round runs every binary once with `sealdem bench --threads 1,2 --json` (the same
settled or initial state for both counts), binaries in turn, so that a slow spell of a
shared machine hits all of them alike. Prints, per binary, the median and the best
particle-steps per second on one and two threads, and the speed-up from the medians and
from the bests (on a shared virtual machine the bests are the less disturbed figures),
with the medians of the stage seconds on two threads.

With --pair, each round also runs two one-thread benches of the first binary at the same
time, as separate processes: their summed speed over one alone is what the machine's two
cores give this workload without any sharing of data between threads, a ceiling for the
speed-up of one process on two threads.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="dilute")
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--pair", action="store_true")
    ap.add_argument("bins", nargs="+")
    a = ap.parse_args()
    runs = {b: {1: [], 2: [], "stages1": [], "stages2": []} for b in a.bins}
    pair = []
    def cmd(b, threads):
        return [b, "bench", "--case", a.case, "--particles", str(a.particles),
                "--steps", str(a.steps), "--threads", threads, "--json"]
    for r in range(a.rounds):
        if a.pair:
            procs = [subprocess.Popen(cmd(a.bins[0], "1"), stdout=subprocess.PIPE, text=True)
                     for _ in range(2)]
            speeds = [json.loads(p.communicate()[0])["runs"][0]["particle_steps_per_second"]
                      for p in procs]
            alone = json.loads(subprocess.run(cmd(a.bins[0], "1"), check=True, capture_output=True,
                                              text=True).stdout)["runs"][0]["particle_steps_per_second"]
            pair.append((speeds, alone))
            print(f"round {r + 1} pair: {speeds[0]:.3e} + {speeds[1]:.3e} together, "
                  f"{alone:.3e} alone", file=sys.stderr)
        for b in a.bins:
            out = subprocess.run(cmd(b, "1,2"), check=True, capture_output=True,
                                 text=True).stdout
            d = json.loads(out)
            for run in d["runs"]:
                t = run["threads"]
                runs[b][t].append(run["particle_steps_per_second"])
                runs[b]["stages%d" % t].append(run["stage_seconds"])
            print(f"round {r + 1} {os.path.basename(b)}: 1 thread "
                  f"{runs[b][1][-1]:.3e}, 2 threads {runs[b][2][-1]:.3e}", file=sys.stderr)
    print(f"# {a.case}, {a.particles} particles, {a.steps} steps, {a.rounds} rounds, "
          f"load average at the end {os.getloadavg()[0]:.2f}")
    print("| binary | 1 thread, median (best) | 2 threads, median (best) | 1 → 2, medians (bests) "
          "| 2 threads: neighbour / contacts / integration s (medians) |")
    print("|---|---|---|---|---|")
    for b in a.bins:
        one, two = runs[b][1], runs[b][2]
        m1, m2 = statistics.median(one), statistics.median(two)
        st = {k: statistics.median(s[k] for s in runs[b]["stages2"])
              for k in ("neighbour_s", "contacts_s", "integration_s")}
        print(f"| {b} | {m1:.3e} ({max(one):.3e}) | {m2:.3e} ({max(two):.3e}) | "
              f"{m2 / m1:.2f}× ({max(two) / max(one):.2f}×) | "
              f"{st['neighbour_s']:.3f} / {st['contacts_s']:.3f} / {st['integration_s']:.3f} |")
    if pair:
        ratios = [sum(sp) / alone for sp, alone in pair]
        print(f"\ntwo one-thread processes of {a.bins[0]} at once: summed speed / one alone = "
              + ", ".join(f"{x:.2f}×" for x in ratios)
              + f" (median {statistics.median(ratios):.2f}×)")


if __name__ == "__main__":
    main()
