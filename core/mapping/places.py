"""Every analogous place of a region: analogies that claim different reference objects.

Paper §3.3 returns the top-K maps of a region of interest; with plain top-K
the list fills with variants of the best place (a mirrored or slightly turned
copy of the same match). A reference with many analogous places (an
open-plan office has many desk corners) needs the opposite: one map per
place. A map *claims* the reference objects its RoI objects were matched to
(``SceneMap.matches``, outliers excluded); two maps are the same place when
their claims overlap, and a set of maps is *distinct places* when no
reference object is claimed twice. That is the rule every front-end applies
before dressing several places at once: two copies of a prop must never be
put on the same reference desk.

This module is the bpy-free home of that rule: the claims of a map, the
greedy choice of places among candidates (``choose_places``, used by the
coarse-to-fine search), the final selection (``preferred_places_order`` then
``one_per_place``, which the search splits to settle near ties both ways in
between; ``distinct_places`` both at once), the check
of a user's selection (``require_distinct_places``) and the parsing of a
``--map-index`` selection (``parse_map_selection``, ``resolve_map_selection``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Hashable, Sequence

import numpy as np

from ..errors import BadInput
from .scenemap import SceneMap
from .selection import full_matches_first, matched_count

ALL_MAPS = "all"


def claimed_objects(scene_map: SceneMap) -> frozenset[str]:
    """The reference objects ``scene_map`` matched a RoI object to (outliers left out)."""
    return frozenset(v for v in scene_map.matches.values() if v is not None)


def choose_places(claims: Sequence[frozenset[Hashable]], order: Sequence[int], per_place: int,
                  max_places: int) -> list[tuple[int, int]]:
    """Group candidates into places, best first; returns (candidate, place) pairs.

    Candidates are visited in ``order`` (best first). A candidate belongs to the
    first place whose *seed* (its first, best candidate) claims an object it
    claims too; it is kept while that place has fewer than ``per_place``
    members. A candidate overlapping no place seeds a new one, up to
    ``max_places``. Comparing with seeds rather than with everything a place
    gathered keeps a stray candidate (one desk of place A and the chair of
    place B) from merging two places. Candidates with no claim are skipped.
    """
    seeds: list[frozenset[Hashable]] = []
    members: list[int] = []
    chosen: list[tuple[int, int]] = []
    for c in order:
        claim = claims[c]
        if not claim:
            continue
        place = next((p for p, seed in enumerate(seeds) if seed & claim), None)
        if place is None:
            if len(seeds) == max_places:
                continue
            seeds.append(claim)
            members.append(0)
            place = len(seeds) - 1
        if members[place] < per_place:
            members[place] += 1
            chosen.append((int(c), place))
    return chosen


def preferred_places_order(maps: Sequence[SceneMap], rho_valid: float,
                           rank: Sequence[float] | None = None) -> list[int]:
    """Positions of the maps below ``rho_valid``, full matches first (``selection``'s first
    rule), then by ``rank`` (default: the cost). Validity is the cost's alone."""
    rank = [m.cost for m in maps] if rank is None else list(rank)
    order = full_matches_first(np.array([matched_count(m) for m in maps], dtype=int), rank)
    return [int(i) for i in order if maps[i].cost < rho_valid]


def one_per_place(maps: Sequence[SceneMap], top_k: int) -> list[SceneMap]:
    """Up to ``top_k`` of ``maps`` (best first), greedily: a map is kept when its claims are
    disjoint from those of every better kept map, so each place keeps its best map."""
    chosen: list[SceneMap] = []
    taken: set[str] = set()
    for m in maps:
        if len(chosen) == top_k:
            break
        claim = claimed_objects(m)
        if claim and not claim & taken:
            chosen.append(m)
            taken |= claim
    return chosen


def distinct_places(maps: Sequence[SceneMap], top_k: int, rho_valid: float,
                    rank: Sequence[float] | None = None) -> list[SceneMap]:
    """Up to ``top_k`` maps below ``rho_valid``, best first, no reference object claimed twice.

    Greedy (``one_per_place``) in the preferred order (``preferred_places_order``):
    full matches first, whatever their ranks, then by ``rank``. Ranked by
    ``rank`` alone, a place that leaves a member out came first where a full
    one existed (every-place search, validation group-level pairs, five
    draws: Bi-PCP@0.25 0.791 -> 0.791, 0.895 -> 0.920, 0.848 -> 0.858,
    0.839 -> 0.839, 0.861 -> 0.871; hard pairs, two draws of 100: PCP@0.25
    0.803 -> 0.803, 0.810 -> 0.797, one partial pair whose place lacks the
    desk losing to a full desk and chairs elsewhere, as plain top-K already
    does).
    """
    return one_per_place([maps[i] for i in preferred_places_order(maps, rho_valid, rank)], top_k)


@dataclass(frozen=True)
class Conflict:
    """Two selected maps (indices into the maps list) that claim the same reference objects."""

    first: int
    second: int
    objects: tuple[str, ...]


def claim_conflicts(maps: Sequence[SceneMap], chosen: Sequence[int]) -> list[Conflict]:
    """Every pair of ``chosen`` maps whose claims overlap, in selection order."""
    out = []
    for a_pos, a in enumerate(chosen):
        for b in chosen[a_pos + 1:]:
            shared = claimed_objects(maps[a]) & claimed_objects(maps[b])
            if shared:
                out.append(Conflict(a, b, tuple(sorted(shared))))
    return out


def require_distinct_places(maps: Sequence[SceneMap], chosen: Sequence[int],
                            name: Callable[[int], str] = lambda i: f"map {i + 1}") -> None:
    """Raise ``BadInput`` naming the first two ``chosen`` maps that claim one reference object.

    ``name`` turns a map index into the words the front-end uses ("map 2",
    "--map-index 1").
    """
    conflicts = claim_conflicts(maps, chosen)
    if conflicts:
        c = conflicts[0]
        objects = ", ".join(f"'{o}'" for o in c.objects)
        raise BadInput(f"{name(c.first)} and {name(c.second)} both claim {objects} in the reference: "
                       "they are the same place; choose one of them")


def parse_map_selection(text: str, limit: int, flag: str = "--map-index") -> tuple[int, ...] | None:
    """``"all"`` (None: every map found) or comma-separated distinct indices below ``limit``.

    ``limit`` is the most maps the run can find (its top-K), so a selection
    that can never be satisfied is refused before anything runs.
    """
    text = text.strip()
    if text.lower() == ALL_MAPS:
        return None
    indices: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit():
            raise BadInput(f"{flag}: '{part}' is not a map index (0 is the best map) nor 'all'")
        index = int(part)
        if index in indices:
            raise BadInput(f"{flag}: map {index} is listed twice")
        if index >= limit:
            raise BadInput(f"{flag}: map {index} can never be found: at most {limit} map"
                           f"{'s are' if limit != 1 else ' is'} searched (--top-k {limit})")
        indices.append(index)
    return tuple(indices)


def resolve_map_selection(selection: tuple[int, ...] | None, found: int,
                          flag: str = "--map-index") -> tuple[int, ...]:
    """The selected indices once ``found`` maps are known (None: all of them)."""
    if selection is None:
        return tuple(range(found))
    missing = [i for i in selection if i >= found]
    if missing:
        raise BadInput(f"{flag}: map {missing[0]} is out of range ({found} map"
                       f"{'s' if found != 1 else ''} found)")
    return selection
