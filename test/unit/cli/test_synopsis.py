"""The README's command-line synopsis is checked against argparse, the one source of the options.

Every option the synopsis names exists on its subcommand, and every option of a subcommand is in the
synopsis (hidden ones aside). The commands msg_docs spells out name only options that exist.
"""
import argparse
import re
from pathlib import Path

import pytest

from robust_planner.cli import _build_parser

ROOT = Path(__file__).resolve().parents[3]
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _commands() -> dict[str, set[str]]:
    """'plan', 'bag info', ... -> the subcommand's long options (without --help and hidden ones)."""
    out = {}

    def walk(prefix: str, parser: argparse.ArgumentParser) -> None:
        subs = _subparsers(parser)
        if prefix and not subs:
            out[prefix] = {o for a in parser._actions if a.help != argparse.SUPPRESS
                           for o in a.option_strings if o.startswith("--")} - {"--help"}
        for name, p in subs.items():
            walk(f"{prefix} {name}".strip(), p)

    walk("", _build_parser())
    return out


def _entries(text: str) -> list[tuple[str, str]]:
    """(command, text) of each ``robust-planner ...`` command in ``text``, continuation lines joined."""
    commands = sorted(_commands(), key=len, reverse=True)
    out = []
    for m in re.finditer(r"robust-planner ((?:[^\n`]|\\\n|\n(?=\s{4}))+)", text):
        body = re.sub(r"#[^\n]*", "", m.group(1))
        body = re.split(r" {3,}(?=[A-Za-z_])", body)[0]  # a second column beside the command (README's two hosts)
        words = body.split()
        for cmd in commands:
            n = len(cmd.split())
            if words[:n] == cmd.split():
                out.append((cmd, body))
                break
    return out


def _synopsis() -> str:
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Command line", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return block


def test_the_synopsis_names_every_subcommand():
    named = {cmd for cmd, _ in _entries(_synopsis())}
    assert named == set(_commands()), (set(_commands()) - named, named - set(_commands()))


@pytest.mark.parametrize("command", sorted(_commands()))
def test_the_synopsis_lists_exactly_the_options_of(command):
    listed = set().union(*[set(OPTION.findall(body)) for cmd, body in _entries(_synopsis()) if cmd == command])
    have = _commands()[command]
    assert (sorted(have - listed), sorted(listed - have)) == ([], []), (
        f"README's synopsis of `robust-planner {command}`: (missing, unknown) options")


@pytest.mark.parametrize("doc", ["msg_docs/plan_files.md", "msg_docs/recorder_node.md", "msg_docs/example_session.md",
                                 "msg_docs/planner_node.md", "msg_docs/plant_node.md", "README.md"])
def test_the_commands_in_the_docs_name_existing_options(doc):
    have = _commands()
    bad = [(cmd, o) for cmd, body in _entries((ROOT / doc).read_text()) for o in OPTION.findall(body)
           if o not in have[cmd] and o != "--version"]
    assert bad == [], f"{doc}: options no subcommand of that name has"


@pytest.mark.parametrize("text, want", [
    ("robust-planner plan C.yaml --no-such-flag", ("plan", "--no-such-flag")),
    ("robust-planner bag recover B --in-place", ("bag recover", "--in-place")),
])
def test_the_entries_are_read_with_their_command(text, want):
    cmd, body = _entries(text)[0]
    assert (cmd, OPTION.findall(body)[-1]) == want
