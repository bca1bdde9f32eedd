"""A tiny stroke font drawn as flat triangles, for text in the 3D scene.

Drake's Meshcat has no text primitive (and WebGL draws lines one pixel wide), so the iteration
number and metrics are written with this font: each glyph is a few polylines on a 4 x 6 grid,
each stroke a thin rectangle in the plane spanned by ``right`` and ``up``. Lower case is drawn
as upper case; characters it does not know are drawn as a blank.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.viz.shapes import Mesh, empty_mesh

_Box = [(0, 0), (4, 0), (4, 6), (0, 6), (0, 0)]

#: Glyph polylines, grid units (x 0..4 right, y 0..6 up).
GLYPHS: dict[str, list[list[tuple[float, float]]]] = {
    "0": [_Box, [(0, 0), (4, 6)]],
    "1": [[(1, 5), (2, 6), (2, 0)], [(1, 0), (3, 0)]],
    "2": [[(0, 6), (4, 6), (4, 3), (0, 3), (0, 0), (4, 0)]],
    "3": [[(0, 6), (4, 6), (4, 0), (0, 0)], [(1, 3), (4, 3)]],
    "4": [[(0, 6), (0, 3), (4, 3)], [(4, 6), (4, 0)]],
    "5": [[(4, 6), (0, 6), (0, 4), (3, 4), (4, 3), (4, 1), (3, 0), (0, 0)]],
    "6": [[(4, 6), (0, 6), (0, 0), (4, 0), (4, 3), (0, 3)]],
    "7": [[(0, 6), (4, 6), (1, 0)]],
    "8": [_Box, [(0, 3), (4, 3)]],
    "9": [[(4, 3), (0, 3), (0, 6), (4, 6), (4, 0), (0, 0)]],
    "A": [[(0, 0), (0, 4), (2, 6), (4, 4), (4, 0)], [(0, 3), (4, 3)]],
    "B": [[(0, 0), (0, 6), (3, 6), (4, 5), (4, 4), (3, 3), (0, 3)], [(3, 3), (4, 2), (4, 1), (3, 0), (0, 0)]],
    "C": [[(4, 6), (0, 6), (0, 0), (4, 0)]],
    "D": [[(0, 0), (0, 6), (2, 6), (4, 4), (4, 2), (2, 0), (0, 0)]],
    "E": [[(4, 6), (0, 6), (0, 0), (4, 0)], [(0, 3), (3, 3)]],
    "F": [[(4, 6), (0, 6), (0, 0)], [(0, 3), (3, 3)]],
    "G": [[(4, 6), (0, 6), (0, 0), (4, 0), (4, 3), (2, 3)]],
    "H": [[(0, 0), (0, 6)], [(4, 0), (4, 6)], [(0, 3), (4, 3)]],
    "I": [[(1, 6), (3, 6)], [(2, 6), (2, 0)], [(1, 0), (3, 0)]],
    "J": [[(4, 6), (4, 0), (0, 0), (0, 2)]],
    "K": [[(0, 0), (0, 6)], [(4, 6), (0, 3), (4, 0)]],
    "L": [[(0, 6), (0, 0), (4, 0)]],
    "M": [[(0, 0), (0, 6), (2, 3), (4, 6), (4, 0)]],
    "N": [[(0, 0), (0, 6), (4, 0), (4, 6)]],
    "O": [_Box],
    "P": [[(0, 0), (0, 6), (4, 6), (4, 3), (0, 3)]],
    "Q": [_Box, [(2, 2), (4, -1)]],
    "R": [[(0, 0), (0, 6), (4, 6), (4, 3), (0, 3), (4, 0)]],
    "S": [[(4, 6), (0, 6), (0, 3), (4, 3), (4, 0), (0, 0)]],
    "T": [[(0, 6), (4, 6)], [(2, 6), (2, 0)]],
    "U": [[(0, 6), (0, 0), (4, 0), (4, 6)]],
    "V": [[(0, 6), (2, 0), (4, 6)]],
    "W": [[(0, 6), (1, 0), (2, 3), (3, 0), (4, 6)]],
    "X": [[(0, 0), (4, 6)], [(0, 6), (4, 0)]],
    "Y": [[(0, 6), (2, 3), (4, 6)], [(2, 3), (2, 0)]],
    "Z": [[(0, 6), (4, 6), (0, 0), (4, 0)]],
    ".": [[(2, 0), (2, 0.7)]],
    ",": [[(2, 1), (1, -1)]],
    "-": [[(1, 3), (3, 3)]],
    "+": [[(1, 3), (3, 3)], [(2, 2), (2, 4)]],
    "=": [[(1, 2), (3, 2)], [(1, 4), (3, 4)]],
    ":": [[(2, 1), (2, 1.7)], [(2, 4), (2, 4.7)]],
    "/": [[(0, 0), (4, 6)]],
    "*": [[(1, 2), (3, 4)], [(1, 4), (3, 2)], [(2, 1.5), (2, 4.5)]],
    "(": [[(3, 6), (2, 5), (2, 1), (3, 0)]],
    ")": [[(1, 6), (2, 5), (2, 1), (1, 0)]],
    "_": [[(0, 0), (4, 0)]],
    "<": [[(4, 6), (0, 3), (4, 0)]],
    ">": [[(0, 6), (4, 3), (0, 0)]],
    "%": [[(0, 0), (4, 6)], [(0, 5), (1, 5)], [(3, 1), (4, 1)]],
}

#: Advance per character and per line, grid units (glyphs are 6 units tall).
CHARACTER_ADVANCE = 6.0
LINE_ADVANCE = 10.0
#: Stroke width, grid units.
STROKE_WIDTH = 0.9


def text_segments(text: str) -> np.ndarray:
    """(S, 2, 2) segments of ``text`` in grid units; line 0's baseline at y = 0, later lines below."""
    segments = []
    for row, line in enumerate(text.split("\n")):
        for column, character in enumerate(line):
            offset = np.array([column * CHARACTER_ADVANCE, -row * LINE_ADVANCE])
            for polyline in GLYPHS.get(character.upper(), []):
                points = np.asarray(polyline, dtype=float) + offset
                segments.extend(zip(points[:-1], points[1:]))
    return np.asarray(segments, dtype=float).reshape(-1, 2, 2)


def text_mesh(text: str, origin_W: np.ndarray, right_W: np.ndarray, up_W: np.ndarray, height: float) -> Mesh:
    """Flat triangles spelling ``text`` with its first baseline starting at ``origin_W`` (m).

    right_W, up_W: (3,) directions of the text plane in W (made orthonormal here); height: the
    height of a capital letter, m. Strokes are rectangles, extended by half their width at both
    ends so polylines join without gaps.
    """
    segments = text_segments(text)
    if len(segments) == 0:
        return empty_mesh()
    right = np.asarray(right_W, dtype=float)
    right = right / np.linalg.norm(right)
    up = np.asarray(up_W, dtype=float)
    up = up - (up @ right) * right
    up = up / np.linalg.norm(up)
    a, b = segments[:, 0, :], segments[:, 1, :]
    along = b - a
    length = np.linalg.norm(along, axis=1, keepdims=True)
    along = np.where(length > 0, along / np.maximum(length, 1e-12), np.array([[0.0, 1.0]]))
    half = 0.5 * STROKE_WIDTH
    across = np.column_stack([-along[:, 1], along[:, 0]]) * half
    a = a - along * half
    b = b + along * half
    corners = np.stack([a - across, b - across, b + across, a + across], axis=1)  # (S, 4, 2) grid
    scale = height / 6.0
    corners_W = (np.asarray(origin_W, dtype=float)
                 + scale * (corners[..., :1] * right + corners[..., 1:] * up))  # (S, 4, 3)
    quad = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    faces = quad[None, :, :] + 4 * np.arange(len(segments))[:, None, None]
    return corners_W.reshape(-1, 3), faces.reshape(-1, 3).astype(np.int32)

