"""docs/options.md is the table generated from the options' metadata."""
from pathlib import Path

from vvsteer.model.config import OPTIONS, options_table

DOC = Path(__file__).resolve().parents[1] / "docs" / "options.md"


def test_options_doc_is_generated():
    assert DOC.read_text() == options_table(), (
        "docs/options.md is out of date; regenerate it with: python -c \"from vvsteer.model.config import "
        "options_table; open('docs/options.md', 'w').write(options_table())\"")


def test_options_doc_lists_every_option():
    text = options_table()
    for name in OPTIONS:
        assert f"| `{name}` |" in text
