#!/usr/bin/python3
"""Plots Voxcast benchmark JSON as run time against error.

  plot_bench.py sweep BENCH.json OUT.png     # `voxcast bench --sweep` output
  plot_bench.py peer PEER.json OUT.png       # vx_cpu_peer_bench output (ours against VTK)

Uses Debian's python3-matplotlib (installed by scripts/setup.sh); no display needed.
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_sweep(data, out):
    sweep = data["sweep"]
    scenes = sorted({(r["tf"], r["shade"]) for r in sweep})
    fig, axes = plt.subplots(1, len(scenes), figsize=(5 * len(scenes), 4.2), squeeze=False)
    for ax, (tf, shade) in zip(axes[0], scenes):
        rows = [r for r in sweep if r["tf"] == tf and r["shade"] == shade]
        groups = {}
        for r in rows:
            if r["variant"] == "step":
                key = "pre-integrated" if r["preintegrate"] else "plain sampling"
            elif r["variant"] == "noskip":
                key = "no skipping (step 0.5)"
            else:
                key = "ERT (step 0.5)"
            if "sampler" in r:  # the GPU sweep: one curve per sampler (and gradient source)
                key = f"{r['sampler']}{', gradient volume' if r.get('gradient') == 'volume' else ''}: {key}"
            groups.setdefault(key, []).append(r)
        for key, rs in groups.items():
            # Median over views per setting.
            by = {}
            for r in rs:
                by.setdefault((r["step"], r["ert"], r["skip"]), []).append(r)
            pts = []
            for (step, ert, _), g in sorted(by.items()):
                t = sorted(x["medianMs"] for x in g)[len(g) // 2]
                e = sorted(x["rmse"] for x in g)[len(g) // 2]
                pts.append((t, e, step, ert))
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=key)
            for t, e, step, ert in pts:
                label = f"Δ{step:g}" if key in ("pre-integrated", "plain sampling") else (f"ert {ert:g}" if "ERT" in key else "")
                if label:
                    ax.annotate(label, (t, e), fontsize=7, textcoords="offset points", xytext=(3, 3))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("frame time, ms (median)")
        ax.set_ylabel("RMSE against float64 Δ/16")
        ax.set_title(f"{tf}{' shaded' if shade else ''}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    m = data.get("machine", {})
    who = m.get("gpu") or f"{m.get('cpu', '')}, {m.get('threads', '?')} threads"
    fig.suptitle(f"voxcast bench --sweep: {who}, {data.get('date', '')}")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_peer(data, out):
    scenes = data["scenes"]
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.6 * len(scenes), 4.2), squeeze=False)
    for ax, s in zip(axes[0], scenes):
        for pre in (True, False):
            rows = sorted((r for r in s["ours"] if r["preintegrate"] == pre), key=lambda r: r["step"])
            ax.plot([r["medianMs"] for r in rows], [r["rmse"] for r in rows], "o-",
                    label="Voxcast CPU" + (" pre-integrated" if pre else ""))
        rows = sorted(s["vtk"], key=lambda r: r["stepVoxels"])
        ax.plot([r["medianMs"] for r in rows], [r["rmse"] for r in rows], "s--", label="VTK fixed-point")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("frame time, ms (median, wall clock)")
        ax.set_ylabel("RMSE (8-bit) against own converged render")
        ax.set_title(s["name"])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"CPU peer benchmark, {data['size']}², {data['threads']} threads, volume {data['volume']['dims']}")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main():
    if len(sys.argv) != 4 or sys.argv[1] not in ("sweep", "peer"):
        sys.exit(__doc__)
    with open(sys.argv[2]) as f:
        data = json.load(f)
    (plot_sweep if sys.argv[1] == "sweep" else plot_peer)(data, sys.argv[3])


if __name__ == "__main__":
    main()
