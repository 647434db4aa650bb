"""The semantic labels l_i of paper §3.1: a fixed vocabulary and a normaliser.

Every scene point carries a class: room corners are class 0 (``CORNER``), the
object classes follow in ``VOCABULARY`` order (``class_index``). The
descriptor field embeds these indices (§3.2, semantic embedding s_phi), so a
free-text label from a scene file (docs/formats.md §1, e.g. ``"Dining Chair.003"``,
``"ArmChair"``, ``"trash bins"``) or an artist's object name
(``"SM_KitchenCounter_LOD0"``, ``"Sofa_3seat"``, ``"Nachttisch"``) is first
reduced to one vocabulary entry (docs/formats.md §4):

1. ``normalise_text``: lower case, accents folded, Blender suffixes and
   numbers dropped, CamelCase / underscores / hyphens / dots split into words;
   the whole text may be a vocabulary entry or a synonym (English, or one of
   the European languages of ``languages.TRANSLATIONS``);
2. the words without noise (``NOISE_WORDS``: exporter and store affixes such
   as ``SM``, ``LOD``, ``low``, ``v2``; materials, colours and sizes such as
   "oak", "glass", "light grey", "large"; seat counts such as "3seat"), then,
   when that finds nothing, all the words; each time
   a. an exact entry or synonym, then the same after turning plural words
      singular (English rules, and for the other languages' words theirs:
      ``Stühle``, ``sedie``, ``krzesła``);
   b. the best vocabulary or synonym phrase contained as whole words,
      preferring phrases that end later in the text (the head noun of an
      English compound is its last word: "office desk lamp" is a lamp), then
      longer phrases; in a Romance-language name the head comes before its
      preposition ("lampe de bureau" is a lamp); a German or Dutch one-word
      compound counts as its head noun ("Glastisch" is a table).

A label that cannot be placed becomes ``"other"`` and is reported, once per
distinct label with the objects it covers (``unknown_label_warnings``). Some
known words deliberately map to ``"other"`` ("toilet paper", "remote control",
"speaker", "printer", "piano"): they name objects with no class of their own
and would otherwise be unknown or mistaken for the class their first word
names. Adding words never changes a label the evaluation's data sets already
get (tests/test_labels.py checks every name those data sets use).
"""
from __future__ import annotations

import re
import unicodedata
from functools import lru_cache
from types import MappingProxyType
from typing import Iterable, Mapping

from .languages import COMPOUND_HEADS, ROMANCE_PREPOSITIONS, TRANSLATIONS

CORNER = "corner"
OTHER = "other"

# The object classes, in embedding order (class index = 1 + position).
# FROZEN: the semantic embedding table of every trained field has
# len(VOCABULARY) + 1 rows indexed by this order. Adding, removing or
# reordering an entry invalidates all trained weights in presets/.
VOCABULARY: tuple[str, ...] = (
    # sleeping and storage furniture
    "bed", "nightstand", "wardrobe", "cabinet", "dresser", "shelf",
    # work and dining surfaces
    "desk", "table", "counter",
    # seating
    "chair", "armchair", "sofa", "stool", "ottoman", "bench",
    # lights and screens
    "lamp", "tv", "monitor", "tv stand", "computer", "laptop", "keyboard", "phone",
    # bathroom fixtures
    "toilet", "bathtub", "shower", "sink", "mirror", "towel",
    # kitchen and laundry appliances
    "refrigerator", "stove", "microwave", "dishwasher", "washer", "kitchen appliance",
    # room fixtures
    "fireplace", "radiator", "door", "window", "curtain", "rug",
    # decoration
    "plant", "painting", "clock", "vase", "decoration", "pillow",
    # props and containers
    "trash can", "book", "box", "basket", "bottle", "cup", "plate", "bowl", "cookware", "toy",
    OTHER,
)

NUM_CLASSES: int = len(VOCABULARY) + 1

# Synonyms grouped by the vocabulary entry they mean. Every phrase is already
# normalised text (lower-case words, single spaces, no digits); AI2-THOR
# objectType names appear in their normalised form ("ArmChair" -> "arm chair").
_SYNONYM_GROUPS: dict[str, tuple[str, ...]] = {
    "bed": ("double bed", "single bed", "twin bed", "queen bed", "king bed", "bunk bed",
            "bed frame", "crib", "cot", "mattress", "dog bed", "pet bed", "kids bed"),
    "nightstand": ("night stand", "night table", "bedside table", "bed side table",
                   "bedside cabinet", "bedside", "bedside stand"),
    "wardrobe": ("closet", "armoire", "wardrobe closet", "clothes closet", "wardrobe cabinet",
                 "clothes cabinet"),
    "cabinet": ("cupboard", "kitchen cabinet", "wall cabinet", "bathroom cabinet",
                "filing cabinet", "file cabinet", "storage cabinet", "sideboard", "credenza",
                "drawer", "drawers", "locker", "cabinetry", "safe"),
    "dresser": ("chest of drawers", "chest", "bureau", "dressing table", "dresser drawer"),
    "shelf": ("bookshelf", "book shelf", "bookcase", "book case", "shelving", "shelving unit",
              "wall shelf", "rack", "shoe rack", "wine rack", "display cabinet",
              "display case"),
    "desk": ("writing desk", "office desk", "computer desk", "study desk", "work desk",
             "workstation", "secretary desk"),
    "table": ("dining table", "coffee table", "side table", "end table", "kitchen table",
              "console table", "tea table", "bar table", "round table", "work table",
              "worktable", "center table", "centre table", "accent table", "folding table",
              "lamp table", "occasional table", "cocktail table"),
    "counter": ("countertop", "counter top", "kitchen counter", "kitchen island", "island",
                "worktop", "bar counter", "breakfast bar"),
    "chair": ("office chair", "dining chair", "desk chair", "swivel chair", "folding chair",
              "kitchen chair", "side chair", "gaming chair", "high chair", "seat"),
    "armchair": ("arm chair", "lounge chair", "easy chair", "recliner", "reclining chair",
                 "wing chair", "wingback chair", "club chair", "accent chair", "rocking chair",
                 "bean bag", "beanbag", "bean bag chair"),
    "sofa": ("couch", "settee", "loveseat", "love seat", "sectional", "sectional sofa",
             "futon", "divan", "chaise longue", "chaise lounge", "chesterfield", "sofa bed",
             "daybed", "day bed"),
    "stool": ("bar stool", "barstool", "step stool", "counter stool", "kitchen stool"),
    "ottoman": ("footstool", "foot stool", "footrest", "foot rest", "pouf", "pouffe", "hassock"),
    "bench": ("storage bench", "piano bench", "shoe bench", "window seat"),
    "lamp": ("floor lamp", "desk lamp", "table lamp", "ceiling light", "ceiling lamp",
             "pendant light", "pendant lamp", "chandelier", "light", "lighting",
             "light fixture", "sconce", "wall lamp", "wall light", "spotlight", "lantern",
             "night light", "reading lamp", "standing lamp", "light bulb"),
    "tv": ("television", "tv set", "tele", "telly", "television set", "flat screen",
           "flatscreen", "smart tv"),
    "monitor": ("computer monitor", "screen", "display", "computer screen"),
    "tv stand": ("tv cabinet", "tv unit", "tv console", "media console", "media unit",
                 "media cabinet", "entertainment center", "entertainment centre",
                 "television stand"),
    "computer": ("desktop", "desktop computer", "pc", "computer tower", "workstation computer"),
    "laptop": ("laptop computer", "notebook computer"),
    "keyboard": ("computer keyboard",),
    "phone": ("cell phone", "cellphone", "mobile phone", "smartphone", "telephone"),
    "toilet": ("wc", "toilet bowl", "toilet seat", "water closet", "lavatory", "commode", "urinal", "bidet"),
    "bathtub": ("bath", "tub", "bath tub", "bathtub basin", "jacuzzi", "hot tub"),
    "shower": ("shower stall", "shower cabin", "shower cubicle", "shower enclosure",
               "shower head", "shower door", "shower glass", "shower screen", "shower tray"),
    "sink": ("basin", "washbasin", "wash basin", "sink basin", "kitchen sink", "bathroom sink",
             "vanity", "bathroom vanity", "washstand", "faucet", "tap"),
    "mirror": ("wall mirror", "bathroom mirror", "dressing mirror", "vanity mirror"),
    "towel": ("hand towel", "bath towel", "towel holder", "hand towel holder", "towel rack",
              "towel rail", "towel bar", "towel ring", "cloth"),
    "refrigerator": ("fridge", "freezer", "fridge freezer", "icebox", "mini fridge",
                     "wine cooler"),
    "stove": ("oven", "range", "cooktop", "cooker", "hob", "stove burner", "stove knob",
              "stovetop", "stove top", "kitchen range", "gas stove", "electric stove",
              "range hood", "cooker hood"),
    "microwave": ("microwave oven",),
    "dishwasher": ("dish washer", "dishwashing machine"),
    "washer": ("washing machine", "clothes washer", "washer dryer", "laundry machine",
               "dryer", "tumble dryer", "clothes dryer"),
    "kitchen appliance": ("coffee machine", "coffee maker", "espresso machine", "toaster",
                          "kettle", "blender", "mixer", "food processor", "rice cooker"),
    "fireplace": ("fire place", "hearth", "mantel", "mantelpiece", "wood stove", "wood burner"),
    "radiator": ("heater", "space heater", "heating"),
    "door": ("doorway", "doorframe", "door frame", "entrance", "sliding door", "front door"),
    "window": ("window frame", "skylight", "windowsill", "window sill"),
    "curtain": ("drape", "drapes", "blind", "blinds", "window blind", "roller blind",
                "shower curtain"),
    "rug": ("carpet", "area rug", "mat", "floor mat", "bath mat", "doormat", "door mat"),
    "plant": ("potted plant", "houseplant", "house plant", "indoor plant", "pot plant",
              "plant pot", "flower pot", "flowerpot", "planter", "flower", "tree", "bonsai",
              "cactus", "succulent", "fern"),
    "painting": ("picture", "poster", "wall art", "artwork", "photo", "photograph",
                 "picture frame", "photo frame", "canvas"),
    "clock": ("alarm clock", "wall clock", "watch"),
    "vase": ("flower vase", "urn"),
    "decoration": ("decor", "room decor", "table top decor", "ornament", "statue", "sculpture",
                   "figurine", "candle", "candlestick", "trophy"),
    "pillow": ("cushion", "throw pillow", "bed pillow"),
    "trash can": ("bin", "trash bin", "garbage can", "garbage bin", "waste basket",
                  "wastebasket", "waste bin", "waste paper basket", "wastepaper basket",
                  "rubbish bin", "dustbin", "trashcan", "trash", "garbage", "litter bin",
                  "recycling bin", "garbage bag"),
    "book": ("novel", "magazine", "newspaper", "notebook", "textbook", "cookbook"),
    "box": ("cardboard box", "crate", "storage box", "storage bin", "tissue box", "carton",
            "package", "toy chest"),
    "basket": ("laundry basket", "laundry hamper", "hamper", "wicker basket"),
    "bottle": ("wine bottle", "water bottle", "soap bottle", "spray bottle", "jar"),
    "cup": ("mug", "glass", "wine glass", "coffee cup", "teacup", "tea cup", "tumbler"),
    "plate": ("dish", "dinner plate", "saucer", "platter"),
    "bowl": ("salad bowl", "mixing bowl"),
    "cookware": ("pot", "pan", "frying pan", "saucepan", "wok", "skillet", "cooking pot"),
    "toy": ("teddy bear", "stuffed animal", "plush", "doll", "toy car", "ball", "basket ball",
            "basketball"),
    # Known small objects without a class of their own (see the module docstring).
    OTHER: ("toilet paper", "toilet paper roll", "toilet paper hanger", "toilet roll",
            "toilet brush", "remote", "remote control", "tv remote", "light switch",
            "hair dryer", "dish sponge", "sponge", "soap bar", "paper towel roll",
            "baseball bat", "tennis racket", "dumbbell", "key chain", "credit card",
            "coat rack", "coat stand", "coat tree", "hat stand", "watering can",
            "vacuum cleaner", "vacuum",
            # electronics and instruments that stand where furniture would
            "speaker", "loudspeaker", "subwoofer", "soundbar", "printer", "scanner", "piano", "grand piano",
            "upright piano", "guitar", "stereo", "projector", "ceiling fan",
            # small AI2-THOR kitchen and desk items
            "apple", "bread", "egg", "lettuce", "potato", "tomato", "fork", "knife",
            "butter knife", "spoon", "spatula", "ladle", "salt shaker", "pepper shaker",
            "aluminum foil", "scrub brush", "plunger", "pen", "pencil", "cd", "boots",
            "target circle"),
}


def _invert(groups: Mapping[str, tuple[str, ...]]) -> dict[str, str]:
    """Map each synonym to its vocabulary entry; a synonym listed twice is an error."""
    out: dict[str, str] = {}
    for target, phrases in groups.items():
        for phrase in phrases:
            if phrase in out:
                raise ValueError(f"synonym '{phrase}' is listed under '{out[phrase]}' and '{target}'")
            out[phrase] = target
    return out


def _merged(*groups: Mapping[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    """Synonym groups joined per vocabulary entry."""
    out: dict[str, tuple[str, ...]] = {}
    for group in groups:
        for target, phrases in group.items():
            out[target] = out.get(target, ()) + tuple(phrases)
    return out


SYNONYMS: Mapping[str, str] = MappingProxyType(_invert(_merged(_SYNONYM_GROUPS, TRANSLATIONS)))

# Every phrase that names a class: the vocabulary entries themselves and the synonyms.
_PHRASES: Mapping[str, str] = MappingProxyType({**SYNONYMS, **{v: v for v in VOCABULARY}})
_KNOWN_WORDS = frozenset(w for phrase in _PHRASES for w in phrase.split())
_FOREIGN_WORDS = frozenset(w for phrases in TRANSLATIONS.values() for p in phrases for w in p.split())
_LONGEST_PHRASE = max(len(phrase.split()) for phrase in _PHRASES)
# Phrases of several words written as one ("tvstand", "trashcan", "diningtable": names converted
# from datasets and exporters that drop spaces and case): the one word -> the phrase's words.
_JOINED: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {phrase.replace(" ", ""): tuple(phrase.split()) for phrase in _PHRASES
     if " " in phrase and phrase.replace(" ", "") not in _KNOWN_WORDS})

# Words that never say what an object is: exporter and asset-store affixes, materials, colours, sizes.
NOISE_WORDS: frozenset[str] = frozenset({
    # affixes: SM_Chair_LOD0, Table_low, Lamp_v2, Sofa_final, UCX_Box
    "sm", "sk", "skm", "geo", "geom", "mesh", "msh", "obj", "mdl", "lod", "lo", "low", "hi", "high", "lp",
    "hp", "lowpoly", "highpoly", "poly", "proxy", "col", "collision", "ucx", "ubx", "final", "old", "new",
    "copy", "backup", "tmp", "temp", "var", "variant", "version", "ver", "v", "asset", "model", "prefab",
    "x", "cm", "mm",
    # materials
    "wood", "wooden", "oak", "walnut", "pine", "birch", "maple", "teak", "cherry", "mahogany", "beech",
    "metal", "metallic", "steel", "iron", "chrome", "brass", "copper", "gold", "golden", "silver",
    "aluminium", "aluminum", "glass", "plastic", "marble", "stone", "granite", "concrete", "leather",
    "fabric", "velvet", "linen", "cotton", "wool", "rattan", "ceramic", "porcelain", "acrylic", "resin",
    # colours and finishes
    "white", "black", "grey", "gray", "red", "blue", "green", "yellow", "brown", "beige", "cream", "pink",
    "orange", "purple", "natural", "matte", "glossy",
    # sizes and styles
    "large", "small", "big", "little", "medium", "tall", "short", "wide", "narrow", "long", "square",
    "rectangular", "double", "single", "xl", "xxl", "modern", "classic", "vintage", "rustic", "simple",
    "basic", "standard",
})
_SHADES = frozenset({"light", "dark"})                # noise before a colour or material: "light grey"
# Words that after a count describe an object rather than name it: its seats, doors, drawers.
_COUNTED_WORDS = frozenset({"seat", "seats", "seater", "seaters", "sitzer", "place", "places", "plazas",
                            "posti", "lugares", "zits", "osobowa",    # "3seat", "2-Sitzer"
                            "door", "doors", "drawer", "drawers"})    # "Wardrobe_2door", "Cabinet_4Drawers"
_NUMBER_WORDS = frozenset({"one", "two", "three", "four", "five", "six"})

_CAMEL_BOUNDARY = re.compile(
    r"(?<=[a-z])(?=[A-Z])"        # nightStand
    r"|(?<=[A-Z])(?=[A-Z][a-z]{2})"  # TVStand, but not TVs
    r"|(?<=[A-Za-z])(?=\d)"       # Chair3
    r"|(?<=\d)(?=[A-Za-z])"       # 3Seater
)
_SEPARATORS = re.compile(r"[\W_]+")
_LETTERS_WITHOUT_ACCENTS = str.maketrans({"ł": "l", "Ł": "L", "ø": "o", "Ø": "O", "æ": "ae", "Æ": "Ae",
                                          "œ": "oe", "Œ": "Oe", "đ": "d", "Đ": "D", "ı": "i"})


def _fold_accents(text: str) -> str:
    """``Étagère`` -> ``Etagere``, ``Łóżko`` -> ``Lozko`` (case kept, so CamelCase still splits)."""
    decomposed = unicodedata.normalize("NFKD", text.translate(_LETTERS_WITHOUT_ACCENTS))
    return "".join(c for c in decomposed if not unicodedata.combining(c))


def _split_words(text: str) -> list[str]:
    """The words of ``text``, numbers included: accents folded, CamelCase and separators split."""
    text = _CAMEL_BOUNDARY.sub(" ", _fold_accents(text))
    return _SEPARATORS.sub(" ", text).casefold().split()


def normalise_text(text: str) -> str:
    """Lower-case words separated by single spaces, without numbers or accents.

    ``"Dining_Chair.003"`` -> ``"dining chair"``, ``"TVStand"`` -> ``"tv stand"``,
    ``"Chair 3"`` -> ``"chair"``, ``"Étagère"`` -> ``"etagere"``. Numbers never
    name a class, so dropping every numeric word removes Blender suffixes
    (".001"), exporter suffixes ("_002") and counters ("Chair 3") alike.
    """
    return " ".join(w for w in _split_words(text) if not w.isdigit())


def _without_noise(text: str) -> tuple[str, ...]:
    """The words of ``text`` less numbers and ``NOISE_WORDS`` ("Sofa_3seat_LightGrey" -> sofa)."""
    words = _split_words(text)
    kept: list[str] = []
    for i, word in enumerate(words):
        after = words[i + 1] if i + 1 < len(words) else ""
        before = words[i - 1] if i > 0 else ""
        counted = before.isdigit() or before in _NUMBER_WORDS
        if (word.isdigit() or word in NOISE_WORDS or (word in _SHADES and after in NOISE_WORDS)
                or ((word.isdigit() or word in _NUMBER_WORDS) and after in _COUNTED_WORDS)
                or (counted and word in _COUNTED_WORDS)):
            continue
        kept.append(word)
    return tuple(kept)


def _foreign_stems(word: str) -> list[str]:
    """Singular candidates of a plural in the other languages: Stühle, Betten, sedie, tavoli, krzesła."""
    stems = []
    if word.endswith(("en", "er", "es")):
        stems.append(word[:-2])                        # Betten, Bücher, sillones
    if word.endswith(("e", "n", "s", "i", "y")):
        stems.append(word[:-1])                        # Stühle, Lampen, chaises, stoły
    if word.endswith("i"):
        stems += [word[:-1] + "o", word[:-1] + "e", word[:-1] + "a"]   # tavoli, bicchieri, książki
    if word.endswith(("e", "y")):
        stems.append(word[:-1] + "a")                  # sedie, lampy
    if word.endswith("a"):
        stems.append(word[:-1] + "o")                  # krzesła
    return [s for s in stems if len(s) >= 4]           # "turn" is no plural of "tur"


def _singular(word: str) -> str:
    """The singular of ``word`` when it is a plural of a known word, else ``word``."""
    if word in _KNOWN_WORDS or len(word) < 3:
        return word
    candidates = []
    if word.endswith("s"):
        candidates.append(word[:-1])                  # chairs
        if word.endswith(("ses", "xes", "zes", "ches", "shes")):
            candidates.append(word[:-2])              # benches, boxes (not "panes" -> "pan")
        if word.endswith("ies"):
            candidates.append(word[:-3] + "y")        # vanities
        if word.endswith("ves"):
            candidates += [word[:-3] + "f", word[:-3] + "fe"]  # shelves
    english = next((c for c in candidates if c in _KNOWN_WORDS), None)
    if english is not None:
        return english
    return next((c for c in _foreign_stems(word) if c in _FOREIGN_WORDS), word)


def _compound_head(word: str) -> str:
    """The head noun of a German or Dutch one-word compound ("glastisch" -> "tisch"), else ``word``."""
    if word in _KNOWN_WORDS:
        return word
    for stem in (word, *_foreign_stems(word)):
        heads = [h for h in COMPOUND_HEADS if stem.endswith(h) and len(stem) - len(h) >= 2]
        if heads:
            return max(heads, key=len)
    return word


def _contained_phrases(words: tuple[str, ...]) -> list[tuple[int, int, str]]:
    """(start, end, label) of every vocabulary or synonym phrase contained in ``words``."""
    found = []
    for end in range(len(words), 0, -1):
        for start in range(max(0, end - _LONGEST_PHRASE), end):
            label = _PHRASES.get(" ".join(words[start:end]))
            if label is not None:
                found.append((start, end, label))
    return found


def _best_contained_phrase(word_sequences: tuple[tuple[str, ...], ...]) -> str | None:
    """The vocabulary entry of the contained phrase ending latest, then longest.

    In a name with a Romance preposition ("lampe de bureau") a phrase before
    the first preposition wins unless one spans it ("table de nuit").
    """
    best: tuple[int, int] | None = None
    best_label: str | None = None
    for words in word_sequences:
        found = _contained_phrases(words)
        preposition = next((i for i, w in enumerate(words) if i > 0 and w in ROMANCE_PREPOSITIONS), None)
        if preposition is not None and not any(s < preposition < e for s, e, _ in found):
            found = [f for f in found if f[1] <= preposition] or found
        for start, end, label in found:
            key = (end, end - start)
            if best is None or key > best:
                best, best_label = key, label
    return best_label


def _label_of_words(words: tuple[str, ...]) -> str | None:
    exact = _PHRASES.get(" ".join(words))
    if exact is not None:
        return exact
    singular = tuple(_singular(w) for w in words)
    exact = _PHRASES.get(" ".join(singular))
    if exact is not None:
        return exact
    heads = tuple(_compound_head(w) for w in singular)
    joined = tuple(part for w in singular for part in _JOINED.get(w, (w,)))
    return _best_contained_phrase((words, singular, heads, joined))


@lru_cache(maxsize=4096)
def normalise_label(text: str) -> str | None:
    """The vocabulary entry a free-text label names, or None when it cannot be placed."""
    normalised = normalise_text(text)
    if not normalised:
        return None
    exact = _PHRASES.get(normalised)
    if exact is not None:
        return exact
    for words in dict.fromkeys((_without_noise(text), tuple(normalised.split()))):
        label = _label_of_words(words) if words else None
        if label is not None:
            return label
    return None


def class_index(vocab_label: str) -> int:
    """Embedding index of a vocabulary entry: 1 + its position (0 is ``CORNER``)."""
    if vocab_label == CORNER:
        return 0
    try:
        return 1 + VOCABULARY.index(vocab_label)
    except ValueError:
        raise ValueError(f"'{vocab_label}' is not a vocabulary entry") from None


def resolve_label(text: str, object_id: str) -> tuple[str, str | None]:
    """(vocabulary entry, warning or None) for the label of one object.

    A label that cannot be placed becomes ``"other"`` with a warning naming the
    object, in the form of docs/formats.md §2's ``warnings``.
    """
    label = normalise_label(text)
    if label is not None:
        return label, None
    return OTHER, (f"label '{text}' of object '{object_id}' is not in the vocabulary; "
                   f"treated as '{OTHER}'")


def unknown_label_warnings(labelled: Iterable[tuple[str, str]], named: int = 5) -> list[str]:
    """One warning per unknown label, naming the objects it covers (at most ``named`` of them).

    ``labelled`` holds (object id, label text) pairs. Labels count as the same
    when their normalised text is ("Gizmo.001", "gizmo_02"); a label of a
    single object is reported as ``resolve_label`` reports it.
    """
    groups: dict[str, list[tuple[str, str]]] = {}
    for object_id, text in labelled:
        if normalise_label(text) is None:
            groups.setdefault(normalise_text(text) or text, []).append((object_id, text))
    lines = []
    for key, members in groups.items():
        if len(members) == 1:
            lines.append(resolve_label(members[0][1], members[0][0])[1])
            continue
        shown = ", ".join(f"'{object_id}'" for object_id, _ in members[:named])
        more = f" and {len(members) - named} more" if len(members) > named else ""
        lines.append(f"label '{key}' of {len(members)} objects ({shown}{more}) is not in the vocabulary; "
                     f"treated as '{OTHER}'")
    return lines


def labels_json() -> dict[str, object]:
    """The vocabulary and synonyms as printed by ``python -m core labels`` (docs/formats.md §4)."""
    return {"vocabulary": list(VOCABULARY), "synonyms": dict(sorted(SYNONYMS.items()))}
