"""The label vocabulary and its normaliser (core/labels.py, docs/formats.md §4)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from core.data.shapes import sh3d_label
from core.scene.labels import (
    CORNER,
    NOISE_WORDS,
    NUM_CLASSES,
    OTHER,
    SYNONYMS,
    VOCABULARY,
    _invert,
    class_index,
    labels_json,
    normalise_label,
    normalise_text,
    resolve_label,
    unknown_label_warnings,
)
from core.scene.languages import COMPOUND_HEADS, TRANSLATIONS

FIXTURES = Path(__file__).resolve().parent / "fixtures"

REQUIRED_CLASSES = ("bed", "nightstand", "wardrobe", "cabinet", "dresser", "shelf", "desk",
                    "table", "chair", "armchair", "sofa", "stool", "lamp", "tv", "monitor",
                    "tv stand", "toilet", "bathtub", "sink", "refrigerator", "stove", "washer",
                    "dishwasher", "fireplace", "plant", "trash can", "door", "window")


def _plural(word: str) -> str:
    if word.endswith("f"):
        return word[:-1] + "ves"
    if word.endswith("y") and word[-2] not in "aeiou":
        return word[:-1] + "ies"
    if word.endswith(("x", "ch", "sh")):
        return word + "es"
    return word + "s"


def test_vocabulary_shape():
    assert VOCABULARY[-1] == "other"
    assert len(VOCABULARY) == len(set(VOCABULARY)) <= 60
    assert CORNER not in VOCABULARY
    assert NUM_CLASSES == len(VOCABULARY) + 1
    for entry in VOCABULARY:
        assert normalise_text(entry) == entry


@pytest.mark.parametrize("entry", REQUIRED_CLASSES)
def test_contract_classes_are_vocabulary_entries(entry):
    assert entry in VOCABULARY
    assert normalise_label(entry) == entry


def test_every_vocabulary_entry_is_idempotent():
    for entry in VOCABULARY:
        assert normalise_label(entry) == entry
        assert normalise_label(normalise_label(entry)) == entry


def test_synonyms_are_normalised_and_target_the_vocabulary():
    for phrase, target in SYNONYMS.items():
        assert normalise_text(phrase) == phrase, phrase
        assert target in VOCABULARY, (phrase, target)
        assert phrase not in VOCABULARY, phrase
        assert normalise_label(phrase) == target, phrase


def test_a_synonym_listed_under_two_entries_is_refused():
    assert _invert({"sofa": ("couch",), "bed": ("cot",)}) == {"couch": "sofa", "cot": "bed"}
    with pytest.raises(ValueError, match="'couch'"):
        _invert({"sofa": ("couch",), "bed": ("couch",)})


@pytest.mark.parametrize("text, expected", [
    ("Armchair", "armchair"), ("arm chair", "armchair"), ("dining table", "table"),
    ("coffee table", "table"), ("side table", "table"), ("end table", "table"),
    ("bookshelf", "shelf"), ("bookcase", "shelf"), ("shelving", "shelf"), ("oven", "stove"),
    ("range", "stove"), ("cooktop", "stove"), ("couch", "sofa"), ("settee", "sofa"),
    ("loveseat", "sofa"), ("television", "tv"), ("tv set", "tv"), ("tele", "tv"),
    ("night stand", "nightstand"), ("bedside table", "nightstand"),
    ("bedside cabinet", "nightstand"), ("fridge", "refrigerator"), ("washing machine", "washer"),
    ("bin", "trash can"), ("trash bin", "trash can"), ("garbage can", "trash can"),
    ("waste basket", "trash can"), ("floor lamp", "lamp"), ("desk lamp", "lamp"),
    ("table lamp", "lamp"), ("ceiling light", "lamp"), ("potted plant", "plant"),
    ("houseplant", "plant"), ("office chair", "chair"), ("dining chair", "chair"),
    ("desk chair", "chair"), ("bar stool", "stool"), ("TV", "tv"), ("tv stand", "tv stand"),
])
def test_contract_and_brief_synonyms(text, expected):
    assert normalise_label(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("Sofa.001", "sofa"), ("Chair_002", "chair"), ("Chair 3", "chair"), ("Chair3", "chair"),
    ("Dining Chair.003", "chair"), ("Table.001.002", "table"), ("Chair (1)", "chair"),
    ("NightStand", "nightstand"), ("TVStand", "tv stand"), ("TrashCan", "trash can"),
    ("CoffeeTable.004", "table"), ("dining-table", "table"), ("coffee_table", "table"),
    ("kitchen.cabinet", "cabinet"), ("  SOFA  ", "sofa"), ("DINING_TABLE", "table"),
])
def test_suffixes_case_camel_case_and_separators(text, expected):
    assert normalise_label(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("Dining_Chair.003", "dining chair"), ("TVStand", "tv stand"), ("NightStand", "night stand"),
    ("Chair 3", "chair"), ("LaptopComputer", "laptop computer"), ("TVs", "tvs"),
    ("PCMonitor", "pc monitor"), ("3-Seater_Sofa", "seater sofa"), ("a--b__c..d", "a b c d"),
    ("", ""), (".001", ""),
])
def test_normalise_text(text, expected):
    assert normalise_text(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("chairs", "chair"), ("shelves", "shelf"), ("Bookshelves", "shelf"), ("benches", "bench"),
    ("boxes", "box"), ("couches", "sofa"), ("TVs", "tv"), ("Curtains", "curtain"),
    ("dining-tables", "table"), ("lavatories", "toilet"), ("knives", "other"),
    ("kitchen cabinets", "cabinet"), ("big chest of drawers", "dresser"),
])
def test_plurals(text, expected):
    assert normalise_label(text) == expected


def test_plural_of_every_single_word_phrase_names_the_same_class():
    phrases = [p for p in (*VOCABULARY, *SYNONYMS) if " " not in p and not p.endswith("s")]
    for phrase in phrases:
        assert normalise_label(_plural(phrase)) == normalise_label(phrase), phrase


@pytest.mark.parametrize("text, expected", [
    ("big red sofa", "sofa"), ("Office Desk Lamp", "lamp"), ("coffee table lamp", "lamp"),
    ("modern wooden coffee table", "table"), ("coffee table book", "book"),
    ("tv stand wood", "tv stand"), ("SM_Chair_01", "chair"), ("IKEAShelf", "shelf"),
    ("sofa cushion", "pillow"), ("tv remote", "other"), ("toilet paper", "other"),
    ("toilet seat", "toilet"), ("plant pot", "plant"), ("sofa bed", "sofa"),
    ("microwave oven", "microwave"), ("hair dryer", "other"), ("dryer", "washer"),
])
def test_contained_phrases_prefer_the_head_noun(text, expected):
    assert normalise_label(text) == expected


AI2THOR_TYPES = {
    "ArmChair": "armchair", "DiningTable": "table", "CoffeeTable": "table",
    "SideTable": "table", "FloorLamp": "lamp", "DeskLamp": "lamp", "Television": "tv",
    "Fridge": "refrigerator", "GarbageCan": "trash can", "HousePlant": "plant",
    "TVStand": "tv stand", "Dresser": "dresser", "Shelf": "shelf", "ShelvingUnit": "shelf",
    "CounterTop": "counter", "StoveBurner": "stove", "StoveKnob": "stove",
    "Microwave": "microwave", "Toilet": "toilet", "Bathtub": "bathtub",
    "BathtubBasin": "bathtub", "Sink": "sink", "SinkBasin": "sink", "Faucet": "sink",
    "Desk": "desk", "Bed": "bed", "Sofa": "sofa", "Chair": "chair", "Stool": "stool",
    "Ottoman": "ottoman", "Footstool": "ottoman", "Painting": "painting", "Poster": "painting",
    "Mirror": "mirror", "Window": "window", "Doorway": "door", "Doorframe": "door",
    "LaptopComputer": "laptop", "Laptop": "laptop", "Desktop": "computer", "Book": "book",
    "Vase": "vase", "Pillow": "pillow", "Box": "box", "Cabinet": "cabinet", "Drawer": "cabinet",
    "Safe": "cabinet", "Curtains": "curtain", "Blinds": "curtain", "ShowerCurtain": "curtain",
    "ShowerDoor": "shower", "ShowerGlass": "shower", "ShowerHead": "shower",
    "Towel": "towel", "HandTowel": "towel", "TowelHolder": "towel",
    "HandTowelHolder": "towel", "Cloth": "towel", "AlarmClock": "clock", "Watch": "clock",
    "CoffeeMachine": "kitchen appliance", "Toaster": "kitchen appliance",
    "Kettle": "kitchen appliance", "Pot": "cookware", "Pan": "cookware", "Bowl": "bowl",
    "Plate": "plate", "Cup": "cup", "Mug": "cup", "Bottle": "bottle", "WineBottle": "bottle",
    "SoapBottle": "bottle", "SprayBottle": "bottle", "TeddyBear": "toy", "BasketBall": "toy",
    "Statue": "decoration", "Candle": "decoration", "TableTopDecor": "decoration",
    "RoomDecor": "decoration", "TissueBox": "box", "LaundryHamper": "basket",
    "GarbageBag": "trash can", "DogBed": "bed", "CellPhone": "phone", "Newspaper": "book",
    "ToiletPaper": "other", "ToiletPaperHanger": "other", "RemoteControl": "other",
    "LightSwitch": "other", "DishSponge": "other", "Apple": "other", "Knife": "other",
    "ButterKnife": "other", "SaltShaker": "other", "WateringCan": "other",
    "VacuumCleaner": "other", "CD": "other", "Boots": "other",
}


@pytest.mark.parametrize("object_type, expected", sorted(AI2THOR_TYPES.items()))
def test_ai2thor_object_types(object_type, expected):
    assert normalise_label(object_type) == expected


def test_unknown_labels():
    for text in ("gizmo", "", "...", "42", "wall", "SM_Gizmo_LOD0", "Oak", "large_v2", "Arrow turn right"):
        assert normalise_label(text) is None, text


def test_resolve_label():
    assert resolve_label("Dining Chair.003", "Chair.003") == ("chair", None)
    assert resolve_label("other", "Thing") == ("other", None)
    assert resolve_label("gizmo", "X") == (
        "other", "label 'gizmo' of object 'X' is not in the vocabulary; treated as 'other'")


def test_class_index():
    assert class_index(CORNER) == 0
    assert class_index(VOCABULARY[0]) == 1
    assert class_index("other") == NUM_CLASSES - 1
    assert sorted(class_index(v) for v in VOCABULARY) == list(range(1, NUM_CLASSES))
    with pytest.raises(ValueError, match="gizmo"):
        class_index("gizmo")


def test_labels_json_round_trips_through_json():
    data = json.loads(json.dumps(labels_json()))
    assert data["vocabulary"] == list(VOCABULARY)
    assert data["synonyms"] == dict(SYNONYMS)
    assert data["synonyms"]["couch"] == "sofa"


def test_es_plural_only_after_sibilants():
    assert normalise_label("benches") == "bench"
    assert normalise_label("boxes") == "box"
    assert normalise_label("Double window 3 panes") == "window"


@pytest.mark.parametrize("text, expected", [
    ("SM_Chair_01", "chair"), ("SM_KitchenCounter_LOD0", "counter"), ("Table_low", "table"),
    ("Sofa_high.001", "sofa"), ("Lamp_v2", "lamp"), ("Desk_final_v3.002", "desk"), ("UCX_Wardrobe", "wardrobe"),
    ("KitchenCounter", "counter"), ("BedDouble", "bed"), ("Sofa_3seat", "sofa"), ("3-Seater_Sofa", "sofa"),
    ("Couch_2_Seater", "sofa"), ("Table_Glass", "table"), ("Glass", "cup"), ("Wine Glass", "cup"),
    ("Sofa_LightGrey", "sofa"), ("Table_LightOak", "table"), ("Desk Light", "lamp"), ("OakTable", "table"),
    ("large oak cabinet", "cabinet"), ("Chair_Wood_Black", "chair"), ("Bookshelves_Large", "shelf"),
    ("Chairs_set", "chair"), ("Nightstands", "nightstand"), ("TVStand_Walnut_120x40", "tv stand"),
    ("Wardrobe_2door", "wardrobe"), ("Cabinet_4Drawers", "cabinet"), ("2_Door_Fridge", "refrigerator"),
    ("three door wardrobe", "wardrobe"), ("Door_2", "door"), ("Double_Door", "door"),
])
def test_artist_and_asset_store_names(text, expected):
    assert normalise_label(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("tvstand", "tv stand"), ("trashcan", "trash can"), ("trashcans", "trash can"), ("diningtable", "table"),
    ("coffeetable", "table"), ("washingmachine", "washer"), ("pottedplant", "plant"), ("officechair", "chair"),
    ("SM_trashcan_01", "trash can"), ("chair_coffeetable", "table"), ("flowerbed", None), ("tablecloth", None),
])
def test_phrases_written_as_one_word(text, expected):
    """Datasets and exporters that drop spaces and case write "tv stand" as "tvstand": a known
    phrase of several words written as one names its class; other run-together words do not split."""
    assert normalise_label(text) == expected


@pytest.mark.parametrize("text, expected", [
    # German, with compounds and plurals
    ("Nachttisch", "nightstand"), ("Schreibtisch", "desk"), ("Esstisch", "table"), ("Glastisch", "table"),
    ("Stuhl", "chair"), ("Stühle", "chair"), ("Schreibtischstuhl", "chair"), ("Kleiderschrank", "wardrobe"),
    ("Küchenschrank", "cabinet"), ("Bücherregal", "shelf"), ("Stehlampe", "lamp"), ("Lampen", "lamp"),
    ("Sessel", "armchair"), ("Kinderbetten", "bed"), ("Kühlschrank", "refrigerator"), ("Wanduhr", "clock"),
    ("Fernseher", "tv"), ("Waschbecken", "sink"), ("Badewanne", "bathtub"), ("Teppich", "rug"),
    # French
    ("Lit", "bed"), ("Table de nuit", "nightstand"), ("Chaise", "chair"), ("chaise de bureau", "chair"),
    ("Canapé", "sofa"), ("Étagère", "shelf"), ("Fauteuil", "armchair"), ("lampe de bureau", "lamp"),
    ("Réfrigérateur", "refrigerator"), ("Évier", "sink"), ("Poubelle", "trash can"),
    # Spanish
    ("Mesita de noche", "nightstand"), ("Silla", "chair"), ("sillas", "chair"), ("Mesa", "table"),
    ("Sofá cama", "sofa"), ("Lámpara de pie", "lamp"), ("Estantería", "shelf"), ("Armario de cocina", "cabinet"),
    # Italian
    ("Sedia", "chair"), ("sedie", "chair"), ("Tavolo", "table"), ("tavoli", "table"), ("Divano", "sofa"),
    ("Comodino", "nightstand"), ("Scrivania", "desk"), ("Lampada da terra", "lamp"), ("Poltrona", "armchair"),
    # Dutch
    ("Stoel", "chair"), ("stoelen", "chair"), ("Tafel", "table"), ("Nachtkastje", "nightstand"),
    ("Boekenkast", "shelf"), ("Koelkast", "refrigerator"), ("Eettafel", "table"),
    # Portuguese
    ("Cadeira", "chair"), ("Mesa de cabeceira", "nightstand"), ("Geladeira", "refrigerator"),
    ("Estante", "shelf"),
    # Polish
    ("Krzesło", "chair"), ("krzesła", "chair"), ("Łóżko", "bed"), ("Szafka nocna", "nightstand"),
    ("Biurko", "desk"), ("Stół", "table"), ("Szafa", "wardrobe"), ("Lodówka", "refrigerator"),
])
def test_the_vocabulary_in_european_languages(text, expected):
    assert normalise_label(text) == expected


@pytest.mark.parametrize("text", ["Speaker", "Speakers", "Printer", "Piano", "Grand piano", "Lautsprecher",
                                  "Drucker", "Klavier", "Imprimante"])
def test_electronics_and_instruments_fall_back_to_other_without_a_warning(text):
    assert normalise_label(text) == OTHER


def test_translations_are_normalised_and_heads_are_translated_words():
    words = {w for phrases in TRANSLATIONS.values() for p in phrases for w in p.split()}
    for target, phrases in TRANSLATIONS.items():
        assert target in VOCABULARY
        for phrase in phrases:
            assert normalise_text(phrase) == phrase
    assert COMPOUND_HEADS <= words
    assert not COMPOUND_HEADS & {w for p in VOCABULARY for w in p.split()}
    assert not NOISE_WORDS & set(VOCABULARY)


def test_the_data_sets_keep_their_labels():
    """Every name the evaluation's data sets label (AI2-THOR types, Sweet Home 3D models, procedural
    roles) gets the label it had when the seeded evaluation ran; None is a name the data set drops."""
    recorded = json.loads((FIXTURES / "dataset_labels.json").read_text(encoding="utf-8"))
    for kind, expected in recorded["ai2thor"].items():
        label = normalise_label(kind)
        assert (None if label in (None, OTHER) else label) == expected, kind
    for key, expected in recorded["sh3d"].items():
        name, category = key.rsplit("|", 1)
        assert sh3d_label(name, category) == expected, key
    for role, expected in recorded["procedural"].items():
        assert normalise_label(role) == expected, role


def test_unknown_labels_are_reported_once_per_label():
    labelled = [("Gizmo", "Gizmo"), ("Gizmo.001", "Gizmo.001"), ("gizmo_02", "gizmo_02"), ("Chair", "Chair"),
                ("Thing", "Thing")]
    assert unknown_label_warnings(labelled) == [
        "label 'gizmo' of 3 objects ('Gizmo', 'Gizmo.001', 'gizmo_02') is not in the vocabulary; "
        "treated as 'other'",
        "label 'Thing' of object 'Thing' is not in the vocabulary; treated as 'other'"]
    many = [(f"Part.{i:03d}", "Part") for i in range(8)]
    assert unknown_label_warnings(many, named=2) == [
        "label 'part' of 8 objects ('Part.000', 'Part.001' and 6 more) is not in the vocabulary; "
        "treated as 'other'"]
