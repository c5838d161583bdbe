"""Recordings (../shared/spec/recording.md): a CSV of static poses measured on a real arm.

`load_recording(path, arm)` validates against the arm (how many joints, which links can take
strains) and returns a `Recording` in the units of computation: radians, strain (not
microstrain). Every mistake is an `InputError` naming file, line and column; nothing is dropped
silently: comment and blank lines, rows missing an optional value and ignored columns are all
counted in `Recording.notes`.
"""
from __future__ import annotations

import math
import re
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexarm import tolerances as tol
from flexarm.conventions import MICRO, history_directions
from flexarm.errors import InputError, located
from flexarm.numbers import is_decimal, parse_decimal

# ASCII digits without leading zeros: `q01`, `q１` (full-width) are near misses, refused below
_Q = re.compile(r"q([1-9][0-9]*)", re.ASCII)
_QCMD = re.compile(r"q([1-9][0-9]*)_cmd", re.ASCII)
_EPS = re.compile(r"eps([1-9][0-9]*)_([1-9][0-9]*)", re.ASCII)
# the side joint j came to the row's pose from (-1, 0, +1): overrides what the order gives
_DIR = re.compile(r"dir([1-9][0-9]*)", re.ASCII)
# what a known column looks like once case, width and leading zeros are forgiven
_NEAR = re.compile(r"(q\d+(_cmd)?|eps\d+_\d+|dir\d+|x|y|phi|payload|sample)")
_SCALARS = {"x", "y", "phi", "payload", "sample"}
# Optional columns whose empty fields mean "not measured in this row" rather than an error.
_MAY_BE_EMPTY = {"phi", "payload"}


class RecordingError(InputError):
    def __init__(self, path, line, column, message):
        self.path, self.line, self.column, self.message = str(path), line, column, message
        super().__init__(located(self.path, line, f"column {column}" if column else "", message))


@dataclass
class Recording:
    """One row per pose; arrays in computation units. `None` for a channel not recorded."""
    path: str
    q: np.ndarray                    # (N, n) encoder angles, rad
    x: np.ndarray                    # (N,)
    y: np.ndarray                    # (N,)
    phi: np.ndarray | None           # (N,) rad, NaN where a row lacks it
    eps: np.ndarray | None           # (N, n, 2) strain (dimensionless)
    payload: np.ndarray | None       # (N,) force, NaN where missing
    sample: np.ndarray               # (N,) recording order
    q_cmd: np.ndarray | None         # (N, n) rad
    lines: np.ndarray                # (N,) line number of each row in the file
    notes: list[str] = field(default_factory=list)
    ignored_columns: tuple[str, ...] = ()
    # `# noise: x=0.005, y=0.005, phi=0.02, eps=2.0` in computation units (length, rad, strain)
    noise: dict | None = None
    noise_line: int | None = None
    extra: dict = field(default_factory=dict)    # other numeric columns: name -> (N,)
    # (N, n) dir{j} of each row (docs/adr/0016): the sign of joint j's last change up to it in
    # the order of `sample`, of q{j}_cmd where recorded, else of the encoder angles; 0 for the
    # first pose; a dir{j} column gives it instead
    directions: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def has_strain(self) -> bool:
        return self.eps is not None

    def subset(self, rows) -> "Recording":
        """The same recording restricted to `rows` (index array or boolean mask)."""
        rows = np.asarray(rows)
        pick = (lambda a: None if a is None else a[rows])
        return Recording(self.path, self.q[rows], self.x[rows], self.y[rows], pick(self.phi),
                         pick(self.eps), pick(self.payload), self.sample[rows], pick(self.q_cmd),
                         self.lines[rows], list(self.notes), self.ignored_columns, self.noise,
                         self.noise_line, {k: v[rows] for k, v in self.extra.items()}, pick(self.directions))

    @property
    def history(self) -> dict:
        """dir1..dirn per pose, the term grammar's history variables (computed on the whole
        recording, so a subset keeps each row's own)."""
        if self.directions is None:
            return {}
        return {f"dir{j + 1}": self.directions[:, j] for j in range(self.directions.shape[1])}


def load_recording(path, arm, *, min_rows: int = tol.RECORDING_MIN_ROWS) -> Recording:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RecordingError(path, None, None, f"cannot read: {exc.strerror}") from None
    return parse_recording(raw, arm, path=str(path), min_rows=min_rows)


def _strain_capable(link) -> bool:
    # Strains give deflections through Z, which needs either the file's Z or gauges with EI.
    return link.Z is not None or (bool(link.gauges) and link.EI is not None)


def parse_recording(raw: bytes | str, arm, *, path="<recording>", min_rows: int = tol.RECORDING_MIN_ROWS) -> Recording:
    if isinstance(raw, bytes):
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise RecordingError(path, None, None, f"not UTF-8 text (byte {exc.start})") from None
    else:
        text = raw
    n = len(arm.links)
    header, header_line, rows, comments, blanks, noise, noise_line = _lines(text, path, n)
    if header is None:
        raise RecordingError(path, None, None, "no header row (the file has no data lines)")

    cols = _columns(header, header_line, n, arm, path)
    unknown = [c for c in header if c not in cols]
    N = len(rows)
    _check_size(rows, path)
    if N < min_rows:
        last = rows[-1][0] if rows else header_line
        raise RecordingError(path, last, None,
                             f"{N} data row(s); the diagnosis needs at least {min_rows} poses")
    data, empty_counts = _values(header, header_line, rows, cols, path)
    absent_notes = _absent(cols, empty_counts, N)

    def col(name):
        return data[:, cols[name]]

    deg = math.pi / 180.0
    q = np.stack([col(f"q{i}") for i in range(1, n + 1)], axis=1) * deg
    eps = None
    if any(_EPS.fullmatch(c) for c in cols):
        eps = np.stack([np.stack([col(f"eps{i}_{j}") for j in (1, 2)], axis=1)
                        for i in range(1, n + 1)], axis=1) * MICRO
    q_cmd = None
    if all(f"q{i}_cmd" in cols for i in range(1, n + 1)):
        q_cmd = np.stack([col(f"q{i}_cmd") for i in range(1, n + 1)], axis=1) * deg
    elif any(_QCMD.fullmatch(c) for c in cols):
        missing = [f"q{i}_cmd" for i in range(1, n + 1) if f"q{i}_cmd" not in cols]
        raise RecordingError(path, header_line, missing[0], "the joint commands must be given for every joint or none")
    sample = col("sample") if "sample" in cols else np.arange(1, N + 1, dtype=float)
    if "sample" in cols:
        _check_samples(sample, rows, path)
    payload = col("payload") if "payload" in cols else None
    _check_distinct(q, payload, rows, path)
    if payload is not None and np.any(payload[np.isfinite(payload)] < 0):
        i = int(np.argmax(np.nan_to_num(payload, nan=0.0) < 0))
        raise RecordingError(path, rows[i][0], "payload", f"a weight cannot be negative ({payload[i]:g})")

    directions = _directions(q_cmd if q_cmd is not None else q, sample, cols, col, rows, n, path)
    extra, non_numeric = _extra_columns(unknown, header, header_line, rows, path)
    notes = _notes(noise, noise_line, comments, blanks, empty_counts, unknown, data, cols, N, extra, non_numeric)
    notes[1 if noise is not None else 0:0] = absent_notes
    declared = None if noise is None else {k: v for k, v in noise.items() if k != "as_given"}
    return Recording(str(path), q, col("x"), col("y"), col("phi") * deg if "phi" in cols else None,
                     eps, payload, sample, q_cmd, np.array([r[0] for r in rows]), notes, tuple(non_numeric),
                     declared, noise_line, extra, directions)


def _directions(seq, sample, cols, col, rows, n, path) -> np.ndarray:
    """dir{j} per row: the history in the recording's order (flexarm.conventions), or the column."""
    order = np.argsort(sample, kind="stable")
    out = np.empty_like(seq)
    out[order] = history_directions(seq[order])
    for j in range(1, n + 1):
        name = f"dir{j}"
        if name in cols:
            v = col(name)
            bad = ~np.isin(v, (-1.0, 0.0, 1.0))
            if np.any(bad):
                i = int(np.argmax(bad))
                raise RecordingError(path, rows[i][0], name, f"a direction is -1, 0 or 1, got {v[i]:g}")
            out[:, j - 1] = v
    return out


def _lines(text: str, path, n: int):
    """The header, the data rows (line number, fields), the comment and blank counts, the noise line."""
    header, header_line, rows = None, None, []
    comments = blanks = 0
    noise, noise_line = None, None
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s:
            blanks += 1
            continue
        if s.startswith("#"):
            if _NOISE.match(s):
                if noise is not None:
                    raise RecordingError(path, lineno, "noise", f"a second noise line (the first is line {noise_line})")
                noise, noise_line = _noise(s, path, lineno, n), lineno
                continue
            comments += 1
            continue
        fields = [f.strip() for f in s.split(",")]
        if header is None:
            header, header_line = fields, lineno
        else:
            rows.append((lineno, fields))
    return header, header_line, rows, comments, blanks, noise, noise_line


def _values(header, header_line, rows, cols, path):
    """The known columns' numbers (rows x header; NaN where a field may be and is empty)."""
    N = len(rows)
    width = len(header)
    data = np.full((N, width), np.nan)
    empty_counts: dict[str, int] = {}
    for r, (lineno, fields) in enumerate(rows):
        if len(fields) != width:
            raise RecordingError(path, lineno, None,
                                 f"{len(fields)} fields, the header (line {header_line}) has {width}")
        for k, (name, text_) in enumerate(zip(header, fields)):
            if name not in cols:
                continue
            if text_ == "":
                if name in _MAY_BE_EMPTY:
                    empty_counts[name] = empty_counts.get(name, 0) + 1
                    continue
                raise RecordingError(path, lineno, name, f"empty field (field {k + 1}); {name} is required in every row")
            try:
                v = parse_decimal(text_)
            except ValueError:
                shown = repr(text_[:40]) + ("..." if len(text_) > 40 else "")
                raise RecordingError(path, lineno, name, f"not a number: {shown} (field {k + 1})") from None
            if not math.isfinite(v):
                raise RecordingError(path, lineno, name, f"not a finite number: {text_!r} (field {k + 1})")
            data[r, k] = v
    return data, empty_counts


def _check_size(rows, path):
    if len(rows) > tol.RECORDING_MAX_ROWS:
        raise RecordingError(path, rows[tol.RECORDING_MAX_ROWS][0], None,
                             f"{len(rows)} data rows; the diagnosis takes at most {tol.RECORDING_MAX_ROWS} "
                             "poses (its time grows faster than linearly): diagnose a subset")


def _absent(cols, empty_counts, N) -> list[str]:
    """An optional column empty in every row was not measured at all: as if it were absent (a
    channel of NaN only would reach the fit and its summaries as an empty comparison)."""
    notes = []
    for name in sorted(_MAY_BE_EMPTY):
        if name in cols and empty_counts.get(name, 0) == N:
            del cols[name], empty_counts[name]
            notes.append(f"column {name} is empty in every row: read as not recorded")
    return notes


def _check_distinct(q, payload, rows, path):
    """Every row one configuration (joint angles and payload): nothing can be fitted, and the
    fit's normal equations are singular; refused (a repeated row is only a note)."""
    conf = q if payload is None else np.column_stack([q, np.nan_to_num(payload, nan=-1.0)])
    if len(np.unique(conf, axis=0)) < 2:
        raise RecordingError(path, rows[-1][0], None, f"all {len(rows)} data rows are 1 distinct pose "
                             "(joint angles and payload): nothing to fit")


def _check_samples(sample, rows, path):
    # sorted (stable): a repeat sits next to its first; the first row with a repeat is reported
    order = np.argsort(sample, kind="stable")
    same = sample[order][1:] == sample[order][:-1]
    if np.any(same):
        r = int(min(order[:-1][same].min(), order[1:][same].min()))
        raise RecordingError(path, rows[r][0], "sample", f"sample {sample[r]:g} appears more than once")


def _extra_columns(unknown, header, header_line, rows, path):
    """Unknown columns that are a number in every row and a name a term can use (candidate
    variables), and the others."""
    extra, non_numeric = {}, []
    for name in unknown:
        if not _usable_name(name, header_line, path):
            non_numeric.append(name)       # kept out of the candidates: no term could name it
            continue
        k = header.index(name)
        try:
            v = np.array([parse_decimal(f[k]) for _, f in rows])
        except ValueError:
            v = None
        if v is None or not np.all(np.isfinite(v)):
            non_numeric.append(name)
        else:
            extra[name] = v
    return extra, non_numeric


def _notes(noise, noise_line, comments, blanks, empty_counts, unknown, data, cols, N, extra, non_numeric) -> list[str]:
    notes = []
    if noise is not None:
        notes.append(f"declared noise (line {noise_line}): " + ", ".join(f"{k}={v:g}" for k, v in noise["as_given"].items()))
    if comments or blanks:
        notes.append(f"{comments} comment and {blanks} blank line(s) skipped")
    for name, k in sorted(empty_counts.items()):
        notes.append(f"{k} row(s) without {name}: those rows are left out of the {name} comparison")
    # every column beyond the table is one of the two notes below (read as a candidate, or
    # ignored as not numeric): said once, not also as "unknown"
    measured = [cols[c] for c in cols if c != "sample"]
    repeats = N - len(np.unique(np.nan_to_num(data[:, measured], nan=np.inf), axis=0))
    if repeats:
        notes.append(f"{repeats} row(s) repeat an earlier row exactly: repeated rows are not independent "
                     "measurements, so the strength of any finding is overstated")
    if extra:
        notes.append("extra column(s) read as candidate variables: " + ", ".join(extra))
    if non_numeric:
        notes.append("ignored column(s) that are not a number in every row or not a name a term "
                     "can use ([a-z][a-z0-9_]*): " + ", ".join(non_numeric))
    return notes


def _usable_name(name: str, line, path) -> bool:
    """Whether an extra column can be a variable a found term is written in (`0.3*temp`). A name
    of the term grammar (`pi`, `sin`, `l`, q/tau of a joint) would read back as that, and is
    refused; one that is no identifier (`a-b`, `q1+q2`, `temp (C)`) is not a candidate."""
    import keyword
    from flexarm.derive.armfile import JOINT_VARIABLE_RE, TERM_NAME_RE
    from flexarm.derive.expr import TERM_FUNCTION_NAMES
    if name in ("pi", "l") or name in TERM_FUNCTION_NAMES or JOINT_VARIABLE_RE.fullmatch(name) or keyword.iskeyword(name):
        raise RecordingError(path, line, name, f"{name!r} is a name of the term grammar (pi, l, "
                             "functions, q1.., tau1.., phi1..): a term in it would read back as that; rename the column")
    return TERM_NAME_RE.fullmatch(name) is not None


_NOISE = re.compile(r"^#\s*noise\s*:", re.IGNORECASE)
_NOISE_CHANNELS = {"x": 1.0, "y": 1.0, "phi": math.pi / 180.0, "eps": MICRO, "q": math.pi / 180.0}   # file unit -> computation unit
_NOISE_ONE = re.compile(r"(q)([1-9][0-9]*)|(eps)([1-9][0-9]*)_([12])")     # one encoder, one gauge


def _noise_key(key: str, part: str, n: int, path, lineno):
    """The channel's unit factor, or an error naming the line: every encoder/gauge or one of them."""
    if key in _NOISE_CHANNELS:
        return _NOISE_CHANNELS[key]
    m = _NOISE_ONE.fullmatch(key)
    if m and 1 <= int(m.group(2) or m.group(4)) <= n:
        return _NOISE_CHANNELS["q" if m.group(1) else "eps"]
    if m:
        raise RecordingError(path, lineno, "noise", f"{key}: the arm has {n} joint(s) and link(s)")
    raise RecordingError(path, lineno, "noise", f"{part.strip()!r}: expected CHANNEL=VALUE with CHANNEL one of "
                         + ", ".join(_NOISE_CHANNELS) + f", q1..q{n} or eps1_1..eps{n}_2")


def encoder_sigma(noise: dict | None, n: int) -> np.ndarray:
    """(n,) standard deviation of each encoder (rad) from a declared noise: `q{i}` where given,
    else `q`, else 0 (encoders taken as exact)."""
    if not noise:
        return np.zeros(n)
    return np.array([noise.get(f"q{i}", noise.get("q", 0.0)) for i in range(1, n + 1)])


def _noise(line: str, path, lineno, n: int) -> dict:
    """`# noise: x=0.005, y=0.005, phi=0.02, eps=2.0, q=0.01`: standard deviations in the columns'
    units (`q` every encoder, `q2` one; `eps` every gauge, `eps1_2` one)."""
    body = line.split(":", 1)[1].strip()
    out, given = {}, {}
    if not body:
        raise RecordingError(path, lineno, "noise", "empty noise line (expected e.g. x=0.005, y=0.005, phi=0.02, eps=2.0)")
    for part in body.split(","):
        key, eq, val = part.partition("=")
        key, val = key.strip(), val.strip()
        if not eq:
            raise RecordingError(path, lineno, "noise", f"{part.strip()!r}: expected CHANNEL=VALUE with CHANNEL one of "
                                 + ", ".join(_NOISE_CHANNELS) + f", q1..q{n} or eps1_1..eps{n}_2")
        unit = _noise_key(key, part, n, path, lineno)
        if key in given:
            raise RecordingError(path, lineno, "noise", f"{key} given twice")
        try:
            v = float(val) if is_decimal(val) else None
        except ValueError:
            v = None
        if v is None or not math.isfinite(v) or v <= 0:
            raise RecordingError(path, lineno, "noise", f"{key}={val}: a standard deviation must be a positive number")
        if v * unit < tol.NOISE_MIN:
            # the fit weighs by 1/sigma^2: below this it overflows
            raise RecordingError(path, lineno, "noise", f"{key}={val}: below {tol.NOISE_MIN:g} "
                                 "(in the computation's units), beyond what the weights carry")
        given[key] = v
        out[key] = v * unit
    out["as_given"] = given
    return out


def _columns(header, line, n, arm, path) -> dict[str, int]:
    """Known column -> field index; raises on duplicates, missing or impossible columns."""
    cols: dict[str, int] = {}
    for k, name in enumerate(header):
        if name == "":
            raise RecordingError(path, line, f"#{k + 1}", "empty column name in the header")
        if name in cols:
            raise RecordingError(path, line, name, f"column named twice (fields {cols[name] + 1} and {k + 1})")
        m = _Q.fullmatch(name) or _QCMD.fullmatch(name)
        if m:
            i = int(m.group(1))
            if not 1 <= i <= n:
                raise RecordingError(path, line, name, f"the arm has {n} joint(s)")
            cols[name] = k
            continue
        m = _DIR.fullmatch(name)
        if m:
            if not 1 <= int(m.group(1)) <= n:
                raise RecordingError(path, line, name, f"the arm has {n} joint(s)")
            cols[name] = k
            continue
        m = _EPS.fullmatch(name)
        if m:
            i, j = int(m.group(1)), int(m.group(2))
            if not 1 <= i <= n or j not in (1, 2):
                raise RecordingError(path, line, name, f"no such gauge: the arm has {n} link(s) with gauges 1 and 2")
            if not _strain_capable(arm.links[i - 1]):
                raise RecordingError(path, line, name, f"link {i} of the arm file has neither gauges nor Z constants")
            cols[name] = k
            continue
        if name in _SCALARS:
            cols[name] = k
            continue
        if _NEAR.fullmatch(unicodedata.normalize("NFKC", name).lower()):
            raise RecordingError(path, line, name, "looks like a known column but is not one (write "
                                 "q1, eps1_2, x, ... in ASCII, lower case, without leading zeros)")
    for name in [f"q{i}" for i in range(1, n + 1)] + ["x", "y"]:
        if name not in cols:
            raise RecordingError(path, line, name, "missing required column")
    eps_cols = [c for c in cols if _EPS.fullmatch(c)]
    if eps_cols:
        for i in range(1, n + 1):
            for j in (1, 2):
                if f"eps{i}_{j}" not in cols:
                    raise RecordingError(path, line, f"eps{i}_{j}",
                                         "missing: strains must be given for both gauges of every link, or none")
    return cols
