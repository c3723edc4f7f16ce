"""rampmerge.figures, the figure scripts' shared face: error line, parser, headless pyplot and atomic PNG."""

from __future__ import annotations

from rampmerge import figures


def test_fail_prints_one_error_line_and_returns_2(capsys):
    assert figures.fail("--out: x is a file") == 2
    assert capsys.readouterr().err == "error: --out: x is a file\n"


def test_figure_parser_describes_with_the_docstrings_first_line():
    assert figures.figure_parser("fig-x: a title\n\nmore text").description == "fig-x: a title"


def test_save_png_writes_what_savefig_writes_and_closes_the_figure(tmp_path):
    plt = figures.pyplot()

    def draw():
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1, 2], [1, 3, 2])
        return fig

    reference = draw()
    reference.savefig(tmp_path / "direct.png", dpi=130, metadata={"Software": None})
    plt.close(reference)
    fig = draw()
    figures.save_png(fig, tmp_path / "out" / "fig.png", dpi=130, metadata={"Software": None})
    assert (tmp_path / "out" / "fig.png").read_bytes() == (tmp_path / "direct.png").read_bytes()
    assert not plt.fignum_exists(fig.number)
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["fig.png"]  # no temporary file left


def test_pyplot_without_matplotlib_says_to_install_the_plot_extra(monkeypatch):
    import sys

    import pytest

    from rampmerge.errors import RampmergeError

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ModuleNotFoundError
    with pytest.raises(figures.FigureError) as info:
        figures.pyplot()
    assert isinstance(info.value, RampmergeError)
    message = str(info.value)
    assert "\n" not in message and "rampmerge[plot]" in message and "make setup" in message
