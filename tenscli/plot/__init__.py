"""Figures of tenscli artifacts (``tenscli plot``): one file per figure, named after what it shows.

The figures of each stage are registered in ``tenscli.plot.<stage>``
(:mod:`tenscli.plot.registry` says how to add one). Figure functions take plain
arrays and return a :class:`matplotlib.figure.Figure`, made without pyplot, so
plotting is headless and a notebook can call them directly::

    from tenscli.plot import make_figures, plot_artifact
    figures = make_figures("build/plan.h5")          # {"plan_forces": Figure, ...}
    paths = plot_artifact("build/plan.h5", "build/figures", "svg")

Still images are written as PNG, SVG or PDF, animations as GIF.
"""

from __future__ import annotations

from pathlib import Path

from tenscli.errors import ArtifactError
from tenscli.plot.registry import (
    COMPARISONS,
    FIGURES,
    Animation,
    Entry,
    Source,
    comparison,
    figure,
    load_stage,
)

FORMATS = ("png", "svg", "pdf")
DPI = 150
NO_DATES = {"png": {"Software": None}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}  # same data, same bytes

__all__ = ["FORMATS", "Animation", "Entry", "Source", "comparison", "default_output_dir", "entries", "figure",
           "make_comparison", "make_figures", "plot_artifact", "plot_artifacts"]


def _source(artifact) -> Source:
    from tenscli.artifacts import Artifact, read_artifact

    return Source(artifact if isinstance(artifact, Artifact) else read_artifact(artifact))


def entries(stage: str, *, several: bool = False) -> dict[str, Entry]:
    """The registered figures of ``stage`` (of several artifacts together with ``several``)."""
    load_stage(stage)
    return dict((COMPARISONS if several else FIGURES).get(stage, {}))


def make_figures(artifact, *, animations: bool = True) -> dict:
    """Every figure of one artifact (a path or a read :class:`~tenscli.artifacts.Artifact`): name -> Figure or Animation.

    Figures the artifact has no data for (no collision check, no control effort) are left out.
    """
    src = _source(artifact)
    table = entries(src.stage)
    if not table:
        raise ArtifactError(f"{src.artifact.path}: no figures for '{src.stage}' artifacts yet")
    made = {}
    for name, entry in table.items():
        if entry.animation and not animations:
            continue
        result = entry.make(src)
        if result is not None:
            made[name] = result
    return made


def make_comparison(artifacts) -> dict:
    """Figures of several artifacts of one stage together (e.g. feedforward and feedback runs): name -> Figure."""
    srcs = [_source(a) for a in artifacts]
    stages = sorted({s.stage for s in srcs})
    if len(stages) != 1:
        raise ArtifactError("artifacts of different stages cannot be plotted together: "
                            + ", ".join(f"{s.artifact.path} is '{s.stage}'" for s in srcs))
    table = entries(stages[0], several=True)
    if not table:
        raise ArtifactError(f"{srcs[0].artifact.path}: '{stages[0]}' artifacts cannot be plotted together; "
                            "give one at a time")
    made = {}
    for name, entry in table.items():
        result = entry.make(srcs)
        if result is not None:
            made[name] = result
    return made


def default_output_dir(paths) -> Path:
    """``build/plan_figures/`` for ``build/plan.h5``; ``build/ff_vs_fb_figures/`` for two artifacts."""
    paths = [Path(p) for p in paths]
    return paths[0].parent / ("_vs_".join(p.stem for p in paths) + "_figures")


def _save(figures: dict, out_dir: Path, fmt: str) -> list[Path]:
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got '{fmt}'")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ArtifactError(f"{out_dir}: cannot create the output directory: {exc.strerror or exc}") from None
    written = []
    for name, fig in figures.items():
        path = out_dir / f"{name}.{'gif' if isinstance(fig, Animation) else fmt}"
        try:
            if isinstance(fig, Animation):
                fig.save(path)
            else:
                fig.savefig(path, dpi=DPI, metadata=NO_DATES[fmt])
        except OSError as exc:
            raise ArtifactError(f"{path}: cannot write the figure: {exc.strerror or exc}") from None
        written.append(path)
    return written


def plot_artifact(path, out_dir=None, fmt: str = "png", *, animations: bool = True) -> list[Path]:
    """Write every figure of the artifact at ``path`` into ``out_dir`` (default beside it); return the files."""
    return _save(make_figures(path, animations=animations), Path(out_dir or default_output_dir([path])), fmt)


def plot_artifacts(paths, out_dir=None, fmt: str = "png") -> list[Path]:
    """Write the figures of several artifacts of one stage together (:func:`make_comparison`); return the files."""
    return _save(make_comparison(paths), Path(out_dir or default_output_dir(paths)), fmt)
