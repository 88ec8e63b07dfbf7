"""Phrase matching: deterministic, explained, ambiguity and unknowns are errors naming candidates."""

from __future__ import annotations

from pathlib import Path

import pytest

from verifsa.core.errors import MatchError
from verifsa.core.task import load_task
from verifsa.synth.matcher import match_action, match_atom, match_prop, words

from conftest import ROOT
ARM = load_task(ROOT / "tasks/red_blocks")
CROSS = load_task(ROOT / "tasks/cross_road")


def test_content_words() -> None:
    assert words("Place it from the table to an off-table location (B).") == \
        ("place", "table", "off", "table", "location", "b")


@pytest.mark.parametrize("phrase, action", [
    ("target one block on the table", "target_one_block"),
    ("classify the color of the targeted block", "classify_color"),
    ("place it from the table to an off-table location (B)", "place_block"),
    ("leave it on the table", "leave_block"),
])
def test_action_phrases_of_the_arm(phrase: str, action: str) -> None:
    m = match_action(ARM, phrase)
    assert m.name == action and "starts with the phrase" in m.how


def test_action_falls_back_to_the_pddl_action_name() -> None:
    m = match_action(ARM, "put the cube away", pddl_name="place-block")
    assert m.name == "place_block" and "PDDL answer names" in m.how


def test_unknown_action_names_the_closest_candidates() -> None:
    with pytest.raises(MatchError) as e:
        match_action(ARM, "paint the block blue")
    assert "paint the block blue" in str(e.value) and "closest" in str(e.value)


def test_condition_phrases() -> None:
    assert match_prop(ARM, "the block is red").name == "block_red"
    assert match_prop(ARM, "it is red").name == "block_red"          # pronoun: words within a phrase
    assert match_prop(CROSS, "the light is green").name == "traffic_light_is_green"


def test_extra_words_never_match() -> None:
    with pytest.raises(MatchError, match="the traffic light is blue"):
        match_prop(CROSS, "the traffic light is blue")


def test_ambiguous_condition_names_the_candidates() -> None:
    with pytest.raises(MatchError) as e:
        match_prop(ARM, "the block")
    msg = str(e.value)
    assert "ambiguous" in msg and "block_red" in msg and "block_yellow" in msg


def test_pddl_atoms_match_exactly_only() -> None:
    assert match_atom(CROSS, "at_other_side", "p").name == "at_other_side"
    assert match_atom(ARM, "block_red", "p").name == "block_red"
    with pytest.raises(MatchError, match="traffic_light_is_blue"):
        match_atom(CROSS, "traffic_light_is_blue", "p")
    with pytest.raises(MatchError):
        match_atom(ARM, "red", "p")
