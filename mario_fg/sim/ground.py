"""Ground height along the walked path: flat floor, flights of stairs and ramps.

The ground is a function of the path arclength ``s`` (m) of the pelvis path; stairs and
ramps are straight (the schedule never turns on them). Heights are in W (m, Z up).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class GroundPiece:
    """A stair flight (``treads`` treads of depth ``tread`` and signed ``riser``) or a ramp
    (``slope`` rad) starting at arclength ``s0`` and height ``z0``."""

    kind: str
    s0: float
    z0: float
    length: float
    riser: float = 0.0
    tread: float = 0.0
    treads: int = 0
    slope: float = 0.0

    @property
    def z1(self) -> float:
        """Height after the piece."""
        if self.kind == "stairs":
            return self.z0 + self.treads * self.riser
        return self.z0 + np.tan(self.slope) * self.length

    def height(self, s: np.ndarray) -> np.ndarray:
        u = np.asarray(s, dtype=np.float64) - self.s0
        if self.kind == "stairs":
            k = np.clip(np.floor(u / self.tread) + 1, 0, self.treads)
            return self.z0 + self.riser * k
        return self.z0 + np.tan(self.slope) * np.clip(u, 0.0, self.length)

    def to_dict(self) -> dict:
        return asdict(self)


class GroundProfile:
    """Piecewise ground height z(s); flat between pieces (pieces sorted and disjoint)."""

    def __init__(self, pieces: list[GroundPiece] | None = None):
        self.pieces: list[GroundPiece] = list(pieces or [])

    def add(self, piece: GroundPiece) -> None:
        self.pieces.append(piece)

    def height(self, s: np.ndarray | float) -> np.ndarray:
        """Ground height (m) at arclength(s) ``s`` (m)."""
        s = np.asarray(s, dtype=np.float64)
        z = np.zeros_like(s)
        for piece in self.pieces:
            after = s >= piece.s0
            z = np.where(after, piece.height(s), z)
        return z

    def snap_to_tread(self, s: float) -> float:
        """Arclength of the centre of the stair tread containing ``s`` (unchanged off stairs)."""
        for piece in self.pieces:
            if piece.kind == "stairs" and piece.s0 <= s < piece.s0 + piece.treads * piece.tread:
                k = np.floor((s - piece.s0) / piece.tread)
                return float(piece.s0 + (k + 0.5) * piece.tread)
        return s

    def to_list(self) -> list[dict]:
        return [p.to_dict() for p in self.pieces]
