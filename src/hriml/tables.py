"""Result tables and figures on the ground floor: every room that writes an ``experiments/`` table uses these.

- :func:`write_table`: ``<stem>.csv`` and ``<stem>.md`` (a title, the table, notes), both written atomically;
- :func:`pyplot`: ``matplotlib.pyplot`` with the non-interactive Agg backend (figures are files, never windows).

Hand-written: pandas / matplotlib formatting of this project's results.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from hriml.files import atomic_write_text

__all__ = ["pyplot", "write_table"]


def write_table(df: pd.DataFrame, out: Path, stem: str, title: str, notes: list[str] | None = None,
                floatfmt: str = ".4g") -> None:
    """``<stem>.csv`` and ``<stem>.md`` (a title, the table, notes), both written atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / f"{stem}.csv", df.to_csv(index=False))
    md = [f"# {title}", "", df.to_markdown(index=False, floatfmt=floatfmt), ""]
    md += [f"- {n}" for n in (notes or [])]
    atomic_write_text(out / f"{stem}.md", "\n".join(md) + "\n")


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib  # figures only: the runtime and the tests that draw nothing never import it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after the backend is chosen

    return plt
