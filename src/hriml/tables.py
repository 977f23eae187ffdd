"""Result tables and figures on the ground floor: every room that writes an ``experiments/`` table uses these.

- :func:`write_table`: ``<stem>.csv`` and ``<stem>.md`` (a title, the table, notes), both written atomically;
- :func:`new_figure`: a :class:`matplotlib.figure.Figure`, not a pyplot figure: library code never imports
  ``matplotlib.pyplot``, never calls ``matplotlib.use`` and keeps no global figure state, so a user's backend
  (an interactive one in a notebook, say) is left as it was;
- :func:`save_figure`: ``fig.savefig`` to a temporary file, then renamed over the target (the format from the
  target's suffix);
- :func:`save_animation`: a :class:`matplotlib.animation.Animation` as a GIF (Pillow; no ffmpeg), atomically.

Hand-written: pandas / matplotlib formatting of this project's results.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from hriml.files import atomic_path, atomic_write, atomic_write_text

if TYPE_CHECKING:
    from matplotlib.animation import Animation  # annotations only: matplotlib is imported where a figure is drawn
    from matplotlib.figure import Figure  # annotations only

__all__ = ["new_figure", "save_animation", "save_figure", "write_table"]


def write_table(df: pd.DataFrame, out: Path, stem: str, title: str, notes: list[str] | None = None,
                floatfmt: str = ".4g") -> None:
    """``<stem>.csv`` and ``<stem>.md`` (a title, the table, notes), both written atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / f"{stem}.csv", df.to_csv(index=False))
    md = [f"# {title}", "", df.to_markdown(index=False, floatfmt=floatfmt), ""]
    md += [f"- {n}" for n in (notes or [])]
    atomic_write_text(out / f"{stem}.md", "\n".join(md) + "\n")


def new_figure(figsize: tuple[float, float], **kwargs) -> Figure:
    """A new :class:`~matplotlib.figure.Figure` of ``figsize`` inches (no pyplot, no backend switch).

    Draw on it with ``fig.subplots(...)`` / ``fig.add_subplot(...)`` and write it with :func:`save_figure`;
    nothing global holds it, so it is freed with its last reference (no ``plt.close``).
    """
    from matplotlib.figure import Figure  # figures only: the runtime and the tests that draw nothing never import it

    return Figure(figsize=figsize, **kwargs)


def save_figure(fig: Figure, path: str | Path, **savefig_kwargs) -> Path:
    """``fig.savefig(path, **savefig_kwargs)`` written atomically (temporary file, then rename); returns ``path``.

    The format is the suffix of ``path`` (``.png`` when it has none) unless ``format=`` is given. The folder is
    created if needed.
    """
    path = Path(path)
    savefig_kwargs.setdefault("format", path.suffix.lstrip(".") or "png")  # the temporary file's suffix is .tmp
    atomic_write(path, lambda tmp: fig.savefig(tmp, **savefig_kwargs))
    return path


def save_animation(anim: Animation, path: str | Path, fps: float, dpi: float | None = None) -> Path:
    """``anim`` as a GIF at ``fps`` frames per second (:class:`~matplotlib.animation.PillowWriter`), written
    atomically; returns ``path``.

    Pillow picks the format by the file's suffix, so the frames go to ``<name>.gif`` in a temporary folder
    beside ``path`` first, which then takes the place of :func:`~hriml.files.atomic_path`'s temporary file.
    """
    from matplotlib.animation import PillowWriter  # animations only: Pillow writes the GIF, no ffmpeg needed

    path = Path(path)
    with atomic_path(path) as tmp, tempfile.TemporaryDirectory(dir=tmp.parent, prefix=f".{path.name}.") as folder:
        gif = Path(folder) / f"{path.stem}.gif"
        anim.save(gif, writer=PillowWriter(fps=fps), dpi=dpi)
        os.replace(gif, tmp)
    return path
