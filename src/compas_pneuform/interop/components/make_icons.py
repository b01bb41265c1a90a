"""Draw the 24x24 ``icon.png`` of every component folder next to this script.

Run ``python src/compas_pneuform/interop/components/make_icons.py`` after adding a component; the icons are committed.
Each icon is a small inflated arch (the membrane) in the component's colour with a glyph.
"""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))

#: folder -> (colour, glyph)
ICONS = {
    "Pf_Scene": ("#4c72b0", "S"),
    "Pf_Fit": ("#55a868", "q"),
    "Pf_Simulate": ("#c44e52", "p"),
    "Pf_Materialise": ("#8172b2", "t"),
    "Pf_Group": ("#ccb974", "k"),
    "Pf_Deviation": ("#dd8452", "d"),
}


def draw(path, colour, glyph):
    fig = plt.figure(figsize=(1, 1), dpi=24)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 24)
    ax.set_ylim(0, 24)
    ax.axis("off")
    x = np.linspace(2, 22, 60)
    y = 2 + 20 * np.sin(np.pi * (x - 2) / 20) ** 0.6
    ax.fill_between(x, 2, y, color=colour, alpha=0.9, linewidth=0)
    ax.plot([0, 24], [2, 2], color="#333333", linewidth=3)
    ax.text(12, 10, glyph, ha="center", va="center", color="white", fontsize=40, fontweight="bold")
    fig.savefig(path, dpi=24, transparent=True)
    plt.close(fig)


def main():
    for folder, (colour, glyph) in ICONS.items():
        path = os.path.join(HERE, folder)
        if os.path.isdir(path):
            draw(os.path.join(path, "icon.png"), colour, glyph)
            print(path)


if __name__ == "__main__":
    main()
