"""The plots return matplotlib figures with the expected content (Agg backend)."""

import io

import matplotlib

matplotlib.use("Agg")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from rlcourse.dp import policy_iteration, value_iteration  # noqa: E402
from rlcourse.examples import russell_norvig_4x3  # noqa: E402
from rlcourse.mdp import TabularMDP  # noqa: E402
from rlcourse.plotting import FIGSIZE, plot_convergence, plot_mdp_values, plot_value_grid  # noqa: E402


@pytest.fixture(scope="module")
def solved():
    mdp = russell_norvig_4x3()
    return mdp, policy_iteration(mdp)


def texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def test_value_grid_figure(solved):
    mdp, result = solved
    fig = plot_value_grid(
        result.v, mdp.state_labels, policy=result.policy, terminal=mdp.terminal, fmt=".3f", title="4x3"
    )
    assert isinstance(fig, Figure)
    assert repr(fig) == "<Figure size 640x480 with 2 Axes>"
    assert tuple(fig.get_size_inches()) == FIGSIZE
    ax = fig.axes[0]
    assert ax.get_title() == "4x3"
    assert sorted(texts(fig)) == sorted(f"{x:.3f}" for x in result.v)
    (arrows,) = [c for c in ax.collections if c.__class__.__name__ == "Quiver"]
    assert arrows.N == 9  # one per non-terminal state
    u, v = arrows.U, arrows.V
    s11 = mdp.state_index((1, 1))  # first arrow: (1,1) goes up
    assert (u[s11], v[s11] > 0) == (0, True)
    fig.savefig(io.BytesIO(), format="png")


def test_walls_and_terminals_are_drawn(solved):
    mdp, result = solved
    fig = plot_value_grid(result.v, mdp.state_labels, terminal=mdp.terminal)
    patches = fig.axes[0].patches
    walls = [p for p in patches if p.get_fill() and p.get_xy() == (1.5, 1.5)]
    assert len(walls) == 1  # the blocked cell (2,2)
    assert sum(not p.get_fill() for p in patches) == 2  # borders of the two exits
    # Without a policy there are no arrows and the numbers are centred.
    assert not [c for c in fig.axes[0].collections if c.__class__.__name__ == "Quiver"]


def test_explicit_blocked_cells(solved):
    mdp, result = solved
    fig = plot_value_grid(result.v, mdp.state_labels, blocked=[])
    assert not [p for p in fig.axes[0].patches if p.get_fill()]


def test_draws_into_a_given_axes(solved):
    mdp, result = solved
    host = Figure()
    ax1, ax2 = host.subplots(1, 2)
    assert plot_mdp_values(mdp, result.v, policy=result.policy, ax=ax2) is host
    assert not ax1.texts and len(ax2.texts) == 11


def test_plot_mdp_values_reads_the_mdp(solved):
    mdp, result = solved
    fig = plot_mdp_values(mdp, result.v, policy=result.policy)
    assert repr(fig) == "<Figure size 640x480 with 2 Axes>"
    assert len(fig.axes[0].texts) == 11


def test_value_grid_errors(solved):
    mdp, result = solved
    with pytest.raises(ValueError, match="v must have one value per label"):
        plot_value_grid(result.v[:3], mdp.state_labels)
    with pytest.raises(ValueError, match="labels must be"):
        plot_value_grid([0.0, 1.0], [(0, 1), (1, 1)])
    with pytest.raises(ValueError, match="policy must have shape"):
        plot_value_grid(result.v, mdp.state_labels, policy=[0, 1])
    with pytest.raises(ValueError, match="policy must hold action indices in 0..3"):
        plot_value_grid(result.v, mdp.state_labels, policy=np.full(11, 7))
    with pytest.raises(ValueError, match="no arrow direction for actions"):
        plot_value_grid(result.v, mdp.state_labels, policy=np.zeros(11, dtype=int), action_labels=[0, 1, 2, 3])


def test_plot_mdp_values_needs_grid_labels():
    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1"), gamma=0.9)
    with pytest.raises(ValueError, match=r"needs state labels that are \(column, row\) cells"):
        plot_mdp_values(mdp, np.zeros(16))


def test_frozen_lake_with_its_own_coordinates():
    """Any grid can be drawn once its states are given (column, row) labels."""
    env = gym.make("FrozenLake-v1")
    mdp = TabularMDP.from_gymnasium(env, gamma=0.9)
    result = value_iteration(mdp)
    labels = [(s % 4 + 1, 4 - s // 4) for s in range(16)]  # row 0 of the map is the top
    fig = plot_value_grid(
        result.v, labels, policy=result.policy, terminal=mdp.terminal, action_labels=["left", "down", "right", "up"]
    )
    assert len(fig.axes[0].texts) == 16


def test_convergence_plot():
    result = value_iteration(russell_norvig_4x3(gamma=0.9))
    fig = plot_convergence(result.history, label="gamma = 0.9")
    assert isinstance(fig, Figure) and repr(fig) == "<Figure size 640x480 with 1 Axes>"
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), np.arange(1, result.iterations + 1))
    np.testing.assert_array_equal(line.get_ydata(), result.history)
    assert ax.get_legend().get_texts()[0].get_text() == "gamma = 0.9"
    fig.savefig(io.BytesIO(), format="png")


def test_convergence_plot_overlays_and_accepts_results():
    fig = plot_convergence(value_iteration(russell_norvig_4x3(gamma=0.9)), label="0.9")
    assert plot_convergence(value_iteration(russell_norvig_4x3(gamma=0.5)), ax=fig.axes[0], label="0.5") is fig
    assert len(fig.axes[0].get_lines()) == 2


def test_convergence_plot_of_policy_iteration_linear_scale():
    result = policy_iteration(russell_norvig_4x3())
    fig = plot_convergence(result.history, log=False, ylabel="states changed")
    ax = fig.axes[0]
    assert ax.get_yscale() == "linear" and ax.get_ylabel() == "states changed"
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), result.history)


def test_convergence_plot_log_scale_leaves_out_zeros():
    fig = plot_convergence([1.0, 0.1, 0.0])
    y = fig.axes[0].get_lines()[0].get_ydata()
    assert y[:2].tolist() == [1.0, 0.1] and np.isnan(y[2])


def test_convergence_plot_error():
    with pytest.raises(ValueError, match="history must be one-dimensional"):
        plot_convergence(np.zeros((2, 2)))


def test_new_figures_are_not_left_open_in_pyplot(solved):
    """Closed at once, so a notebook shows each figure once (as the cell's value), not twice."""
    import matplotlib.pyplot as plt

    mdp, result = solved
    before = plt.get_fignums()
    figs = [plot_mdp_values(mdp, result.v), plot_convergence(result.history)]
    assert plt.get_fignums() == before
    for fig in figs:
        fig.savefig(io.BytesIO(), format="png")  # closed figures still render


def test_offline_jshtml_is_reproducible_and_loads_nothing() -> None:
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    from rlcourse.plotting import offline_jshtml

    def make() -> FuncAnimation:
        fig, ax = plt.subplots(figsize=(1, 1))
        (line,) = ax.plot([0, 1], [0, 0])
        anim = FuncAnimation(fig, lambda k: (line.set_ydata([0, k]),), frames=3, blit=False)
        plt.close(fig)
        return anim

    first, second = offline_jshtml(make(), dpi=20), offline_jshtml(make(), dpi=20)
    assert first == second
    assert "font-awesome" not in first and "<link" not in first
    assert 'class="fa' not in first  # icons replaced by Unicode symbols
    assert first.count("data:image/png;base64") == 3


def test_moving_average_is_the_mean_of_each_window():
    from rlcourse.plotting import moving_average

    x = np.random.default_rng(0).normal(size=(3, 40))
    for window in (1, 7, 40):
        expected = np.array([[row[k : k + window].mean() for k in range(40 - window + 1)] for row in x])
        np.testing.assert_allclose(moving_average(x, window), expected, rtol=1e-12, atol=1e-12)
    for bad in (0, 41, 2.5, True):
        with pytest.raises(ValueError, match="window must be an integer from 1 to 40"):
            moving_average(x, bad)


def test_learning_curves_draw_the_centre_and_the_band_of_the_runs():
    from matplotlib.collections import PolyCollection

    from rlcourse.plotting import moving_average, plot_learning_curves

    rng = np.random.default_rng(1)
    runs = {"Q-learning": rng.normal(size=(20, 100)), "SARSA": 3 + rng.normal(size=(20, 100))}
    fig = plot_learning_curves(runs, window=10, title="t")
    ax = fig.axes[0]
    assert repr(fig) == "<Figure size 640x480 with 1 Axes>" and ax.get_title() == "t"
    assert ax.get_ylabel() == "return (moving average of 10)"
    for line, (name, values) in zip(ax.lines, runs.items()):
        smooth = moving_average(values, 10)
        np.testing.assert_allclose(line.get_xdata(), np.arange(10, 101))
        np.testing.assert_allclose(line.get_ydata(), np.median(smooth, axis=0))
        assert line.get_label() == f"{name}: median of 20 runs"
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 2
    # the band of the first learner spans its 10 % to 90 % quantiles: its vertices' y values
    ys = bands[0].get_paths()[0].vertices[:, 1]
    smooth = moving_average(runs["Q-learning"], 10)
    assert ys.min() == pytest.approx(np.quantile(smooth, 0.1, axis=0).min())
    assert ys.max() == pytest.approx(np.quantile(smooth, 0.9, axis=0).max())
    mean_fig = plot_learning_curves({"a": np.ones((2, 5))}, centre="mean", band="range")
    np.testing.assert_allclose(mean_fig.axes[0].lines[0].get_ydata(), 1.0)


def test_learning_curves_check_their_input():
    from rlcourse.plotting import plot_learning_curves

    with pytest.raises(TypeError, match="curves must be a non-empty dict"):
        plot_learning_curves([np.zeros((2, 3))])
    with pytest.raises(ValueError, match=r"curves\['a'\] must have shape \(n_seeds, n_episodes\); got shape \(3,\)"):
        plot_learning_curves({"a": np.zeros(3)})
    with pytest.raises(ValueError, match="centre must be 'median' or 'mean'"):
        plot_learning_curves({"a": np.zeros((2, 3))}, centre="max")
    with pytest.raises(ValueError, match="band must be two quantiles"):
        plot_learning_curves({"a": np.zeros((2, 3))}, band=(0.9, 0.1))
    with pytest.raises(ValueError, match="window must be an integer from 1 to 3"):
        plot_learning_curves({"a": np.zeros((2, 3))}, window=5)
    with pytest.raises(ValueError, match="colors must give one colour per learner"):
        plot_learning_curves({"a": np.zeros((2, 3)), "b": np.zeros((2, 3))}, colors=["C0"])
