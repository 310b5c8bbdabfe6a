"""Exact one-UAV pricing for the hindsight optimum: ``min over S of cost_k(S) - pi(S)`` by
value functions of the free time, piecewise linear and computed backwards.

UAV ``k`` alone, with multipliers ``pi`` on the incidents, chooses which incidents to serve
(in arrival order, within its mask). Its state after serving incident ``i`` is the free time
``F`` at ``i``'s cell, and ``V_i(F)``, the least reduced cost still to come from there, obeys::

    V_i(F) = min(0, min over later j of  a_ij(F) - t_j - pi_j + V_j(a_ij(F) + s_j))

where ``a_ij(F)`` is the UAV's exact arrival at ``j`` (the simulator's ready rule, then the
ETA). With a return home, ``a_ij`` is ``F + D_m`` on the free times where waypoint ``m`` of
the way home is the ready point, ``D_m = T_m + dist(w_m, c_j) / v``, and constant (home) once
``F + T_last <= t_j``; the pieces fall as ``F`` crosses each ``t_j - T_m`` (``D`` grows along
the way home by the triangle inequality). Idle at a cell (``stay``, or the incident was at the
base), ``a_ij(F) = max(F, t_j) + dist(c_i, c_j) / v``. So every ``V_i`` is piecewise linear
with integer slopes, and a backward pass over ``i`` builds each from the later ones: no label
is merged or dropped, and the minimum is exact (``docs/hindsight.md``, "Exact pricing").

The free times where ``a_ij`` jumps are the simulator's float comparisons ``F + T_m < t_j``;
each lower piece is extended ``EDGE`` (relative) to the left over the higher one, so that
rounding at a jump can only lower the function, and the result is lowered by ``SLACK``
(relative) for the rounding of the arithmetic: the value is a lower bound of the exact
minimum that meets it to about 1e-10. Past a horizon (a response to ``i`` longer than it)
``V_i`` is a constant lower bound (:func:`_tail_floor`); :func:`exact_pricing` doubles the
horizon until the set the functions lead to (:func:`_follow`) replays at their minimum, which
proves it exact. :func:`dual_bound` raises the Lagrangian bound these minima give.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from uav_dispatch.sim.hindsight import (
    DISTANCE_SLACK,
    HindsightProblem,
    HindsightSolver,
    _arrival_at,
)
from uav_dispatch.sim.hindsight_columns import ColumnGeneration, _uav_costs

#: How far (relative to the decision time) a lower piece of ``a_ij`` is extended over a jump.
EDGE = 1e-10
#: Rounding allowance of the result, relative to the size of the numbers it adds up.
SLACK = 1e-12
#: The pricing's first horizon (the longest response to one incident its value functions
#: follow exactly), as a multiple of the largest multiplier; it doubles until the minimum is
#: proven exact. Twice the largest multiplier was exact at the first try on hotspots.
HORIZON_FACTOR = 2.0


# ------------------------------------------------------------------ piecewise-linear functions
# A function is a run of contiguous segments: breakpoints x[0] < ... < x[m] and, per segment
# p, its value y[p] at x[p] and its slope s[p]. V_i is 0 past x[m] (stop serving).


@numba.njit(cache=True)
def _push(x: np.ndarray, y: np.ndarray, s: np.ndarray, count: int, x0: float, x1: float,
          y0: float, slope: float) -> int:  # fmt: skip
    """Append the segment ``[x0, x1)`` to a run of ``count`` segments ending at ``x0``;
    continue the last one instead when it is the same line. Returns the new count."""
    if not x1 > x0:
        return count
    if count > 0 and s[count - 1] == slope:
        expected = y[count - 1] + slope * (x0 - x[count - 1])
        if abs(expected - y0) <= 1e-13 * (1.0 + abs(y0)):
            x[count] = x1
            return count
    x[count] = x0
    y[count] = y0
    s[count] = slope
    x[count + 1] = x1
    return count + 1


@numba.njit(cache=True)
def _segment_at(x: np.ndarray, start: int, count: int, at: float) -> int:
    """The last of segments ``start .. start + count - 1`` whose start is at most ``at`` (the
    first one when ``at`` is before them all)."""
    lo = start
    hi = start + count - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if x[mid] <= at:
            lo = mid
        else:
            hi = mid - 1
    return lo


@numba.njit(cache=True)
def _value(x: np.ndarray, y: np.ndarray, s: np.ndarray, start: int, count: int,
           at: float) -> float:  # fmt: skip
    """The function stored in segments ``start .. start + count - 1`` of ``x, y, s`` at
    ``at``: 0 past its end, its first segment's line before its start."""
    if count == 0 or at >= x[start + count]:
        return 0.0
    q = _segment_at(x, start, count, at)
    return y[q] + s[q] * (at - x[q])


@numba.njit(cache=True)
def _lower(ax: np.ndarray, ay: np.ndarray, as_: np.ndarray, an: int, gx: np.ndarray,
           gy: np.ndarray, gs: np.ndarray, gn: int, ox: np.ndarray, oy: np.ndarray,
           os_: np.ndarray) -> int:  # fmt: skip
    """``min(a, g)`` into ``o``, where ``g``'s domain lies inside ``a``'s (both contiguous
    runs); ``a`` alone outside ``g``. Returns the number of segments of ``o``."""
    out = 0
    p = 0
    q = 0
    u = ax[0]
    end = ax[an]
    while u < end:
        while p < an - 1 and ax[p + 1] <= u:
            p += 1
        inside = gn > 0 and gx[0] <= u < gx[gn]
        if inside:
            while q < gn - 1 and gx[q + 1] <= u:
                q += 1
        w = ax[p + 1]
        if inside:
            w = min(w, gx[q + 1])
        elif gn > 0 and u < gx[0]:
            w = min(w, gx[0])
        va = ay[p] + as_[p] * (u - ax[p])
        if not inside:
            out = _push(ox, oy, os_, out, u, w, va, as_[p])
            u = w
            continue
        vg = gy[q] + gs[q] * (u - gx[q])
        da = va - vg
        dw = da + (as_[p] - gs[q]) * (w - u)
        if da <= 0.0 and dw <= 0.0:
            out = _push(ox, oy, os_, out, u, w, va, as_[p])
        elif da >= 0.0 and dw >= 0.0:
            out = _push(ox, oy, os_, out, u, w, vg, gs[q])
        else:
            cross = u + da / (gs[q] - as_[p])
            cross = min(max(cross, u), w)
            if da < 0.0:
                out = _push(ox, oy, os_, out, u, cross, va, as_[p])
                out = _push(ox, oy, os_, out, cross, w, vg + gs[q] * (cross - u), gs[q])
            else:
                out = _push(ox, oy, os_, out, u, cross, vg, gs[q])
                out = _push(ox, oy, os_, out, cross, w, va + as_[p] * (cross - u), as_[p])
        u = w
    return out


@numba.njit(cache=True)
def _grow(a: np.ndarray, need: int) -> np.ndarray:
    """``a`` itself when it holds ``need`` entries, else a copy at least twice as long."""
    if a.size >= need:
        return a
    b = np.empty(max(need, 2 * a.size), dtype=a.dtype)
    b[: a.size] = a
    return b


@numba.njit(cache=True)
def _stop(x: np.ndarray, floor: np.ndarray, start: int, count: int, t: float, pi_j: float,
          s_j: float, d0: float) -> float:  # fmt: skip
    """A free time after ``i`` from which serving ``j`` next never costs less than 0: with
    ``d0 = dist(c_i, c_j) / v`` (no piece of ``a_ij`` is below ``F + d0``) and ``floor``, the
    suffix minima of ``V_j`` (0 past its end), the term is at least
    ``F + d0 - t_j - pi_j + floor(F + d0 + s_j)``, which does not decrease with ``F``."""
    tail = t + pi_j - d0  # where V_j is 0
    if count == 0 or x[start + count] - s_j - t - pi_j < 0.0:
        return tail
    lo = start
    hi = start + count
    while lo < hi:  # the first breakpoint q where the lower bound reaches 0
        mid = (lo + hi) // 2
        below = floor[mid] if mid < start + count else 0.0
        if x[mid] - s_j - t - pi_j + below >= 0.0:
            hi = mid
        else:
            lo = mid + 1
    return x[lo] - d0 - s_j


# ------------------------------------------------------------------ the backward pass
@numba.njit(cache=True)
def _term(k: int, i: int, j: int, start: float, stop: float, pi: np.ndarray,
          times: np.ndarray, service: np.ndarray, inc: np.ndarray, dist: np.ndarray,
          bases: np.ndarray, speeds: np.ndarray, returns: bool, plan_cells: np.ndarray,
          plan_times: np.ndarray, plan_len: np.ndarray, vx: np.ndarray, vy: np.ndarray,
          vs: np.ndarray, v_start: np.ndarray, v_count: np.ndarray, gx: np.ndarray,
          gy: np.ndarray, gs: np.ndarray) -> int:  # fmt: skip
    """``a_ij(F) - t_j - pi_j + V_j(a_ij(F) + s_j)`` on the free times ``[start, stop)`` after
    ``i`` where ``a_ij`` is not constant, into ``g``; returns its number of segments."""
    t = times[j]
    v = speeds[k]
    edge = EDGE * (1.0 + abs(t))
    moving = returns and inc[i] != bases[k]
    pieces = plan_len[k, i] if moving else 1
    count = 0
    vj0 = v_start[j]
    vjn = v_count[j]
    end_j = vx[vj0 + vjn] if vjn > 0 else -np.inf
    for piece in range(pieces - 1, -1, -1):
        if moving:
            # Waypoint ``piece`` is the ready point for F in [t - T_m, t - T_(m-1)), each
            # lower piece (smaller m) pulled ``edge`` to the left over the jump.
            u = t - plan_times[k, i, piece] - (edge if piece < pieces - 1 else 0.0)
            w = t - plan_times[k, i, piece - 1] - edge if piece > 0 else np.inf
            offset = plan_times[k, i, piece] + dist[plan_cells[k, i, piece], j] / v
        else:
            u = t
            w = np.inf
            offset = dist[inc[i], j] / v
        u = max(u, start)
        w = min(w, stop)
        if not w > u:
            continue
        shift = offset + service[j]
        base = offset - t - pi[j]
        f = u
        while f < w:
            x = f + shift
            if vjn == 0 or x >= end_j:
                count = _push(gx, gy, gs, count, f, w, f + base, 1.0)
                break
            lo = _segment_at(vx, vj0, vjn, x)
            seg_end = min(vx[lo + 1] - shift, w)
            if not seg_end > f:  # rounding at a breakpoint: step onto the next one
                seg_end = min(np.nextafter(vx[lo + 1], np.inf) - shift, w)
                if not seg_end > f:
                    seg_end = np.nextafter(f, np.inf)
            value = f + base + vy[lo] + vs[lo] * (x - vx[lo])
            count = _push(gx, gy, gs, count, f, seg_end, value, 1.0 + vs[lo])
            f = seg_end
    return count


@numba.njit(cache=True)
def _tail_floor(k: int, i: int, h: float, pi: np.ndarray, times: np.ndarray,
                service: np.ndarray, inc: np.ndarray, dist: np.ndarray, speeds: np.ndarray,
                mask: np.ndarray, vx: np.ndarray, vy: np.ndarray, vs: np.ndarray,
                lm: np.ndarray, v_start: np.ndarray, v_count: np.ndarray) -> float:  # fmt: skip
    """A lower bound of ``V_i(F)`` for every ``F >= h``: the UAV is at ``c_i`` at ``F``, so by
    Lemma 1 it arrives at a later ``j`` at some ``a >= max(t_j, h + dist(c_i, c_j) / v)``
    (distances scaled by ``1 - DISTANCE_SLACK`` against rounding), and serving ``j`` next
    costs at least the least ``a - t_j - pi_j + V_j(a + s_j)`` over those ``a``; ``lm`` holds
    the suffix minima of ``a + V_j(a + s_j)`` at ``V_j``'s segment starts (the function
    increases along each segment, slope ``1 + s``)."""
    v = speeds[k]
    best = 0.0
    for j in range(i + 1, times.size):
        if not mask[j, k]:
            continue
        earliest = max(times[j], h + dist[inc[i], j] * (1.0 - DISTANCE_SLACK) / v)
        x = earliest + service[j]
        start = v_start[j]
        count = v_count[j]
        if count == 0 or x >= vx[start + count]:
            least = earliest
        elif x < vx[start]:
            least = lm[start]
        else:
            lo = _segment_at(vx, start, count, x)
            least = min(earliest + vy[lo] + vs[lo] * (x - vx[lo]), lm[lo + 1])
        best = min(best, least - times[j] - pi[j])
    return best


@numba.njit(cache=True)
def _value_functions(
    k: int, pi: np.ndarray, times: np.ndarray, service: np.ndarray, inc: np.ndarray,
    dist: np.ndarray, bases: np.ndarray, speeds: np.ndarray, returns: bool, mask: np.ndarray,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray, horizon: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:  # fmt: skip
    """Every ``V_i`` of UAV ``k`` at multipliers ``pi`` (segments ``v_start[i] ..
    v_start[i] + v_count[i] - 1`` of ``vx, vy, vs``; none for an incident outside the mask)
    and the start's value ``min(0, min over j of H_j)``, ``H_j`` serving ``j`` first, from
    the base at ``t_j`` (not lowered by the rounding allowance).

    ``V_i`` is exact on the free times ``[t_i + s_i, t_i + s_i + horizon)``; past them (a
    response to ``i`` of more than ``horizon``) it is the constant :func:`_tail_floor`, a
    lower bound of ``V_i`` there, so every value stays a lower bound (``horizon = inf``:
    exact everywhere)."""
    n = times.size
    v = speeds[k]
    vx = np.zeros(1024)
    vy = np.zeros(1024)
    vs = np.zeros(1024)
    v_start = np.zeros(n, dtype=np.int64)
    v_count = np.zeros(n, dtype=np.int64)
    vm = np.zeros(1024)  # suffix minima of each V_i, per segment
    lm = np.zeros(1024)  # suffix minima of (a + V_i(a + s_i)) at segment starts
    used = 0
    home = np.full(n, np.inf)  # H_j
    size = 256
    ax = np.zeros(size + 1)
    ay = np.zeros(size)
    as_ = np.zeros(size)
    bx = np.zeros(size + 1)
    by = np.zeros(size)
    bs = np.zeros(size)
    gx = np.zeros(size + 1)
    gy = np.zeros(size)
    gs = np.zeros(size)
    const = np.full(n + 1, np.inf)
    for i in range(n - 1, -1, -1):
        if not mask[i, k]:
            continue
        lo = times[i] + service[i] - EDGE * (1.0 + abs(times[i]))
        h = lo + horizon
        moving = returns and inc[i] != bases[k]
        back = plan_times[k, i, plan_len[k, i] - 1] if moving else 0.0
        cell = bases[k] if moving else inc[i]
        # Constant part: for F below j's breakpoint (home by t_j, or idle until it) serving
        # j costs the same whatever F; their suffix minima make a step function of F.
        const[n] = 0.0
        for j in range(n - 1, i, -1):
            c = np.inf
            if mask[j, k]:
                if moving:
                    c = home[j]
                else:
                    arrival = times[j] + dist[cell, j] / v
                    after = _value(vx, vy, vs, v_start[j], v_count[j], arrival + service[j])
                    c = arrival - times[j] - pi[j] + after
            const[j] = min(const[j + 1], c)
        # The active window, ``an`` segments ending at ``a_hi``: the part of V_i that later
        # incidents may still lower; left of it V_i is final (``out`` segments).
        an = 0
        a_hi = lo
        step = i + 1  # the constant part's next breakpoint
        out_start = used
        out = 0
        for j in range(i + 1, n + 1):
            if j < n and not mask[j, k]:
                continue
            last = j == n
            if not last:
                s0 = max(lo, times[j] - back)
                last = s0 >= h
            if last:
                s0 = np.inf
                stop = -np.inf
            else:
                # Past ``stop`` the term is positive: nothing to lower there.
                d0 = dist[inc[i], j] / v
                stop = _stop(vx, vm, v_start[j], v_count[j], times[j], pi[j], service[j], d0)
                stop = min(stop, h)
            # Finish the window left of s0: it is final.
            done = 0
            while done < an and ax[done + 1] <= s0:
                done += 1
            if done > 0:
                need = used + out + done + 2
                vx = _grow(vx, need)
                vy = _grow(vy, need)
                vs = _grow(vs, need)
                for p in range(done):
                    out = _push(vx[out_start:], vy[out_start:], vs[out_start:], out, ax[p],
                                ax[p + 1], ay[p], as_[p])  # fmt: skip
                for p in range(done, an):
                    ax[p - done] = ax[p]
                    ay[p - done] = ay[p]
                    as_[p - done] = as_[p]
                ax[an - done] = ax[an]
                an -= done
            if last:
                break
            if not stop > s0:
                continue
            # Extend the window to ``stop`` with the constant part.
            while a_hi < stop:
                while step < n and (not mask[step, k] or times[step] - back <= a_hi):
                    step += 1
                nxt = times[step] - back if step < n else np.inf
                seg_end = min(nxt, stop)
                if nxt == np.inf:
                    seg_end = stop
                if an + 2 >= ax.size:
                    ax = _grow(ax, 2 * ax.size)
                    ay = _grow(ay, 2 * ay.size)
                    as_ = _grow(as_, 2 * as_.size)
                an = _push(ax, ay, as_, an, a_hi, seg_end, min(0.0, const[step]), 0.0)
                a_hi = seg_end
            need = 2 * (plan_times.shape[2] + v_count[j]) + 8
            if gx.size < need:
                gx = np.zeros(need + 1)
                gy = np.zeros(need)
                gs = np.zeros(need)
            gn = _term(k, i, j, s0, stop, pi, times, service, inc, dist, bases, speeds, returns,
                       plan_cells, plan_times, plan_len, vx, vy, vs, v_start, v_count, gx, gy,
                       gs)  # fmt: skip
            if gn == 0:
                continue
            need = 2 * (an + gn) + 4
            if bx.size < need:
                bx = np.zeros(need + 1)
                by = np.zeros(need)
                bs = np.zeros(need)
            bn = _lower(ax, ay, as_, an, gx, gy, gs, gn, bx, by, bs)
            ax, bx = bx, ax
            ay, by = by, ay
            as_, bs = bs, as_
            an = bn
        # The constant part past the window, to its last breakpoint (0 beyond) or ``h``.
        while a_hi < h:
            while step < n and (not mask[step, k] or times[step] - back <= a_hi):
                step += 1
            if step >= n and horizon == np.inf:
                break
            nxt = min(times[step] - back if step < n else np.inf, h)
            need = used + out + 4
            vx = _grow(vx, need)
            vy = _grow(vy, need)
            vs = _grow(vs, need)
            value = min(0.0, const[step])
            out = _push(vx[out_start:], vy[out_start:], vs[out_start:], out, a_hi, nxt, value,
                        0.0)  # fmt: skip
            a_hi = nxt
        if horizon < np.inf:
            floor = _tail_floor(k, i, h, pi, times, service, inc, dist, speeds, mask, vx, vy,
                                vs, lm, v_start, v_count)  # fmt: skip
            if floor < 0.0:
                out = _push(vx[out_start:], vy[out_start:], vs[out_start:], out, h, np.inf,
                            floor, 0.0)  # fmt: skip
        # Trailing zeros are the default past the end.
        while out > 0 and vs[out_start + out - 1] == 0.0 and vy[out_start + out - 1] == 0.0:
            out -= 1
        v_start[i] = out_start
        v_count[i] = out
        vm = _grow(vm, out_start + out + 1)
        lm = _grow(lm, out_start + out + 1)
        below = 0.0
        lm[out_start + out] = vx[out_start + out] - service[i] if out > 0 else np.inf
        for p in range(out_start + out - 1, out_start - 1, -1):
            right = vy[p] + vs[p] * (vx[p + 1] - vx[p]) if vs[p] != 0.0 else vy[p]
            below = min(below, vy[p], right)
            vm[p] = below
            lm[p] = min(lm[p + 1], vx[p] - service[i] + vy[p])
        used = out_start + out + 1
        arrival = times[i] + dist[bases[k], i] / v
        home[i] = arrival - times[i] - pi[i] + _value(vx, vy, vs, out_start, out,
                                                      arrival + service[i])  # fmt: skip
    first = 0.0
    for j in range(n):
        if mask[j, k]:
            first = min(first, home[j])
    return vx, vy, vs, v_start, v_count, first


@numba.njit(cache=True)
def _follow(
    k: int, pi: np.ndarray, times: np.ndarray, service: np.ndarray, inc: np.ndarray,
    dist: np.ndarray, bases: np.ndarray, speeds: np.ndarray, returns: bool, mask: np.ndarray,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray, vx: np.ndarray,
    vy: np.ndarray, vs: np.ndarray, v_start: np.ndarray, v_count: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The set the value functions lead to: from the start, the next incident whose exact
    arrival and ``V`` after it are least, until stopping is cheapest."""
    n = times.size
    v = speeds[k]
    chosen = np.zeros(n, dtype=np.bool_)
    last = -1
    free = 0.0
    while True:
        best = 0.0
        pick = -1
        pick_free = 0.0
        for j in range(last + 1, n):
            if not mask[j, k]:
                continue
            if last < 0:
                arrival = times[j] + dist[bases[k], j] / v
            else:
                arrival = _arrival_at(k, last, free, j, times, inc, dist, bases, speeds,
                                      returns, plan_cells, plan_times, plan_len)  # fmt: skip
            after = arrival + service[j]
            value = arrival - times[j] - pi[j] + _value(vx, vy, vs, v_start[j], v_count[j],
                                                        after)  # fmt: skip
            if value < best:
                best = value
                pick = j
                pick_free = after
        if pick < 0:
            return chosen
        chosen[pick] = True
        last = pick
        free = pick_free


def exact_pricing(
    p: HindsightProblem, k: int, pi: np.ndarray, horizon: float | None = None
) -> tuple[float, np.ndarray]:
    """``(bound, chosen)``: a lower bound on ``min over S of cost_k(S) - pi(S)`` for UAV ``k``
    that meets the minimum up to rounding (about 1e-10 relative), and the set (bool ``(n,)``)
    the value functions lead to, a real set whose replayed reduced cost is the minimum up to
    the same rounding.

    ``horizon``: how long a response the value functions follow exactly (see
    :func:`_value_functions`); ``None`` starts at :data:`HORIZON_FACTOR` times the largest
    multiplier and doubles it until the set's replayed reduced cost meets the bound, which
    proves the bound exact (it is below the minimum, and the set is above it).
    """
    pi = np.ascontiguousarray(pi, dtype=np.float64)
    scale = float(np.abs(pi).sum() + p.n * (float(p.times.max(initial=0.0)) + 1.0))
    slack = SLACK * scale
    if horizon is None:
        span = HORIZON_FACTOR * max(float(pi.max(initial=0.0)), 1.0)
        exact = False
    else:
        span = float(horizon)
        exact = True
    best = -math.inf
    while True:
        vx, vy, vs, start, count, first = _value_functions(
            k, pi, p.times, p.service, p.inc, p.dist, p.bases, p.speeds, p.returns, p.mask,
            p.plan_cells, p.plan_times, p.plan_len, span,
        )  # fmt: skip
        chosen = _follow(k, pi, p.times, p.service, p.inc, p.dist, p.bases, p.speeds,
                         p.returns, p.mask, p.plan_cells, p.plan_times, p.plan_len, vx, vy, vs,
                         start, count)  # fmt: skip
        best = max(best, first - slack)
        if exact or span == math.inf:
            return best, chosen
        replayed = 0.0
        if chosen.any():
            replayed = float(_uav_costs(k, chosen[None, :], p.times, p.inc, p.dist, p.service,
                                        p.bases, p.speeds, p.returns, p.plan_cells,
                                        p.plan_times, p.plan_len)[0] - pi @ chosen)  # fmt: skip
        if replayed - best <= 1e-9 * (1.0 + abs(replayed)) + 2.0 * slack:
            return best, chosen
        span = 2.0 * span if span < 1e6 else math.inf


# ------------------------------------------------------------------ the Lagrangian bound
def lagrangian(p: HindsightProblem, pi: np.ndarray) -> tuple[float, list[np.ndarray]]:
    """``L(pi) = sum_j pi_j + sum_k min(0, min over S of cost_k(S) - pi(S))`` over the
    servable incidents, a lower bound on every plan's sum of responses (``docs/hindsight.md``),
    each UAV's minimum by :func:`exact_pricing`; and each UAV's set (empty where no set has a
    negative reduced cost)."""
    served = p.mask.any(axis=1)
    pi = np.where(served, pi, 0.0).astype(np.float64)
    value = float(pi.sum())
    sets = []
    for k in range(p.k):
        low, chosen = exact_pricing(p, k, pi)
        if low < 0.0:
            value += low
            sets.append(chosen)
        else:
            sets.append(np.zeros(p.n, dtype=np.bool_))
    return value, sets


#: Constant multipliers tried first, as multiples of the incumbent's mean response.
START_LEVELS = (0.6, 0.8, 1.0, 1.2)
#: Share of the bound's time for subgradient steps before the stabilised column generation.
SUBGRADIENT_SHARE = 0.5
#: Weight of the best multipliers in the smoothed duals the column generation prices at.
SMOOTHING = 0.7
#: Share of the bound's time kept for the integer master over the columns.
INTEGER_SHARE = 0.1


@dataclass
class DualResult:
    """What :func:`dual_bound` found.

    Attributes:
        bound: The best ``L(pi)`` (a lower bound on every plan's sum of responses).
        pi: Its multipliers.
        lp_value: The last master LP's value (``inf`` before the first).
        converged: The exact pricing found no column of negative reduced cost at the master's
            duals: the bound is the LP relaxation's value.
        evaluations: ``L(pi)`` evaluations (each prices every UAV exactly).
        columns: Columns in the pool.
        actions: The integer master's plan (or None), cost ``cost``.
    """

    bound: float = -math.inf
    pi: np.ndarray | None = None
    lp_value: float = math.inf
    converged: bool = False
    evaluations: int = 0
    columns: int = 0
    actions: np.ndarray | None = None
    cost: float = math.inf


def dual_bound(
    solver: HindsightSolver, plans: list[np.ndarray], deadline: float, upper: float
) -> DualResult:
    """The Lagrangian bound with exact pricing, until ``deadline``; ``upper`` is the
    incumbent's cost (the bound stops when it meets it, and the subgradient steps aim at it).

    First constant multipliers (:data:`START_LEVELS`), then subgradient steps (Polyak's)
    for :data:`SUBGRADIENT_SHARE` of the time, then column generation over the sets every
    evaluation found and the columns of ``plans``: the master LP's duals, smoothed towards the
    best multipliers so far (weight :data:`SMOOTHING`, less after a round that finds no
    column for the LP), are priced exactly, so every round's ``L`` is a bound, and a round
    at the LP's own duals that finds no column proves the LP's value a bound. The integer
    master over the pool makes a plan with the time left (:data:`INTEGER_SHARE`).
    """
    started = time.perf_counter()
    ascent = _DualAscent(solver, plans, upper)
    if ascent.start(deadline):
        span = deadline - started
        ascent.subgradient(started + SUBGRADIENT_SHARE * span)
        ascent.columns(deadline - INTEGER_SHARE * span if math.isfinite(span) else deadline)
        ascent.integer_master(deadline)
    ascent.result.columns = len(ascent.cg.costs)
    return ascent.result


class _DualAscent:
    """The state of :func:`dual_bound`: the best multipliers, the column pool, the result."""

    def __init__(self, solver: HindsightSolver, plans: list[np.ndarray], upper: float) -> None:
        self.solver = solver
        self.p = solver.p
        self.served = self.p.mask.any(axis=1)
        self.upper = upper
        self.tol = 1e-9 * (1.0 + abs(upper))
        self.result = DualResult()
        self.cg = ColumnGeneration(solver)
        for plan in plans:
            self.cg.add_plan(plan)

    def evaluate(self, pi: np.ndarray) -> tuple[float, list[np.ndarray]]:
        """``L(pi)`` and each UAV's set; the sets join the pool, the best bound is kept."""
        value, sets = lagrangian(self.p, pi)
        self.result.evaluations += 1
        for k, chosen in enumerate(sets):
            self.cg.add_columns(k, chosen[None, :])
        if value > self.result.bound:
            self.result.bound, self.result.pi = value, np.where(self.served, pi, 0.0)
        return value, sets

    def closed(self) -> bool:
        """The bound meets the incumbent: nothing left to prove."""
        return self.result.bound >= self.upper - self.tol

    def start(self, deadline: float) -> bool:
        """The constant multipliers; whether there is time and a gap left after them."""
        mean = self.upper / max(int(self.served.sum()), 1)
        for level in START_LEVELS:
            self.evaluate(np.where(self.served, level * mean, 0.0))
            if self.closed() or time.perf_counter() >= deadline:
                return False
        return True

    def subgradient(self, stop: float) -> None:
        """Polyak steps towards the incumbent's cost from the best multipliers, the step
        halved after 10 evaluations without a better bound."""
        assert self.result.pi is not None
        pi = self.result.pi.copy()
        theta, stale, best = 1.0, 0, self.result.bound
        while time.perf_counter() < stop and theta > 1e-4 and not self.closed():
            value, sets = self.evaluate(pi)
            if self.result.bound > best + self.tol:
                best, stale = self.result.bound, 0
            else:
                stale += 1
                if stale >= 10:
                    theta, stale = theta / 2.0, 0
            g = np.where(self.served, 1.0 - np.sum(sets, axis=0), 0.0)
            norm = float(g @ g)
            if norm == 0.0:
                return
            pi = pi + theta * max(self.upper - value, self.tol) / norm * g

    def columns(self, stop: float) -> None:
        """Column generation with duals smoothed towards the best multipliers, until
        ``stop`` or until the LP's own duals price no column (converged)."""
        cg = self.cg
        while time.perf_counter() < stop and not self.closed():
            self.result.lp_value = cg.solve_lp()
            lp_pi = cg.pi.copy()
            weight = SMOOTHING
            while True:
                assert self.result.pi is not None
                _, sets = self.evaluate(weight * self.result.pi + (1.0 - weight) * lp_pi)
                found = any(
                    chosen.any() and cg.cost(k, chosen) - lp_pi @ chosen - cg.mu[k] < -self.tol
                    for k, chosen in enumerate(sets)
                )
                if found or weight == 0.0 or time.perf_counter() >= stop:
                    break
                weight = max(0.0, weight - 0.25)
            if not found and weight == 0.0:
                self.result.converged = True
                return

    def integer_master(self, deadline: float) -> None:
        """The integer master over the pool: a plan, until ``deadline``."""
        actions = self.cg.solve_integer(max(deadline - time.perf_counter(), 0.05))
        if actions is not None:
            self.result.actions = actions
            self.result.cost = self.solver.cost(actions)
