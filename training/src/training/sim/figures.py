"""Tables drawn as PNGs for the docs (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def table_png(header: list[str], rows: list[list[str]], title: str, path: str | Path) -> Path:
    """Draw ``rows`` (strings) under ``header`` with ``title`` into the PNG at ``path``."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    width = max(6.0, 1.3 * len(header) + 0.09 * max(len(r[0]) for r in rows + [header]))
    figure, axes = plt.subplots(figsize=(width, 0.45 * (len(rows) + 2)))
    axes.axis("off")
    table = axes.table(cellText=rows, colLabels=header, loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.scale(1.0, 1.3)
    for (row, column), cell in table.get_celld().items():
        if row == 0:
            cell.set_text_props(weight="bold")
            cell.set_facecolor("#e6e6e6")
        if column == 0:
            cell.set_text_props(ha="left")
    axes.set_title(title, fontsize=10)
    figure.tight_layout()
    figure.savefig(out, dpi=130)
    plt.close(figure)
    return out
