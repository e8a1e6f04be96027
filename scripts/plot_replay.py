#!/usr/bin/python3
"""Plots `voxcast replay` JSON like TR fig. 8: the render latencies (p50, p90, p99, max) against the
number of simultaneous clients, and the shares of renders served GOLD (< 67 ms) and SILVER (< 100 ms).

  plot_replay.py REPLAY.json OUT.png

Uses Debian's python3-matplotlib (installed by scripts/setup.sh); no display needed.
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(src, out):
    data = json.load(open(src))
    runs = sorted(data["runs"], key=lambda r: r["clients"])
    n = [r["clients"] for r in runs]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7.5), sharex=True)
    for key, style in (("p50", "o-"), ("p90", "s-"), ("p99", "^-"), ("max", "x:")):
        top.plot(n, [r["latency_ms"][key] for r in runs], style, label=key)
    top.axhline(data.get("gold_ms", 67), color="goldenrod", lw=0.8, ls="--", label="GOLD limit")
    top.axhline(data.get("silver_ms", 100), color="grey", lw=0.8, ls="--", label="SILVER limit")
    top.set_yscale("log")
    top.set_ylabel("render latency (ms)")
    top.legend(fontsize=8)
    top.grid(True, which="both", alpha=0.3)
    bottom.plot(n, [100 * r["gold"] for r in runs], "o-", color="goldenrod", label="GOLD (< 67 ms)")
    bottom.plot(n, [100 * r["silver"] for r in runs], "s-", color="grey", label="SILVER (< 100 ms)")
    bottom.axhline(90, color="goldenrod", lw=0.8, ls=":", label="target: 90 % GOLD")
    bottom.set_ylim(0, 102)
    if len(n) <= 8:
        bottom.set_xticks(n)
    bottom.set_xlabel("simultaneous clients")
    bottom.set_ylabel("renders (%)")
    bottom.legend(fontsize=8)
    bottom.grid(True, alpha=0.3)
    devices = ", ".join(data.get("server_devices", []))
    scheme = data.get("scheme", {}).get("name", "")
    fig.suptitle(f"voxcast replay: {devices}\n{data.get('date', '')}, scheme {scheme}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
