"""Splitting a written number into its digits, in reading order (:func:`preprocess_digits`).

Several lines of writing (a number over two rows, a small table of digits) are found first:
lines are separated by bands of paper (:func:`_row_lines`); each line is split into digits on
its own, and the digits come top line first, each line left to right (``Digits.lines`` says
which line each is on).

The ink is found once for the whole image (:mod:`handwriting.images`); its connected components
are grouped into digits by their column ranges (a 5's detached bar, a 4 in two strokes and a
stroke broken in two are one digit), small broken-off fragments join the nearest digit, far-away
dots and dashes are dropped, touching digits are cut where they touch (a minimum cut through the
ink), and pieces that are not digit-like (a solid blob, noise, a flat mark, a leaning straight
line) are refused with :class:`~handwriting.errors.NoDigitsError`. Each digit is then scaled,
centred and drawn on its own, with its own affine back to the input image's pixels.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from handwriting.errors import NoDigitsError
from handwriting.image_files import decode, to_grey
from handwriting.image_settings import DEFAULT_SETTINGS, ImageSource, Preprocessed, PreprocessSettings
from handwriting.images import render
from handwriting.ink import Ink, find_ink

__all__ = ["NumberSettings", "DEFAULT_NUMBER", "Digits", "preprocess_digits"]


@dataclass(frozen=True)
class NumberSettings:
    """How :func:`preprocess_digits` finds the digits of a written number.

    Lengths are in units of the typical digit height ``H`` (the median ink height of the
    pieces at least half as tall as the tallest) or width ``W`` (for a piece, the median ink
    width of the other such pieces, at least ``min_width`` H, so that a row of narrow 1s does
    not make every other digit look wide).

    Attributes
    ----------
    min_overlap : float
        Ink components whose column ranges overlap by this fraction of the narrower range are
        one digit (a 5's detached bar, a 4 written in two strokes, a stroke broken in two).
    line_gap : float
        Lines of writing are apart where a band of paper at least this many times the taller
        line's height runs across the page (a narrower band is a digit's broken stroke).
    fragment_height : float
        A piece lower than this (in H) is a fragment: a broken-off bit of a digit, a dot or a dash.
    fragment_gap : float
        A fragment this close (in H, nearest ink to nearest ink) to a digit joins it; a
        fragment farther from every digit is dropped (a decimal point, a dash).
    split_width : float
        A piece wider than this many W holds touching digits and is cut (with other digits
        beside it to compare).
    split_aspect : float
        A piece alone in the image is cut when its ink is wider than this many times its own
        height (MNIST's digits: median 0.75, 99.9th percentile 1.78).
    lone_width : float
        The expected width (in the piece's own height) of each digit of a lone piece that is cut.
    min_width : float
        Floor of W in H (see above).
    max_cut : float
        A cut between touching digits removes at most this many stroke widths of ink
        (:func:`_split`).
    min_part_height, min_part_width : float
        Each digit cut from a piece is at least this tall and this wide (in H).
    max_thickness : float
        A piece whose thickest point (twice the largest distance from ink to paper) is more
        than this fraction of its ink's longer side is a solid blob, not a digit (bold marker
        digits are about 0.15, a blot where the pen rested about twice that; MNIST's digits:
        median 0.21, largest of 10,000 0.55).
    filled_hole : float
        A piece whose enclosed holes differ from the paper by more than this fraction of the
        ink's contrast is a solid blob (a 0's hole is paper).
    min_hole : float
        Only holes with at least this fraction of the ink's area count for ``filled_hole``
        (a bold digit's small loop may fill in).
    max_length : float
        A piece whose ink, traced at its stroke width, is longer than this many times its
        longer side is a tangle (noise), not a digit (an 8 is about 3.5; MNIST's largest of
        10,000: 6.9).
    line_width : float
        A piece whose ink spreads less than this many stroke widths across its main direction
        (``sqrt(12 * minor variance)`` of the ink's pixels) is one straight stroke.
    line_max_tilt_deg : float
        A straight stroke is a digit (a 1) only if it leans at most this far from upright
        (MNIST's straight strokes lean up to 56 deg).
    min_flatness : float
        A piece whose pen path is less tall than this many times its width is a flat mark
        (an underline, a wave), not a digit.
    """

    min_overlap: float = 0.5
    line_gap: float = 0.3
    fragment_height: float = 0.5
    fragment_gap: float = 0.12
    split_width: float = 1.5
    split_aspect: float = 1.8
    lone_width: float = 0.75
    min_width: float = 0.5
    max_cut: float = 6.0
    min_part_height: float = 0.5
    min_part_width: float = 0.15
    max_thickness: float = 0.6
    filled_hole: float = 0.6
    min_hole: float = 0.25
    max_length: float = 10.0
    line_width: float = 2.0
    line_max_tilt_deg: float = 60.0
    min_flatness: float = 0.35


DEFAULT_NUMBER = NumberSettings()


def _find_objects(labels: np.ndarray) -> list[tuple[slice, slice] | None]:
    """The box of every component of a label image (int (h, w), 0 = paper, labels >= 0): for
    label ``k`` (1 .. max), item ``k - 1`` is ``(rows, cols)`` slices (exclusive ends), None
    when ``k`` does not occur. The same as ``scipy.ndimage.find_objects`` (tested), which would
    cost the run the import of ``scipy.ndimage`` (~45 ms); as fast (~0.3 ms at 400 x 400)."""
    ink = labels > 0
    rows = np.flatnonzero(ink.any(axis=1))
    if not rows.size:
        return []
    cols = np.flatnonzero(ink.any(axis=0))
    r0, c0 = int(rows[0]), int(cols[0])
    window = (slice(r0, int(rows[-1]) + 1), slice(c0, int(cols[-1]) + 1))
    ys, xs = np.nonzero(ink[window])
    lab = labels[window][ys, xs]
    n = int(lab.max()) + 1
    lo_y, hi_y = np.full(n, labels.size, np.intp), np.full(n, -1, np.intp)
    lo_x, hi_x = lo_y.copy(), hi_y.copy()
    np.minimum.at(lo_y, lab, ys)
    np.maximum.at(hi_y, lab, ys)
    np.minimum.at(lo_x, lab, xs)
    np.maximum.at(hi_x, lab, xs)
    boxes = zip(lo_y[1:].tolist(), hi_y[1:].tolist(), lo_x[1:].tolist(), hi_x[1:].tolist())
    return [(slice(r0 + y0, r0 + y1 + 1), slice(c0 + x0, c0 + x1 + 1)) if y1 >= 0 else None for y0, y1, x0, x1 in boxes]


def _column_groups(ink: Ink, objects: list[tuple[slice, slice] | None], min_overlap: float) -> list[np.ndarray]:
    """The kept ink components grouped by their column ranges, left to right.

    Components whose column ranges overlap by at least ``min_overlap`` of the narrower range
    belong to one group; ``objects`` are the boxes of ``ink.labels`` (:func:`_find_objects`).
    Returns one component look-up table (bool (n,)) per group.
    """
    n = len(objects) + 1
    kept = _lut(ink)
    kept[0] = False
    spans = sorted(
        (sl[1].start, sl[1].stop, lab) for lab, sl in enumerate(objects, start=1) if sl is not None and kept[lab]
    )
    groups: list[tuple[int, int, list[int]]] = []
    for x0, x1, lab in spans:
        if groups:
            g0, g1, members = groups[-1]
            overlap = min(g1, x1) - max(g0, x0)
            if overlap >= min_overlap * min(g1 - g0, x1 - x0):
                groups[-1] = (min(g0, x0), max(g1, x1), members + [lab])
                continue
        groups.append((x0, x1, [lab]))
    luts = []
    for _, _, members in groups:
        lut = np.zeros(n, dtype=bool)
        lut[members] = True
        luts.append(lut)
    return luts


def _lut(ink: Ink) -> np.ndarray:
    """A copy of ``ink``'s component look-up table (bool (n,); every component when it has none)."""
    if ink.keep_lut is None:
        return np.ones(int(ink.labels.max()) + 1, dtype=bool)
    return ink.keep_lut.copy()


def _typical(pieces: list[Ink], ns: NumberSettings) -> tuple[float, float]:
    """Typical digit height H and width W (work px) of the pieces (see :class:`NumberSettings`)."""
    hs = np.array([p.bbox[3] - p.bbox[1] for p in pieces], float)
    ws = np.array([p.bbox[2] - p.bbox[0] for p in pieces], float)
    tall = hs >= 0.5 * hs.max()
    H = float(np.median(hs[tall]))
    return H, max(float(np.median(ws[tall])), ns.min_width * H)


def _merge_fragments(ink: Ink, pieces: list[Ink], ns: NumberSettings) -> list[Ink]:
    """Join fragments to the digit they broke off from; drop fragments far from every digit."""
    H, _ = _typical(pieces, ns)
    small = [p.bbox[3] - p.bbox[1] < ns.fragment_height * H for p in pieces]
    if not any(small) or all(small):
        return pieces
    h, w = ink.labels.shape
    big = [i for i, f in enumerate(small) if not f]
    # distance (work px) from every pixel to each digit's ink
    dists = {i: cv2.distanceTransform((~pieces[i].keep(0, h, 0, w)).astype(np.uint8), cv2.DIST_L2, 3) for i in big}
    luts = {i: _lut(pieces[i]) for i in big}
    for j, frag in enumerate(small):
        if not frag:
            continue
        mask = pieces[j].keep(0, h, 0, w)
        d, i = min((float(dists[i][mask].min()), i) for i in big)
        if d <= ns.fragment_gap * H:
            luts[i] |= pieces[j].keep_lut
    return [ink.select(luts[i]) for i in big]


_INF = 1 << 24


def _min_cut(mask: np.ndarray, source: np.ndarray, sink: np.ndarray) -> tuple[int, np.ndarray]:
    """The fewest ink pixels whose removal disconnects ``source`` ink from ``sink`` ink.

    A maximum flow through the ink (8-connected pixels, each of capacity one: every pixel is
    split into an in- and an out-node joined by an edge of capacity 1) from the ``source``
    pixels to the ``sink`` pixels (scipy's Dinic); by the max-flow min-cut theorem its value is
    the smallest number of pixels that separate them: the neck where two digits touch.

    Parameters
    ----------
    mask : np.ndarray
        (h, w) bool ink.
    source, sink : np.ndarray
        (h, w) bool, parts of the ink on either side (disjoint).

    Returns
    -------
    cut : int
        Number of pixels in the minimum cut.
    side : np.ndarray
        (h, w) bool, the ink on the source's side of the cut (the cut pixels included).
    """
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import breadth_first_order, maximum_flow

    h, w = mask.shape
    idx = -np.ones((h, w), np.int64)
    n = int(mask.sum())
    idx[mask] = np.arange(n)
    S, T = 2 * n, 2 * n + 1
    rows, cols, caps = [2 * np.arange(n)], [2 * np.arange(n) + 1], [np.ones(n, np.int64)]
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each 8-neighbour pair once
        a = idx[0 : h - dy, max(0, -dx) : w - max(0, dx)]
        b = idx[dy:h, max(0, dx) : w - max(0, -dx)]
        both = (a >= 0) & (b >= 0)
        pa, pb = a[both], b[both]
        rows += [2 * pa + 1, 2 * pb + 1]
        cols += [2 * pb, 2 * pa]
        caps += [np.full(len(pa), _INF, np.int64)] * 2
    src, snk = idx[source & mask], idx[sink & mask]
    rows += [np.full(len(src), S), 2 * snk + 1]
    cols += [2 * src, np.full(len(snk), T)]
    caps += [np.full(len(src), _INF, np.int64), np.full(len(snk), _INF, np.int64)]
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = csr_array((np.concatenate(caps).astype(np.int32), (r, c)), shape=(2 * n + 2, 2 * n + 2))
    res = maximum_flow(graph, S, T)
    residual = (graph - res.flow).tocsr()
    residual.data[residual.data < 0] = 0
    residual.eliminate_zeros()
    reached = breadth_first_order(residual, S, directed=True, return_predecessors=False)
    on_side = np.zeros(2 * n + 2, bool)
    on_side[reached] = True
    side = np.zeros((h, w), bool)
    side[mask] = on_side[2 * np.arange(n)]
    return int(res.flow_value), side


def _split(piece: Ink, k: int, height: float, ns: NumberSettings) -> list[Ink] | None:
    """Cut a piece that holds ``k`` touching digits apart, or None when it does not come apart.

    Digits are cut off from the left, one at a time: the ink in the left half of the expected
    first digit's columns is kept apart from the ink beyond it by the smallest set of pixels
    (:func:`_min_cut`), i.e. at the neck where the digits touch, however they interleave.
    A cut may take at most ``max_cut`` stroke widths of ink (a single wide 0 or 8 cannot be cut
    through one stroke), and every part must be at least ``min_part_height`` and
    ``min_part_width`` of the typical digit ``height``.
    """
    parts: list[Ink] = []
    rest = piece
    hh, ww = piece.labels.shape
    region = np.ones((hh, ww), bool) if piece.region is None else piece.region
    for j in range(k - 1):
        x0, y0, x1, y1 = rest.bbox
        step = (x1 - x0) / (k - j)
        mask = rest.keep(y0, y1, x0, x1)
        cx = np.arange(x1 - x0)[None, :]
        cut, side = _min_cut(
            mask, np.broadcast_to(cx < 0.5 * step, mask.shape), np.broadcast_to(cx >= 1.5 * step, mask.shape)
        )
        if cut > ns.max_cut * max(rest.width, 1.0):
            return None
        left = np.zeros((hh, ww), bool)
        left[y0:y1, x0:x1] = side
        right = region & ~left
        if not left.any() or not (right[y0:y1, x0:x1] & mask).any():
            return None
        parts.append(rest.select(rest.keep_lut, region & left))
        rest = rest.select(rest.keep_lut, right)
        region = right
    parts.append(rest)
    for part in parts:
        if (
            part.bbox[3] - part.bbox[1] < ns.min_part_height * height
            or part.bbox[2] - part.bbox[0] < ns.min_part_width * height
        ):
            return None  # a tail or a sliver: not digits side by side
    return parts


def _paper_level(grey: np.ndarray, ink: Ink) -> float:
    """Median grey level of the page away from the ink."""
    h, w = grey.shape
    near = cv2.dilate(ink.keep(0, h, 0, w).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    return float(np.median(grey[~near])) if (~near).any() else float(np.median(grey))


def _not_a_digit(p: Ink, ns: NumberSettings, grey: np.ndarray, paper: Callable[[], float]) -> str | None:
    """Why a piece of ink is not digit-like, or None when it may be a digit.

    ``grey`` is the work image (the ink's pixels), ``paper()`` its paper level.
    """
    x0, y0, x1, y1 = p.bbox
    side = float(max(x1 - x0, y1 - y0))
    mask = p.keep(y0, y1, x0, x1)
    padded = np.pad(mask, 1).astype(np.uint8)
    dt = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_5)
    if 2.0 * float(dt.max()) > ns.max_thickness * side:
        return "a solid blob"
    # A large solid blob looks like a thick ring to the ink finder (its middle is taken for
    # paper, since the paper level is a local median): its holes are as dark as its ink.
    outside = padded.copy()
    cv2.floodFill(outside, None, (0, 0), 2)
    holes = (outside == 0)[1:-1, 1:-1]
    if holes.sum() > ns.min_hole * p.area:
        g = grey[y0:y1, x0:x1]
        ink_level, hole_level = float(np.median(g[mask])), float(np.median(g[holes]))
        level = paper()
        if abs(hole_level - level) > ns.filled_hole * abs(ink_level - level):
            return "a solid blob"
    if p.area / max(p.width, 1.0) > ns.max_length * side:
        return "a tangle of ink (noise)"
    ys, xs = np.nonzero(mask)
    cov = np.cov(np.stack([xs, ys]).astype(np.float64)) if len(xs) > 2 else np.zeros((2, 2))
    evals, evecs = np.linalg.eigh(cov)
    minor = math.sqrt(12.0 * max(float(evals[0]), 0.0))  # the width of a straight stroke
    if minor < ns.line_width * max(p.width, 1.0):
        major = evecs[:, 1]
        tilt = math.degrees(math.atan2(abs(major[0]), abs(major[1])))  # from upright
        if tilt > ns.line_max_tilt_deg:
            return "a straight line that is not upright"
    a0, b0, a1, b1 = p.axis_box
    if max(b1 - b0, 0.0) < ns.min_flatness * max(a1 - a0, 0.0):
        return "a flat mark"
    return None


def _find_digits(
    ink: Ink,
    objects: list[tuple[slice, slice] | None],
    grey: np.ndarray,
    ns: NumberSettings,
    name: str,
    max_digits: int,
    scale: float,
) -> list[Ink]:
    """The digits of the ink (found on the work image ``grey``), left to right (see
    :func:`preprocess_digits`); ``objects``: the boxes of ``ink.labels``; ``scale``: input
    image pixels per work pixel (for messages)."""

    def where(p: Ink) -> str:
        return f"the ink at x = {p.bbox[0] * scale:.0f}-{p.bbox[2] * scale:.0f} px"

    luts = _column_groups(ink, objects, ns.min_overlap)
    if len(luts) > max_digits:
        raise NoDigitsError(
            f"image {name} holds {len(luts)} separate pieces of ink, more than a number of {max_digits} digits"
        )
    pieces = [ink.select(lut) for lut in luts] if len(luts) > 1 else [ink]
    pieces = _merge_fragments(ink, pieces, ns)
    cache: list[float] = []

    def paper() -> float:  # only needed for pieces with holes
        if not cache:
            cache.append(_paper_level(grey, ink))
        return cache[0]

    verdict: dict[int, str | None] = {}
    # Whole pieces first: a blob or a long line must not be cut into digit-sized bits.
    for p in pieces:
        why = verdict[id(p)] = _not_a_digit(p, ns, grey, paper)
        if why in ("a solid blob", "a straight line that is not upright"):
            raise NoDigitsError(f"image {name} holds nothing digit-like: {where(p)} is {why}")
    H, _ = _typical(pieces, ns)
    out: list[Ink] = []
    for i, p in enumerate(pieces):
        pw, ph = p.bbox[2] - p.bbox[0], p.bbox[3] - p.bbox[1]
        if len(pieces) > 1:
            W = _typical(pieces[:i] + pieces[i + 1 :], ns)[1]  # the other digits' width
            k = max(2, int(round(pw / W))) if pw > ns.split_width * W else 1
        else:
            k = max(2, int(round(pw / max(ns.lone_width * ph, 1.0)))) if pw > ns.split_aspect * ph else 1
        if k > max_digits:
            raise NoDigitsError(f"image {name} holds nothing digit-like: {where(p)} is a flat mark")
        parts = _split(p, k, H if len(pieces) > 1 else float(p.bbox[3] - p.bbox[1]), ns) if k >= 2 else None
        out.extend(parts if parts is not None else [p])
    if len(out) > max_digits:
        raise NoDigitsError(f"image {name} holds {len(out)} digits or more, more than a number of {max_digits} digits")
    for p in out:
        why = verdict[id(p)] if id(p) in verdict else _not_a_digit(p, ns, grey, paper)
        if why is not None:
            raise NoDigitsError(f"image {name} holds nothing digit-like: {where(p)} is {why}")
    return out


def _row_lines(
    ink: Ink, objects: list[tuple[slice, slice] | None], ns: NumberSettings, max_pieces: int
) -> list[np.ndarray]:
    """The kept ink components grouped into lines of writing, top to bottom.

    The digit-sized components (at least ``fragment_height`` of the tallest's height) whose row
    ranges overlap, directly or through a chain of others, are one line; lines are separated by
    a horizontal band of paper at least ``line_gap`` of the taller line's height. Smaller components (a 5's bar, a dot, a dash) join the line
    whose rows are nearest to their middle. Returns one component look-up table (bool (n,))
    per line; a single line when the writing has no band of paper across it, or when there are
    more than ``max_pieces`` digit-sized pieces (noise: judged as a whole). ``objects``: the
    boxes of ``ink.labels`` (:func:`_find_objects`).
    """
    n = len(objects) + 1
    kept = _lut(ink)
    kept[0] = False
    comps = [(sl[0].start, sl[0].stop, lab) for lab, sl in enumerate(objects, start=1) if sl is not None and kept[lab]]
    if not comps:
        return [kept]
    tallest = max(y1 - y0 for y0, y1, _ in comps)
    big = sorted(c for c in comps if c[1] - c[0] >= ns.fragment_height * tallest)
    if len(big) > max_pieces:  # more pieces than any page of digits: noise, judged as a whole
        return [kept]
    lines: list[list[int]] = []
    ranges: list[list[int]] = []
    for y0, y1, lab in big:
        # a band of paper narrower than ``line_gap`` of the taller neighbour is a broken stroke
        if ranges and y0 < ranges[-1][1] + ns.line_gap * max(ranges[-1][1] - ranges[-1][0], y1 - y0):
            ranges[-1][1] = max(ranges[-1][1], y1)
            lines[-1].append(lab)
        else:
            ranges.append([y0, y1])
            lines.append([lab])
    if len(lines) == 1:
        return [kept]
    for y0, y1, lab in comps:
        if y1 - y0 < ns.fragment_height * tallest:
            mid = 0.5 * (y0 + y1)
            gaps = [0.0 if a <= mid <= b else min(abs(mid - a), abs(mid - b)) for a, b in ranges]
            lines[int(np.argmin(gaps))].append(lab)
    luts = []
    for members in lines:
        lut = np.zeros(n, dtype=bool)
        lut[members] = True
        luts.append(lut)
    return luts


class Digits(list):
    """The digits of a picture in reading order (a list of :class:`Preprocessed`), with
    ``lines``: the line of writing (0 = top) each digit is on."""

    def __init__(self, items: list[Preprocessed] | None = None, lines: list[int] | None = None):
        super().__init__(items or [])
        self.lines: list[int] = list(lines) if lines is not None else [0] * len(self)


def preprocess_digits(
    image: ImageSource,
    *,
    settings: PreprocessSettings | None = None,
    max_digits: int = 12,
    number: NumberSettings | None = None,
) -> Digits:
    """Preprocess every digit of a written number, left to right.

    The ink is found once for the whole image (as in :func:`preprocess`), then:

    1. its connected components are grouped by their column ranges (components overlapping by
       half the narrower one's width are one digit: a broken stroke, a 5's detached bar);
    2. fragments (pieces less than half as tall as a typical digit) join the digit they come
       within 0.12 digit heights of, or are dropped (a decimal point, a dash);
    3. a piece 1.5 times as wide as the other digits (or, alone, 1.8 times as wide as tall)
       holds touching digits: it is cut into ``round(width / typical width)`` digits, each cut
       the fewest ink pixels that separate one digit's side from the rest (a maximum-flow
       minimum cut through the ink: the neck where they touch, however they interleave); a
       touching pair alone in an image, or a pair with a narrow 1, is usually not wide enough
       to be cut;
    4. every piece must look like a digit: not a solid blob, not a tangle of noise, not a
       straight line unless upright (a 1), not a flat mark (:class:`NumberSettings`);

    and each digit is scaled, centred and drawn on its own, with its own transform to the input
    image's pixels. A single digit gives exactly what :func:`preprocess_details` gives.

    Parameters
    ----------
    image : str, os.PathLike, np.ndarray or PIL.Image.Image
        See :func:`read_image`.
    settings : PreprocessSettings, optional
        As for :func:`preprocess`.
    max_digits : int
        A number has at most this many digits.
    number : NumberSettings, optional
        How digits are grouped, cut and checked.

    Returns
    -------
    Digits
        A list of Preprocessed, one per digit (at least one), in reading order: the top line
        first, each line left to right; its ``lines`` gives each digit's line (0 = top).

    Raises
    ------
    NoDigitsError
        Nothing digit-like (a blob, a line, noise, a flat mark), or more than ``max_digits``
        digits or separate pieces of ink.
    BlankImageError
        No ink; and every error of :func:`read_image`.
    """
    s = settings or DEFAULT_SETTINGS
    ns = number or DEFAULT_NUMBER
    dec = decode(image, s, s.work_size)
    grey, work_to_input = to_grey(dec, s, s.work_size)
    ink = find_ink(grey, s, dec.name)
    scale = float(np.sqrt(abs(np.linalg.det(work_to_input[:2, :2]))))
    found: list[Ink] = []
    lines: list[int] = []
    objects = _find_objects(ink.labels)  # the lines' inks share these labels
    row_luts = _row_lines(ink, objects, ns, 2 * max_digits)
    for k, lut in enumerate(row_luts):
        line_ink = ink if len(row_luts) == 1 else ink.select(lut)
        got = _find_digits(line_ink, objects, grey, ns, dec.name, max_digits, scale)
        found += got
        lines += [k] * len(got)
        if len(found) > max_digits:
            raise NoDigitsError(
                f"image {dec.name} holds {len(found)} digits or more, more than a number of {max_digits} digits"
            )
    return Digits([render(p, s, work_to_input, dec.input_size, dec.name) for p in found], lines)
