"""Input quantisers: video frames or live input → controller symbols (paper §VIII-A, §IX-B).

The multimodal controller needs every training frame (and every live input)
mapped to one of ``Ns`` discrete symbols.  For the paper's video data sets
that quantisation is simple image processing; this module provides it as
plain numpy functions so that the same code labels the training frames (at
``mimic fit --auto-labels``) and quantises live input (a pointer, a webcam).

Conventions
-----------
frames
    ndarray of shape ``(n, H, W, 3)`` (RGB) or ``(n, H, W)`` (grey), either
    ``uint8`` (0–255) or float in [0, 1].  A single frame drops the first axis.
image coordinates
    ``x`` grows to the right (columns), ``y`` grows downwards (rows); the
    pixel in row ``r``, column ``c`` sits at ``(x, y) = (c, r)``.  The frame
    centre is ``((W - 1) / 2, (H - 1) / 2)``.
sectors
    Angles are measured *counter-clockwise as seen on screen*, starting at
    "3 o'clock": ``angle = atan2(-(y - cy), x - cx) mod 2π``.  With ``N``
    sectors, sector ``k`` covers ``[2πk/N, 2π(k+1)/N)``.  For ``N = 4``:
    0 upper right, 1 upper left, 2 lower left, 3 lower right.  The same
    convention is used by :func:`brightness_sector` (training frames) and
    :func:`pointer_sector` (live mouse / touch input), so a pointer on a
    spot yields the spot's symbol.
left / right
    As seen in the picture (small ``x`` is left), not the subject's own left.

Functions work on frame stacks in blocks of :data:`BLOCK` frames, so the
float working copy stays small even for thousands of frames.  Nothing here
is random.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..errors import MimicError

__all__ = [
    "LEAN_NAMES", "luminance", "brightest_point", "brightness_sector", "brightness_levels", "flame_lean",
    "pointer_sector", "sector_title", "WaveGestureDetector", "parse_auto_labels", "auto_labels",
]

#: Symbol names of :func:`flame_lean` codes 0, 1, 2.
LEAN_NAMES = ("left", "centre", "right")
#: Frames processed at once by the stack functions.
BLOCK = 256

_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)  # ITU-R BT.601


# -- helpers -----------------------------------------------------------------------
def luminance(frames) -> np.ndarray:
    """Grey level in [0, 1] (BT.601 weights).

    Parameters
    ----------
    frames : ndarray of shape (..., H, W, 3) or (..., H, W)
        RGB or grey, uint8 or float in [0, 1].  A last axis of length 3 is
        taken as RGB.

    Returns
    -------
    ndarray of shape (..., H, W), float32
    """
    a = np.asarray(frames)
    scale = np.float32(1.0 / 255.0) if a.dtype == np.uint8 else np.float32(1.0)
    if a.ndim >= 3 and a.shape[-1] == 3:
        return (a.astype(np.float32, copy=False) @ _LUMA) * scale
    return a.astype(np.float32) * scale


def _stack(frames) -> np.ndarray:
    a = np.asarray(frames)
    if a.ndim == 4 and a.shape[-1] == 3:
        return a
    if a.ndim == 3:
        return a
    raise MimicError(f"frames must have shape (n, H, W, 3) or (n, H, W), got {a.shape}")


def _grey(F: np.ndarray) -> np.ndarray:
    """Grey levels of a frame stack from :func:`_stack`: (n, H, W, 3) is RGB, (n, H, W) grey."""
    if F.ndim == 4:
        return luminance(F)
    return F.astype(np.float32) * (np.float32(1.0 / 255.0) if F.dtype == np.uint8 else np.float32(1.0))


def _box_mean(L: np.ndarray, r: int) -> np.ndarray:
    """Mean over a (2r+1)² window (clipped at the borders), per frame.

    ``L`` has shape (b, H, W); returns the same shape, float64.
    """
    if r <= 0:
        return L.astype(np.float64)
    b, H, W = L.shape
    y0 = np.clip(np.arange(H) - r, 0, H)
    y1 = np.clip(np.arange(H) + r + 1, 0, H)
    x0 = np.clip(np.arange(W) - r, 0, W)
    x1 = np.clip(np.arange(W) + r + 1, 0, W)
    S = np.zeros((b, H + 1, W), dtype=np.float64)      # running sums down the rows
    np.cumsum(L, axis=1, dtype=np.float64, out=S[:, 1:])
    R = S[:, y1] - S[:, y0]                            # (b, H, W): vertical window sums
    S = np.zeros((b, H, W + 1), dtype=np.float64)
    np.cumsum(R, axis=2, out=S[:, :, 1:])
    tot = S[:, :, x1] - S[:, :, x0]
    cnt = (y1 - y0)[:, None] * (x1 - x0)[None, :]
    return tot / cnt


def _sector_of(x, y, cx: float, cy: float, n_sectors: int) -> np.ndarray:
    ang = np.mod(np.arctan2(-(np.asarray(y, dtype=np.float64) - cy), np.asarray(x, dtype=np.float64) - cx),
                 2.0 * math.pi)
    k = np.floor(ang / (2.0 * math.pi / n_sectors)).astype(np.int64)
    return np.clip(k, 0, n_sectors - 1)


def _check_n(n, what: str, minimum: int = 1) -> int:
    if isinstance(n, bool) or int(n) != n or int(n) < minimum:
        raise MimicError(f"{what} must be a whole number >= {minimum}, got {n!r}")
    return int(n)


# -- brightest region / sectors ------------------------------------------------------
def brightest_point(frames, *, blur: float = 0.05, centre=None,
                    min_radius: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Position of the brightest region of each frame.

    The grey image is box-blurred (window half-width ``blur * min(H, W)``,
    at least 1 pixel) so that the *region* wins rather than one hot pixel,
    then the maximum is taken (first one in row-major order on ties).

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3) or (n, H, W)
    blur : float >= 0
        Blur half-width as a fraction of the shorter frame side.
    centre : (cx, cy) or None
        Centre for ``min_radius`` (default: the frame centre).
    min_radius : float in [0, 1)
        Ignore pixels closer to the centre than ``min_radius * min(H, W) / 2``
        (e.g. a plasma ball's always-bright electrode).

    Returns
    -------
    x, y : ndarrays of shape (n,), float64
        Column and row of the brightest region.
    """
    F = _stack(frames)
    n, H, W = F.shape[:3]
    if not (blur >= 0):
        raise MimicError(f"blur must be >= 0, got {blur}")
    if not (0 <= min_radius < 1):
        raise MimicError(f"min_radius must be in [0, 1), got {min_radius}")
    r = max(1, int(round(blur * min(H, W)))) if blur > 0 else 0
    cx, cy = ((W - 1) / 2.0, (H - 1) / 2.0) if centre is None else (float(centre[0]), float(centre[1]))
    mask = None
    if min_radius > 0:
        yy, xx = np.mgrid[0:H, 0:W]
        mask = np.hypot(xx - cx, yy - cy) < min_radius * min(H, W) / 2.0
    xs = np.empty(n)
    ys = np.empty(n)
    for a in range(0, n, BLOCK):
        B = _box_mean(_grey(F[a:a + BLOCK]), r)
        if mask is not None:
            B[:, mask] = -np.inf
        idx = B.reshape(len(B), -1).argmax(axis=1)
        ys[a:a + len(B)], xs[a:a + len(B)] = np.divmod(idx, W)
    return xs, ys


def brightness_sector(frames, n_sectors: int, *, blur: float = 0.05, centre=None,
                      min_radius: float = 0.0) -> np.ndarray:
    """Angular sector, around the centre, of each frame's brightest region.

    The paper's plasma ball (§IX-B) divides the rim into 11 regions; this
    labels each training frame with the region its beam touches.

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3) or (n, H, W)
    n_sectors : int >= 1
    blur, centre, min_radius
        See :func:`brightest_point`.

    Returns
    -------
    ndarray of shape (n,), int64 in ``0 .. n_sectors-1``
        Sector convention: see the module docstring (counter-clockwise on
        screen from 3 o'clock), identical to :func:`pointer_sector`.
    """
    n_sectors = _check_n(n_sectors, "n_sectors")
    F = _stack(frames)
    H, W = F.shape[1:3]
    cx, cy = ((W - 1) / 2.0, (H - 1) / 2.0) if centre is None else (float(centre[0]), float(centre[1]))
    x, y = brightest_point(F, blur=blur, centre=(cx, cy), min_radius=min_radius)
    return _sector_of(x, y, cx, cy, n_sectors)


def pointer_sector(x, y, width: float, height: float, n_sectors: int, *, centre=None):
    """Sector symbol of a 2-D pointer (mouse, touch) position.

    Parameters
    ----------
    x, y : float or array_like
        Pointer position in pixels of a ``width × height`` view (x right,
        y down), i.e. the same coordinates as a frame's columns and rows.
    width, height : float
        Size of the view (the video frame, or the element showing it).
    n_sectors : int >= 1
    centre : (cx, cy) or None
        Default ``((width - 1) / 2, (height - 1) / 2)``, the centre
        :func:`brightness_sector` uses for frames of that size.

    Returns
    -------
    int, or ndarray of int64 with the broadcast shape of ``x`` and ``y``.
    A pointer exactly on the centre is in sector 0.
    """
    n_sectors = _check_n(n_sectors, "n_sectors")
    if not (width > 0 and height > 0):
        raise MimicError(f"width and height must be positive, got {width} x {height}")
    cx, cy = ((width - 1) / 2.0, (height - 1) / 2.0) if centre is None else (float(centre[0]), float(centre[1]))
    k = _sector_of(x, y, cx, cy, n_sectors)
    return int(k) if k.ndim == 0 else k


_COMPASS = ("right", "up-right", "up", "up-left", "left", "down-left", "down", "down-right")


def sector_title(k: int, n_sectors: int) -> str:
    """A human name for sector ``k`` of ``n_sectors``: the screen direction of its middle, e.g. "up-right".

    The sector's middle angle (the module's convention: counter-clockwise on screen from 3 o'clock)
    is named by the compass direction within 11.25° of it, or else by the two it lies between
    ("right / up-right"); if two sectors would still share a name, the angle in degrees is added.
    """
    n_sectors = _check_n(n_sectors, "n_sectors")
    if n_sectors == 1:
        return "anywhere"

    def name(j: int) -> str:
        deg = ((j + 0.5) * 360.0 / n_sectors) % 360.0
        near = deg / 45.0
        if abs(near - round(near)) <= 0.25:
            return _COMPASS[int(round(near)) % 8]
        lo = int(np.floor(near))
        return f"{_COMPASS[lo % 8]} / {_COMPASS[(lo + 1) % 8]}"

    base = name(int(k))
    if sum(name(j) == base for j in range(n_sectors)) > 1:
        return f"{base} {round((int(k) + 0.5) * 360.0 / n_sectors):d}°"
    return base


# -- brightness levels ---------------------------------------------------------------
def brightness_levels(frames, n_levels: int, *, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """Quantised mean brightness of each frame (lamps on / off, dimming).

    The mean grey level ``m`` of each frame is cut into ``n_levels`` equal
    intervals between ``lo`` and ``hi`` (default: the darkest and brightest
    frame's mean): ``level = floor((m - lo) / (hi - lo) * n_levels)``,
    clipped to ``0 .. n_levels-1``.  Level 0 is the darkest.

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3) or (n, H, W)
    n_levels : int >= 1
    lo, hi : float in [0, 1] or None

    Returns
    -------
    ndarray of shape (n,), int64
        All zero if every frame has the same mean.
    """
    n_levels = _check_n(n_levels, "n_levels")
    F = _stack(frames)
    m = np.concatenate([_grey(F[a:a + BLOCK]).mean(axis=(1, 2), dtype=np.float64)
                        for a in range(0, len(F), BLOCK)]) if len(F) else np.zeros(0)
    if len(m) == 0:
        return np.zeros(0, dtype=np.int64)
    lo = float(m.min()) if lo is None else float(lo)
    hi = float(m.max()) if hi is None else float(hi)
    if hi <= lo:
        return np.zeros(len(m), dtype=np.int64)
    k = np.floor((m - lo) / (hi - lo) * n_levels).astype(np.int64)
    return np.clip(k, 0, n_levels - 1)


# -- flame lean ----------------------------------------------------------------------
def flame_lean(frames, *, neutral: str | float = "clip", dead_zone: float | str = 0.02, level: float = 0.99,
               return_offsets: bool = False):
    """Horizontal lean of each frame's bright mass: left / centre / right.

    The *bright mass* of a frame is its grey image above a threshold ``t``:
    weight ``w = max(grey - t, 0)``, with ``t`` the ``level`` quantile of the
    clip's grey values (sampled on up to 64 evenly spaced frames), so by
    default only the brightest 1 % of the clip's pixels — the flame — count.
    A frame with no pixel above ``t`` uses its own ``level`` quantile.
    Its centroid column ``cx`` is compared with a neutral column:

    * ``neutral="clip"`` (default): the median ``cx`` of the clip — the
      flame's resting position, wherever the candle stands in the picture;
    * ``neutral="frame"``: the frame's centre column ``(W - 1) / 2``;
    * a number: that column, in pixels.

    The offset ``(cx - neutral) / W`` (fraction of the frame width, negative
    = left) is quantised with a dead zone: ``|offset| <= dead_zone`` is
    "centre", below it "left", above it "right".  ``dead_zone="auto"`` uses
    the median ``|offset|`` of the clip, which puts about half of the frames
    in "centre" and splits the rest by side.

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3) or (n, H, W)
    neutral : "clip", "frame" or float
    dead_zone : float >= 0 (fraction of the width) or "auto"
    level : float in (0, 1)
        Quantile of the clip's grey values above which pixels count as mass.
    return_offsets : bool
        Also return the offsets.

    Returns
    -------
    codes : ndarray of shape (n,), int64
        0 = left, 1 = centre, 2 = right (names in :data:`LEAN_NAMES`).
    offsets : ndarray of shape (n,), float64
        Only with ``return_offsets=True``.
    """
    F = _stack(frames)
    n, H, W = F.shape[:3]
    if not (0 < level < 1):
        raise MimicError(f"level must be in (0, 1), got {level}")
    if n == 0:
        z = np.zeros(0, dtype=np.int64)
        return (z, np.zeros(0)) if return_offsets else z
    sample = np.unique(np.linspace(0, n - 1, min(n, 64)).round().astype(np.int64))
    t_clip = float(np.quantile(_grey(F[sample]), level))
    xs = np.arange(W, dtype=np.float64)
    cx = np.empty(n)
    for a in range(0, n, BLOCK):
        L = _grey(F[a:a + BLOCK])
        w = np.maximum(L - np.float32(t_clip), 0.0)
        col = w.sum(axis=1, dtype=np.float64)            # (b, W)
        mass = col.sum(axis=1)
        for j in np.flatnonzero(mass <= 0):              # frame dimmer than the clip threshold
            t = np.quantile(L[j], level)
            col[j] = np.maximum(L[j] - t, 0.0).sum(axis=0, dtype=np.float64)
            if col[j].sum() <= 0:                        # uniform frame: no mass anywhere
                col[j] = 1.0
        cx[a:a + len(L)] = (col @ xs) / col.sum(axis=1)
    if isinstance(neutral, str):
        if neutral == "clip":
            c0 = float(np.median(cx))
        elif neutral == "frame":
            c0 = (W - 1) / 2.0
        else:
            raise MimicError(f"neutral must be 'clip', 'frame' or a column, got {neutral!r}")
    else:
        c0 = float(neutral)
    off = (cx - c0) / W
    if isinstance(dead_zone, str):
        if dead_zone != "auto":
            raise MimicError(f"dead_zone must be a number or 'auto', got {dead_zone!r}")
        dz = float(np.median(np.abs(off)))
    else:
        dz = float(dead_zone)
        if not (dz >= 0):
            raise MimicError(f"dead_zone must be >= 0, got {dead_zone}")
    codes = np.ones(n, dtype=np.int64)
    codes[off < -dz] = 0
    codes[off > dz] = 2
    return (codes, off) if return_offsets else codes


# -- wave gestures -------------------------------------------------------------------
class WaveGestureDetector:
    """Left / right hand waves in a webcam stream, by frame differencing.

    Feed frames one at a time with :meth:`update`.  For each frame the
    pixels whose grey level changed by more than ``diff_threshold`` since
    the previous frame form the *difference mass*; if at least
    ``min_motion`` of the pixels changed, the mass's centroid column (as a
    fraction of the width) is recorded.  Over the last ``window`` frames the
    least-squares slope of those centroids times the frames they span gives
    the *travel* (fraction of the width the motion moved; positive = to the
    right).  Hysteresis: with no gesture active, ``travel >= on`` starts
    "right" and ``travel <= -on`` starts "left"; an active gesture ends when
    its travel falls below ``off`` and flips when the opposite side reaches
    ``on``.  Fewer than 3 moving frames in the window count as no travel.

    Parameters
    ----------
    window : int >= 3
        Frames over which travel is measured (at 15–30 fps: 0.2–0.5 s).
    diff_threshold : float in (0, 1)
        Grey-level change that counts as motion.
    min_motion : float in [0, 1)
        Fraction of the pixels that must change for a frame to count.
    on, off : float, 0 <= off < on
        Travel thresholds (fractions of the frame width).
    mirror : bool
        Swap left and right (a selfie-view webcam shows the user mirrored).
    max_width : int
        Frames wider than this are block-averaged down first (speed, noise).

    Attributes
    ----------
    state : {"left", "right", None}
        The gesture reported by the last :meth:`update`.
    travel : float
        The last travel measured.
    """

    def __init__(self, window: int = 8, diff_threshold: float = 0.15, min_motion: float = 0.002,
                 on: float = 0.2, off: float = 0.05, mirror: bool = False, max_width: int = 160):
        self.window = _check_n(window, "window", 3)
        if not (0 < diff_threshold < 1):
            raise MimicError(f"diff_threshold must be in (0, 1), got {diff_threshold}")
        if not (0 <= min_motion < 1):
            raise MimicError(f"min_motion must be in [0, 1), got {min_motion}")
        if not (0 <= off < on):
            raise MimicError(f"need 0 <= off < on, got off={off}, on={on}")
        self.diff_threshold = float(diff_threshold)
        self.min_motion = float(min_motion)
        self.on, self.off = float(on), float(off)
        self.mirror = bool(mirror)
        self.max_width = _check_n(max_width, "max_width")
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame, the history and the active gesture."""
        self._prev: np.ndarray | None = None
        self._hist: deque = deque(maxlen=self.window)
        self._side = 0
        self.travel = 0.0

    @property
    def state(self) -> str | None:
        """The gesture of the last :meth:`update`: "left", "right" or None."""
        return self._name(self._side)

    def _name(self, side: int) -> str | None:
        if self.mirror:
            side = -side
        return {1: "right", -1: "left"}.get(side)

    def _grey(self, frame) -> np.ndarray:
        a = np.asarray(frame)
        if not (a.ndim == 2 or (a.ndim == 3 and a.shape[-1] == 3)):
            raise MimicError(f"a frame must have shape (H, W, 3) or (H, W), got {a.shape}")
        g = luminance(a) if a.ndim == 3 else a.astype(np.float32) * (np.float32(1 / 255) if a.dtype == np.uint8 else 1)
        f = -(-g.shape[1] // self.max_width)
        if f > 1:
            H, W = (g.shape[0] // f) * f, (g.shape[1] // f) * f
            g = g[:H, :W].reshape(H // f, f, W // f, f).mean(axis=(1, 3))
        return g

    def update(self, frame) -> str | None:
        """Add one frame; return the current gesture: "left", "right" or None.

        Parameters
        ----------
        frame : ndarray of shape (H, W, 3) or (H, W)
            uint8 or float in [0, 1].  A change of size restarts the detector.
        """
        g = self._grey(frame)
        if self._prev is None or self._prev.shape != g.shape:
            if self._prev is not None:
                self.reset()
            self._prev = g
            return self.state
        moving = np.abs(g - self._prev) > self.diff_threshold
        self._prev = g
        cnt = int(moving.sum())
        if cnt > 0 and cnt >= self.min_motion * moving.size:
            cols = moving.sum(axis=0)
            self._hist.append(float(cols @ np.arange(g.shape[1])) / cnt / g.shape[1])
        else:
            self._hist.append(None)
        t = np.array([i for i, v in enumerate(self._hist) if v is not None], dtype=np.float64)
        if len(t) >= 3:
            v = np.array([v for v in self._hist if v is not None])
            tc = t - t.mean()
            slope = float(tc @ (v - v.mean()) / (tc @ tc))
            self.travel = slope * float(t[-1] - t[0])
        else:
            self.travel = 0.0
        tr = self.travel
        if self._side == 0:
            if tr >= self.on:
                self._side = 1
            elif tr <= -self.on:
                self._side = -1
        else:
            s = self._side
            if s * tr <= -self.on:
                self._side = -s
            elif s * tr < self.off:
                self._side = 0
        return self.state


# -- auto labels (mimic fit --auto-labels) ----------------------------------------------
#: Most classes ``sector:N`` / ``brightness:N`` may ask for.
MAX_CLASSES = 256


def parse_auto_labels(spec: str) -> tuple[str, int]:
    """Parse ``lean``, ``sector:N`` or ``brightness:N`` into ``(kind, N)``.

    ``N`` is 3 for ``lean``; ``sector`` needs ``N >= 2``, ``brightness``
    ``N >= 2``.
    """
    s = str(spec).strip().lower()
    kind, sep, arg = s.partition(":")
    if kind == "lean" and not sep:
        return "lean", 3
    if kind in ("sector", "brightness") and sep:
        try:
            n = int(arg)
        except ValueError:
            n = -1
        if 2 <= n <= MAX_CLASSES:
            return kind, n
        raise MimicError(f"--auto-labels {str(spec)[:40]!r}: {kind}:N needs a whole number N in 2..{MAX_CLASSES}")
    raise MimicError(f"--auto-labels must be lean, sector:N or brightness:N, got {str(spec)[:40]!r}")


def auto_labels(frames, spec: str) -> tuple[np.ndarray, list[str]]:
    """Label frames by a quantiser named by ``spec`` (see :func:`parse_auto_labels`).

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3) or (n, H, W)
    spec : str
        ``lean`` (:func:`flame_lean`, clip-relative neutral, default dead
        zone) → "left", "centre", "right"; ``sector:N``
        (:func:`brightness_sector`) → "sector0" … "sector{N-1}";
        ``brightness:N`` (:func:`brightness_levels`) → "level0" …
        "level{N-1}" (level0 darkest).

    Returns
    -------
    labels : ndarray of shape (n,), int32
        Index into ``names``.
    names : list of str
        The symbols that occur, in the quantiser's order (symbols no frame
        has are left out).
    """
    kind, n = parse_auto_labels(spec)
    if kind == "lean":
        codes, all_names = flame_lean(frames), list(LEAN_NAMES)
    elif kind == "sector":
        codes, all_names = brightness_sector(frames, n), [f"sector{k}" for k in range(n)]
    else:
        codes, all_names = brightness_levels(frames, n), [f"level{k}" for k in range(n)]
    used = np.unique(codes)
    lut = np.full(len(all_names), -1, dtype=np.int32)
    lut[used] = np.arange(len(used), dtype=np.int32)
    return lut[codes], [all_names[k] for k in used]
