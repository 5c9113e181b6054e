"""Families of Class 1 tensegrity structures, as geometry and topology (``tenscli generate``).

Each family is a frozen parameter record (pydantic, unknown keys refused) with a
``build()`` returning the nodes, tendons and bars (0-based) and the lines that say
how the shape was made. Sections and the integrity bound are added by
:mod:`tenscli.generate.stage`, the same way for every family.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydantic import Field

from tenscli.model.base import Strict

#: Upper bound on the bar count of a generated structure (files beyond it are too large to be useful).
MAX_BARS = 100_000


class Geometry(NamedTuple):
    """What a family builds: ``nodes (n, 3)`` [m], ``tendons (n_t, 2)``, ``bars (n_b, 2)``, 0-based."""

    nodes: np.ndarray
    tendons: np.ndarray
    bars: np.ndarray
    notes: tuple[str, ...]
    supports: tuple[tuple[int, tuple[str, ...]], ...] = ()


def prism_twist(n: int) -> float:
    """The stable twist of the regular n-prism [rad]: theta = pi/2 + pi/n, top against bottom.

    With verticals b_i - t_(i-1) it is the only twist at which the prism has a state of
    self-stress: the tangential equilibrium of b_i reads cos(theta - pi/n) = 0.
    """
    return np.pi / 2 + np.pi / n


def prism_force_densities(n: int) -> tuple[float, float, float]:
    """Force densities (ring, vertical, bar) of the regular n-prism's self-stress, vertical = 1.

    From the equilibrium of a bottom node b_0: the axial part gives q_bar = -q_vertical; the
    radial part -4 r q_ring sin^2(pi/n) + 2 r q_vertical sin(pi/n) sin(theta - pi/n) = 0 with
    theta - pi/n = pi/2 gives q_ring = q_vertical / (2 sin(pi/n)).
    """
    return 1.0 / (2.0 * np.sin(np.pi / n)), 1.0, -1.0


def _ring(n: int, radius: float, z: float, phase: float) -> np.ndarray:
    a = phase + 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)])


class Family(Strict):
    """Material, sections and integrity, the same for every family (steel, as the shipped structures)."""

    tendon_radius: float = Field(1e-3, gt=0, le=1.0, description="Tendon radius r_t [m].")
    bar_radius: float | None = Field(None, gt=0, le=10.0, description=(
        "Bar tube outer radius [m]; default: sized so that no bar exceeds half its allowed force "
        "(buckling 3.13, yield 3.14), rounded up to 0.1 mm."))
    bar_inner_ratio: float = Field(0.7, ge=0, lt=1, description="Inner over outer radius of the bar tubes [-].")
    alpha: float | None = Field(None, gt=0, le=1e9, description=(
        "Minimum tendon force alpha [N]; default 0.06 of the tendon yield force (Eq. 2.59)."))
    collision: bool = Field(True, description="checks.collision of the file (Section 3.2).")


class Prism(Family):
    """The regular n-prism at its stable twist: nodes 1..n the bottom ring b_i, n+1..2n the top ring t_i."""

    n: int = Field(3, ge=3, le=MAX_BARS, description="Number of bars (n >= 3).")
    radius: float = Field(0.15, gt=0, le=1e4, description="Radius of both rings [m].")
    height: float = Field(0.30, gt=0, le=1e4, description="Height of the top ring above the bottom ring [m].")

    def build(self) -> Geometry:
        n = self.n
        theta = prism_twist(n)
        nodes = np.vstack([_ring(n, self.radius, 0.0, 0.0), _ring(n, self.radius, self.height, theta)])
        i = np.arange(n)
        tendons = np.vstack([np.column_stack([i, (i + 1) % n]),            # bottom ring
                             np.column_stack([n + i, n + (i + 1) % n]),    # top ring
                             np.column_stack([i, n + (i - 1) % n])])       # verticals b_i - t_(i-1)
        bars = np.column_stack([i, n + i])
        q_ring, q_vertical, q_bar = prism_force_densities(n)
        notes = (f"regular {n}-prism: rings of radius {self.radius:g} m, height {self.height:g} m, top ring rotated "
                 f"theta = 90 + 180/{n} degrees (the stable twist); bars b_i - t_i, rings, verticals b_i - t_(i-1)",
                 f"analytic self-stress, force densities ring : vertical : bar = {q_ring:.12g} : {q_vertical:g} : "
                 f"{q_bar:g} (1 / (2 sin(pi/n)) : 1 : -1)")
        return Geometry(nodes, tendons, bars, notes)


FAMILIES: dict[str, type[Family]] = {"prism": Prism}
