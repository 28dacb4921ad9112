"""app/services/views.py: the sentence above the question maps, from the two plans' visits per region; the
line on repeated visits and what they are worth; times and decays in words."""

from __future__ import annotations

from datetime import datetime

import numpy as np
import pytest

from app.services.views import (
    DECAY_WORDS,
    SENTENCE_REGIONS,
    decay_words,
    difference_sentence,
    repeat_sentence,
    repeat_worth,
    shared_stops,
    to_minute,
)
from core.io import geojson as G


def visits(**counts: int) -> list[dict]:
    return [{"region": i, "name": name.replace("_", " "), "visits": n} for i, (name, n) in enumerate(counts.items())]


def test_names_more_and_skipped_visits_in_words() -> None:
    a = visits(Ramsay_Bay=1, Scott_Reef=2, Dunk_Island=3)
    b = visits(Ramsay_Bay=7, Scott_Reef=0, Dunk_Island=3)
    want = "Compared with plan A, plan B visits Ramsay Bay 6 more times and skips Scott Reef."
    assert difference_sentence(a, b) == want


def test_counts_read_as_words_and_one_verb_serves_several_regions() -> None:
    a = visits(Low_Isles=3, Green_Island=1, Fitzroy=0, Michaelmas=4)
    b = visits(Low_Isles=2, Green_Island=3, Fitzroy=1, Michaelmas=4)
    assert difference_sentence(a, b) == (
        "Compared with plan A, plan B visits Green Island twice more, Low Isles once less and adds Fitzroy."
    )
    assert difference_sentence(visits(Reef=0), visits(Reef=4)) == "Compared with plan A, plan B adds Reef (4 visits)."


def test_largest_changes_first_and_the_rest_counted() -> None:
    names = [f"R{i}" for i in range(SENTENCE_REGIONS + 2)]
    a = visits(**dict.fromkeys(names, 0))
    b = visits(**{n: i + 1 for i, n in enumerate(names)})
    text = difference_sentence(a, b)
    largest = names[::-1][:SENTENCE_REGIONS]
    assert all(n in text for n in largest) and "differs in 2 other regions" in text
    assert text.index(largest[0]) < text.index(largest[1])


def test_the_same_visits_say_that_only_the_routes_differ() -> None:
    same = visits(A=2, B=0)
    assert difference_sentence(same, same) == (
        "Both plans visit every region the same number of times; only their routes differ."
    )


def _tours(*stops: list[int]) -> dict:
    return {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"kind": "tour", "robot": k + 1, "vertices": v}, "geometry": None}
            for k, v in enumerate(stops)
        ]
        + [{"type": "Feature", "properties": {"kind": "depot"}, "geometry": None}],
    }


def test_shared_stops_name_each_pair_of_robots_that_stop_at_the_same_points() -> None:
    assert shared_stops(_tours([1, 2, 3, 4], [2, 3, 4, 9], [7])) == ["robot 2 repeats 3 of robot 1's 4 stops"]
    assert shared_stops(_tours([1, 2], [3], [2, 3])) == [
        "robot 3 repeats 1 of robot 1's 2 stops",
        "robot 3 repeats 1 of robot 2's 1 stops",
    ]
    assert shared_stops(_tours([1, 2], [3, 4])) == []


def test_a_repeat_visit_is_worth_what_the_learned_decays_say() -> None:
    scen = G.demo()
    n, g = scen.n_regions, np.asarray(scen.gammas)
    # All the weight on the decay that halves each visit: a second visit is worth half, a third a quarter.
    w = np.zeros((n, len(g)))
    w[:, list(g).index(0.5)] = 1.0
    assert repeat_worth(scen, w.ravel()) == pytest.approx((0.5, 0.25))
    # All on "every visit counts the same": repeats are worth as much as the first.
    w = np.zeros((n, len(g)))
    w[:, list(g).index(1.0)] = 1.0
    assert repeat_worth(scen, w.ravel()) == pytest.approx((1.0, 1.0))
    assert repeat_worth(scen, np.zeros(n * len(g))) is None


def test_the_repeat_line_says_which_robots_share_stops_and_what_a_second_visit_is_worth() -> None:
    once = [{"visits": 1}, {"visits": 0}]
    twice = [{"visits": 2}, {"visits": 0}]
    plans = {"plan A": _tours([1, 2], [2, 5]), "plan B": _tours([1], [3])}
    line = repeat_sentence(plans, {"A": twice, "B": once}, (0.43, 0.2), answered=2)
    assert line == (
        "Plan A: robot 2 repeats 1 of robot 1's 2 stops (each robot's stop is a visit of its own). To you, from "
        "your answers so far, a region's second visit is worth about 43 % of its first, and a third about 20 %."
    )
    # No shared stop but a region visited twice; before any answer the worth is the learner's starting guess.
    line = repeat_sentence({"": _tours([1], [3])}, {"": twice}, (0.5, 0.25), answered=0)
    assert line.startswith("Some regions are visited more than once. Before your first answer TourPref assumes")
    # Nothing repeated: no line.
    assert repeat_sentence({"": _tours([1], [3])}, {"": once}, (0.5, 0.25), answered=3) is None


def test_times_are_shown_to_the_minute_in_utc() -> None:
    assert to_minute("2026-12-25T14:50:12.123456Z") == "2026-12-25 14:50 UTC"
    assert to_minute(datetime(2026, 1, 2, 3, 4, 59, 999999)) == "2026-01-02 03:04 UTC"
    assert to_minute(None) == ""


def test_every_decay_has_words_for_people() -> None:
    assert decay_words(0.5) == "each visit worth half the one before"
    assert decay_words(0.25) == "each visit worth 0.25 times the one before"
    assert {decay_words(g) for g in G.demo().gammas} <= set(DECAY_WORDS.values())
