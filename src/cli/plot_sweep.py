# `flipsim sweep --collect DIR --plot`: per varied key, the runs' final volume drift, kinetic
# energy and wall time against its values, from DIR/summary.csv (argv: summary, plots folder,
# the varied keys). Exit 3 without matplotlib.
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

summary, out, keys = sys.argv[1], sys.argv[2], sys.argv[3:]
rows = list(csv.DictReader(open(summary, newline="")))


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def safe(name):
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


panels = [("volume_drift", "final volume drift (%)", 100.0),
          ("kinetic_energy", "final kinetic energy (J)", 1.0),
          ("total_wall_seconds", "simulation wall time (s)", 1.0)]
for key in keys:
    values = []
    for r in rows:
        if r.get(key) not in values:
            values.append(r.get(key))
    numeric = all(number(v) is not None for v in values)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), dpi=100)
    others = [k for k in keys if k != key]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in others), []).append(r)
    for ax, (col, label, scale) in zip(axes, panels):
        for group, members in sorted(groups.items()):
            pts = []
            for r in members:
                y = number(r.get(col))
                if y is None:
                    continue
                x = number(r[key]) if numeric else values.index(r[key])
                pts.append((x, y * scale))
            pts.sort()
            name = ", ".join("%s=%s" % (k.split(".")[-1], v) for k, v in zip(others, group)) or None
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=name)
        if not numeric:
            ax.set_xticks(range(len(values)))
            ax.set_xticklabels(values, rotation=30, ha="right")
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    if others:
        axes[0].legend(fontsize=8)
    fig.suptitle("sweep over %s (%d runs)" % (key, len(rows)))
    fig.tight_layout()
    path = os.path.join(out, "sweep_%s.png" % safe(key))
    fig.savefig(path)
    plt.close(fig)
    print("  " + path)
