"""`flexarm identify LOADINGS.csv [--json] [--offset]`: Z1..Z6 from calibration loadings (ch. III).

Each loading gives two equations of the strain-deflection model (conventions.md)

    dLt    = Z1 eps1 + Z2 eps2 + Z3 c
    dtheta = Z4 eps1 + Z5 eps2 + Z6 c,      c = g . n = cos(theta) for default gravity,

so both deflections share one design matrix X = [eps1, eps2, c] (one row per loading) and are
fitted by least squares separately. What the loadings can tell is read off X itself: its rank
and null space (on unit-norm columns, so strain and c are commensurate) say which constants are
determined, `n - rank` the residual degrees of freedom behind the standard errors.

Identifiability, honestly:
- all loadings at one orientation: c is a constant column, so Z3 and Z6 are fitted as the
  intercept, indistinguishable from a constant offset of the deflection measurement. `--offset`
  fits that offset too; the null space then shows Z3 and the offset tied (load at a second
  orientation to separate them);
- c = 0 throughout (link vertical): Z3 and Z6 are not determined at all;
- as many independent loadings as unknowns: the fit is exact, with no residual degrees of
  freedom, and standard errors are undefined (reported as null, never as 0).
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexarm import tolerances as tol
from flexarm.conventions import DEFAULT_GRAVITY, MICRO, transverse_share
from flexarm.errors import InputError, located
from flexarm.numbers import parse_decimal

REQUIRED = ("load", "P_lbf", "A_in", "eps1_microstrain", "eps2_microstrain", "dLt_in", "dtheta_rad")
OPTIONAL = ("theta_deg",)
NUMERIC = REQUIRED[1:] + OPTIONAL
Z_NAMES = ("Z1", "Z2", "Z3", "Z4", "Z5", "Z6")


@dataclass(frozen=True)
class Loadings:
    ids: tuple[str, ...]
    eps: np.ndarray          # (n, 2) dimensionless strain
    c: np.ndarray            # (n,)
    theta_deg: np.ndarray    # (n,)
    dLt: np.ndarray
    dtheta: np.ndarray
    P: np.ndarray
    A: np.ndarray


# --------------------------------------------------------------------------- reading

def read_loadings(path) -> Loadings:
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(located(path, None, "", f"cannot read: {exc.strerror}")) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(located(path, None, "", "not UTF-8 text")) from None
    return parse_loadings(text, str(path))


def _records(text: str, path: str) -> list[tuple[int, list[str]]]:
    """(file line where the record starts, fields) of every non-blank CSV record."""
    reader = csv.reader(io.StringIO(text))
    out, start = [], 1
    while True:
        try:
            r = next(reader)
        except StopIteration:
            return out
        except csv.Error as exc:        # e.g. a field beyond csv's size limit
            raise InputError(located(path, start, "", f"CSV: {exc}")) from None
        if r and not (len(r) == 1 and not r[0].strip()):
            out.append((start, r))
        start = reader.line_num + 1


def parse_loadings(text: str, path: str = "<loadings>") -> Loadings:
    rows = _records(text, path)
    if not rows:
        raise InputError(located(path, None, "", "empty file: expected a header and loadings"))
    hline, header = rows[0]
    header = [h.strip() for h in header]
    for k, h in enumerate(header):
        if h not in REQUIRED and h not in OPTIONAL:
            raise InputError(located(path, hline, h or f"column {k + 1}",
                                     "unknown column (expected " + ", ".join(REQUIRED + OPTIONAL) + ")"))
        if header.index(h) != k:
            raise InputError(located(path, hline, h, "column given twice"))
    for h in REQUIRED:
        if h not in header:
            raise InputError(located(path, hline, h, "missing column"))
    data = {h: [] for h in header}
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise InputError(located(path, line, "", f"{len(r)} fields, the header has {len(header)}"))
        for h, v in zip(header, r):
            v = v.strip()
            if h == "load":
                if not v:
                    raise InputError(located(path, line, h, "empty"))
                data[h].append(v)
                continue
            try:
                x = parse_decimal(v)
            except ValueError:
                raise InputError(located(path, line, h, f"expected a number, got {v[:40]!r}" + ("..." if len(v) > 40 else ""))) from None
            if not math.isfinite(x):
                raise InputError(located(path, line, h, f"must be finite, got {v!r}"))
            if abs(x) > tol.CALIB_VALUE_MAX:
                raise InputError(located(path, line, h, f"{x:g} is beyond +-{tol.CALIB_VALUE_MAX:g}: "
                                         "least squares squares it (overflow)"))
            data[h].append(x)
    n = len(rows) - 1
    if n == 0:
        raise InputError(located(path, hline, "", "no loadings after the header"))
    theta = np.array(data.get("theta_deg", [0.0] * n))
    c = transverse_share(DEFAULT_GRAVITY, np.radians(theta))
    c = np.where(np.abs(c) < tol.CALIB_C_ZERO, 0.0, c)   # else a vertical link's c column looks full rank once scaled
    eps = np.column_stack([data["eps1_microstrain"], data["eps2_microstrain"]]) * MICRO
    return Loadings(tuple(data["load"]), eps, c, theta, np.array(data["dLt_in"]),
                    np.array(data["dtheta_rad"]), np.array(data["P_lbf"]), np.array(data["A_in"]))


# --------------------------------------------------------------------------- fitting

@dataclass(frozen=True)
class Fit:
    names: tuple[str, ...]            # unknowns of one deflection equation
    Z: list                           # Z1..Z6, None where not determined
    stderr: list                      # None where not determined or no residual dof
    offset: tuple | None              # (dLt offset, dtheta offset) with --offset, None entries if tied
    offset_stderr: tuple | None
    residuals: np.ndarray             # (n, 2): measured - fitted
    rank: int
    dof: int
    condition: float                  # column-scaled design
    condition_unscaled: float
    undetermined: tuple[str, ...]
    ties: tuple[str, ...]             # the combinations the loadings do fix, for tied unknowns
    notes: tuple[str, ...]


def design(ld: Loadings, offset: bool):
    cols = [ld.eps[:, 0], ld.eps[:, 1], ld.c]
    names = ["eps1", "eps2", "c"]
    if offset:
        cols.append(np.ones_like(ld.c))
        names.append("offset")
    return np.column_stack(cols), tuple(names)


def fit(ld: Loadings, offset: bool = False) -> Fit:
    X, cols = design(ld, offset)
    n, p = X.shape
    norms = np.linalg.norm(X, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    Xs = X / scale
    # thin when n >= p: a full U of n x n (2e5 loadings: 300 GiB) is never used; Vt is p x p either way
    U, s, Vt = np.linalg.svd(Xs, full_matrices=n < p)
    s_full = np.zeros(p)
    s_full[:len(s)] = s
    rank = int(np.sum(s_full > tol.CALIB_RANK_REL * s_full.max())) if s_full.max() > 0 else 0
    Vr, Vn = Vt[:rank].T, Vt[rank:].T
    null_share = np.linalg.norm(Vn, axis=1) if Vn.size else np.zeros(p)
    determined = null_share <= tol.CALIB_NULL_SHARE
    condition = float(s_full[0] / s_full[-1]) if s_full[-1] > 0 else math.inf
    sv_raw = np.linalg.svd(X, compute_uv=False)
    condition_unscaled = float(sv_raw[0] / sv_raw[-1]) if len(sv_raw) == p and sv_raw[-1] > 0 else math.inf

    Y = np.column_stack([ld.dLt, ld.dtheta])
    pinv_s = Vr @ np.diag(1.0 / s_full[:rank]) @ U[:, :rank].T if rank else np.zeros((p, n))
    B = (pinv_s @ Y) / scale[:, None]                 # (p, 2), unique on the determined entries
    residuals = Y - X @ B
    dof = n - rank
    cov_unit = (Vr @ np.diag(1.0 / s_full[:rank] ** 2) @ Vr.T) / np.outer(scale, scale) if rank else np.zeros((p, p))
    se = None
    if dof > 0:
        sigma2 = np.sum(residuals ** 2, axis=0) / dof
        se = np.sqrt(np.outer(np.diag(cov_unit), sigma2))   # (p, 2)

    def pick(mat, j, i):
        return float(mat[i, j]) if mat is not None and determined[i] else None

    Z = [pick(B, j, i) for j in range(2) for i in range(3)]
    stderr = [pick(se, j, i) for j in range(2) for i in range(3)]
    off = off_se = None
    if offset:
        off = (pick(B, 0, 3), pick(B, 1, 3))
        off_se = (pick(se, 0, 3), pick(se, 1, 3))

    label = {"eps1": ("Z1", "Z4"), "eps2": ("Z2", "Z5"), "c": ("Z3", "Z6"),
             "offset": ("dLt offset", "dtheta offset")}
    undetermined = tuple(label[cols[i]][j] for j in range(2) for i in range(p) if not determined[i])
    ties = []
    for v in Vn.T:
        # every null vector: the data fix the combinations orthogonal to it; say which unknowns
        # it moves together (in the raw units: Z_i changes by v_i / scale_i)
        involved = [i for i in range(p) if abs(v[i]) > tol.CALIB_NULL_SHARE]
        if len(involved) > 1:
            w = v[involved] / scale[involved]
            w = w / w[np.argmax(np.abs(w))]
            for j in range(2):
                names = [label[cols[i]][j] for i in involved]
                moves = ", ".join(f"{n} by {wi:+.6g}*t" for n, wi in zip(names, w))
                ties.append(f"{' and '.join(names)} are tied: changing {moves} fits the loadings "
                            "equally well, for any t")

    notes = []
    same_c = np.ptp(ld.c) <= tol.CALIB_SAME_C
    if same_c and abs(ld.c[0]) <= tol.CALIB_SAME_C:
        notes.append("all loadings have c = 0 (link vertical): Z3 and Z6 cannot be determined; "
                     "load at another orientation")
    elif same_c:
        notes.append(f"all loadings at one orientation (theta = {ld.theta_deg[0]:g} deg, c = {ld.c[0]:.6g}): "
                     "Z3 and Z6 are fitted as the intercept and cannot be told apart from a constant "
                     "offset of the deflection measurement; load at a second orientation to separate them")
    if rank < p:
        notes.append(f"the loadings determine {rank} of {p} unknowns per deflection: "
                     + ", ".join(undetermined) + " not determined (reported as null)")
    if dof == 0:
        notes.append(f"exactly determined ({n} loadings, {rank} independent unknowns per deflection): "
                     "no residual degrees of freedom, so standard errors are undefined (null)")
    elif dof > 0 and rank == p:
        notes.append(f"over-determined: {n} loadings, {dof} residual degree(s) of freedom per deflection")
    if condition > tol.CALIB_CONDITION_WARN and rank == p:
        notes.append(f"ill-conditioned (condition number {condition:.3g}): the loadings barely separate "
                     "the constants; vary the load's place and orientation more")
    return Fit(cols, Z, stderr, off, off_se, residuals, rank, dof, condition, condition_unscaled,
               undetermined, tuple(ties), tuple(notes))
