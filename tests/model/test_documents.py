"""Reading the small text files (_files.py): a missing file, one that is not UTF-8, and JSON or
YAML that does not parse, each named with its path and, for YAML, the line and column."""

import pytest

from vlcpose.errors import SiteError
from vlcpose.model.documents import parse_yaml_or_json, read_text


def test_a_missing_or_undecodable_file_is_named(tmp_path):
    with pytest.raises(SiteError, match=rf"^site file '{tmp_path}/none.yaml' does not exist$"):
        read_text(tmp_path / "none.yaml", SiteError, "site file")
    (tmp_path / "latin.yaml").write_bytes("caf\u00e9: 1".encode("latin-1"))
    with pytest.raises(
        SiteError,
        match=rf"^site file '{tmp_path}/latin.yaml' cannot be read as UTF-8 text: "
        r"'utf-8' codec can't decode",
    ):
        read_text(tmp_path / "latin.yaml", SiteError, "site file")
    (tmp_path / "utf8.yaml").write_text("caf\u00e9: 1", encoding="utf-8")
    assert read_text(tmp_path / "utf8.yaml", SiteError, "site file") == "caf\u00e9: 1"


def test_json_and_yaml_errors_are_one_line_with_where(tmp_path):
    assert parse_yaml_or_json('{"a": [1, 2]}', tmp_path / "a.json", SiteError, "site file") == {"a": [1, 2]}
    assert parse_yaml_or_json("a:\n  - 1\n  - 2\n", tmp_path / "a.yaml", SiteError, "site file") == {"a": [1, 2]}
    with pytest.raises(SiteError, match=r"^site file '.*a.json' is not valid JSON: Expecting ',' delimiter: line 1"):
        parse_yaml_or_json('{"a": 1 "b": 2}', tmp_path / "a.json", SiteError, "site file")
    # PyYAML's own message spans lines; ours is one, with the line and column of the problem.
    with pytest.raises(SiteError) as caught:
        parse_yaml_or_json("a: 1\nb: [1, 2\nc: 3\n", tmp_path / "a.yaml", SiteError, "site file")
    assert str(caught.value) == (
        f"site file '{tmp_path}/a.yaml' is not valid YAML: line 3, column 2: expected ',' or ']', but got ':'"
    )
    # An error without a place (a document that ends inside a construct) is its message alone.
    from vlcpose.model.documents import _yaml_problem

    class Bare(Exception):
        pass

    assert _yaml_problem(Bare("two\n  lines")) == "two lines"
