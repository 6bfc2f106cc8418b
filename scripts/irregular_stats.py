"""Time averages of a regime that is neither steady nor periodic, with their statistical error (docs/attractor.md 4.5).

Reads the per-cycle JSON lines that ``scripts/held_orbit.py --log`` writes (one cycle of the Poincare section each:
its ``period`` and the means over it) and prints, for each quantity, the time average over the cycles after
``--skip``, its standard error by batch means, the integrated autocorrelation time, and the two halves' averages
against each other (a drift). Then a test of determinism on the section coordinate and on the cycle's mean force
(nearest-neighbour prediction in a delay embedding): how well each sequence predicts itself ``h`` cycles ahead,
and the strongest lines of its spectrum (a quasi-periodic regime puts its variance in a few). Last the slow drift:
means over windows of a few modulation periods (``MODULATIONS``), and the limit of a geometric approach fitted to them.

    PYTHONPATH=. python scripts/irregular_stats.py held15c.jsonl --skip 100
    PYTHONPATH=. python scripts/irregular_stats.py held15c.jsonl held15r.jsonl --skip 100   # side by side

Batch means: the cycles are split into ``--batches`` consecutive batches; each batch's time average is one sample,
and the standard error is their standard deviation over ``sqrt(batches)``. It holds when a batch is much longer
than the correlation time, which the printed ``tau`` (in cycles; Sokal's window, ``c = 5``) lets one check.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math

import numpy as np

from rodsim.dynamics.returnmap import spectrum

QUANTITIES = ("force_mean", "amplitude", "amplitude_s", "period", "U_mean")
#: the drift's windows span one of these numbers of modulation periods (the mean force's strongest spectral line)
MODULATIONS = (3, 4, 5, 6, 7, 8)


def load(path):
    """The per-cycle records of a log (``.jsonl``, or gzipped ``.jsonl.gz`` as in ``docs/data/held/``)."""
    with (gzip.open(path, "rt") if path.endswith(".gz") else open(path)) as f:
        return [json.loads(line) for line in f if line.strip()]


def weighted_mean(q, w):
    return float(np.sum(q * w) / np.sum(w))


def batch_means(q, w, batches):
    """``(mean, standard error)`` of the period-weighted average of ``q`` by ``batches`` consecutive batches."""
    n = len(q) // batches
    if n < 1:
        return weighted_mean(q, w), math.nan
    m = np.array([weighted_mean(q[k * n:(k + 1) * n], w[k * n:(k + 1) * n]) for k in range(batches)])
    return weighted_mean(q, w), float(np.std(m, ddof=1) / math.sqrt(batches))


def tau_int(q, c=5.0):
    """The integrated autocorrelation time of the sequence ``q`` (in samples), with Sokal's automatic window:
    the smallest ``M`` with ``M >= c tau(M)``."""
    x = np.asarray(q, float) - np.mean(q)
    n = len(x)
    if n < 4 or not np.any(x):
        return math.nan
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    acf = acf / acf[0]
    tau = 1.0
    for M in range(1, n):
        tau = 1.0 + 2.0 * float(np.sum(acf[1:M + 1]))
        if M >= c * tau:
            break
    return tau


def prediction_error(r, dim=3, horizons=(1, 2, 4, 8)):
    """The nearest-neighbour forecast error of the sequence ``r`` over its standard deviation, ``h`` steps ahead.

    Each point of the second half, embedded as ``(r_k, r_k-1, ..., r_k-dim+1)``, is forecast by the successor of
    its nearest neighbour in the first half. Low-dimensional determinism forecasts well at ``h = 1``; a
    quasi-periodic sequence as well at every ``h``; chaos worse as ``h`` grows; noise (or a dimension far above
    ``dim``) about ``sqrt(2)`` at every ``h``.
    """
    r = np.asarray(r, float)
    n = len(r)
    hmax = max(horizons)
    if n < 4 * (dim + hmax):
        return {}
    E = np.array([r[k - dim + 1:k + 1][::-1] for k in range(dim - 1, n)])  # row j: the embedding of r[j + dim - 1]
    idx = np.arange(dim - 1, n)
    half = n // 2
    lib = np.flatnonzero(idx < half - hmax)
    tgt = np.flatnonzero(idx >= half)
    tgt = tgt[idx[tgt] + hmax < n]
    sd = float(np.std(r))
    out = {}
    for h in horizons:
        err = []
        for j in tgt:
            dist = np.max(np.abs(E[lib] - E[j]), axis=1)
            nb = idx[lib[int(np.argmin(dist))]]
            err.append(r[nb + h] - r[idx[j] + h])
        out[h] = float(np.sqrt(np.mean(np.square(err))) / sd) if sd > 0 else math.nan
    return out


def spectral_peaks(q, peaks=3, width=2):
    """The ``peaks`` strongest lines of ``q``'s periodogram (:func:`rodsim.dynamics.returnmap.spectrum`: linear trend
    removed, Hann window): ``[(period in samples, fraction of the variance within +-width bins)]``, strongest
    first, each line's frequency placed between bins by a parabola through the log power of its bin and the two
    beside it. A quasi-periodic sequence puts nearly all its variance in a few lines; broadband chaos and noise
    spread it (a line then holds ~``(2 width + 1) / (n / 2)``)."""
    f, p = spectrum(q)
    p = np.array(p, float)
    p[0] = 0.0
    total, out = float(np.sum(p)), []
    if total <= 0:
        return out
    df = f[1] - f[0]
    for _ in range(peaks):
        k = int(np.argmax(p))
        lo, hi = max(k - width, 1), min(k + width + 1, len(p))
        kk = float(k)
        if 1 <= k < len(p) - 1 and min(p[k - 1], p[k + 1]) > 0:
            a, b, c = np.log(p[k - 1]), np.log(p[k]), np.log(p[k + 1])
            kk += 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
        out.append((1.0 / (kk * df) if kk > 0 else math.inf, float(np.sum(p[lo:hi])) / total))
        p[lo:hi] = 0.0
    return out


def window_means(q, w, window):
    """Period-weighted means of ``q`` over consecutive windows of ``window`` cycles (the last partial one left out):
    a window of whole modulation periods averages the modulation out and leaves the slow drift."""
    n = len(q) // window
    return np.array([weighted_mean(q[k * window:(k + 1) * window], w[k * window:(k + 1) * window]) for k in range(n)])


def geometric_tail(m, grid=2000):
    """The least-squares ``m_j = a + b r^j`` through the window means ``m`` (``0 < r < 1``): ``(a, r, rms)``, the
    limit the sequence approaches, its ratio per window and the fit's residual. ``r`` at the grid's end (near 1)
    means a drift the windows do not yet bend: ``a`` is then no estimate."""
    m = np.asarray(m, float)
    j = np.arange(len(m))
    best = (math.inf, math.nan, math.nan)
    if len(m) < 4:
        return best[1], best[2], best[0]
    for r in np.linspace(0.0, 1.0, grid + 1)[1:-1]:
        A = np.column_stack([np.ones_like(m), r ** j])
        coef, *_ = np.linalg.lstsq(A, m, rcond=None)
        rms = float(np.sqrt(np.mean((A @ coef - m) ** 2)))
        if rms < best[0]:
            best = (rms, float(coef[0]), float(r))
    return best[1], best[2], best[0]


def spans(recs, n, last):
    """The time that ``n`` consecutive cycles span, over one rotation period (2 pi in the DAE's units), for each
    run of ``n`` among the last ``last`` cycles: a locked orbit of ``n`` crossings gives one value."""
    te = np.array([c["t0"] + c["period"] for c in recs])
    d = (te[n:] - te[:-n]) / (2 * math.pi)
    return d[-last:]


#: a window of ``--orbit`` cycles whose span is this far (rotation periods) from the median holds a crossing more or
#: fewer than one orbit: a cycle is 0.3-1.2 turns long in the folded regime, so one crossing more or fewer moves it
#: by at least that, and one orbit's span wanders by 0.01 turn
ORBIT_SPAN_TOL = 0.25


def orbit_means(recs, n, key="force_mean"):
    """``(span, mean)`` of each consecutive window of ``n`` cycles from the first: the time it spans over one
    rotation period and the period-weighted mean of ``key`` over it. On an orbit of ``n`` section crossings a
    window is one period, so its mean is the orbit's time average whatever the phase it starts at, and a drift
    between windows is the orbit's own (a crossing lost or gained at a tangency changes ``n``: the spans say so)."""
    out = []
    for k in range(0, len(recs) - n + 1, n):
        w = np.array([c["period"] for c in recs[k:k + n]])
        q = np.array([c[key] for c in recs[k:k + n]], float)
        out.append((float(np.sum(w)) / (2 * math.pi), float(np.sum(w * q) / np.sum(w))))
    return out


def summary(recs, batches):
    """The statistics of the cycles ``recs`` (the transient already left out)."""
    w = np.array([c["period"] for c in recs])
    rows = {}
    for k in QUANTITIES:
        q = np.array([c.get(k, math.nan) for c in recs], float)
        if not np.all(np.isfinite(q)) or not np.any(q):
            continue
        m, se = batch_means(q, w, batches)
        h = len(q) // 2
        m1, se1 = batch_means(q[:h], w[:h], max(batches // 2, 2))
        m2, se2 = batch_means(q[h:], w[h:], max(batches // 2, 2))
        rows[k] = dict(mean=m, se=se, tau=tau_int(q), std=float(np.std(q)), halves=(m1, m2),
                       drift=abs(m2 - m1) / math.hypot(se1, se2) if se1 > 0 and se2 > 0 else math.nan)
    seq = {k: [c[k] for c in recs] for k in ("radius", "force_mean")}
    lines = {k: spectral_peaks(v) for k, v in seq.items()}
    # the drift: means over windows of ~MODULATIONS modulation periods (the mean force's strongest line)
    tails = {}
    T_mod = lines["force_mean"][0][0] if lines.get("force_mean") else math.nan
    if math.isfinite(T_mod) and T_mod < len(recs) / (6 * MODULATIONS[0]):
        # the window whose whole number of cycles lies closest to a whole number of modulation periods (the
        # modulation's residual in a window mean is that mismatch over the window's length)
        m = min(MODULATIONS, key=lambda m: abs(m * T_mod - round(m * T_mod)) / (m * T_mod))
        window = max(int(round(m * T_mod)), 1)
        for k in ("force_mean", "amplitude"):
            wm = window_means(np.array([c[k] for c in recs], float), w, window)
            tails[k] = (window, wm, *geometric_tail(wm))
    return len(recs), rows, {k: prediction_error(v) for k, v in seq.items()}, lines, tails


def plot(paths, skip, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(len(paths), 3, figsize=(13, 3.2 * len(paths)), squeeze=False)
    for row, path in zip(ax, paths):
        recs = [c for c in load(path) if c["cycle"] > skip]
        k = np.array([c["cycle"] for c in recs])
        F = np.array([c["force_mean"] for c in recs])
        row[0].plot(k, F, lw=0.6)
        row[0].set(xlabel="cycle", ylabel="mean held force (trace units)", title=path.rsplit("/", 1)[-1])
        f, p = spectrum(F)
        row[1].semilogy(f[1:], p[1:] / p[1:].sum(), lw=0.6)
        row[1].set(xlabel="frequency (1/cycle)", ylabel="fraction of variance")
        row[2].plot(F[:-1], F[1:], ".", ms=2)
        row[2].set(xlabel="F_k", ylabel="F_k+1", title="return map")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--skip", type=int, default=0, help="cycles left out at the start (a transient)")
    ap.add_argument("--batches", type=int, default=10)
    ap.add_argument("--steady-force", type=float, default=math.nan,
                    help="the unstable steady state's held force (trace units): the mean is also printed over it")
    ap.add_argument("--plot", default=None, help="draw each log's mean force per cycle, its spectrum and its "
                    "return map (F_k+1 against F_k) to this image")
    ap.add_argument("--span", type=int, default=9, help="print the time N consecutive cycles span (a locked orbit "
                    "of N crossings: one value); 0: not")
    ap.add_argument("--orbit", type=int, default=0, help="print the span and mean force of consecutive windows of N "
                    "cycles (one orbit of N crossings each), the last eight; 0: not")
    args = ap.parse_args()
    if args.plot:
        plot(args.logs, args.skip, args.plot)
    for path in args.logs:
        recs = [c for c in load(path) if c["cycle"] > args.skip]
        n, rows, pe, lines, tails = summary(recs, args.batches)
        print(f"# {path}: {n} cycles after the first {args.skip}, {args.batches} batches")
        print("# quantity mean standard_error tau_cycles std_per_cycle first_half second_half drift/se")
        for k, r in rows.items():
            print(f"{k} {r['mean']:.7g} {r['se']:.3g} {r['tau']:.3g} {r['std']:.3g} {r['halves'][0]:.7g} "
                  f"{r['halves'][1]:.7g} {r['drift']:.3g}")
        f = rows.get("force_mean")
        if f and math.isfinite(args.steady_force):
            print(f"force_mean / steady {f['mean'] / args.steady_force:.4g} +- {f['se'] / abs(args.steady_force):.2g}")
        for k, e in pe.items():
            if e:
                print(f"# {k}: nearest-neighbour forecast error / std h cycles ahead (embedding 3): "
                      + ", ".join(f"h={h}: {v:.3g}" for h, v in e.items()))
        for k, e in lines.items():
            print(f"# {k}: strongest lines of the per-cycle spectrum (period in cycles, fraction of variance): "
                  + ", ".join(f"{T:.4g} {f:.3f}" for T, f in e) + f"; together {sum(f for _, f in e):.3f}")
        if args.span and len(recs) > 5 * args.span:
            d = spans(recs, args.span, 4 * args.span)
            print(f"# {args.span} consecutive cycles span (rotation periods), the last {4 * args.span}: median "
                  f"{np.median(d):.4f}, {d.min():.4f}-{d.max():.4f}")
        if args.orbit and len(recs) >= args.orbit:
            om = orbit_means(recs, args.orbit)
            sp, mm = np.array([a for a, _ in om]), np.array([m for _, m in om])
            print(f"# windows of {args.orbit} cycles, the last {min(8, len(om))}: span (rotation periods) and mean "
                  "force: " + ", ".join(f"{a:.4f} {m:.8g}" for a, m in om[-8:]))
            # a window a quarter turn or more off the median span holds a crossing more or fewer (a spurious one, or
            # one lost at a tangency): not one orbit
            one = np.abs(sp - np.median(sp)) < ORBIT_SPAN_TOL
            print(f"orbit windows {int(np.sum(one))} of {len(om)} (those within {ORBIT_SPAN_TOL} turn of the median "
                  f"span): span {np.min(sp[one]):.4f}-{np.max(sp[one]):.4f}, mean force {np.mean(mm[one]):.8g} "
                  f"(range {np.min(mm[one]):.8g}-{np.max(mm[one]):.8g})")
        for k, (window, wm, a, r, rms) in tails.items():
            print(f"# {k}: means over windows of {window} cycles: " + " ".join(f"{v:.6g}" for v in wm))
            print(f"{k} geometric tail: limit {a:.7g}, ratio {r:.4g} per window, fit rms {rms:.2g}; "
                  f"last window {wm[-1]:.7g}, its distance from the limit {abs(a - wm[-1]):.2g}")


if __name__ == "__main__":
    main()
