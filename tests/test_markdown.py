"""The one Markdown table helper: the format every generated document of the project has."""

import pytest

from sims.config.markdown import header, row, table


def test_a_table_is_heading_delimiters_and_rows_one_space_around_each_cell():
    assert table(["key", "value"], [["`seed`", 0], ["mass", 1.5]]) == [
        "| key | value |", "|---|---|", "| `seed` | 0 |", "| mass | 1.5 |"]


def test_an_empty_cell_is_a_single_space_and_nothing_is_escaped():
    # "| critic | | nominal x |" is the committed reproduction report's heading; a "|" stays as the caller wrote it
    assert row(["critic", "", "nominal x"]) == "| critic | | nominal x |"
    assert row([r"a \| b", "|phi|"]) == r"| a \| b | |phi| |"


def test_alignment_marks_the_delimiter_row():
    assert header(["a", "b", "c", "d"], ["left", "center", "right", None])[1] == "|:---|:---:|---:|---|"


@pytest.mark.parametrize("call", [lambda: header(["a", "b"], ["left"]), lambda: header(["a"], ["middle"]),
                                  lambda: table(["a", "b"], [["only one"]])])
def test_mismatched_columns_and_unknown_alignments_are_refused(call):
    with pytest.raises(ValueError):
        call()
