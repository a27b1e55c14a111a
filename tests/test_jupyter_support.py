"""The notebook-execution helpers in rlcourse._jupyter."""

from __future__ import annotations

import copy

import nbformat
import numpy as np
import pytest

from rlcourse import _jupyter


def test_retry_gives_up_after_the_last_attempt() -> None:
    calls = []

    def always_dies() -> None:
        calls.append(1)
        raise RuntimeError("Kernel died before replying to kernel_info")

    with pytest.raises(RuntimeError, match="kernel_info"):
        _jupyter.retry_kernel_start(always_dies, attempts=3)()
    assert len(calls) == 3


def test_retry_does_not_swallow_other_errors() -> None:
    def broken() -> None:
        raise ValueError("not a kernel start problem")

    with pytest.raises(ValueError):
        _jupyter.retry_kernel_start(broken)()


def test_retry_rejects_zero_attempts() -> None:
    with pytest.raises(ValueError, match="attempts"):
        _jupyter.retry_kernel_start(lambda: None, attempts=0)


def test_stall_fix_wakes_pending_receives_after_each_send(monkeypatch: pytest.MonkeyPatch) -> None:
    from jupyter_client.channels import AsyncZMQSocketChannel

    monkeypatch.setattr(AsyncZMQSocketChannel, "send", AsyncZMQSocketChannel.send)  # restored after
    assert _jupyter.install_nbclient_stall_fix()
    assert _jupyter.install_nbclient_stall_fix()  # idempotent

    events = []

    class FakeSocket:
        def _schedule_remaining_events(self) -> None:
            events.append("rechecked")

    class FakeSession:
        def send(self, socket: object, msg: dict) -> None:
            events.append("sent")

    channel = AsyncZMQSocketChannel.__new__(AsyncZMQSocketChannel)
    channel.socket = FakeSocket()
    channel.session = FakeSession()
    channel.send({"header": {}})
    assert events == ["sent", "rechecked"]


def _widget_notebook(model_ids: list[str]) -> nbformat.NotebookNode:
    """A notebook whose one output shows model_ids[0], which references the rest."""
    root, *children = model_ids
    state = {
        root: {"model_name": "TabModel", "state": {"children": [f"IPY_MODEL_{c}" for c in children]}},
        **{c: {"model_name": "HTMLModel", "state": {"value": c[:4]}} for c in children},
    }
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("t")
    cell.outputs = [
        nbformat.v4.new_output(
            "display_data",
            data={"application/vnd.jupyter.widget-view+json": {"model_id": root, "version_major": 2, "version_minor": 0}},
        )
    ]
    nb.cells = [cell]
    nb.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": {"state": state, "version_major": 2, "version_minor": 0}}
    return nb


def test_widget_ids_become_stable() -> None:
    ids_a = ["f" * 32, "1" * 32, "a" * 32]
    ids_b = ["0" * 31 + "9", "e" * 32, "b" * 32]
    a = _jupyter.stabilise_widget_ids(_widget_notebook(ids_a))
    b = _jupyter.stabilise_widget_ids(_widget_notebook(ids_b))
    view = a.cells[0].outputs[0].data["application/vnd.jupyter.widget-view+json"]["model_id"]
    assert view == "0" * 32
    state = a.metadata.widgets["application/vnd.jupyter.widget-state+json"]["state"]
    assert state[view]["state"]["children"] == [f"IPY_MODEL_{1:032x}", f"IPY_MODEL_{2:032x}"]
    # Same structure, different random ids -> the same stable ids.
    assert set(state) == set(b.metadata.widgets["application/vnd.jupyter.widget-state+json"]["state"])


def test_notebook_without_widgets_is_unchanged() -> None:
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    before = copy.deepcopy(nb)
    assert _jupyter.stabilise_widget_ids(nb) == before


def _linked_sliders_notebook(ids: list[str], link_ids: list[str], rng: np.random.Generator) -> nbformat.NotebookNode:
    """Three shown sliders and three unshown links (jslink), slider k to slider (k + 1) % 3; the state in a random order."""
    state = {i: {"model_name": "IntSliderModel", "state": {"value": 0}} for i in ids}
    for k, link in enumerate(link_ids):
        state[link] = {"model_name": "LinkModel",
                       "state": {"source": [f"IPY_MODEL_{ids[k]}", "value"], "target": [f"IPY_MODEL_{ids[(k + 1) % 3]}", "value"]}}
    order = rng.permutation(len(state))
    items = list(state.items())
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("s", id="sliders")
    cell.outputs = [
        nbformat.v4.new_output("display_data", data={"application/vnd.jupyter.widget-view+json": {
            "model_id": i, "version_major": 2, "version_minor": 0}}) for i in ids
    ]
    nb.cells = [cell]
    nb.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": {
        "state": dict(items[j] for j in order), "version_major": 2, "version_minor": 0}}
    return nb


def test_unshown_models_alike_but_for_their_references_get_the_same_ids_every_time() -> None:
    # Links differ only in which sliders they join; whatever their random ids and their order in the
    # saved state, each gets the same stable id (a set's order used to decide, so re-executing a
    # notebook with jslinks changed its file).
    rng = np.random.default_rng(0)
    texts = set()
    for trial in range(6):
        hexes = [f"{x:032x}" for x in rng.choice(2**60, size=6, replace=False)]
        nb = _jupyter.stabilise_widget_ids(_linked_sliders_notebook(hexes[:3], hexes[3:], rng))
        texts.add(nbformat.writes(nb))
    assert len(texts) == 1
    state = nbformat.reads(texts.pop(), as_version=4).metadata.widgets["application/vnd.jupyter.widget-state+json"]["state"]
    links = {k: v["state"] for k, v in state.items() if v["model_name"] == "LinkModel"}
    assert sorted(links) == [f"{k:032x}" for k in (3, 4, 5)]
    assert links[f"{3:032x}"]["source"][0] == f"IPY_MODEL_{0:032x}"  # the link from the first slider comes first
