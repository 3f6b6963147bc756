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
    characters = sum(max(len(row[column]) for row in rows + [header]) for column in range(len(header)))
    figure, axes = plt.subplots(figsize=(max(6.0, 0.085 * characters + 0.4 * len(header)), 0.32 * (len(rows) + 3)))
    axes.axis("off")
    table = axes.table(cellText=rows, colLabels=header, loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.auto_set_column_width(list(range(len(header))))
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
