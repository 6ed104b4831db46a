"""docs/RESULTS.md is generated from docs/results/*.json, and the design and results docs say
what is, not how it came to be.  No simulation: a second at most."""

import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks import results_doc  # noqa: E402

DOCS = ROOT / "docs"

#: Words that tell the history of the work rather than what the code does.
HISTORY = [
    r"\bissues? \d+",
    r"\bissue-\d+",
    r"\b(first|second|third|fourth|next|previous|earlier|this|last) (pass|round)\b",
    r"\bround of work\b",
    r"\b(this|previous|that|another|second|same) session\b",
    r"\b(this|helper|helper's) branch\b",
    r"\bmerged?\b",
    r"\bthis work\b",
    r"\bfinal code\b",
    r"\bno longer\b",
    r"\bnow\b",
    r"\bused to\b",
    r"\bwe (first )?tried\b",
]


def test_results_md_is_what_the_json_renders():
    """Catches an edit of docs/RESULTS.md without its JSON (or the reverse): rerun
    ``python -m benchmarks.results_doc``."""
    assert (DOCS / "RESULTS.md").read_text(encoding="utf-8") == results_doc.render()


def test_every_measurement_says_how_where_and_when():
    """Catches a topic file whose figures have no command to reproduce them, or no machine,
    date or commit they were measured at."""
    for path in sorted((DOCS / "results").glob("*.json")):
        topic = json.loads(path.read_text(encoding="utf-8"))
        assert topic.get("title"), path.name
        assert topic.get("measurements"), path.name
        for k, m in enumerate(topic["measurements"]):
            for key in ("command", "machine", "date", "commit"):
                assert m.get(key), f"{path.name}, measurement {k}: no {key}"
            assert re.fullmatch(r"\d{4}-\d\d-\d\d", m["date"]), (path.name, k, m["date"])


def test_the_renderer_refuses_a_table_left_out_or_a_name_unknown(tmp_path):
    """Catches a renderer that silently drops data or leaves a placeholder in the text."""

    def topic(text, tables):
        return {
            "title": "T",
            "measurements": [
                {"command": ["x"], "text": text, "tables": tables, "figures": {"a": 1.5}}
            ],
        }

    table = {"columns": ["k", "v"], "rows": [["x", 0.25]]}
    (tmp_path / "t.json").write_text(
        json.dumps(topic(["a = {{a}}", "{{table:one}}"], {"one": table}))
    )
    text = results_doc.render(tmp_path)
    assert "a = 1.5" in text and "| x | 0.25 |" in text
    for text_lines, tables in (
        (["{{table:one}}"], {}),
        (["{{b}}"], {}),
        (["no table"], {"one": table}),
    ):
        (tmp_path / "t.json").write_text(json.dumps(topic(text_lines, tables)))
        with pytest.raises(ValueError):
            results_doc.render(tmp_path)


@pytest.mark.parametrize("name", ["DESIGN.md", "RESULTS.md"])
def test_docs_carry_no_history(name):
    """Catches a remark about how the work went ("issue 12", "second pass", "now") in the
    docs, which say what the code is and does."""
    text = (DOCS / name).read_text(encoding="utf-8")
    hits = []
    for pattern in HISTORY:
        for m in re.finditer(pattern, text, flags=re.IGNORECASE):
            line = text.count("\n", 0, m.start()) + 1
            hits.append(f"{name}:{line}: {m.group(0)!r}")
    assert not hits, "\n".join(hits)
