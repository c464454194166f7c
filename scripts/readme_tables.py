"""Rewrite the README's generated blocks in place: the field reference (fomc.study.schema.markdown)
and the tables of fomc.metrics.markdown_table. tests/test_schema.py and
tests/test_metric_vocabulary.py fail when they drift; this puts them right.

    .venv/bin/python scripts/readme_tables.py
"""

from pathlib import Path

from fomc.metrics import METRICS_JSON, TABLE, markdown_table
from fomc.study.schema import markdown

README = Path(__file__).resolve().parents[1] / "README.md"
END = "<!-- end of the generated table -->"


def replaced(text: str, marker: str, body: str) -> str:
    head, rest = text.split(marker, 1)
    _, tail = rest.split(END, 1)
    return head + marker + body + END + tail


def main() -> None:
    text = README.read_text()
    text = replaced(text, "<!-- fomc.study.schema.markdown() -->\n", markdown())
    for output in (TABLE, METRICS_JSON):
        text = replaced(text, f'<!-- fomc.metrics.markdown_table("{output}") -->\n',
                        markdown_table(output) + "\n")
    README.write_text(text)


if __name__ == "__main__":
    main()
