"""Hypothesis strategies for the hostile-input tests: malformed JSON, wrong types, NaN and infinities,
out-of-range coordinates, degenerate geometry, NUL characters and lone surrogates, as scenario uploads and
session bodies that the app must refuse.
"""

from __future__ import annotations

import json
import math
from typing import Any

from hypothesis import strategies as st

from app.config import MAX_REGIONS
from tests.app.conftest import small_upload

NASTY_TEXT = st.sampled_from(
    [
        "",
        " ",
        "\x00",
        "a\x00b",
        "\ud800",
        "x\udfffy",
        "<script>alert(1)</script>",
        "../../etc/passwd",
        "%00",
        "😀" * 50,
        "a" * 300,
        "NaN",
        "Infinity",
        "null",
        "{}",
        "[]",
        "\\",
        "'; DROP TABLE sessions; --",
    ]
)
TEXT = st.one_of(NASTY_TEXT, st.text(max_size=20))
NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0, 2**63, -(2**63) - 1]),
)
SCALARS = st.one_of(st.none(), st.booleans(), NUMBERS, TEXT)
JSON = st.recursive(
    SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(TEXT, inner, max_size=4), max_leaves=12
)
NOT_A_NUMBER = st.one_of(
    st.none(), st.booleans(), TEXT, st.lists(SCALARS, max_size=3), st.dictionaries(TEXT, SCALARS, max_size=2)
)
BAD_COORD = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf]),
    st.floats(min_value=180.0001, max_value=1e300),
    st.floats(max_value=-180.0001, min_value=-1e300),
    NOT_A_NUMBER,
)
BAD_LAT = st.one_of(
    st.floats(min_value=90.0001, max_value=1e300), st.floats(max_value=-90.0001, min_value=-1e300), BAD_COORD
)


def dumps(value: Any) -> bytes:
    """JSON as an attacker writes it: NaN/Infinity literals allowed, lone surrogates escaped."""
    return json.dumps(value, allow_nan=True).encode()


UPLOAD_DEFECTS = (
    "json",
    "bytes",
    "depot",
    "depot-lat",
    "coord",
    "lat",
    "type",
    "features",
    "empty",
    "geometry",
    "feature",
    "name",
    "seed",
    "many",
    "ring",
)
#: The upload form takes the depot, name and seed from its own fields, not from the file.
FILE_DEFECTS = tuple(d for d in UPLOAD_DEFECTS if d not in ("depot", "depot-lat", "name", "seed"))


def a_position(v: Any) -> bool:
    """Could ``v`` be a valid GeoJSON position (two or three finite numbers in range)?"""
    return (
        isinstance(v, list)
        and len(v) in (2, 3)
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    )


@st.composite
def bad_uploads(draw, defects: tuple[str, ...] = UPLOAD_DEFECTS) -> bytes:
    """A scenario upload with at least one thing wrong with it (never a valid one by accident)."""
    data = small_upload()
    feats = data["features"]
    kind = draw(st.sampled_from(defects))
    if kind == "json":  # any JSON that is not an object with a FeatureCollection
        value = draw(JSON.filter(lambda v: not (isinstance(v, dict) and v.get("type") == "FeatureCollection")))
        return dumps(value)
    if kind == "bytes":  # not JSON at all, or cut short
        raw = draw(st.one_of(st.binary(min_size=1, max_size=200), st.just(dumps(data)[: draw(st.integers(1, 200))])))
        try:
            json.loads(raw)
            return b"\xff" + raw  # it happened to parse: make sure it does not
        except (ValueError, UnicodeDecodeError):
            return raw
    if kind == "depot":
        data["depot"] = draw(
            st.one_of(
                NOT_A_NUMBER,
                st.lists(NUMBERS, max_size=1),
                st.lists(NUMBERS, min_size=3, max_size=5),
                st.tuples(BAD_COORD, st.floats(-89, 89)).map(list),
            )
        )
    elif kind == "depot-lat":
        data["depot"] = [146.0, draw(BAD_LAT)]
    elif kind == "coord":  # one vertex of one region replaced
        i = draw(st.integers(0, 2))
        ring = feats[i]["geometry"]["coordinates"][0]
        j = draw(st.integers(0, len(ring) - 2))
        ring[j] = [draw(BAD_COORD), ring[j][1]]
        if j == 0:
            ring[-1] = ring[0]
    elif kind == "lat":
        feats[3]["geometry"]["coordinates"] = [146.2, draw(BAD_LAT)]
    elif kind == "type":
        data["type"] = draw(
            st.one_of(
                TEXT.filter(lambda t: t != "FeatureCollection"),
                NOT_A_NUMBER.filter(lambda v: isinstance(v, (list, dict, bool)) or v is None),
            )
        )
    elif kind == "features":
        data["features"] = draw(st.one_of(st.just([]), SCALARS, st.dictionaries(TEXT, SCALARS, max_size=3)))
    elif kind == "empty":
        data["features"] = [
            {
                "type": "Feature",
                "properties": {},
                "geometry": {"type": "Polygon", "coordinates": draw(st.sampled_from([[], [[]], [[[]]]]))},
            }
        ]
    elif kind == "geometry":
        feats[draw(st.integers(0, 3))]["geometry"] = draw(
            st.one_of(
                SCALARS,
                st.just({}),
                st.fixed_dictionaries(
                    {
                        "type": st.sampled_from(
                            ["LineString", "Polygon", "Point", "MultiPolygon", "GeometryCollection", "Nope"]
                        ),
                        "coordinates": JSON.filter(
                            lambda v: (
                                not a_position(v)
                                and (not isinstance(v, list) or not v or not all(isinstance(x, list) for x in v))
                            )
                        ),
                    }
                ),
            )
        )
    elif kind == "feature":
        feats[draw(st.integers(0, 3))] = draw(st.one_of(SCALARS, st.lists(SCALARS, max_size=2)))
    elif kind == "name":
        data["name"] = draw(
            st.one_of(
                NASTY_TEXT.filter(lambda t: "\x00" in t or any(0xD800 <= ord(c) <= 0xDFFF for c in t) or len(t) > 200),
                NOT_A_NUMBER.filter(lambda v: not isinstance(v, str) and v is not None),
            )
        )
    elif kind == "seed":
        data["seed"] = draw(
            st.one_of(
                st.integers(max_value=-1),
                st.integers(min_value=2**31),
                st.floats(allow_nan=True).filter(lambda f: f != int(f) if math.isfinite(f) else True),
                TEXT,
                st.booleans(),
                st.lists(SCALARS, max_size=2),
            )
        )
    elif kind == "many":  # huge collections: more regions than allowed
        n = draw(st.integers(MAX_REGIONS + 1, MAX_REGIONS + 100))
        data["features"] = [feats[3]] * n
    elif kind == "ring":  # a region that is not a polygon (too few or collinear vertices)
        feats[0]["geometry"]["coordinates"] = [
            draw(st.sampled_from([[[146, -18], [146, -18]], [[146, -18], [146.1, -18], [146.2, -18], [146, -18]]]))
        ]
    return dumps(data)


def valid_session() -> dict[str, Any]:
    return {"scenario_id": "demo", "robots": 1, "questions": 2, "user_model": "deterministic", "seed": 1}


@st.composite
def bad_sessions(draw) -> Any:
    """A POST /sessions body with at least one field wrong."""
    body = valid_session()
    field = draw(
        st.sampled_from(
            [
                "robots",
                "questions",
                "seed",
                "user_model",
                "method",
                "solver",
                "budgets",
                "scenario_id",
                "label",
                "extra",
                "whole",
            ]
        )
    )
    if field == "whole":
        return draw(JSON.filter(lambda v: not isinstance(v, dict)))
    if field in ("robots", "questions"):
        body[field] = draw(
            st.one_of(
                st.integers(max_value=0),
                st.integers(min_value=101),
                NOT_A_NUMBER,
                st.floats(allow_nan=True, allow_infinity=True),
            )
        )
    elif field == "seed":
        body[field] = draw(
            st.one_of(
                st.integers(max_value=-1),
                st.integers(min_value=2**31),
                st.booleans(),
                TEXT,
                st.floats(allow_nan=True, allow_infinity=True),
            )
        )
    elif field == "user_model":
        body[field] = draw(
            st.one_of(
                TEXT.filter(lambda t: t not in ("deterministic", "noisy")),
                NOT_A_NUMBER.filter(lambda v: not isinstance(v, str)),
            )
        )
    elif field in ("method", "solver"):
        from core import learning, planning

        known = set(learning.GENERATORS) | set(planning.SOLVERS)
        body[field] = draw(
            st.one_of(TEXT.filter(lambda t: t not in known and t != ""), st.integers(), st.lists(SCALARS, max_size=2))
        )
    elif field == "budgets":
        bad_number = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e300]), NOT_A_NUMBER)
        body[field] = draw(
            st.one_of(
                st.lists(bad_number, min_size=1, max_size=3),  # a bad value
                st.lists(st.floats(1000, 1e6), min_size=2, max_size=5),  # more budgets than robots (1)
                st.just([1000.0] * 10_000),  # huge
                st.one_of(TEXT, st.dictionaries(TEXT, SCALARS, max_size=2), st.booleans(), NUMBERS),
            )
        )
    elif field == "scenario_id":
        body[field] = draw(
            st.one_of(
                TEXT.filter(lambda t: t not in ("demo", "gbr17")), NOT_A_NUMBER.filter(lambda v: not isinstance(v, str))
            )
        )
    elif field == "label":
        body[field] = draw(
            st.one_of(
                NASTY_TEXT.filter(lambda t: "\x00" in t or any(0xD800 <= ord(c) <= 0xDFFF for c in t) or len(t) > 200),
                st.integers(),
                st.lists(SCALARS, max_size=2),
                st.booleans(),
            )
        )
    else:
        body[draw(TEXT.filter(lambda t: t not in body))] = draw(SCALARS)
    return body
