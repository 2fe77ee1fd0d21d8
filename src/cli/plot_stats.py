# flipsim plot: PNG plots of a run's stats.csv (embedded in the flipsim binary, run by
# `flipsim plot OUT_DIR`, which has already checked the CSV's shape and numbers).
# Usage: python3 -c <this script> STATS_CSV PLOTS_DIR WIDTH HEIGHT
import csv
import os
import sys

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as e:
    print(e, file=sys.stderr)
    sys.exit(3)

stats_path, plots_dir, width, height = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
with open(stats_path, newline="") as f:
    rows = list(csv.reader(f))
header, data = rows[0], [[float(x) for x in r] for r in rows[1:] if r]
col = {name: [r[i] for r in data] for i, name in enumerate(header)}
t = col["time"]
DPI = 100


def save(fig, name):
    # Written beside the target and renamed, so a plot is never half written.
    path = os.path.join(plots_dir, name)
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=DPI)
    plt.close(fig)
    os.replace(tmp, path)


def line_plot(name, y, ylabel, title, fmt="-"):
    fig, ax = plt.subplots(figsize=(width / DPI, height / DPI))
    ax.plot(t, y, fmt, color="#1f77b4", linewidth=1.6, markersize=3)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save(fig, name)


v0 = col["liquid_volume"][0]
if v0 != 0:
    line_plot("volume.png", [100.0 * (v / v0 - 1.0) for v in col["liquid_volume"]],
              "liquid volume change since frame 0 (%)", "Liquid volume relative to frame 0")
else:
    line_plot("volume.png", col["liquid_volume"], "liquid volume (m³)", "Liquid volume (frame 0 has none)")
line_plot("kinetic_energy.png", col["kinetic_energy"], "kinetic energy (J)", "Kinetic energy of the liquid")
line_plot("max_speed.png", col["max_speed"], "max speed (m/s)", "Largest particle speed")
line_plot("max_divergence.png", col["max_divergence"], "max |∇·u| after projection (1/s)", "Largest divergence after projection")
line_plot("pressure_iterations.png", col["pressure_iterations"], "PCG iterations (largest of the frame's substeps)",
          "Pressure solve iterations", fmt="-o")

# Time per stage, stacked per frame: every ms_* column (the solver's stages, then the outputs).
stages = [h for h in header if h.startswith("ms_")]
fig, ax = plt.subplots(figsize=(width / DPI, height / DPI))
frames = col["frame"]
cmap = plt.get_cmap("tab20")
bottom = [0.0] * len(frames)
for k, s in enumerate(stages):
    y = col[s]
    ax.bar(frames, y, bottom=bottom, width=0.9, color=cmap(k % 20), label=s[3:], linewidth=0)
    bottom = [b + v for b, v in zip(bottom, y)]
ax.set_xlabel("frame")
ax.set_ylabel("wall time per frame (ms)")
ax.set_title("Time per stage, stacked")
ax.grid(True, axis="y", alpha=0.3)
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
fig.tight_layout()
save(fig, "stage_times.png")
print("\n".join(os.path.join(plots_dir, n) for n in
                ("volume.png", "kinetic_energy.png", "max_speed.png", "max_divergence.png",
                 "pressure_iterations.png", "stage_times.png")))
