"""Render scored leaderboard entries as HTML, Markdown, CSV and JSON (deterministic text).

Every string that comes from a submission is untrusted: it is escaped for the format it
lands in (:func:`html.escape` for HTML text *and* attributes, :func:`escape_markdown`,
:func:`csv_cell` against spreadsheet formulas), and only ``https://`` URLs that pass
:func:`safe_https_url` become links. The HTML page also carries a Content-Security-Policy
that allows only its own inline style and script (by SHA-256 hash) and ``data:`` images,
so even an escaping mistake could not run injected script or load anything from the
network.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import html
import io
import json
import re
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any
from urllib.parse import quote, urlsplit

from swarm_bench.leaderboard import scoring
from swarm_bench.leaderboard.board import Board

#: ``format`` of leaderboard.json.
JSON_FORMAT = "swarm-bench-leaderboard-v1"
_NUMERIC_RE = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_MD_SPECIAL = re.compile(r"([\\|*_`\[\]<>])")
# Characters kept as they are in a link target; everything else is percent-encoded, so a
# URL can never close an HTML attribute or a Markdown link, whatever it contains.
_URL_SAFE = "-._~:/?#@!$&*+,;=%"


# ----------------------------------------------------------------- escaping helpers


def escape_html(s: Any) -> str:
    """``html.escape(str(s), quote=True)``: safe in HTML text and in quoted attributes."""
    return html.escape(str(s), quote=True)


def escape_markdown(s: Any) -> str:
    """Escape ``s`` for a Markdown table cell.

    Backslash-escapes ``\\ | * _ ` [ ] < >`` (no table breaks, emphasis, code spans, links
    or raw HTML) and turns newlines / carriage returns into spaces (a cell is one line).
    """
    text = str(s).replace("\r\n", " ").replace("\r", " ").replace("\n", " ")
    return _MD_SPECIAL.sub(r"\\\1", text)


def csv_cell(v: Any) -> str | int | float:
    """A CSV cell that no spreadsheet runs as a formula.

    Numbers pass through; a string starting with ``= + - @``, tab or CR gets a leading
    ``'`` unless the whole string is a plain number (``-1.5`` stays a number). None is an
    empty cell.
    """
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int | float):
        return v
    s = str(v)
    if s.startswith(_FORMULA_START) and not _NUMERIC_RE.match(s):
        return "'" + s
    return s


def safe_https_url(url: Any) -> str | None:
    """The URL to link to, or None when ``url`` is not a plain ``https://host/...`` URL.

    Rejects other schemes (``javascript:``, ``data:``, ``http:``), missing hosts, control
    characters, whitespace and backslashes; percent-encodes quotes, brackets, parentheses,
    ``<``, ``>``, ``|`` and non-ASCII so the result is inert in HTML attributes and
    Markdown link targets.
    """
    if not isinstance(url, str) or not url.lower().startswith("https://") or len(url) > 2048:
        return None
    if any(ord(c) <= 0x20 or ord(c) == 0x7F for c in url) or "\\" in url:
        return None
    try:
        parts = urlsplit(url)
    except ValueError:
        return None
    if parts.scheme != "https" or not parts.hostname or "@" in parts.netloc:
        return None
    return quote(url, safe=_URL_SAFE)


def fmt(v: float | None, digits: int = 3) -> str:
    """``v`` with ``digits`` decimals ("-0.000" shown as "0.000"); an em dash for None."""
    if v is None:
        return "\u2014"
    r = round(float(v), digits) + 0.0  # + 0.0 turns -0.0 into 0.0
    return f"{r:.{digits}f}"


def no_interval(ci: Sequence[float], n_seeds: int | None) -> str | None:
    """The note shown instead of a zero-width interval (None when ``ci`` has a width).

    A bootstrap over one seed, or over seeds that all score the same, gives ``[x, x]``:
    that is no statement of uncertainty, so it is never printed as an interval (issue 34).
    """
    if ci[1] > ci[0]:
        return None
    if n_seeds is not None and n_seeds < 2:
        return f"no interval: {n_seeds} seed gives none"
    seeds = f"{n_seeds} seeds" if n_seeds is not None else "the seeds"
    return f"no interval: {seeds} scored alike"


def fmt_ci(point: float, ci: Sequence[float], n_seeds: int | None = None) -> str:
    """``"0.812 [0.700, 0.905]"``, or ``"0.812 (no interval: ...)"`` for a zero-width ``ci``."""
    note = no_interval(ci, n_seeds)
    if note is not None:
        return f"{fmt(point)} ({note})"
    return f"{fmt(point)} [{fmt(ci[0])}, {fmt(ci[1])}]"


def _poi(e: Mapping[str, Any]) -> tuple[float | None, list[float] | None]:
    p = e.get("poi_vs_leader")
    return (None, None) if p is None else (p["p"], p["ci"])


def split_entries(entries: Sequence[Mapping[str, Any]]) -> tuple[list[Mapping[str, Any]],
                                                                  list[Mapping[str, Any]]]:
    """``(ranked, unverified)``: entries with a rank, and the ``reported`` claims (rank None)."""
    return [e for e in entries if e["rank"] is not None], [e for e in entries if e["rank"] is None]


_UNVERIFIED_NOTE = ("Unverified claims: these entries validate, but no maintainer has re-evaluated their "
                    "parameters, so they are not ranked and are listed apart, whatever they claim.")


def _stats_note(board: Board) -> str:
    return (f"Scores are normalised per task with the board's fixed references: "
            f"(mean team return - random) / (reference - random), 0 = uniform-random policy, "
            f"1 = reference baseline. IQM = interquartile "
            f"mean over seeds (per task) or over all seed x task scores (aggregate); intervals are 95% "
            f"stratified-bootstrap percentile intervals ({scoring.N_BOOT} replicates, seeds resampled within "
            f"each task, fixed seed {scoring.BOOTSTRAP_SEED}). Entries whose aggregate interval overlaps the "
            f"interval of the best entry of their group share its rank. P(> leader) = probability that a "
            f"random seed of the entry beats a random seed of the leader, averaged over tasks. Env steps "
            f"are the submitter's claim (checked against the budget only) unless marked retrained: "
            f"the maintainers re-trained the entry for them with 'verify --retrain'.")


# ----------------------------------------------------------------- JSON / CSV / Markdown


def render_json(board: Board, entries: Sequence[Mapping[str, Any]]) -> str:
    """``leaderboard.json``: board summary, statistics settings and the entries in rank order."""
    doc = {
        "format": JSON_FORMAT,
        "board": {
            "name": board.name, "version": board.version, "description": board.description,
            "metric": board.metric,
            "tasks": [{"id": t.id, "config_hash": t.config_hash, "env_steps": t.env_steps,
                       "reference": {"random": t.reference.random, "reference": t.reference.reference,
                                     "reference_name": t.reference.reference_name}} for t in board.tasks],
        },
        "statistics": {"interval": "stratified bootstrap, percentile", "level": 1 - scoring.ALPHA,
                       "n_boot": scoring.N_BOOT, "seed": scoring.BOOTSTRAP_SEED,
                       "ranking": "baseline and verified entries only, sorted by aggregate IQM; "
                                  "overlapping intervals share a rank; unverified claims are listed "
                                  "apart, unranked"},
        "entries": [{k: v for k, v in e.items() if k != "scores"} for e in split_entries(entries)[0]],
        "unverified": [{k: v for k, v in e.items() if k != "scores"} for e in split_entries(entries)[1]],
    }
    return json.dumps(doc, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def csv_header(board: Board) -> list[str]:
    """Column names of ``leaderboard.csv``."""
    cols = ["rank", "folder", "method", "tier", "code_url", "code_commit",
            "aggregate_iqm", "aggregate_ci_low", "aggregate_ci_high"]
    for t in board.task_ids:
        cols += [f"{t}_iqm", f"{t}_ci_low", f"{t}_ci_high"]
    return cols + ["env_steps_per_seed", "n_seeds", "poi_vs_leader", "poi_ci_low", "poi_ci_high", "flags"]


def render_csv(board: Board, entries: Sequence[Mapping[str, Any]]) -> str:
    """``leaderboard.csv``: one row per entry (unverified claims last, empty rank), full precision."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(csv_header(board))
    for e in entries:
        agg = e["aggregate"]
        row: list[Any] = [e["rank"], e["folder"], e["method"]["name"], e["tier"], e["code"]["url"],
                          e["code"]["commit"], agg["iqm"], agg["ci"][0], agg["ci"][1]]
        for t in board.task_ids:
            r = e["tasks"][t]
            row += [r["iqm"], r["ci"][0], r["ci"][1]]
        p, ci = _poi(e)
        row += [e["env_steps_per_seed"], e["n_seeds"], p, None if ci is None else ci[0],
                None if ci is None else ci[1], "; ".join(e.get("flags", ()))]
        w.writerow([csv_cell(c) for c in row])
    return buf.getvalue()


def render_markdown(board: Board, entries: Sequence[Mapping[str, Any]]) -> str:
    """``leaderboard.md``: a GitHub-flavoured Markdown table plus the plots."""
    task_ids = board.task_ids
    lines = [f"# Leaderboard {escape_markdown(board.name)} (version {board.version})", "",
             escape_markdown(board.description), "", escape_markdown(_stats_note(board)), ""]
    head = ["Rank", "Method", "Tier", "Aggregate IQM [95% CI]", *[escape_markdown(t) for t in task_ids],
            "Env steps / seed (all tasks)", "Seeds", "P(> leader) [95% CI]"]
    ranked, unverified = split_entries(entries)
    lines += _markdown_table(head, ranked, task_ids)
    if unverified:
        lines += ["", "## Unverified claims", "", escape_markdown(_UNVERIFIED_NOTE), ""]
        lines += _markdown_table(head, unverified, task_ids)
    flagged = [e for e in entries if e.get("flags")]
    if flagged:
        lines += ["", "## Flags", ""]
        lines += [f"- {escape_markdown(e['folder'])}: {escape_markdown(f)}"
                  for e in flagged for f in e["flags"]]
    lines += ["", "## Normalisation references", "", "| Task | Random | Reference | Reference policy |",
              "|---|---|---|---|"]
    for t in board.tasks:
        lines.append(f"| {escape_markdown(t.id)} | {t.reference.random:g} | {t.reference.reference:g} | "
                     f"{escape_markdown(t.reference.reference_name)} |")
    lines += ["", "![Aggregate IQM with 95% intervals](aggregate_iqm.png)", "",
              "![Performance profiles](performance_profiles.png)", ""]
    return "\n".join(lines)


def _markdown_table(head: list[str], entries: Sequence[Mapping[str, Any]],
                    task_ids: Sequence[str]) -> list[str]:
    """Lines of one Markdown table of ``entries`` (a row of dashes when empty)."""
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]
    for e in entries:
        name = escape_markdown(e["method"]["name"])
        url = safe_https_url(e["code"]["url"])
        method = f"[{name}]({url})" if url else name
        p, ci = _poi(e)
        cells = ["\u2014" if e["rank"] is None else str(e["rank"]), method, escape_markdown(e["tier"]),
                 fmt_ci(e["aggregate"]["iqm"], e["aggregate"]["ci"], e["n_seeds"]),
                 *[fmt_ci(e["tasks"][t]["iqm"], e["tasks"][t]["ci"], e["n_seeds"]) for t in task_ids],
                 f'{e["env_steps_per_seed"]} ({e.get("env_steps_checked", "claimed")})',
                 str(e["n_seeds"]), "\u2014" if p is None else fmt_ci(p, ci)]
        lines.append("| " + " | ".join(cells) + " |")
    if not entries:
        lines.append("| " + " | ".join(["\u2014"] * len(head)) + " |")
    return lines


# ----------------------------------------------------------------- HTML


def _template(name: str) -> str:
    return (resources.files("swarm_bench.leaderboard") / "templates" / name).read_text(encoding="utf-8")


def _csp_hash(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii") + "'"


def _td(text: str, sort: Any = None, cls: str | None = None, raw: bool = False) -> str:
    """A cell: ``text`` escaped (unless ``raw``: already-safe HTML), ``sort`` as data-sort."""
    attrs = "" if cls is None else f' class="{cls}"'
    if sort is not None:
        attrs += f' data-sort="{escape_html(sort)}"'
    return f"<td{attrs}>{text if raw else escape_html(text)}</td>"


def _ci_cell(point: float | None, ci: Sequence[float] | None, n_seeds: int | None = None) -> str:
    if point is None:
        return _td("\u2014", "", "num")
    note = no_interval(ci, n_seeds)
    if note is not None:
        body = f'{escape_html(fmt(point))} <span class="ci">({escape_html(note)})</span>'
        return _td(body, repr(float(point)), "num", raw=True)
    lo, hi = escape_html(fmt(ci[0])), escape_html(fmt(ci[1]))
    body = f'{escape_html(fmt(point))} <span class="ci">[{lo}, {hi}]</span>'
    return _td(body, repr(float(point)), "num", raw=True)


def _row(board: Board, e: Mapping[str, Any]) -> str:
    name = escape_html(e["method"]["name"])
    url = safe_https_url(e["code"]["url"])
    link = f'<a href="{escape_html(url)}" rel="noopener noreferrer nofollow">{name}</a>' if url else name
    commit = e["code"]["commit"][:12]
    if commit:
        link += f' <span class="commit">{escape_html(commit)}</span>'
    method = (f'<td data-sort="{name}" title="{escape_html(e["method"]["description"])}">{link}</td>')
    tier = e["tier"]
    rank = "\u2014" if e["rank"] is None else str(e["rank"])
    flags = "".join(f'<br><span class="flag">{escape_html(f)}</span>' for f in e.get("flags", ()))
    method = method[:-len("</td>")] + flags + "</td>"
    cells = [
        _td(rank, e["rank"], "num"),
        method,
        _td(f'<span class="tier tier-{escape_html(tier)}">{escape_html(tier)}</span>', tier, raw=True),
        _ci_cell(e["aggregate"]["iqm"], e["aggregate"]["ci"], e["n_seeds"]),
        *[_ci_cell(e["tasks"][t]["iqm"], e["tasks"][t]["ci"], e["n_seeds"]) for t in board.task_ids],
        _td(f'{e["env_steps_per_seed"]:,}', e["env_steps_per_seed"], "num"),
        _td(str(e["n_seeds"]), e["n_seeds"], "num"),
        _ci_cell(*_poi(e)),
    ]
    return f'<tr data-folder="{escape_html(e["folder"])}">' + "".join(cells) + "</tr>"


def render_html(board: Board, entries: Sequence[Mapping[str, Any]], images: Mapping[str, bytes]) -> str:
    """``index.html``: self-contained page (inline CSS/JS, PNGs as data: URIs, no network).

    ``images`` maps a caption to PNG bytes, shown in that (caller-sorted) order.
    """
    style, script = _template("style.css"), _template("sort.js")
    csp = (f"default-src 'none'; img-src data:; style-src {_csp_hash(style)}; "
           f"script-src {_csp_hash(script)}; base-uri 'none'; form-action 'none'")
    heads = [("Rank", "number"), ("Method", "text"), ("Tier", "text"), ("Aggregate IQM [95% CI]", "number"),
             *[(t, "number") for t in board.task_ids], ("Env steps / seed (all tasks)", "number"),
             ("Seeds", "number"),
             ("P(> leader) [95% CI]", "number")]
    thead = "".join(f'<th scope="col" data-type="{k}"><button type="button">{escape_html(h)}</button></th>'
                    for h, k in heads)
    ranked, unverified = split_entries(entries)
    rows = "\n".join(_row(board, e) for e in ranked)
    apart = ""
    if unverified:
        rows_u = "\n".join(_row(board, e) for e in unverified)
        apart = (f'\n<h2>Unverified claims</h2>\n<p>{escape_html(_UNVERIFIED_NOTE)}</p>\n'
                 f'<table id="unverified">\n<thead><tr>{thead}</tr></thead>\n<tbody>\n{rows_u}\n'
                 '</tbody>\n</table>')
    refs = "\n".join(
        f"<tr><td>{escape_html(t.id)}</td><td class=\"num\">{escape_html(f'{t.reference.random:g}')}</td>"
        f"<td class=\"num\">{escape_html(f'{t.reference.reference:g}')}</td>"
        f"<td>{escape_html(t.reference.reference_name)}</td>"
        f"<td class=\"num\">{t.env_steps:,}</td></tr>" for t in board.tasks)
    figures = "\n".join(
        f'<figure><img alt="{escape_html(cap)}" '
        f'src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}">'
        f"<figcaption>{escape_html(cap)}</figcaption></figure>" for cap, png in images.items())
    body = f"""<header>
<h1>Leaderboard {escape_html(board.name)} <small>(version {board.version})</small></h1>
<p class="lead">{escape_html(board.description)}</p>
</header>
<main>
<table id="leaderboard">
<thead><tr>{thead}</tr></thead>
<tbody>
{rows}
</tbody>
</table>{apart}
<p>{escape_html(_stats_note(board))} Click a column header to sort.</p>
<h2>Plots</h2>
{figures}
<h2>Normalisation references</h2>
<table id="references">
<thead><tr><th>Task</th><th>Random</th><th>Reference</th><th>Reference policy</th>
<th>Env steps / seed</th></tr></thead>
<tbody>
{refs}
</tbody>
</table>
<p>Metric: <code>{escape_html(board.metric)}</code>. {escape_html(board.metric_doc)}</p>
</main>"""
    fields = {"CSP": escape_html(csp), "TITLE": escape_html(f"swarm-bench leaderboard {board.name}"),
              "STYLE": style, "SCRIPT": script, "BODY": body}
    # One pass: text inserted for one marker is never scanned for another marker.
    return re.sub(r"\{\{([A-Z]+)\}\}", lambda m: fields[m.group(1)], _template("index.html"))
