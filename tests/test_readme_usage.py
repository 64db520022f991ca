"""The README's usage blocks and every subcommand's ``--help`` name the same options.

A usage block is a fenced code block of README.md whose lines start with ``nnsmc COMMAND``;
indented lines after such a line continue it.  Each subcommand's options, as its parser
accepts them, must all appear in its ``--help`` and in its README usage, and the README
must not name an option the parser does not accept.  ``--plugin`` (added to every command)
and ``-h/--help`` are documented once, not per command.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from nnsmc.cli import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"
COMMON = {"-h", "--help", "--plugin"}
OPTION = re.compile(r"(?<![\w-])(--?[a-zA-Z][\w-]*)")


def _subparsers() -> dict:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    return dict(sub.choices)


def usage_blocks(text: str) -> dict[str, set[str]]:
    """Options named by the README's usage lines, per subcommand."""
    commands = set(_subparsers())
    found: dict[str, set[str]] = {}
    blocks = re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.M | re.S)
    for block in blocks:
        current = None
        for line in block.splitlines():
            words = line.split()
            if line[:1].strip() and words[:1] == ["nnsmc"]:  # a new usage line
                name = next((w for w in words[1:] if not w.startswith("-")), None)
                current = name if name in commands else None
                if current is not None:
                    found.setdefault(current, set())
            elif not line[:1].strip() and line.strip() and current is not None:
                pass  # a continuation line of the current usage
            else:
                current = None
                continue
            if current is not None:
                found[current].update(OPTION.findall(line))
    return found


def accepted(parser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings} - COMMON


def test_usage_parser_reads_continuation_lines():
    text = "```\nnnsmc run --plant P\n          [--dt DT]\nnot usage --zzz\n```\n"
    assert usage_blocks(text) == {"run": {"--plant", "--dt"}}


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_help_shows_every_option(command):
    parser = _subparsers()[command]
    shown = set(OPTION.findall(parser.format_help()))
    missing = accepted(parser) - shown
    assert not missing, f"`nnsmc {command} --help` does not show {sorted(missing)}"


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_readme_usage_matches_parser(command):
    blocks = usage_blocks(README.read_text(encoding="utf-8"))
    assert command in blocks, f"README.md has no usage block for `nnsmc {command}`"
    options = accepted(_subparsers()[command])
    assert blocks[command] - options - COMMON == set(), f"README names options `nnsmc {command}` does not accept"
    assert options - blocks[command] == set(), f"README's usage of `nnsmc {command}` lacks options"


def test_readme_documents_the_common_options():
    text = README.read_text(encoding="utf-8")
    assert "--plugin" in text and "--debug" in text
