"""Near ties settled by estimating the analogy both ways (paper §4.1, the bijectivity metric).

``selection.preferred_order`` ranks the final maps of one estimate by what
that estimate sees: its cost, the reverse cost of each map's affine part, the
group's arrangement. The inverse estimate of the same pair ranks the same
analogy by costs that differ by several per cent, so a near tie (the two
handednesses of a two-object group, the sibling chairs of a dining set) can be
settled one way forwards and the other way backwards: on validation
group-level pairs, 27 of 43 failed round trips had a consistent inverse among
the inverse estimate's final maps, and the inverse picked another.

Here the preferred map and its near ties (the maps with as many matches
within ``joint_window``, relative, of its rank; at most ``joint_candidates``)
are estimated backwards: each map's matched reference objects become the
region of a plain estimate with the scenes' roles swapped (the same pipeline
without this step, so one level deep). A map's joint rank is its rank plus the
lowest rank among that inverse estimate's maps that carry its RoI back onto
itself (mean round trip within ``joint_round_trip`` metres). The lowest joint
rank comes first; a map without such an inverse loses to one with. The
inverse estimate of the pair forms the same two sums for the same two
analogies, so both directions settle the tie alike.

Ranks are the estimates' own: context penalties relative to the best of the
most complete maps of that estimate (``relative_penalty``), so each region's
cost is read against the best its surroundings allow. With the context floors
added back (absolute ranks), a decoy's inverse paid for its missing
surroundings, but group-level pairs did worse (validation mean Bi-PCP 0.875
against 0.878; hard 0.811 against 0.806).

Validation group-level pairs, five draws (40, 40, 100, 100, 100), Bi-PCP@0.25,
with ``selection.distinct`` keeping both handednesses apart: 0.870 -> 0.847,
0.856 -> 0.884, 0.886 -> 0.898, 0.840 -> 0.848, 0.868 -> 0.913 (mean
0.864 -> 0.878); hard pairs, two draws of 100, PCP@0.25: 0.804 -> 0.804,
0.824 -> 0.807 (a decoy: the lone copy's mirror image, now kept apart, has a
cheap inverse). A round trip within 0.3 m instead of 0.15 m let a decoy's
inverse count too. The search for every place settles its first map's near
ties the same way, among every valid map before one is kept per place, so a
place's other handedness can win too (``estimate_maps``). Not in the paper.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .scenemap import SceneMap
from .selection import matched_count, near_ties

InverseFn = Callable[[list[str]], tuple[list[SceneMap], list[float]]]


def tied_with_first(maps: Sequence[SceneMap], rank: Sequence[float], window: float, limit: int
                    ) -> list[int]:
    """Positions in ``maps`` (preferred first, ranks ``rank``) of the first map and of its
    ``selection.near_ties`` within ``window``; at most ``limit``."""
    if not maps:
        return []
    count = [matched_count(m) for m in maps]
    return near_ties(0, range(len(maps)), count, rank, window)[:limit]


def round_trip(forward: SceneMap, inverse: SceneMap) -> float:
    """Mean distance (metres) by which ``inverse`` misses carrying ``forward``'s images of its
    RoI points back onto them."""
    back = inverse.apply(forward.mapped_points)
    return float(np.mean(np.linalg.norm(back - forward.roi_points, axis=1)))


def joint_rank(forward: SceneMap, rank: float, inverse_maps: Sequence[SceneMap],
               inverse_rank: Sequence[float], tolerance: float) -> float:
    """``rank`` plus the lowest rank of an inverse map whose round trip with ``forward``
    stays within ``tolerance``; inf without one."""
    back = [r for g, r in zip(inverse_maps, inverse_rank) if round_trip(forward, g) < tolerance]
    return rank + min(back) if back else float("inf")


def settled_both_ways(maps: list[SceneMap], rank: Sequence[float], inverse: InverseFn,
                      window: float, limit: int, tolerance: float) -> list[SceneMap]:
    """``maps`` (preferred first, ranks ``rank``) with the near tie of lowest joint rank first.

    ``inverse`` estimates the analogy backwards from the given reference objects and
    returns its valid maps and their ranks. Unchanged when there is no near tie or no map
    has a consistent inverse.
    """
    tied = tied_with_first(maps, rank, window, limit)
    if len(tied) < 2:
        return maps
    joint = []
    for i in tied:
        matched = [j for j in maps[i].matches.values() if j is not None]   # RoI order
        inverse_maps, inverse_rank = inverse(matched)
        joint.append(joint_rank(maps[i], rank[i], inverse_maps, inverse_rank, tolerance))
    if not np.isfinite(min(joint)):
        return maps
    first = tied[int(np.argmin(joint))]
    return [maps[first]] + [m for i, m in enumerate(maps) if i != first]
