"""Leaderboard scoring and site build: determinism, escaping, ranks, tiers, independence."""

import csv
import hashlib
import io
import json
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import leaderboard_fixtures as F
import numpy as np
import pytest

from swarm_bench.cli import build_parser
from swarm_bench.cli import leaderboard as leaderboard_cli
from swarm_bench.leaderboard import build, duplicates, render, scoring


def _run_build(subs: Path, out: Path, board_path: Path) -> int:
    # The command's own run (not main), so a ValueError reaches the test instead of stderr.
    args = build_parser("leaderboard").parse_args(["leaderboard", "build", "--submissions", str(subs),
                                                   "--out", str(out), "--board", str(board_path)])
    return leaderboard_cli.run(args)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("lb")
    board_path, subs, levels = F.standard_site(root)
    out = root / "site"
    assert _run_build(subs, out, board_path) == 0
    return {"root": root, "board_path": board_path, "subs": subs, "out": out, "levels": levels}


def _read_all(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in build.OUTPUT_FILES}


# ----------------------------------------------------------------- determinism


def test_rebuild_is_byte_identical(site, tmp_path):
    first = _read_all(site["out"])
    assert _run_build(site["subs"], tmp_path / "again", site["board_path"]) == 0
    assert _read_all(tmp_path / "again") == first
    # Rebuilding over the existing site keeps it identical too (atomic replace, no stale state).
    assert _run_build(site["subs"], site["out"], site["board_path"]) == 0
    assert _read_all(site["out"]) == first
    for png in ("aggregate_iqm.png", "performance_profiles.png"):
        data = first[png]
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        assert b"matplotlib" not in data.lower() and b"Software" not in data  # no version metadata
    assert sorted(p.name for p in site["out"].iterdir()) == sorted(build.OUTPUT_FILES)  # no temp files left
    assert all((site["out"] / n).stat().st_mode & 0o777 == 0o644 for n in build.OUTPUT_FILES)


def test_build_does_not_import_jax(site, tmp_path):
    code = (
        "import sys\n"
        "from swarm_bench.cli import main\n"
        f"assert main(['leaderboard', 'build', '--submissions', {str(site['subs'])!r}, "
        f"'--out', {str(tmp_path)!r}, '--board', {str(site['board_path'])!r}]) == 0\n"
        "assert 'jax' not in sys.modules, 'leaderboard build imported jax'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert _read_all(tmp_path) == _read_all(site["out"])


# ----------------------------------------------------------------- escaping


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def test_html_escapes_submitted_strings(site):
    page = (site["out"] / "index.html").read_text(encoding="utf-8")
    parser = _Tags()
    parser.feed(page)
    tags = parser.tags
    # Only our own elements: two data: images (the plots), one script, https links only.
    imgs = [a for t, a in tags if t == "img"]
    assert len(imgs) == 2 and all(a["src"].startswith("data:image/png;base64,") for a in imgs)
    assert [t for t, _ in tags].count("script") == 1
    hrefs = [a.get("href") for t, a in tags if t == "a"]
    assert hrefs and all(h.startswith("https://") for h in hrefs)
    assert not any("javascript" in (v or "") for _, a in tags for v in a.values())
    assert F.XSS_NAME not in page and "<script>alert(2)" not in page
    assert "&lt;img src=x onerror=alert(1)&gt;" in page
    # The description went into a title attribute, escaped: the attribute did not break out.
    titles = [a["title"] for t, a in tags if t == "td" and "title" in a]
    assert '"><script>alert(2)</script>' in titles
    # CSP: only the hashed inline style/script, data: images, nothing from the network.
    csp = next(a["content"] for t, a in tags
               if t == "meta" and a.get("http-equiv") == "Content-Security-Policy")
    assert "default-src 'none'" in csp and "img-src data:" in csp and "unsafe-inline" not in csp


def test_safe_https_url():
    ok = render.safe_https_url
    assert ok("https://github.com/a/b") == "https://github.com/a/b"
    for bad in ("javascript:alert(1)", "http://github.com/a", "data:text/html,<b>", "https://", "ftp://x",
                "https://exa mple.com", "https://a.com/\\x", "https://a.com/\n", " https://a.com", None, 3,
                "https://user@evil.com/"):
        assert ok(bad) is None, bad
    # Quotes, brackets and pipes are percent-encoded: inert in attributes and Markdown links.
    enc = ok('https://a.com/x"onmouseover=alert(1)(y)[z]|<w>')
    assert enc == "https://a.com/x%22onmouseover=alert%281%29%28y%29%5Bz%5D%7C%3Cw%3E"


def test_markdown_escaping():
    name = "a|b *c* _d_ `e` [f](g) <h> \\ x\ny\r\nz"
    esc = render.escape_markdown(name)
    assert esc == r"a\|b \*c\* \_d\_ \`e\` \[f\](g) \<h\> \\ x y z"
    assert "\n" not in esc and "\r" not in esc


def _md_cells(line: str) -> list[str]:
    return re.split(r"(?<!\\)\|", line.strip())[1:-1]


def test_markdown_table_survives_hostile_names(tmp_path):
    board = F.load_test_board(tmp_path)
    hostile = "pipe | star *x* <script>alert(1)</script>\nnewline"
    obj = F.submission("a", hostile, F.seed_returns(0.5, 1))
    subs = [scoring.SubmissionInput("20260101_a", obj, "verified")]
    md = render.render_markdown(board, scoring.score_entries(board, subs, n_boot=200))
    rows = [ln for ln in md.splitlines() if ln.startswith("| 1 |")]
    assert len(rows) == 1
    assert len(_md_cells(rows[0])) == len(_md_cells(md.splitlines()[6]))  # same cell count as the header
    assert "<script>" not in md and r"\<script\>" in md and r"pipe \| star \*x\*" in md


def test_csv_formula_injection(tmp_path):
    assert render.csv_cell("=HYPERLINK(\"http://x\")") == "'=HYPERLINK(\"http://x\")"
    for s in ("+1+1", "-2+3", "@SUM(A1)", "\tx", "\rx", "-cmd|' /C calc'!A0"):
        assert render.csv_cell(s) == "'" + s
    for s in ("-1.5", "+2", "-3e-2", "plain", ""):
        assert render.csv_cell(s) == s  # numbers-as-text and ordinary text untouched
    assert render.csv_cell(-0.25) == -0.25 and render.csv_cell(None) == ""
    board = F.load_test_board(tmp_path)
    obj = F.submission("a", "=cmd|' /C calc'!A0", F.seed_returns(-0.3, 1), url="@evil")
    subs = [scoring.SubmissionInput("20260101_a", obj, "verified")]
    text = render.render_csv(board, scoring.score_entries(board, subs, n_boot=200))
    header, row = list(csv.reader(io.StringIO(text)))
    cell = dict(zip(header, row, strict=True))
    assert cell["method"] == "'=cmd|' /C calc'!A0" and cell["code_url"] == "'@evil"
    assert float(cell["aggregate_iqm"]) < 0 and cell["aggregate_iqm"].startswith("-")  # numeric: no prefix


# ----------------------------------------------------------------- scoring


def _const_sub(slug, level, n_seeds=5):
    seeds = {}
    for tid, rnd, ref in F.TASKS:
        v = rnd + (ref - rnd) * level
        seeds[tid] = {str(k): [v, v] for k in range(n_seeds)}
    return F.submission(slug, slug.upper(), seeds)


def test_seed_score_is_normalised_mean_of_returns(tmp_path):
    board = F.load_test_board(tmp_path)
    (tid, rnd, ref), (tid2, rnd2, ref2) = F.TASKS
    seeds = {tid: {"0": [rnd, ref], "1": [ref, ref, ref], "2": [rnd]},  # means: mid, ref, random
             tid2: {"0": [ref2], "1": [rnd2], "2": [rnd2 + 2 * (ref2 - rnd2)]}}
    e = scoring.score_submission(board, scoring.SubmissionInput("20260101_a", F.submission("a", "A", seeds),
                                                                "verified"), n_boot=100)
    np.testing.assert_allclose(e["tasks"][tid]["seed_mean_return"], [(rnd + ref) / 2, ref, rnd])
    np.testing.assert_allclose(e["tasks"][tid]["seed_score"], [0.5, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(e["tasks"][tid2]["seed_score"], [1.0, 0.0, 2.0], atol=1e-15)
    # 3 seeds x 2 tasks = 6 scores {0, 0, .5, 1, 1, 2}: trim 1 each end -> mean(0, .5, 1, 1).
    assert e["aggregate"]["iqm"] == pytest.approx(0.625)
    assert e["env_steps_per_seed"] == 2 * 250000 and e["n_seeds"] == 3


def test_ranks_and_ties_on_crafted_data(tmp_path):
    board = F.load_test_board(tmp_path)
    assert scoring.assign_ranks([[0, 2], [1, 3], [2.5, 4]]) == [1, 1, 3]
    assert scoring.assign_ranks([[5, 6], [1, 2], [0, 1.5], [-3, -2]]) == [1, 2, 2, 4]
    assert scoring.assign_ranks([[1, 1], [1, 1], [0, 0]]) == [1, 1, 3]  # touching closed intervals overlap
    assert scoring.assign_ranks([]) == []
    # Constant scores give zero-width intervals: equal levels tie, lower levels do not.
    subs = [scoring.SubmissionInput(f"2026010{i}_{s}", _const_sub(s, lv), "verified")
            for i, (s, lv) in enumerate([("c", 0.5), ("b", 1.0), ("a", 1.0), ("d", 0.25)], start=1)]
    entries = scoring.score_entries(board, subs, n_boot=200)
    assert [(e["folder"], e["rank"]) for e in entries] == [
        ("20260102_b", 1), ("20260103_a", 1), ("20260101_c", 3), ("20260104_d", 4)]
    assert entries[0]["aggregate"]["ci"] == [1.0, 1.0]
    assert entries[0]["poi_vs_leader"] is None
    assert entries[1]["poi_vs_leader"] == {"p": 0.5, "ci": [0.5, 0.5]}  # identical scores
    assert entries[2]["poi_vs_leader"]["p"] == 0.0


def test_noisy_overlap_shares_rank(site):
    data = json.loads((site["out"] / "leaderboard.json").read_text())
    ranks = {e["folder"]: e["rank"] for e in data["entries"]}
    # Well separated levels (1.6, 1.0, 0.6, -0.3) -> distinct ranks 1..4.
    assert ranks == {"20260102_strong": 1, "20260101_base": 2, "20260104_xss": 3, "20260103_weak": 4}
    # Two noisy entries at the same level overlap and share a rank.
    board = F.load_test_board(site["root"] / "b2")
    subs = [scoring.SubmissionInput(f"2026010{i}_m{i}", F.submission(f"m{i}", f"M{i}",
                                                                     F.seed_returns(1.0, 10 + i, spread=0.2)),
                                    "verified") for i in (1, 2)]
    entries = scoring.score_entries(board, subs, n_boot=2000)
    a, b = entries[0]["aggregate"]["ci"], entries[1]["aggregate"]["ci"]
    assert max(a[0], b[0]) <= min(a[1], b[1])
    assert [e["rank"] for e in entries] == [1, 1]


def test_tiers_come_only_from_board_pins(tmp_path):
    subs = tmp_path / "subs"
    obj = F.submission("x", "X", F.seed_returns(0.5, 1))
    base = F.write_submission(subs, "20260101_base", dict(obj, method={"name": "B", "slug": "base",
                                                                       "description": ""}))
    ver = F.write_submission(subs, "20260102_ver", F.submission("v", "V", F.seed_returns(0.6, 2)),
                             verification_status="verified")
    edited = F.write_submission(subs, "20260107_edited", F.submission("e", "E", F.seed_returns(0.7, 3)),
                                verification_status="verified")
    swapped = F.write_submission(subs, "20260108_swapped", F.submission("s", "S", F.seed_returns(0.8, 4)),
                                 verification_status="verified")
    pins = (F.pin_of(base, "baseline"), F.pin_of(ver, "verified"), F.pin_of(edited, "verified"),
            F.pin_of(swapped, "verified"))
    board = F.load_test_board(tmp_path, pins)
    # Unpinned: a self-written "verified" record, a failed one, none, an unreadable one.
    F.write_submission(subs, "20260103_self", F.submission("s3", "S3", F.seed_returns(0.1, 5)),
                       verification_status="verified")
    F.write_submission(subs, "20260104_failed", F.submission("f", "F", F.seed_returns(0.2, 6)),
                       verification_status="failed")
    F.write_submission(subs, "20260105_none", F.submission("n", "N", F.seed_returns(0.3, 7)))
    F.write_submission(subs, "20260106_broken", F.submission("b", "B", F.seed_returns(0.4, 8)))
    (subs / "20260106_broken" / "verification.json").write_text("{not json")
    other = F.submission("o", "O", F.seed_returns(0.9, 9))
    other["board"] = "another-board"
    F.write_submission(subs, "20260109_other", other)
    # A pinned entry whose submission.json gained one trailing newline, or whose verification
    # record was replaced (even by a "verified" one), is a board that disagrees with the tree:
    # build refuses (it used to demote the entry and re-rank the board with one note line).
    sub_bytes = (edited / "submission.json").read_bytes()
    ver_text = (swapped / "verification.json").read_text()
    (edited / "submission.json").write_bytes(sub_bytes + b"\n")
    (swapped / "verification.json").write_text(ver_text + " ")
    with pytest.raises(ValueError) as exc:
        build.load_submissions(subs, board)
    msg = str(exc.value)
    assert msg.startswith("2 submission folder(s) cannot be built")
    assert "20260107_edited: pinned as verified" in msg and "no longer a verified" in msg
    assert "20260108_swapped: pinned as verified" in msg and "verification.json sha256" in msg
    (edited / "submission.json").write_bytes(sub_bytes)
    (swapped / "verification.json").write_text(ver_text)
    loaded, notes = build.load_submissions(subs, board)
    tiers = {s.folder: s.tier for s in loaded}
    assert tiers == {"20260101_base": "baseline", "20260102_ver": "verified", "20260103_self": "reported",
                     "20260104_failed": "reported", "20260105_none": "reported",
                     "20260106_broken": "reported", "20260107_edited": "verified",
                     "20260108_swapped": "verified"}
    assert any("20260109_other" in n and "skipped" in n for n in notes)
    assert any("20260103_self" in n and "not accepted from a submitter" in n for n in notes)
    # A verification record alone never grants a tier, whatever it says.
    raw = b'{"a": 1}'
    v = json.dumps({"format": scoring.VERIFICATION_FORMAT, "status": "verified",
                    "submission_sha256": hashlib.sha256(raw).hexdigest()}).encode()
    assert scoring.assign_tier("20260110_z", board, raw, v) == "reported"


def _inflated_probe_site(tmp_path):
    """The issue's probes 1-3: a self-verified 500/episode claim, a tampered baseline, a copy."""
    subs = tmp_path / "subs"
    base = F.write_submission(subs, "20260101_base", F.submission("base", "Base", F.seed_returns(1.0, 1)))
    honest = F.write_submission(subs, "20260102_honest", F.submission("honest", "Honest",
                                                                      F.seed_returns(0.8, 2)))
    board_path = F.write_board(tmp_path, (F.pin_of(base, "baseline"), F.pin_of(honest, "baseline")))
    claim = F.submission("claim", "Claim", {t: {k: [500.0] * 20 for k in map(str, range(5))}
                                            for t, _, _ in F.TASKS})
    F.write_submission(subs, "20260103_claim", claim, verification_status="verified")
    F.write_submission(subs, "20260104_copy", dict(json.loads((base / "submission.json").read_text()),
                                                   method={"name": "Copy", "slug": "copy",
                                                           "description": ""}))
    sub = json.loads((honest / "submission.json").read_text())
    for res in sub["results"].values():
        for e in res["seeds"].values():
            e["returns"] = [r + 1000.0 for r in e["returns"]]
    (honest / "submission.json").write_text(json.dumps(sub, indent=1))
    return board_path, subs


def test_inflated_claims_never_rank_above_pinned_entries(tmp_path):
    board_path, subs = _inflated_probe_site(tmp_path)
    out = tmp_path / "out"
    # The tampered baseline still carries its pin: the board and the tree disagree, build refuses.
    with pytest.raises(ValueError, match="20260102_honest: pinned as baseline"):
        _run_build(subs, out, board_path)
    assert not out.exists()
    # The maintainers drop that pin (pins_digest updated with it): the edited entry is a claim.
    board_path = F.write_board(tmp_path, (F.pin_of(subs / "20260101_base", "baseline"),))
    assert _run_build(subs, out, board_path) == 0
    data = json.loads((out / "leaderboard.json").read_text())
    assert [(e["folder"], e["rank"], e["tier"]) for e in data["entries"]] == [
        ("20260101_base", 1, "baseline")]
    apart = {e["folder"]: e for e in data["unverified"]}
    # The self-verified 500/episode claim and the tampered (+1000) baseline are unranked claims.
    assert set(apart) == {"20260102_honest", "20260103_claim", "20260104_copy"}
    assert all(e["rank"] is None and e["tier"] == "reported" for e in apart.values())
    assert apart["20260103_claim"]["aggregate"]["iqm"] > data["entries"][0]["aggregate"]["iqm"]
    assert apart["20260104_copy"]["flags"] == [
        f"duplicate: {F.TASKS[0][0]} seed 0 has the same returns as 20260101_base ({F.TASKS[0][0]} seed 0)"]
    md = (out / "leaderboard.md").read_text()
    assert md.index("[Base]") < md.index("## Unverified claims") < md.index("[Claim]")
    assert "## Flags" in md and "20260104\\_copy: duplicate" in md
    html = (out / "index.html").read_text()
    ranked_table = html[html.index('<table id="leaderboard">'):html.index('<table id="unverified">')]
    assert "20260101_base" in ranked_table and "20260103_claim" not in ranked_table
    rows = list(csv.reader(io.StringIO((out / "leaderboard.csv").read_text())))
    assert (rows[1][0], rows[1][1]) == ("1", "20260101_base")
    assert {r[1]: (r[0], r[-1][:10]) for r in rows[2:]} == {
        "20260102_honest": ("", ""), "20260103_claim": ("", "implausibl"),
        "20260104_copy": ("", "duplicate:")}
    # 500.0 on every episode of every seed is no evaluation of random starts: flagged as such.
    assert apart["20260103_claim"]["flags"][0].startswith("implausible: all 100 returns")


def test_duplicates_by_params_and_by_returns(tmp_path):
    obj = F.submission("a", "A", F.seed_returns(0.5, 1))
    sha = "ab" * 32
    obj["results"][F.TASKS[1][0]]["seeds"]["3"]["params"] = {"file": "x", "sha256": sha}
    other = F.submission("b", "B", F.seed_returns(0.6, 2))
    other["results"][F.TASKS[1][0]]["seeds"]["0"]["params"] = {"file": "y", "sha256": sha}
    fresh = F.submission("c", "C", F.seed_returns(0.6, 3))
    t0 = F.TASKS[0][0]
    partial = F.submission("d", "D", F.seed_returns(0.7, 4))
    partial["results"][t0]["seeds"]["2"]["returns"] = list(obj["results"][t0]["seeds"]["4"]["returns"])
    flags = duplicates.duplicate_flags([("20260105_b", other, False), ("20260101_a", obj, False),
                                        ("20260103_c", fresh, False), ("20260104_d", partial, False)])
    # Neither copy is pinned: which came first cannot be told from the files, so both are flagged.
    t1 = F.TASKS[1][0]
    assert set(flags) == {"20260105_b", "20260101_a", "20260104_d"}
    assert flags["20260105_b"][0].startswith(f"duplicate: {t1} seed 0 has the same parameters as "
                                             f"20260101_a ({t1} seed 3); neither is pinned")
    assert flags["20260101_a"][0].startswith(f"duplicate: {t1} seed 3 has the same parameters as "
                                             f"20260105_b ({t1} seed 0); neither is pinned")
    assert any(f.startswith(f"duplicate: {t0} seed 2 has the same returns as 20260101_a ({t0} seed 4)")
               for f in flags["20260104_d"])
    # A pinned entry is the original even when its folder sorts later; a backdated copy is the copy.
    flags = duplicates.duplicate_flags([("20000101_thief", obj, False), ("20260109_z", obj, True)])
    assert set(flags) == {"20000101_thief"}
    assert " as 20260109_z (" in flags["20000101_thief"][0] and "neither" not in flags["20000101_thief"][0]
    flags = duplicates.duplicate_flags([("20260101_a", obj, False), ("20260109_z", obj, True)])
    assert set(flags) == {"20260101_a"}


def test_build_reports_every_bad_folder_and_survives_deep_json(tmp_path):
    board_path = F.write_board(tmp_path)
    subs = tmp_path / "subs"
    good = F.submission("ok", "OK", F.seed_returns(0.5, 1))
    F.write_submission(subs, "20260101_ok", good)
    for depth, folder in ((600, "20260102_deep"), (5000, "20260103_deeper")):
        F.write_submission(subs, folder, dict(good, hyperparameters=json.loads("[" * 100 + "]" * 100)))
        raw = (subs / folder / "submission.json").read_text()
        (subs / folder / "submission.json").write_text(raw.replace('"hyperparameters": [',
                                                                   '"hyperparameters": [' + "[" * depth, 1)
                                                       .replace("]", "]" * (depth + 1), 1))
    (subs / "not-a-submission").mkdir()
    with pytest.raises(ValueError) as err:
        _run_build(subs, tmp_path / "out", board_path)
    msg = str(err.value)
    assert msg.startswith("3 submission folder(s) cannot be built")
    assert "20260102_deep" in msg and "20260103_deeper" in msg and "more than the limit 32" in msg
    assert "not-a-submission" in msg and "yyyymmdd" in msg
    assert not (tmp_path / "out").exists()


def test_adding_an_entry_leaves_other_scores_unchanged(tmp_path):
    board = F.load_test_board(tmp_path)
    subs = [scoring.SubmissionInput(f"2026010{i}_s{i}", F.submission(f"s{i}", f"S{i}", F.seed_returns(lv, i)),
                                    "verified") for i, lv in enumerate([1.0, 0.7, 0.4], start=1)]
    before = {e["folder"]: e for e in scoring.score_entries(board, subs, n_boot=500)}
    for extra_level in (0.1, 5.0):  # a new last entry, then a new (far ahead) leader
        obj = F.submission("new", "New", F.seed_returns(extra_level, 9))
        new = scoring.SubmissionInput("20260109_new", obj, "verified")
        after = {e["folder"]: e for e in scoring.score_entries(board, [*subs, new], n_boot=500)}
        for folder, e in before.items():
            a = after[folder]
            assert a["tasks"] == e["tasks"] and a["aggregate"] == e["aggregate"]
            assert a["scores"] == e["scores"]
            if extra_level < 1.0:  # same leader -> P(improvement vs leader) unchanged too
                assert a["poi_vs_leader"] == e["poi_vs_leader"] and a["rank"] == e["rank"]


def test_scoring_rejects_incomplete_submissions(tmp_path):
    board = F.load_test_board(tmp_path)
    seeds = F.seed_returns(0.5, 1)
    tid0, tid1 = (t[0] for t in F.TASKS)

    def sub(per_task):
        return scoring.SubmissionInput("20260101_a", F.submission("a", "A", per_task), "verified")

    with pytest.raises(ValueError, match="no results for board task"):
        scoring.score_submission(board, sub({tid0: seeds[tid0]}))
    with pytest.raises(ValueError, match="same seeds"):
        scoring.score_submission(board, sub({tid0: seeds[tid0], tid1: {"0": [1.0], "1": [2.0]}}))
    with pytest.raises(ValueError, match="exactly '0'"):
        scoring.score_submission(board, sub({tid0: {"0": [1.0], "2": [1.0]}, tid1: seeds[tid1]}))
    with pytest.raises(ValueError, match="non-empty 'returns'"):
        scoring.score_submission(board, sub({tid0: {"0": []}, tid1: {"0": [1.0]}}))
    with pytest.raises(ValueError, match="unique|more than once"):
        scoring.score_entries(board, [sub(seeds), sub(seeds)], n_boot=10)


def test_build_rejects_bad_folders(tmp_path):
    board_path = F.write_board(tmp_path)
    subs = tmp_path / "subs"
    (subs / "not-a-submission").mkdir(parents=True)
    with pytest.raises(ValueError, match="yyyymmdd"):
        _run_build(subs, tmp_path / "out", board_path)
    (subs / "not-a-submission").rmdir()
    (subs / "20260101_dup").mkdir()
    (subs / "20260101_dup" / "submission.json").write_text('{"board": "x", "board": "y"}')
    with pytest.raises(ValueError, match="duplicate key"):
        _run_build(subs, tmp_path / "out", board_path)
    assert not (tmp_path / "out").exists()  # nothing written by a failing build


def test_empty_board_builds(tmp_path):
    board_path = F.write_board(tmp_path)
    (tmp_path / "subs").mkdir()
    assert _run_build(tmp_path / "subs", tmp_path / "out", board_path) == 0
    data = json.loads((tmp_path / "out" / "leaderboard.json").read_text())
    assert data["entries"] == [] and data["format"] == render.JSON_FORMAT


def test_the_table_verify_prints_is_what_grants_the_verified_tier(tmp_path):
    from swarm_bench.leaderboard.verify import verified_pin_toml

    subs = tmp_path / "subs"
    folder = F.write_submission(subs, "20260101_new", F.submission("new", "New", F.seed_returns(0.9, 1)),
                                verification_status="verified")
    board_path = F.write_board(tmp_path)

    def tiers():
        board = build.board_mod.load_board(board_path)
        return {s.folder: s.tier for s in build.load_submissions(subs, board)[0]}

    assert tiers() == {"20260101_new": "reported"}  # the record alone grants nothing
    board_path.write_text(board_path.read_text() + verified_pin_toml(folder))
    assert tiers() == {"20260101_new": "verified"}
