"""Generation: candidate scoring, trellis lookahead and stochastic choice (§VII-C, §VII-D, §VIII).

Vocabulary
----------
cut point   : a frame chosen by segmentation; index ``i`` into ``cut_frames``.
triplet     : ``(y, z, C^z)`` — a cut point ``y`` and the next cut point ``z``
              of the same clip; playing it shows frames ``y..z`` (Fig. 7).
candidates  : at cut point ``z`` in cluster ``C_t``, every triplet whose start
              lies in ``C_t`` (the natural continuation is one of them).

Scoring (eq. 5, 10, 11), per triplet ``t`` from cluster ``k`` to ``l``::

    φ_t = P(l | k) · P′(z_t)^β · ω_t,   q_t = φ_t / Σ_{t' from k} φ_t'

With no command ``ω = 1``.  With command ``r``, ``ω_t = P(l | r)`` (eq. 9
and 11) where that is positive.  The paper sets ω = 0 elsewhere, which
stalls the stream whenever the goal is more than one transition away; we
floor it at ``goal_floor`` times the smallest positive P(· | r) and multiply
by ``exp(−g_t / goal_tau)``, where ``g_t`` is the playing time (frames) from
taking ``t`` until a subsequence *showing* label ``r`` (at its middle frame)
can start (0 for such subsequences; shortest route over the cluster graph
otherwise); a subsequence that shows ``r`` is further weighted by
``s_t^share_weight``, the share ``s_t`` of its frames that carry ``r``
(floored at ``SHARE_FLOOR``).  So the walk keeps moving
towards the goal through intermediate states (the candle's right → still →
left), prefers the quickest route, inside a mixed cluster picks the start
point whose frames carry the requested label, and once there keeps to the
subsequences that show it throughout (a walker told to turn left keeps
turning, rather than showing a moment of a turn and walking on straight).

Lookahead (trellis over cluster states, m levels): with the cluster-level
step probabilities ``Q[k, l] = Σ_{t: k→l} q_t``, the Viterbi values
``V_0 = 1`` on live clusters and ``V_j(k) = max_l Q[k, l] V_{j-1}(l)`` give
the probability of the best continuation; the next triplet is sampled by
eq. 6 from ``q_t · V_{m-1}(l_t)``.  ``m = 1`` is exactly the paper's greedy
eq. 5–6.  Clusters from which no endless walk exists (only clip ends ahead)
are removed beforehand, and so are clusters outside the largest strongly
connected component, so the stream never reaches a dead end and no closed
set of clusters can trap it.

All tables (per command and lookahead) are computed once and cached; a
decision at run time is a random number and a binary search.
"""
from __future__ import annotations

import numpy as np

from .cutgraph import live_clusters, route_times, subsequences
from .errors import MimicError

#: Deepest trellis: the tables are cached per (command, lookahead), and beyond a few levels the
#: Viterbi values no longer change the choice (the walk's horizon is seconds, not minutes).
MAX_LOOKAHEAD = 12
#: The smallest label share the share term counts (a subsequence without the label is not -inf).
SHARE_FLOOR = 0.05


class Planner:
    """Candidate tables and the stochastic trellis planner.

    Parameters
    ----------
    cut_frames : ndarray of shape (K,)
        Sorted global frame index of each cut point.
    cut_cluster : ndarray of shape (K,)
    cut_logp : ndarray of shape (K,)
        log P′ at each cut point (precomputed pose-space PDF).
    transition : ndarray of shape (Nc, Nc)
        Row-stochastic Markov matrix.
    symbol_probs : ndarray of shape (Ns, Nc)
        ``P(C | symbol)`` (eq. 9).
    frame_labels : ndarray of shape (n_frames,)
    clip_starts, clip_stops : ndarray of shape (n_clips,)
    speed : ndarray of shape (n_frames,) or None
        Scalar speed per frame for velocity interpolation (§IX-A).
    lookahead : int in 1 .. MAX_LOOKAHEAD
    blend_frames : int >= 0
    pdf_weight, goal_floor, goal_tau, share_weight : float
        See the module docstring; ``use_pdf=False`` / ``use_transitions=False``
        switch the two terms off (ablations).
    """

    def __init__(self, cut_frames, cut_cluster, cut_logp, transition, symbol_probs, frame_labels,
                 clip_starts, clip_stops, speed=None, *, lookahead: int = 3, blend_frames: int = 6,
                 pdf_weight: float = 1.0, goal_floor: float = 1e-2, goal_tau: float = 15.0,
                 use_pdf: bool = True, use_transitions: bool = True,
                 uniform: bool = False, waypoint_cut=None, exit_margin: float = 15.0, share_weight: float = 3.0):
        self.cut_frames = np.asarray(cut_frames, dtype=np.int64)
        self.cut_cluster = np.asarray(cut_cluster, dtype=np.int64)
        self.cut_logp = np.asarray(cut_logp, dtype=np.float64)
        self.P = np.asarray(transition, dtype=np.float64)
        self.W = np.asarray(symbol_probs, dtype=np.float64)
        self.frame_labels = np.asarray(frame_labels, dtype=np.int32)
        self.clip_starts = np.asarray(clip_starts, dtype=np.int64)
        self.clip_stops = np.asarray(clip_stops, dtype=np.int64)
        self.speed = None if speed is None else np.asarray(speed, dtype=np.float64)
        if not 1 <= int(lookahead) <= MAX_LOOKAHEAD:
            raise MimicError(f"lookahead must be between 1 and {MAX_LOOKAHEAD}, got {lookahead}")
        if int(blend_frames) < 0:
            raise MimicError(f"blend frames must be >= 0, got {blend_frames}")
        self.lookahead = int(lookahead)
        self.blend_frames = int(blend_frames)
        self.pdf_weight = float(pdf_weight) if use_pdf else 0.0
        self.use_transitions = bool(use_transitions)
        self.uniform = bool(uniform)
        self.goal_floor = float(goal_floor)
        self.goal_tau = float(goal_tau)
        self.waypoint_cut = None if waypoint_cut is None else np.asarray(waypoint_cut, dtype=np.int64)
        self.exit_margin = float(exit_margin)
        self.share_weight = float(share_weight)
        self.n_clusters = int(self.P.shape[0])
        self.n_symbols = int(self.W.shape[0])
        self._build_triplets()
        self._cache: dict = {}

    # -- graph -------------------------------------------------------------------
    def _build_triplets(self) -> None:
        cf, cc = self.cut_frames, self.cut_cluster
        start = subsequences(cf, self.clip_starts)   # cut index of each triplet's start
        end = start + 1                              # cut index of its end
        ks, ls = cc[start], cc[end]
        live, has_cycle = live_clusters(self.n_clusters, ks, ls)
        if not has_cycle:
            raise MimicError("the cut-point graph has no cycle: every path runs into the end of a clip; "
                             "try a larger theta or more medoids")
        ok = live[ks] & live[ls]
        start, end, ks, ls = start[ok], end[ok], ks[ok], ls[ok]
        order = np.argsort(ks, kind="stable")
        self.t_start, self.t_end = start[order], end[order]
        self.t_from, self.t_to = ks[order], ls[order]
        mid = (cf[self.t_start] + cf[self.t_end]) // 2
        self.t_label = self.frame_labels[mid]
        self.live = live
        self.offsets = np.searchsorted(self.t_from, np.arange(self.n_clusters + 1))

    def goal_time(self, command: int) -> np.ndarray:
        """Frames of playing time, per triplet, until a subsequence showing ``command`` can start.

        0 for a triplet that itself shows the label; otherwise its own
        duration plus the shortest route (Dijkstra over clusters, edges
        weighted by subsequence duration) from its end cluster to a cluster
        where such a subsequence starts.  ``inf`` where none is reachable.
        """
        key = ("goal", int(command))
        if key in self._cache:
            return self._cache[key]
        shows = self.t_label == command
        if not np.any(shows):
            return np.full(len(self.t_start), np.inf)
        dur = (self.cut_frames[self.t_end] - self.cut_frames[self.t_start]).astype(np.float64)
        goals = np.unique(self.t_from[shows])
        D = route_times(self.n_clusters, self.t_from, self.t_to, dur, goals)
        self._cache[key] = np.where(shows, 0.0, dur + D[self.t_to])
        return self._cache[key]

    def label_share(self, command: int) -> np.ndarray:
        """Per triplet, the share of its frames (start included, end excluded) that carry label ``command``."""
        key = ("share", int(command))
        if key not in self._cache:
            c = np.concatenate([[0], np.cumsum(self.frame_labels == command, dtype=np.int64)])
            s, e = self.cut_frames[self.t_start], self.cut_frames[self.t_end]
            self._cache[key] = (c[e] - c[s]) / np.maximum(e - s, 1)
        return self._cache[key]

    def cluster_goal_time(self, command: int) -> np.ndarray:
        """Best goal time over each cluster's triplets (inf for clusters without any)."""
        key = ("cgoal", int(command))
        if key not in self._cache:
            g = self.goal_time(command)
            gc = np.full(self.n_clusters, np.inf)
            np.minimum.at(gc, self.t_from, g)
            self._cache[key] = gc
        return self._cache[key]

    # -- scoring -----------------------------------------------------------------
    def log_phi(self, command: int) -> np.ndarray:
        """log φ for every triplet under ``command`` (-1: none), unnormalised."""
        T = len(self.t_start)
        if self.uniform:
            return np.zeros(T)
        lp = np.zeros(T)
        if self.use_transitions:
            lp += np.log(self.P[self.t_from, self.t_to])
        if self.pdf_weight:
            lp += self.pdf_weight * self.cut_logp[self.t_end]
        if command >= 0:
            w = self.W[command]
            pos = w[w > 0]
            floor = self.goal_floor * (pos.min() if pos.size else 1.0)
            lp += np.log(np.maximum(w[self.t_to], floor))          # eq. 10–11, floored
            g = self.goal_time(command)
            lp += np.where(np.isfinite(g), -g / self.goal_tau, -(len(self.frame_labels) / self.goal_tau))
            if self.share_weight:  # among the subsequences that show the label: the purer, the better
                lp += np.where(g == 0, self.share_weight * np.log(np.maximum(self.label_share(command), SHARE_FLOOR)), 0.0)
        return lp

    def _normalised(self, lp: np.ndarray) -> np.ndarray:
        """q_t: φ normalised within each start cluster (eq. 5, step 5)."""
        q = np.empty_like(lp)
        for k in range(self.n_clusters):
            a, b = self.offsets[k], self.offsets[k + 1]
            if b > a:
                x = lp[a:b] - lp[a:b].max()
                e = np.exp(x)
                q[a:b] = e / e.sum()
        return q

    def trellis_values(self, q: np.ndarray, levels: int) -> np.ndarray:
        """Viterbi values V_levels over clusters (scaled so the max is 1)."""
        Q = np.zeros((self.n_clusters, self.n_clusters))
        np.add.at(Q, (self.t_from, self.t_to), q)
        V = self.live.astype(np.float64)
        for _ in range(levels):
            V = (Q * V[None, :]).max(axis=1)
            m = V.max()
            if m > 0:
                V = V / m
        return V

    def tables(self, command: int, lookahead: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per-triplet choice CDF (grouped by start cluster) and the weights behind it."""
        m = self.lookahead if lookahead is None else int(lookahead)
        if not 1 <= m <= MAX_LOOKAHEAD:
            raise MimicError(f"lookahead must be between 1 and {MAX_LOOKAHEAD}, got {lookahead}")
        key = (int(command), m)
        if key not in self._cache:
            q = self._normalised(self.log_phi(command))
            w = q * self.trellis_values(q, m - 1)[self.t_to]
            cdf = np.empty_like(w)
            for k in range(self.n_clusters):
                a, b = self.offsets[k], self.offsets[k + 1]
                if b > a:
                    s = w[a:b].sum()
                    if s <= 0:      # every continuation dies within m steps: fall back to φ
                        ww = q[a:b]
                        s = ww.sum()
                    else:
                        ww = w[a:b]
                    c = np.cumsum(ww) / s
                    c[-1] = 1.0
                    cdf[a:b] = c
            self._cache[key] = (cdf, w)
        return self._cache[key]

    # -- streaming -------------------------------------------------------------------
    def stream(self, seed: int = 0, start_cut: int | None = None, command: int = -1,
               lookahead: int | None = None) -> "PlannerStream":
        """A stateful, seeded synthesis stream (used by :meth:`synthesize` and the viewer)."""
        return PlannerStream(self, seed, start_cut, command, lookahead)

    def synthesize(self, n_frames: int, commands: list[tuple[int, int]] | None = None, seed: int = 0,
                   lookahead: int | None = None) -> dict[str, np.ndarray]:
        """Generate ``n_frames`` output frames.

        ``commands`` is a list of ``(frame, symbol)`` — from output frame
        ``frame`` on, ``symbol`` is requested (-1 clears it).  Returns arrays
        ``pos, prev_pos, blend, cluster, label, command`` of length n_frames.
        """
        commands = sorted(commands or [])
        cmd_frames = np.array([c[0] for c in commands], dtype=np.int64)
        cmd_syms = np.array([c[1] for c in commands], dtype=np.int64)

        def active(frame: int) -> int:
            j = np.searchsorted(cmd_frames, frame, side="right") - 1
            return int(cmd_syms[j]) if j >= 0 else -1

        st = self.stream(seed=seed, command=active(0), lookahead=lookahead)
        parts = [st.first()]
        out = 1
        while out < n_frames:
            st.command = active(out)
            seg = st.next_segment()
            # a command arriving inside this segment may leave it early at a waypoint
            j = np.searchsorted(cmd_frames, out, side="right")
            if j < len(cmd_frames) and cmd_frames[j] < out + len(seg[0]):
                st.command = int(cmd_syms[j])
                seg = st.interrupt(int(cmd_frames[j] - out), seg)
            parts.append(seg)
            out += len(seg[0])
        pos = np.concatenate([p[0] for p in parts])[:n_frames]
        prev = np.concatenate([p[1] for p in parts])[:n_frames]
        blend = np.concatenate([p[2] for p in parts])[:n_frames]
        cluster = np.concatenate([p[3] for p in parts])[:n_frames]
        cmd = np.full(n_frames, -1, dtype=np.int32)
        for f, s in commands:
            cmd[max(int(f), 0):] = s
        label = self.frame_labels[np.rint(pos).astype(np.int64)]
        return {"pos": pos, "prev_pos": prev, "blend": blend.astype(np.float32),
                "cluster": cluster.astype(np.int32), "label": label.astype(np.int32), "command": cmd}


    # -- loops -------------------------------------------------------------------------
    #: Largest (frames + 1) x clusters x clusters table of :meth:`walk_table`, in entries (bytes).
    MAX_WALK_TABLE = 400_000_000

    def walk_table(self, max_frames: int) -> np.ndarray:
        """``R[r, i, j]``: a walk of exactly ``r`` frames from cluster ``i`` (whole playable subsequences,
        no waypoint exits) ends at a cut point of cluster ``j``.

        Dynamic programming over the frames left: ``R[r, i] = OR over triplets t from i with
        duration d_t <= r of R[r - d_t, to_t]``; O(max_frames · triplets · clusters).
        """
        K, N = self.n_clusters, int(max_frames)
        if (N + 1) * K * K > self.MAX_WALK_TABLE:
            raise MimicError(f"a loop of {N} frames over {K} clusters is too long to plan; ask for fewer seconds")
        dur = (self.cut_frames[self.t_end] - self.cut_frames[self.t_start]).astype(np.int64)
        R = np.zeros((N + 1, K, K), dtype=bool)
        R[0] = np.eye(K, dtype=bool)
        for r in range(1, N + 1):
            ok = np.flatnonzero(dur <= r)
            if ok.size:
                np.logical_or.at(R[r], self.t_from[ok], R[r - dur[ok], self.t_to[ok]])
        return R

    def loop(self, n_frames: int, seed: int = 0, lookahead: int | None = None,
             max_shift: int | None = None) -> dict[str, np.ndarray]:
        """A seamless loop of ``n_frames`` output frames (or the nearest length that exists).

        The walk is the planner's own (eq. 6 over the lookahead weights, no command) restricted at
        every choice to the triplets from which a walk of exactly the remaining length can still
        return to the start cluster (:meth:`walk_table`); so the final segment ends at a cut
        point of the cluster the loop starts from, and played again the loop's first segment is one
        of the planner's candidates there: the wrap from the last frame to the first is a real,
        blended transition.  The first segment is rendered as that transition (blended from the
        frames after the final cut point), so the loop is seamless from its first frame.

        ``max_shift`` (default: 10 % of ``n_frames``, at least 30) bounds how far the length may
        move when exactly ``n_frames`` is impossible.  Waypoint exits and velocity interpolation
        are not used (every segment is a whole subsequence at rate 1).  Returns the arrays of
        :meth:`synthesize`.
        """
        n = int(n_frames)
        if n < 2:
            raise MimicError(f"a loop needs at least 2 frames, got {n}")
        shift = max(30, n // 10) if max_shift is None else int(max_shift)
        R = self.walk_table(n + shift)
        live = np.flatnonzero(self.live)
        F = R[:, live, live]                                   # F[m, i]: a closed walk of m frames from live[i]
        lengths = [m for d in range(shift + 1) for m in ((n - d, n + d) if d else (n,)) if m >= 1]
        length = next((m for m in lengths if m <= n + shift and F[m].any()), None)
        if length is None:
            raise MimicError(f"no loop of about {n} frames exists in this model's cut-point graph "
                             f"(none within {shift} frames); try other --seconds")
        rng = np.random.default_rng(seed)
        k0 = int(live[rng.choice(np.flatnonzero(F[length]))])
        G = R[:, :, k0]
        _, w = self.tables(-1, lookahead)
        dur = (self.cut_frames[self.t_end] - self.cut_frames[self.t_start]).astype(np.int64)
        path, k, left = [], k0, length
        while left > 0:
            a, b = self.offsets[k], self.offsets[k + 1]
            t = np.arange(a, b)
            ok = dur[t] <= left
            ok[ok] = G[left - dur[t[ok]], self.t_to[t[ok]]]
            ww = np.where(ok, w[a:b], 0.0)
            if ww.sum() <= 0:                       # allowed triplets all have weight 0: choose among them evenly
                ww = ok.astype(np.float64)
            j = int(t[np.searchsorted(np.cumsum(ww) / ww.sum(), rng.random(), side="right").clip(0, b - a - 1)])
            path.append(j)
            left -= int(dur[j])
            k = int(self.t_to[j])
        parts = []
        prev_end = int(self.cut_frames[self.t_end[path[-1]]])
        for j in path:
            parts.append(self._whole_segment(j, prev_end))
            prev_end = int(self.cut_frames[self.t_end[j]])
        pos, prev, blend, cluster = (np.concatenate([q[i] for q in parts]) for i in range(4))
        return {"pos": pos, "prev_pos": prev, "blend": blend.astype(np.float32), "cluster": cluster.astype(np.int32),
                "label": self.frame_labels[np.rint(pos).astype(np.int64)].astype(np.int32),
                "command": np.full(len(pos), -1, dtype=np.int32)}

    def _whole_segment(self, t: int, a: int) -> tuple[np.ndarray, ...]:
        """Frames of triplet ``t`` played whole at rate 1, entered from source frame ``a`` (blended if a jump)."""
        y = int(self.cut_frames[self.t_start[t]])
        z = int(self.cut_frames[self.t_end[t]])
        n = z - y
        pos = np.arange(y + 1, z + 1, dtype=np.float64)
        prev = np.full(n, np.nan)
        blend = np.zeros(n)
        if y != a and self.blend_frames > 0:
            L = min(self.blend_frames, n - 1)
            last = int(self.clip_stops[np.searchsorted(self.clip_starts, a, side="right") - 1]) - 1
            prev[:L] = np.minimum(a + 1 + np.arange(L), last)
            blend[:L] = 1.0 - np.arange(1, L + 1) / (L + 1)
        return pos, prev, blend, np.full(n, int(self.t_from[t]))


class PlannerStream:
    """One synthesis stream: current position, command, seeded RNG.

    The stream sits at ``frame``, which is the cut point ``cut`` or one of
    its waypoints; candidates are the triplets of ``cut``'s cluster.
    """

    def __init__(self, planner: Planner, seed: int, start_cut: int | None, command: int,
                 lookahead: int | None):
        self.p = planner
        self.rng = np.random.default_rng(seed)
        self.command = int(command)
        self.lookahead = lookahead
        if start_cut is None:
            starts = planner.t_start
            if command >= 0 and np.any(planner.t_label == command):
                starts = starts[planner.t_label == command]
            start_cut = int(starts[self.rng.integers(len(starts))])
        self.cut = int(start_cut)
        self.frame = int(planner.cut_frames[self.cut])
        self.cluster = int(planner.cut_cluster[self.cut])
        self._last = None       # (source frames of the last segment, its end state) for interrupt()

    @property
    def last(self) -> tuple | None:
        """The last subsequence planned, ``(y, z, triplet)`` (what :meth:`interrupt` may shorten), or None."""
        return self._last

    def resume(self, cut: int, frame: int, last: tuple | None = None) -> None:
        """Continue from source ``frame`` standing for cut point ``cut``.

        A re-plan goes back to where an already shown segment ends; ``last``
        is that segment's :attr:`last` record, so that :meth:`interrupt` can
        still leave it early.
        """
        self.cut, self.frame = int(cut), int(frame)
        self.cluster = int(self.p.cut_cluster[self.cut])
        self._last = last

    def first(self) -> tuple[np.ndarray, ...]:
        """The starting frame (the start cut point itself)."""
        f = float(self.frame)
        return (np.array([f]), np.array([np.nan]), np.zeros(1), np.array([self.cluster]))

    def choose(self) -> int:
        """Sample the next triplet from the current cluster (eq. 6 over lookahead weights)."""
        p = self.p
        cdf, _ = p.tables(self.command, self.lookahead)
        k = int(p.cut_cluster[self.cut])
        a, b = p.offsets[k], p.offsets[k + 1]
        j = a + int(np.searchsorted(cdf[a:b], self.rng.random(), side="right"))
        return min(j, b - 1)

    def _exit(self, lo: int, hi: int, planned: float, elapsed0: int) -> tuple[int, int] | None:
        """Earliest waypoint in source frames [lo, hi) that reaches the goal sooner.

        ``planned`` is the playing time (frames) to the goal without leaving;
        leaving at waypoint ``f`` costs ``elapsed0 + (f - lo)`` plus the best
        goal time of the waypoint's cluster.  Returns ``(f, cut)`` or None.
        """
        p = self.p
        if self.command < 0 or p.waypoint_cut is None or hi <= lo:
            return None
        gc = p.cluster_goal_time(self.command)
        w = p.waypoint_cut[lo:hi]
        ok = np.flatnonzero(w >= 0)
        if ok.size == 0:
            return None
        cost = elapsed0 + ok + gc[p.cut_cluster[w[ok]]]
        better = np.flatnonzero(cost + p.exit_margin < planned)
        if better.size == 0:
            return None
        j = ok[better[0]]
        return lo + int(j), int(w[j])

    def next_segment(self) -> tuple[np.ndarray, ...]:
        """Frames of the next subsequence, with a blended entry if it jumps.

        Under a command, a subsequence that does not show the requested
        label is left early at a waypoint when that reaches the goal at
        least ``exit_margin`` frames sooner.  Returns ``(pos, prev_pos,
        blend, cluster)`` arrays.
        """
        p = self.p
        t = self.choose()
        a = self.frame
        y = int(p.cut_frames[p.t_start[t]])
        z = int(p.cut_frames[p.t_end[t]])
        end_cut = int(p.t_end[t])
        k = int(p.t_from[t])
        room = p.blend_frames + 2
        if self.command >= 0:
            g = p.goal_time(self.command)[t]
            if g > 0:
                ex = self._exit(y + room, z - room, g, 0)
                if ex is not None:
                    z, end_cut = ex
        n = z - y
        if y == a or p.blend_frames == 0:
            pos = np.arange(y + 1, z + 1, dtype=np.float64)
            prev = np.full(n, np.nan)
            blend = np.zeros(n)
        else:
            L = min(p.blend_frames, n - 1)
            rate = np.ones(L)
            if p.speed is not None and L > 1:
                va, vy = p.speed[a], p.speed[y]
                if va > 1e-6 and vy > 1e-6:
                    rho = float(np.clip(va / vy, 0.5, 2.0))
                    r = rho + (1.0 - rho) * (np.arange(1, L + 1) / L)
                    K = int(round(r.sum()))
                    if 1 <= K <= n - 1:
                        rate = r * (K / r.sum())
            adv = np.cumsum(rate)
            K = int(round(adv[-1]))
            adv[-1] = K
            pos = np.concatenate([y + adv, np.arange(y + K + 1, z + 1, dtype=np.float64)])
            m = len(pos)
            prev = np.full(m, np.nan)
            last = int(p.clip_stops[np.searchsorted(p.clip_starts, a, side="right") - 1]) - 1
            prev[:L] = np.minimum(a + 1 + np.arange(L), last)   # the old clip plays on, held at its end
            blend = np.zeros(m)
            blend[:L] = 1.0 - np.arange(1, L + 1) / (L + 1)
        self.frame, self.cut = z, end_cut
        self.cluster = int(p.cut_cluster[self.cut])
        self._last = (y, z, t)
        return pos, prev, blend, np.full(len(pos), k)

    def interrupt(self, shown: int, segment: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """A command arrived after ``shown`` frames of ``segment`` were output.

        If the rest of the segment plays a subsequence that does not show
        the new command's label (at its middle frame, or in at least half of
        the frames still to play) and a waypoint after the blend reaches it
        sooner, the segment is cut there and the stream continues from the
        waypoint.  Returns the (possibly shortened) segment.
        """
        p = self.p
        if self._last is None or self.command < 0 or shown >= len(segment[0]):
            return segment
        y, z, t = self._last
        pos = segment[0]
        inb = ~np.isnan(segment[1])
        first_free = max(shown, int(np.flatnonzero(~inb)[0]) if np.any(~inb) else len(pos))
        if first_free >= len(pos) - 1:
            return segment
        if p.goal_time(self.command)[t] == 0:
            # the subsequence shows the label (at its middle frame); it is kept unless what is left of it
            # mostly does not (a long one that wanders through other labels is left like any other)
            rest = p.frame_labels[np.rint(pos[first_free:]).astype(np.int64)]
            if np.mean(rest == self.command) >= 0.5:
                return segment
        f0 = int(np.rint(pos[first_free]))
        room = p.blend_frames + 2
        planned = (self.frame - f0) + p.cluster_goal_time(self.command)[p.cut_cluster[self.cut]]
        ex = self._exit(f0, self.frame - room, planned, 0)
        if ex is None:
            return segment
        f, cut = ex
        keep = first_free + (f - f0) + 1
        self.frame, self.cut = f, cut
        self.cluster = int(p.cut_cluster[cut])
        return tuple(a[:keep] for a in segment)
