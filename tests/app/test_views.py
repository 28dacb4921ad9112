"""app/services/views.py: the sentence above the question maps, from the two plans' visits per region."""

from __future__ import annotations

from app.services.views import SENTENCE_REGIONS, difference_sentence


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
