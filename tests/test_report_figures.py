"""The report's figures keep their key when a sweep is half done: the legend goes on the
last panel that has lines, not on an empty last one (which drew no key and warned)."""

import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ism_lab.report.figures import key_on_last_drawn  # noqa: E402


def test_the_key_goes_on_the_last_panel_with_lines():
    fig, axes = plt.subplots(1, 3, squeeze=False)
    axes[0][0].plot([0, 1], [0, 1], label="Local-MARL (n=5)")
    axes[0][1].plot([0, 1], [1, 0], label="ISM-Shared (n=2)")  # the office, half trained
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        key_on_last_drawn(axes)  # the third layout: nothing yet
    assert axes[0][1].get_legend() is not None
    assert axes[0][0].get_legend() is None and axes[0][2].get_legend() is None
    blank, empty = plt.subplots(1, 2, squeeze=False)
    key_on_last_drawn(empty)  # nothing drawn at all: no key
    assert all(ax.get_legend() is None for ax in empty[0])
    plt.close(fig)
    plt.close(blank)
