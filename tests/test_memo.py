"""What a process keeps of work done lately (hrcplan.memo)."""

from __future__ import annotations

import pickle
import threading

from hrcplan.memo import Recent
from hrcplan.render import render_problem
from hrcplan.sweep.specs import Inputs
from tests.conftest import PAPER


def test_the_oldest_makes_room_and_a_key_put_again_keeps_its_place() -> None:
    kept: Recent[str, int] = Recent(2)
    kept.put("a", 1)
    kept.put("b", 2)
    kept.put("a", 3)  # a key already kept takes no room
    assert (kept.get("a"), kept.get("b"), len(kept)) == (3, 2, 2)
    kept.put("c", 4)
    assert (kept.get("a"), kept.get("b"), kept.get("c")) == (None, 2, 4)


def test_threads_that_share_it_keep_it_bounded() -> None:
    kept: Recent[tuple[int, int], int] = Recent(8)

    def fill(thread: int) -> None:
        for i in range(5000):
            kept.put((thread, i), i)

    threads = [threading.Thread(target=fill, args=(t,)) for t in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(kept) == 8


def test_a_sweeps_inputs_pickle_as_dask_sends_them_without_what_was_kept() -> None:
    inputs = Inputs.load(PAPER)
    text = render_problem(inputs.scenario, inputs.domain)
    copy = pickle.loads(pickle.dumps(inputs))
    assert len(inputs.domain._rendered) >= 1 and len(copy.domain._rendered) == 0
    assert copy.domain == inputs.domain and render_problem(copy.scenario, copy.domain) == text
